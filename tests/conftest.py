import os

import pytest
from hypothesis import HealthCheck, settings

import ffn

# Property tests (tests/test_properties.py) run a fixed number of examples from a fixed
# seed, so that CI takes a bounded, repeatable time; HYPOTHESIS_PROFILE=thorough searches
# longer, from a random seed, when hunting for a bug.
settings.register_profile(
    "ci",
    max_examples=30,
    derandomize=True,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile("thorough", max_examples=500, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture(scope="session")
def mk3s() -> ffn.Robot:
    return ffn.load_robot("mk3s")


@pytest.fixture(scope="session")
def kr6() -> ffn.Robot:
    return ffn.load_robot("kr6r900")


@pytest.fixture(scope="session")
def demo_push_nrmse(mk3s):
    """nrmse against eq. (6) of the MK3S's demo push at (1, 0.5, 0) on an arm of a profile.

    ``measure(prof, laws)``: for each law of the mapping, the push 0.2 s into a 0.2 s
    preroll, run for 0.6 s on ``build_arm(mk3s, prof)``; the laws' keys, their nrmse.
    """
    from ffn.demo import demo_push
    from ffn.metrics import nrmse
    from ffn.sim import run_ideal
    from ffn.sim.forces import Shifted
    from ffn.sim.profiles import build_arm
    from ffn.sim.run import run_on_arm

    force = demo_push(mk3s)
    ideal = run_ideal(mk3s, cf=1.0, cd=0.5, cg=0.0, duration_s=0.6, force=force)

    def measure(prof, laws):
        arm = lambda: build_arm(mk3s, prof, force=Shifted(force, 0.2))  # noqa: E731
        return {
            k: nrmse(run_on_arm(arm(), law, 0.6, preroll_s=0.2), ideal) for k, law in laws.items()
        }

    return measure
