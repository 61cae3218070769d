"""A reference that arrives part of the way into a period: commissioning finds it, the law
predicts across it (issue 11: random truth draws delay references by any 0-2 periods)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from ffn.control.faithful import FaithfulLaw
from ffn.errors import ConfigurationError, ParameterError
from ffn.ident import commission
from ffn.ident.delay_fit import WINDOW_PERIODS, fit_reference_delay, step_responses
from ffn.ident.model_file import load_model, save_model
from ffn.records import ArmModel
from ffn.sim import true_estimates
from ffn.sim.profiles import build_arm, profile
from ffn.timing import Timing


def _matched(periods: float, **fields: object):
    """The law's own simulator with the reference ``periods`` late (servo-sample steps)."""
    return dataclasses.replace(profile("matched"), reference_delay_periods=periods, **fields)


@pytest.mark.parametrize("periods", [0.25, 0.5, 0.75, 1.5, 2.25])
def test_commissioning_finds_the_delay_to_the_servo_sample(mk3s, periods):
    c = commission(mk3s, build_arm(mk3s, _matched(periods)))
    samples = round(periods * Timing().substeps)
    assert (c.reference_delay, c.reference_delay_samples) == divmod(samples, 4)
    assert c.summary()["reference_delay_samples"] == samples % 4


def test_commissioning_tells_a_late_reference_from_a_lagging_reading(kr6):
    """Half a period of reference delay beside a 0.17 ms current lag and a monitor half a
    period late (the torque readings alone took it, beside the lag only, for no delay and a
    mix of 0.65)."""
    prof = _matched(0.5, current_lag_s=1.7e-4, monitor_delay_periods=0.5)
    c = commission(kr6, build_arm(kr6, prof))
    assert (c.reference_delay, c.reference_delay_samples) == (0, 2)


def test_the_fit_weighs_every_candidate(mk3s):
    c = commission(mk3s, build_arm(mk3s, _matched(0.5)))
    fit = fit_reference_delay(c.recording, mk3s.servo, c.timing, 0.0, 12)
    assert fit.samples == 2 and fit.cost.shape == (13,) and fit.steps > 0
    assert np.argmin(fit.cost) == 2 and fit.cost[2] < 0.5 * np.delete(fit.cost, 2).min()


def test_a_step_response_starts_when_the_step_arrives(mk3s):
    """Nothing moves before the arrival sample; the first period's end moves only for an
    arrival inside it, the less the later."""
    g = step_responses(mk3s.servo, Timing(), 0.0, 8, 1.0)
    assert g.shape == (9, WINDOW_PERIODS, 2)
    first = g[:, 0, 0]
    assert np.all(first[4:] == 0.0) and np.all(np.diff(first[:5]) < 0)
    assert np.all(g[8, :2] == 0.0) and np.all(g[8, 2] > 0)


@pytest.mark.parametrize("filter_s", [0.0, 5e-4])
def test_the_law_follows_eq6_across_half_a_period(mk3s, filter_s, demo_push_nrmse):
    """The demo push at (1, 0.5, 0), the reference half a period late: told the delay to the
    sample the law is as faithful as across a whole period (0.0067-0.0069 measured; 0.0069
    with one whole period), rounded to a whole period either way it is not (0.17, 0.27)."""
    # fmt: off
    laws = {
        (d, m): FaithfulLaw(
            mk3s.servo, true_estimates(mk3s), cf=1.0, cd=0.5, cg=0.0, reference_delay=d,
            reference_delay_samples=m, velocity_filter_s=filter_s,
        )
        for d, m in ((0, 2), (0, 0), (1, 0))
    }
    # fmt: on
    errors = demo_push_nrmse(_matched(0.5, velocity_filter_s=filter_s), laws)
    assert errors[(0, 2)] < 0.01, errors
    assert min(errors[(0, 0)], errors[(1, 0)]) > 10 * errors[(0, 2)], errors


@pytest.mark.parametrize("value", [-1, 4, 1.5, True])
def test_a_bad_part_names_itself(mk3s, value):
    with pytest.raises(ParameterError, match="reference_delay_samples"):
        FaithfulLaw(
            mk3s.servo, true_estimates(mk3s), cf=1.0, cd=0.5, cg=0.0,
            reference_delay_samples=value,
        )  # fmt: skip


def test_the_model_file_keeps_the_part(mk3s, tmp_path):
    model = ArmModel(mk3s.servo, Timing(), true_estimates(mk3s), 1, reference_delay_samples=3)
    path = tmp_path / "model.json"
    save_model(path, mk3s, model)
    assert load_model(path, mk3s).reference_delay_samples == 3
    doc = json.loads(path.read_text())
    doc["servo"]["reference_delay_samples"] = 4
    path.write_text(json.dumps(doc))
    with pytest.raises(ConfigurationError, match=r"reference_delay_samples.*0\.\.3"):
        load_model(path, mk3s)
    del doc["servo"]["reference_delay_samples"]  # a file written before: no part
    path.write_text(json.dumps(doc))
    assert load_model(path, mk3s).reference_delay_samples == 0
