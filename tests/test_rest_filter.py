"""The faithful law across a reference delay: the rest torque's low-pass, the correction's step."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import ffn
from ffn.control import from_identification
from ffn.control.faithful import FaithfulLaw
from ffn.control.servo_model import OUTPUTS, REST_TIME_CONSTANT_LONG_S, REST_TIME_CONSTANT_S
from ffn.demo import demo_push
from ffn.errors import ParameterError
from ffn.ident import commission
from ffn.metrics import nrmse
from ffn.sim import run_ideal, true_estimates
from ffn.sim.forces import Shifted
from ffn.sim.profiles import build_arm, profile, profile_estimates, truth_friction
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
    assert _law(kr6, reference_delay=2).rest_time_constant_s == REST_TIME_CONSTANT_LONG_S


@pytest.mark.parametrize("value", [-1e-3, math.nan, math.inf])
def test_bad_time_constant_names_the_value(kr6, value):
    with pytest.raises(ParameterError, match="rest_time_constant_s"):
        _law(kr6, reference_delay=1, rest_time_constant_s=value)


def test_the_filter_keeps_an_elastic_arm_with_a_delay_stable():
    """The UR10 (motor share 0.12 at its shoulder) on `typical` (elastic gears, one period of
    reference delay): without the filter the shoulder's reference error alternates in sign
    and grows until the supervisor trips it at 0.038 s; with it the arm rests. Commissioned
    servo, the profile's own friction and gravity, no push."""
    ur10 = ffn.load_robot("ur10")
    prof = profile("typical")
    model = commission(ur10, build_arm(ur10, prof)).arm_model(profile_estimates(ur10, prof))
    assert model.reference_delay == 1
    trips = {}
    for name, kw in (("off", {"rest_time_constant_s": 0.0}), ("on", {})):
        law = from_identification(model, cf=1.0, cd=0.0, cg=0.0, **kw)
        trips[name] = run_on_arm(build_arm(ur10, prof), law, 0.3, preroll_s=0.5).trip
    assert trips["off"] is not None and trips["off"].time_s < 0.1, trips["off"]
    assert trips["on"] is None, trips["on"]


@pytest.mark.parametrize("delay", [0, 1, 2])
def test_the_correction_counts_itself_once_whatever_the_delay(kr6, delay):
    """d(bias_now)/d(bias) is 1 - gain with a delay (the model's error less the correction
    already carried), 1 without (the target slot is the target itself, the correction in
    it): either way the step is bias + gain (c - bias), c the model's error."""
    law = _law(kr6, reference_delay=delay, bias_gain=0.3)
    n, size = kr6.nq, law._layout.size
    state = np.random.default_rng(5).normal(size=size * n)
    moved = state.copy()
    moved[6 * n : 7 * n] += 1.0  # the bias row of STATE
    change = law.linear_part(moved)[3] - law.linear_part(state)[3]
    # a difference of two outputs up to 1e4 in size: round-off of 1e-12 of them
    np.testing.assert_allclose(change, 0.7 if delay else 1.0, rtol=1e-9)


def test_a_delayed_slot_holds_the_target_less_its_correction(kr6):
    """After a compiled step the newest queued target is the step's target less its bias."""
    law = _law(kr6, reference_delay=2)
    law.step(np.array(kr6.home), np.zeros(kr6.nq), np.zeros(kr6.nq))
    q = np.array(kr6.home) + 1e-3
    law.step(q, np.full(kr6.nq, 0.01), np.full(kr6.nq, 0.5))
    wb, n, lay = law._buffer, kr6.nq, law._layout
    newest = wb.state[(lay.targets + lay.d - 1) * n : (lay.targets + lay.d) * n]
    np.testing.assert_array_equal(newest, wb.target - wb.state[6 * n : 7 * n])


def test_two_periods_of_delay_take_the_longer_filter():
    """The UR10 on `typical` with two periods of reference delay, the demo push at
    (1, 0.5, 0): with the one-period time constant (2 ms) its shoulder's loop through the rest
    torque grows until the supervisor trips it within 0.05 s of the push; with the default
    from two periods on (50 ms) it follows eq. (6) (0.053 measured). Commissioned servo, the
    profile's own friction and gravity."""
    ur10 = ffn.load_robot("ur10")
    prof = dataclasses.replace(profile("typical"), name="two periods", reference_delay_periods=2.0)
    model = commission(ur10, build_arm(ur10, prof)).arm_model(profile_estimates(ur10, prof))
    assert model.reference_delay == 2
    push = demo_push(ur10)
    runs = {}
    for name, kw in (("short", {"rest_time_constant_s": REST_TIME_CONSTANT_S}), ("default", {})):
        law = from_identification(model, cf=1.0, cd=0.5, cg=0.0, **kw)
        arm = build_arm(ur10, prof, force=Shifted(push, 0.5))
        runs[name] = run_on_arm(arm, law, 0.3, preroll_s=0.5)
    assert runs["short"].trip is not None and runs["short"].trip.time_s < 0.1, runs["short"].trip
    assert runs["default"].trip is None, runs["default"].trip
    ideal = run_ideal(ur10, cf=1.0, cd=0.5, cg=0.0, duration_s=0.3, force=push,
                      friction=truth_friction(ur10, prof))  # fmt: skip
    assert nrmse(runs["default"], ideal) < 0.1
