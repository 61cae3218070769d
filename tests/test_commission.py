"""Commissioning (ffn.ident.commission) and the law it feeds, on arms unlike their documentation."""

import collections

import numpy as np
import pytest

from ffn.control import from_identification, make_law
from ffn.control.servo_model import REST_TIME_CONSTANT_S
from ffn.demo import demo_push
from ffn.errors import ConfigurationError, ParameterError
from ffn.ident import commission
from ffn.metrics import nrmse
from ffn.models import ServoGains
from ffn.records import ArmModel
from ffn.runtime import run
from ffn.sim import PPIServo, SimulatedArm, run_ideal, true_estimates
from ffn.timing import Timing


class DelayedArm:
    """An interface that applies each reference ``d`` periods late and reports the monitor
    ``m`` periods late (a delay line each side), around any arm."""

    def __init__(self, arm, d, m):
        self.arm, self.d, self.m = arm, d, m
        q, _ = arm.read_state()
        self.refs = collections.deque([q.copy()] * d)
        self.readings = collections.deque([arm.read_torque_monitor()] * m)
        self.reading = arm.read_torque_monitor()

    @property
    def period_s(self):
        return self.arm.period_s

    def read_state(self):
        return self.arm.read_state()

    def read_torque_monitor(self):
        return self.reading.copy()

    def write_reference(self, qd):
        self.refs.append(np.array(qd, dtype=float))
        self.arm.write_reference(self.refs.popleft())

    def wait(self):
        self.arm.wait()
        self.readings.append(self.arm.read_torque_monitor())
        self.reading = self.readings.popleft()


def test_the_documented_servo_is_found_on_an_arm_that_matches_it(kr6):
    c = commission(kr6, SimulatedArm(kr6))
    assert (c.reference_delay, c.monitor_delay, c.monitor_sampling) == (0, 0, "mean")
    for measured, documented in ((c.servo.kp, kr6.servo.kp), (c.servo.kv, kr6.servo.kv)):
        np.testing.assert_allclose(measured, documented, rtol=1e-3)
    np.testing.assert_allclose(c.servo.ti, kr6.servo.ti, rtol=1e-3)
    assert np.all(c.noise_sigma < 1e-9)


def test_gains_off_their_documentation_are_measured(mk3s):
    """Ktau Kv 2 % high, Kp 7 % high, Ti 25 % long: commissioning reads the true ones."""
    d = mk3s.servo
    true = ServoGains.create(
        d.kp * 1.07, d.kv * 1.1, d.ktau * 0.93, d.ti * 1.25, d.monitor_scale, 2
    )
    c = commission(mk3s, SimulatedArm(mk3s, servo=PPIServo(true, 2.5e-4)))
    np.testing.assert_allclose(c.servo.kv * c.servo.ktau, true.kv * true.ktau, rtol=1e-3)
    np.testing.assert_allclose(c.servo.kp, true.kp, rtol=1e-3)
    np.testing.assert_allclose(c.servo.ti, true.ti, rtol=1e-3)
    std = np.array([f.std for f in c.fits])
    assert np.all(std > 0) and np.all(np.isfinite(std))


@pytest.mark.parametrize(("d", "m"), [(1, 0), (2, 1), (0, 1)])
def test_delays_of_the_interface_are_found(mk3s, d, m):
    c = commission(mk3s, DelayedArm(SimulatedArm(mk3s), d, m))
    assert (c.reference_delay, c.monitor_delay, c.monitor_sampling) == (d, m, "mean")
    assert c.hypotheses[0].residual < 0.1 * c.hypotheses[1].residual


def test_a_last_sample_monitor_is_told_apart(mk3s):
    c = commission(mk3s, SimulatedArm(mk3s, timing=Timing(monitor_sampling="last")))
    assert c.monitor_sampling == "last" and c.timing.monitor_sampling == "last"


def _fidelity(robot, arm, law, force):
    traj = run(arm, law, duration_s=0.6, kinematics=robot)
    ideal = run_ideal(robot, cf=law.cf, cd=law.cd, cg=law.cg, duration_s=0.6, force=force)
    return nrmse(traj, ideal)


