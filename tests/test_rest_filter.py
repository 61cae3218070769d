"""The low-pass on the rest torque the faithful law predicts with across a reference delay."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import ffn
from ffn.control import from_identification
from ffn.control.faithful import FaithfulLaw
from ffn.control.servo_model import OUTPUTS, REST_TIME_CONSTANT_S
from ffn.errors import ParameterError
from ffn.ident import commission
from ffn.sim import true_estimates
from ffn.sim.profiles import build_arm, profile, profile_estimates
from ffn.sim.run import run_on_arm


def _law(robot: ffn.Robot, **kw: object) -> FaithfulLaw:
    return FaithfulLaw(robot.servo, true_estimates(robot), cf=1.0, cd=0.5, cg=0.0, **kw)


def test_the_rest_row_is_a_first_order_low_pass(kr6):
    """Its kept row is held + a (rest - held), a = 1 - exp(-T / tau), rest the raw row."""
    law = _law(kr6, reference_delay=2, rest_time_constant_s=0.004)
    lay, n = law._layout, kr6.nq
    assert lay.rest == lay.size - 1 and lay.tail == lay.m + 1
    state = np.random.default_rng(3).normal(size=lay.size * n)
    out = law.linear_part(state)
    held = state.reshape(lay.size, n)[lay.rest]
    a = 1.0 - math.exp(-law.period_s / 0.004)
    np.testing.assert_allclose(out[-1], held + a * (out[11] - held), rtol=1e-12, atol=1e-12)
    # the step's matrix holds the same row: the compiled step keeps it in its state
    np.testing.assert_allclose(
        (law._linear @ state).reshape(-1, n)[-1], out[-1], rtol=1e-9, atol=1e-9
    )


def test_no_row_without_a_delay_or_with_the_filter_off(kr6):
    """Nothing is predicted without a delay; 0 turns the filter off: the layout is as before."""
    assert _law(kr6)._layout.rest is None
    off = _law(kr6, reference_delay=1, rest_time_constant_s=0.0)
    assert off._layout.rest is None and off._layout.tail == off._layout.m
    assert off.linear_part(np.ones(off._layout.size * kr6.nq)).shape[0] == OUTPUTS + 1
    assert _law(kr6, reference_delay=1).rest_time_constant_s == REST_TIME_CONSTANT_S


@pytest.mark.parametrize("value", [-1e-3, math.nan, math.inf])
def test_bad_time_constant_names_the_value(kr6, value):
    with pytest.raises(ParameterError, match="rest_time_constant_s"):
        _law(kr6, reference_delay=1, rest_time_constant_s=value)


def test_the_filter_keeps_an_elastic_arm_with_a_delay_stable():
    """The UR10 (motor share 0.12 at its shoulder) on elastic gears and one period of
    reference delay, otherwise `matched`: without the filter the shoulder's reference error
    alternates in sign and grows until the supervisor trips it at 0.116 s; with it the arm
    rests. Commissioned servo, the profile's own friction and gravity, no push."""
    ur10 = ffn.load_robot("ur10")
    prof = dataclasses.replace(
        profile("matched"),
        name="test",
        reference_delay_periods=1,
        physics="mujoco",
        integrator="implicitfast",
        physics_substeps=2,
        gear_elasticity=True,
    )
    model = commission(ur10, build_arm(ur10, prof)).arm_model(profile_estimates(ur10, prof))
    assert model.reference_delay == 1
    trips = {}
    for name, kw in (("off", {"rest_time_constant_s": 0.0}), ("on", {})):
        law = from_identification(model, cf=1.0, cd=0.0, cg=0.0, **kw)
        trips[name] = run_on_arm(build_arm(ur10, prof), law, 0.3, preroll_s=0.5).trip
    assert trips["off"] is not None and trips["off"].time_s < 0.2, trips["off"]
    assert trips["on"] is None, trips["on"]
