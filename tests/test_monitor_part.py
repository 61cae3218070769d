"""A last-sample monitor reading part of a period late: commissioning finds the sample it
holds, the law models it (issue 11: random truth draws delay the monitor by 0-1 period)."""

from __future__ import annotations

import dataclasses
import json

import pytest

from ffn.control.faithful import FaithfulLaw
from ffn.errors import ConfigurationError, ParameterError
from ffn.ident import commission
from ffn.ident.model_file import load_model, save_model
from ffn.records import ArmModel
from ffn.sim import true_estimates
from ffn.sim.profiles import build_arm, profile
from ffn.timing import Timing

LAST = Timing(monitor_sampling="last")


def _last(samples: int, **fields: object):
    """The law's own simulator, its monitor reporting one sample ``samples`` late."""
    return dataclasses.replace(
        profile("matched"),
        monitor_sampling="last",
        monitor_delay_periods=samples / LAST.substeps,
        **fields,
    )


@pytest.mark.parametrize("samples", [1, 2, 3, 4])
def test_commissioning_finds_the_sample_a_reading_holds(mk3s, samples):
    c = commission(mk3s, build_arm(mk3s, _last(samples)))
    assert c.monitor_sampling == "last"
    assert (c.monitor_delay, c.monitor_delay_samples) == divmod(samples, 4)
    assert c.summary()["monitor_delay_samples"] == samples % 4
    model = c.arm_model(true_estimates(mk3s))
    assert model.monitor_delay_samples == samples % 4


def test_the_law_follows_eq6_with_the_sample_it_is_told(mk3s, demo_push_nrmse):
    """The demo push at (1, 0.5, 0), each reading the sample half a period before the
    period's last: told that sample the law is as faithful as with no delay (0.0042
    measured; 0.0041 with no delay), told the last sample of the period or of the one
    before it is not (0.104, 0.105)."""
    # fmt: off
    laws = {
        (whole, part): FaithfulLaw(
            mk3s.servo, true_estimates(mk3s), cf=1.0, cd=0.5, cg=0.0, timing=LAST,
            monitor_delay=whole, monitor_delay_samples=part,
        )
        for whole, part in ((0, 2), (0, 0), (1, 0))
    }
    # fmt: on
    errors = demo_push_nrmse(_last(2), laws)
    assert errors[(0, 2)] < 0.01, errors
    assert min(errors[(0, 0)], errors[(1, 0)]) > 10 * errors[(0, 2)], errors


@pytest.mark.parametrize(
    ("value", "timing", "match"),
    [
        (-1, LAST, "monitor_delay_samples"),
        (4, LAST, "monitor_delay_samples"),
        (1.5, LAST, "monitor_delay_samples"),
        (2, Timing(), "needs a last-sample monitor.*got monitor_sampling = 'mean'"),
    ],
)
def test_a_bad_sample_names_itself(mk3s, value, timing, match):
    with pytest.raises(ParameterError, match=match):
        FaithfulLaw(
            mk3s.servo, true_estimates(mk3s), cf=1.0, cd=0.5, cg=0.0, timing=timing,
            monitor_delay_samples=value,
        )  # fmt: skip


def test_the_model_file_keeps_the_sample(mk3s, tmp_path):
    model = ArmModel(mk3s.servo, LAST, true_estimates(mk3s), monitor_delay_samples=3)
    path = tmp_path / "model.json"
    save_model(path, mk3s, model)
    assert load_model(path, mk3s).monitor_delay_samples == 3
    doc = json.loads(path.read_text())
    doc["servo"]["monitor_delay_samples"] = 4
    path.write_text(json.dumps(doc))
    with pytest.raises(ConfigurationError, match=r"monitor_delay_samples.*0\.\.3"):
        load_model(path, mk3s)
    doc["servo"].update(monitor_delay_samples=1, monitor_sampling="mean")
    path.write_text(json.dumps(doc))
    with pytest.raises(ConfigurationError, match="monitor_delay_samples = 1 needs"):
        load_model(path, mk3s)
    del doc["servo"]["monitor_delay_samples"]  # a file written before: the last sample
    path.write_text(json.dumps(doc))
    assert load_model(path, mk3s).monitor_delay_samples == 0