@pytest.mark.parametrize(("d", "m"), [(1, 0), (2, 1)])
def test_the_law_told_the_delays_follows_eq6(mk3s, d, m):
    """One period of transport delay costs nrmse 0.29 unpredicted; predicted, below 0.005.

    The law runs without its damping corner (ffn.control.shaping), whose own cost on this
    rigid arm (0.003) is not the delays', and with the one-period rest filter (2 ms): the
    test is about predicting the delays. The default from two periods on (50 ms, for elastic
    gears) lags the push's torque on this rigid arm: 0.025 measured, checked below 0.05.
    """
    push, est = demo_push(mk3s), true_estimates(mk3s)
    results = []
    for told in (False, True):
        arm = DelayedArm(SimulatedArm(mk3s, force=push), d, m)
        delays = {"reference_delay": d, "monitor_delay": m} if told else {}
        delays["damping_corner_hz"] = 0.0
        delays["rest_time_constant_s"] = REST_TIME_CONSTANT_S
        law = make_law("faithful", mk3s.servo, est, cf=1.0, cd=0.0, cg=0.0, **delays)
        results.append(_fidelity(mk3s, arm, law, push))
    assert results[0] > 0.2
    assert results[1] < 0.005
    if d > 1:  # the default rest filter's cost where the arm is rigid
        delays.pop("rest_time_constant_s")
        law = make_law("faithful", mk3s.servo, est, cf=1.0, cd=0.0, cg=0.0, **delays)
        arm = DelayedArm(SimulatedArm(mk3s, force=push), d, m)
        assert _fidelity(mk3s, arm, law, push) < 0.05


def test_from_identification_builds_the_law_on_what_commissioning_measured(mk3s):
    """The law predicts the commissioned delay (0.29 unpredicted, the test above). The bound
    is the default law's on this rigid arm: 0.0069 measured, of which the one-period damping
    corner (40 Hz, docs/robustness.md) takes its share (0.0034 with the old 60 Hz)."""
    push = demo_push(mk3s)
    c = commission(mk3s, DelayedArm(SimulatedArm(mk3s), 1, 0))
    model = ArmModel(c.servo, c.timing, true_estimates(mk3s), c.reference_delay, c.monitor_delay)
    law = from_identification(model, cf=1.0, cd=0.5, cg=0.0)
    assert law.reference_delay == 1
    assert _fidelity(mk3s, DelayedArm(SimulatedArm(mk3s, force=push), 1, 0), law, push) < 0.01
    with pytest.raises(ConfigurationError, match="needs 'model'"):
        from_identification(model, cf=1.0, cd=0.0, cg=0.0, law="faithful-model")
    with pytest.raises(ParameterError, match="needs an Identification or an ArmModel"):
        from_identification("model.json", cf=1.0, cd=0.0, cg=0.0)
    with pytest.raises(ParameterError, match=r"reference_delay must be in 0\.\.8, got 9"):
        make_law("faithful", mk3s.servo, true_estimates(mk3s), cf=1, cd=0, cg=0, reference_delay=9)


def _large_joint_gain_errors(robot, prof, prefilter_hz):
    """Relative errors of commissioned Kp and Kv on joints 1-3 of the arm of ``prof``."""
    from ffn.ident import CommissionConfig
    from ffn.sim.profiles import build_arm

    config = CommissionConfig(prefilter_hz=prefilter_hz)
    c = commission(robot, build_arm(robot, prof), config=config)
    d = robot.servo
    kp = c.servo.kp / (d.kp * (1 + prof.kp_error)) - 1
    kv = c.servo.kv / (d.kv * (1 + prof.kv_error)) - 1  # the monitor reads the drive's Ktau
    return np.abs(kp[:3]), np.abs(kv[:3])


def test_the_prefilter_takes_the_elastic_gears_ringing_out_of_the_gains():
    """On the typical UR5 (elastic gears, a 0.5 ms velocity filter) the unfiltered fit reads
    Kv 0.24-0.31 % high on the large joints (0.5-1.6 % before the readings' lag was
    modelled); through the 50 Hz prefilter 0.00-0.20 %, and Kp within 0.07 %."""
    import ffn
    from ffn.sim.profiles import profile

    ur5, prof = ffn.load_robot("ur5"), profile("typical", 0)
    _, kv_raw = _large_joint_gain_errors(ur5, prof, 0.0)
    assert kv_raw.min() > 2e-3
    kp, kv = _large_joint_gain_errors(ur5, prof, 50.0)
    assert kv.max() < 0.75 * kv_raw.max() and kp.max() < 1e-3


@pytest.mark.parametrize("corner", [-1.0, float("nan"), float("inf"), 500.0])
def test_a_prefilter_corner_out_of_range_is_refused(mk3s, corner):
    from ffn.ident import CommissionConfig

    with pytest.raises(ParameterError, match=r"prefilter_hz must be finite, >= 0 and below"):
        commission(mk3s, SimulatedArm(mk3s), config=CommissionConfig(prefilter_hz=corner))
