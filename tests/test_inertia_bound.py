"""The model-free law's force gain, bounded by an inertia identified on the arm.

ffn.control.inertia_bound: the direction the servo's nominal inertia Ktau overestimates most
keeps INERTIA_FLOOR of cf_realised's inertia. Checked against an independent eigenvalue
computation, the closed form of the rule, the law's construction and a random KR 6 draw.
"""

import dataclasses
import warnings

import numpy as np
import pinocchio as pin
import pytest

from ffn import bench
from ffn.bench.profile_runs import commissioned_model, run_law_on
from ffn.control import from_identification
from ffn.control.faithful import MAX_MODEL_FREE_FORCE_GAIN, MODEL_FREE_MIN_CF
from ffn.control.inertia_bound import (
    INERTIA_FLOOR,
    force_gain_for_ratio,
    identified_bound,
    largest_inertia_ratio,
)
from ffn.errors import ConfigurationError, FfnWarning, ParameterError
from ffn.ident import load_model, save_model
from ffn.ident.dynamics_params import IdentifiedDynamics
from ffn.metrics import nrmse
from ffn.records import ArmModel
from ffn.sim.profiles import profile
from ffn.sim.truth import dynamic_parameters, true_estimates
from ffn.timing import Timing


def _perfect(robot, scale=1.0):
    """What a perfect dynamic identification finds: the URDF's inertias, times ``scale``."""
    full = np.concatenate([dynamic_parameters(robot), robot.model.armature]) * scale
    found = IdentifiedDynamics.create(robot.model, full, (), [], [], [])
    return dataclasses.replace(found, home=robot.home)


def _h(model, q):
    h = pin.crba(model, model.createData(), q)
    return np.triu(h) + np.triu(h, 1).T


def test_the_ratio_is_the_largest_eigenvalue_of_ktau_h_inverse(kr6):
    at_home = largest_inertia_ratio(kr6.model, kr6.servo.ktau, kr6.home, span_rad=0.0)
    direct = np.linalg.eigvals(np.diag(kr6.servo.ktau) @ np.linalg.inv(_h(kr6.model, kr6.home)))
    assert at_home == pytest.approx(direct.real.max(), rel=1e-12)
    assert round(at_home, 2) == 1.93  # docs/faithful.md's table: 0.67 to 1.93 at home
    near = largest_inertia_ratio(kr6.model, kr6.servo.ktau, kr6.home)
    assert at_home < near <= 2.37 * 1.001  # the table: up to 2.37 within 0.5 rad
    # an arm whose H is Ktau everywhere (a one-joint arm at its own inertia) has ratio 1
    one = pin.buildSampleModelManipulator()
    q = pin.neutral(one)
    ktau = np.diag(_h(one, q)).copy()
    assert largest_inertia_ratio(one, ktau, q, span_rad=0.0) >= 1.0 - 1e-12


@pytest.mark.parametrize("ratio", [1.2, 1.93, 2.37, 3.0])
def test_the_bound_keeps_the_floor_of_the_inertia_cf_realised_gives(ratio):
    gain = force_gain_for_ratio(ratio, ceiling=100.0)
    cf_r = 1.0 / (1.0 + gain)
    # along the eigenvector the apparent inertia is 1 - (1 - cf_r) lambda of H
    assert 1.0 - (1.0 - cf_r) * ratio == pytest.approx(INERTIA_FLOOR * cf_r, rel=1e-12)
    assert force_gain_for_ratio(ratio, ceiling=0.1) == 0.1


def test_no_bound_where_ktau_does_not_overestimate_and_bad_input_is_refused(mk3s):
    assert force_gain_for_ratio(1.0, ceiling=0.9) == 0.9
    assert force_gain_for_ratio(0.7, ceiling=0.9) == 0.9
    with pytest.raises(ConfigurationError, match="floor"):
        force_gain_for_ratio(2.0, ceiling=0.9, floor=1.0)
    with pytest.raises(ConfigurationError, match="home"):
        arm = ArmModel(mk3s.servo, Timing(), true_estimates(mk3s), dynamics=object())
        identified_bound(arm, 0.5, 0.9)


def test_a_bound_note_that_is_not_text_is_refused(mk3s):
    arm = ArmModel(mk3s.servo, Timing(), true_estimates(mk3s))
    with pytest.raises(ParameterError, match="bound_note must be a str, got 3"):
        from_identification(arm, cf=1.0, cd=0.0, cg=0.0, bound_note=3)


