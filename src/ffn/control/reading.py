"""What a torque-monitor reading holds, as the faithful law models it.

A reading reports one controller period's servo torque: its mean over the period's servo
samples, or one sample's (``Timing.monitor_sampling``). It may arrive late: whole periods
(``monitor_delay``), a fraction of a period for a mean (``monitor_mix``: the reading holds
1 - mix of its period and mix of the one before, as a current loop's lag or a delay of a
few servo samples makes it), and servo samples for one sample's reading
(``monitor_delay_samples``: the sample that many before the period's last). Commissioning
measures all three (ffn.ident.commission).
"""

from __future__ import annotations

from ffn._validate import scalar, whole
from ffn.control.servo_model import MAX_DELAY_PERIODS
from ffn.errors import ParameterError
from ffn.timing import Timing

__all__ = ["monitor_reading"]


def monitor_reading(timing: Timing, delay: int, mix: float, samples: int) -> tuple[int, float, int]:
    """(monitor_delay, monitor_mix, monitor_delay_samples), checked against ``timing``.

    Raises:
        ParameterError: a delay not a whole number in range, a mix outside [0, 1), or
            samples beyond a period's or given for a period-mean reading.

    """
    delay = whole("monitor_delay", delay, MAX_DELAY_PERIODS)
    mix = scalar("monitor_mix", mix, nonnegative=True)
    if mix >= 1.0:
        raise ParameterError(f"monitor_mix must be in [0, 1), got {mix}")
    samples = whole("monitor_delay_samples", samples, timing.substeps - 1)
    if samples and timing.monitor_sampling != "last":
        raise ParameterError(
            f"monitor_delay_samples = {samples} needs a last-sample monitor (a period-mean "
            f"reading's lag is monitor_mix), got monitor_sampling = {timing.monitor_sampling!r}"
        )
    return delay, mix, samples