def test_the_law_takes_its_bound_from_identified_dynamics_and_says_so(kr6, mk3s, tmp_path):
    arm = ArmModel(kr6.servo, Timing(), true_estimates(kr6))
    plain = from_identification(arm, cf=1.0, cd=0.0, cg=0.0)
    assert plain.max_force_gain == MAX_MODEL_FREE_FORCE_GAIN
    assert plain.bound_note == ""
    with_dynamics = dataclasses.replace(arm, dynamics=_perfect(kr6))
    expected = force_gain_for_ratio(
        largest_inertia_ratio(kr6.model, kr6.servo.ktau, kr6.home), MAX_MODEL_FREE_FORCE_GAIN
    )
    with pytest.warns(FfnWarning, match="identified inertia"):
        law = from_identification(with_dynamics, cf=0.5, cd=0.0, cg=0.0)
    assert law.max_force_gain == pytest.approx(expected, rel=1e-12) and expected < 0.4
    assert law.cf_realised == pytest.approx(1.0 / (1.0 + expected)) and not law.model_based
    assert law.bound_note.startswith("identified inertia: largest lambda(Ktau H^-1) 2.")
    # a bound given by the caller stands; cf = 1 feeds back no external torque to bound
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FfnWarning)
        given = from_identification(with_dynamics, cf=0.5, cd=0.0, cg=0.0, max_force_gain=0.8)
    assert given.max_force_gain == 0.8
    assert from_identification(with_dynamics, cf=1.0, cd=0.0, cg=0.0).max_force_gain == 0.9
    # the MK3S's Ktau is within 7 % of H near home: the constant bound is the tighter one
    mk = ArmModel(mk3s.servo, Timing(), true_estimates(mk3s), dynamics=_perfect(mk3s))
    with pytest.warns(FfnWarning, match="cf_realised"):
        light = from_identification(mk, cf=0.5, cd=0.0, cg=0.0)
    assert light.cf_realised == pytest.approx(MODEL_FREE_MIN_CF)
    assert light.bound_note.startswith("the constant bound 0.9; the identified inertia allows")
    # a model file read for the robot gives its dynamics the robot's home
    loaded = load_model(save_model(tmp_path / "kr6.json", kr6, with_dynamics), kr6)
    assert np.array_equal(loaded.dynamics.home, kr6.home)


def test_a_random_kr6_draw_at_half_the_inertia_follows_eq6_with_the_bound(kr6):
    """Random draw 0, tip push at (0.5, 0, 0): nrmse 2.02 at the constant bound, 0.41 here.

    The dynamics are a perfect identification's in the monitor's units (the drawn torque
    constant scales every torque it reports): docs/dynamics.md measures identified H within
    1-5 % of that, and the largest ratio within 1.5 % on draws 0 and 1.
    """
    prof = profile("random", 0)
    tasks = bench.plan(
        robots=["kr6r900"], laws=["faithful"], scenarios=["tip-push"],
        servo_profile="random", draws=1, seed=0,
    )  # fmt: skip
    (task,) = [t for t in tasks if (t.cf, t.cd) == (0.5, 0.0)]
    force = task.scenario.force.build(kr6, task.robot)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = commissioned_model(kr6, prof)
        dyn = _perfect(kr6, 1.0 / (1.0 + prof.ktau_error))
        errors = {}
        arms = {"constant": model, "identified": dataclasses.replace(model, dynamics=dyn)}
        for name, arm in arms.items():
            law = from_identification(arm, cf=0.5, cd=0.0, cg=0.0)
            real, ideal, _ = run_law_on(task, force, prof, law)
            assert real.stable
            errors[name] = nrmse(real, ideal)
    assert errors["constant"] > 1.5  # the coupled A2 / A3 direction, far lighter than asked
    assert errors["identified"] < 0.6


def test_the_bench_identifies_the_inertia_where_a_model_free_law_is_asked_below_cf_1(
    kr6, monkeypatch
):
    """ffn bench off matched: a cf < 1 row's law carries the arm's identified inertia.

    Random draw 0, tip push: the row's cf_realised is the bounded law's (0.745 measured, the
    constant bound's 0.526 without it) and its nrmse 0.41 (2.02 without); 0.365 against
    eq. (6) at cf_realised (nrmse_at_cf_realised). A cf = 1 row
    identifies nothing more than the commissioning.
    """
    from ffn.bench import profile_runs
    from ffn.bench.runs import run_one

    tasks = bench.plan(
        robots=["kr6r900"], laws=["faithful"], scenarios=["tip-push"],
        servo_profile="random", draws=1, seed=0,
    )  # fmt: skip
    light = next(t for t in tasks if (t.cf, t.cd) == (0.5, 0.0))
    heavy = next(t for t in tasks if (t.cf, t.cd) == (1.0, 0.0))
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        row = run_one(light)[0]
        assert row.stable and row.draw_seed == 0
        assert 0.65 < row.cf_realised < 0.85
        assert row.nrmse < 0.6
        # against eq. (6) at the cf it realises: closer (0.365 measured), and still not
        # there, as H - (1 - cf_r) Ktau is not cf_r H
        assert 0.2 < row.nrmse_at_cf_realised < row.nrmse
        # the row says cf_realised; the law's warning, different per draw, is not repeated
        assert not [w for w in seen if "lowest cf it realises" in str(w.message)]

        def refuse(*args, **kwargs):
            raise AssertionError("a cf = 1 row identified the inertia")

        monkeypatch.setattr(profile_runs, "identify_dynamics", refuse)
        law = profile_runs._law(heavy, identified=False)
    assert law.cf_realised == 1.0 and law.max_force_gain == MAX_MODEL_FREE_FORCE_GAIN


def test_an_arm_whose_inertia_cannot_be_identified_keeps_the_constant_bound(monkeypatch):
    """The bench says why and builds the law on commissioning alone, as on a real arm."""
    from ffn.bench import profile_runs

    def fail(*args, **kwargs):
        raise ConfigurationError("no excitation motion clears the floor")

    monkeypatch.setattr(profile_runs, "identify_dynamics", fail)
    profile_runs._with_inertia.cache_clear()
    with pytest.warns(FfnWarning, match=r"mk3s: inertia not identified \(no excitation.*constant"):
        model = profile_runs._with_inertia("mk3s", "random", 3, False)
    profile_runs._with_inertia.cache_clear()
    assert model.dynamics is None
    assert model == profile_runs._commissioned("mk3s", "random", 3)
