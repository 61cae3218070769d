"""Rest without drift (issue 12, item 2): the rest hold, its breakaway and its hysteresis."""

import numpy as np
import pytest

from ffn.errors import ParameterError
from ffn.metrics import peak_tip_displacement_mm
from ffn.runtime import POSITION, ModeController, RestHold, RestHoldConfig
from ffn.runtime.safety_cases import scaled_gravity
from ffn.sim import Push, SimulatedArm, true_estimates
from ffn.sim.run import run_on_arm, simulated_law


def law_on(robot, scale=1.0, cd=0.0):
    est = scaled_gravity(true_estimates(robot), scale)
    return simulated_law(robot, cf=1, cd=cd, cg=0, estimates=est)


def breakaway_force(robot, traj, hold):
    released = [e for e in hold.events if e.action.startswith("released")]
    assert released, "the hold never let go"
    k = int(np.searchsorted(traj.t, released[0].time_s))
    return float(np.linalg.norm(traj.force[k])), released[0]


@pytest.mark.parametrize("scale", [1.001, 1.3])
def test_a_gravity_error_does_not_move_the_held_arm(mk3s, scale):
    # 0.1 %: the order of an identified estimate's residual; 30 %: the bad estimate
    plain = run_on_arm(SimulatedArm(mk3s), law_on(mk3s, scale), 1.0)
    hold = RestHold(law_on(mk3s, scale), mk3s)
    held = run_on_arm(SimulatedArm(mk3s), hold, 1.0)
    assert peak_tip_displacement_mm(plain) > 0.1  # the law alone drifts
    assert peak_tip_displacement_mm(held) < 1e-6
    assert hold.held and hold.events == ()
    assert np.all(held.qd == held.qd[0])  # the reference stands still


def test_the_tare_takes_the_residual_so_the_threshold_is_the_hands(mk3s):
    hold = RestHold(law_on(mk3s, 1.3), mk3s)
    run_on_arm(SimulatedArm(mk3s), hold, 0.1)
    est, true = scaled_gravity(true_estimates(mk3s), 1.3), true_estimates(mk3s)
    residual = est.gravity.torque(mk3s.home) - true.gravity.torque(mk3s.home)
    assert np.allclose(hold.tare, residual, atol=1e-3 * np.abs(residual).max())
    assert np.all(np.abs(residual) > hold.breakaway_torque)  # untared, it would break away


def test_a_growing_tip_force_breaks_the_hold_below_5_n_on_the_mk3s(mk3s):
    push = Push.create(10.0, (-1.0, 0.0, 0.0), 0.05, 1.0, 0.0, 0.05)  # 10 N/s at first
    hold = RestHold(law_on(mk3s), mk3s)
    traj = run_on_arm(SimulatedArm(mk3s, force=push), hold, 0.45)
    force, event = breakaway_force(mk3s, traj, hold)
    assert 1.0 < force < 5.0
    assert event.action == "released (breakaway)" and abs(event.value) > event.limit
    before = traj.t < event.time_s
    assert np.all(traj.qd[before] == traj.qd[0])  # held until then
    assert peak_tip_displacement_mm(traj) > 0.1  # and then it moves


def test_breakaway_torques_are_the_force_times_each_joints_lever(kr6):
    hold = RestHold(law_on(kr6), kr6, RestHoldConfig(breakaway_n=4.0, min_lever_m=0.1))
    hold.step(kr6.home, np.zeros(kr6.nq), np.zeros(kr6.nq))
    eps, base = 1e-6, kr6.frame_position(kr6.home)
    levers = []
    for j in range(kr6.nq):  # the tip's speed per unit joint speed, by finite differences
        q = kr6.home.copy()
        q[j] += eps
        levers.append(np.linalg.norm(kr6.frame_position(q) - base) / eps)
    expected = 4.0 * np.maximum(levers, 0.1)
    assert np.allclose(hold.breakaway_torque, expected, rtol=1e-4)
    assert hold.breakaway_torque[-1] == pytest.approx(0.4)  # its axis passes the tip: floor


def test_a_slow_arm_is_held_again_and_stays(mk3s):
    push = Push.create(mk3s.demo_push_n, (-1.0, 0.0, 0.0), 0.05, 0.02, 0.01, 0.02)
    hold = RestHold(law_on(mk3s, cd=0.5), mk3s)  # half friction: eq. (6) comes to rest
    traj = run_on_arm(SimulatedArm(mk3s, force=push), hold, 1.0)
    actions = [e.action for e in hold.events]
    assert actions[0] == "released (breakaway)" and actions[-1] == "held"
    again = hold.events[-1].time_s
    after = traj.t > again
    assert np.ptp(traj.qd[after], axis=0).max() == 0.0  # the reference stands
    assert np.abs(traj.dq[after][-1]).max() < hold.config.rest_speed_rad_s


def test_a_position_mode_moving_the_arm_releases_the_hold(mk3s):
    start = mk3s.home.copy()
    hold = RestHold(law_on(mk3s), mk3s)
    modes = ModeController(
        hold,
        [(0.0, POSITION), (0.3, "forcefree")],
        trajectory=lambda t: start + 0.1 * min(t, 0.2) ** 2 / 0.4 + 0.1 * max(t - 0.2, 0),
    )
    traj = run_on_arm(SimulatedArm(mk3s), modes, 0.4)
    assert [e.action for e in hold.events] == ["released (moving)"]
    # forcefree at 0.3 s does not stop the moving arm: it coasts on (cf, cd, cg) = (1, 0, 0)
    assert traj.dq[-1] == pytest.approx(traj.dq[300], abs=0.01)


def test_no_breakaway_at_rest_on_the_typical_truth(mk3s):
    from ffn.sim.profiles import build_arm

    hold = RestHold(law_on(mk3s), mk3s)
    traj = run_on_arm(build_arm(mk3s, "typical"), hold, 0.3)
    assert hold.events == () and peak_tip_displacement_mm(traj) < 0.01


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"hold_fraction": 1.0}, "hold_fraction must be in (0, 1)"),
        ({"breakaway_n": 0.0}, "breakaway_n"),
        ({"moving_speed_rad_s": 0.001}, "moving_speed_rad_s must exceed"),
        ({"tare_time_constant_s": -1.0}, "tare_time_constant_s"),
    ],
)
def test_bad_settings_are_refused(kwargs, words):
    with pytest.raises(ParameterError, match=words.replace("(", r"\(").replace(")", r"\)")):
        RestHoldConfig(**kwargs)


def test_a_law_without_an_estimate_is_refused(mk3s):
    paper = simulated_law(mk3s, cf=1, cd=0, cg=0, law="paper")
    with pytest.raises(ParameterError, match="external_torque_estimate"):
        RestHold(paper, mk3s)


class _ScriptedLaw:
    """A law whose estimate is a given series: what RestHold reads, and nothing else."""

    period_s = 1e-3

    def __init__(self, robot, estimates, start_steps=0):
        self.n, self._series, self.start_steps = robot.nq, estimates, start_steps
        self._k = 0

    def reset(self):
        self._k = 0

    def step(self, q, dq, tau_monitor):
        self._k += 1
        return np.array(q, dtype=float)

    def external_torque_estimate(self):
        return self._series[min(self._k, len(self._series)) - 1]

    def amend(self, qd_sent):
        pass


def _hold_on(robot, series, config=None, start_steps=0):
    hold = RestHold(_ScriptedLaw(robot, series, start_steps), robot, config)
    for _ in range(len(series)):
        hold.step(robot.home, np.zeros(robot.nq), np.zeros(robot.nq))
    return hold


def test_the_breakaway_torque_stays_above_the_estimates_noise_at_rest(mk3s):
    """Noise at half the force's breakaway torque on joint 2: no breakaway in 10 s."""
    base = _hold_on(mk3s, [np.zeros(2)]).breakaway_torque  # the force's, at home
    rng = np.random.default_rng(4)
    sigma = np.array([0.0, base[1] / 2.0])
    series = list(rng.standard_normal((10_000, 2)) * sigma)
    quiet = _hold_on(mk3s, series)
    assert quiet.events == () and quiet.held
    # the measured noise sets joint 2's breakaway torque: about 6 x its low-passed RMS
    alpha = 1.0 - np.exp(-1.0)  # the estimate's 1 ms low-pass at 1 ms
    low_passed = sigma[1] * np.sqrt(alpha / (2.0 - alpha))
    assert quiet.breakaway_torque[1] == pytest.approx(6.0 * low_passed, rel=0.25)
    assert quiet.breakaway_torque[0] == base[0]
    # on the breakaway torque alone, the same noise breaks the hold
    alone = _hold_on(mk3s, series, RestHoldConfig(noise_factor=0.0))
    assert alone.events and alone.events[0].action == "released (breakaway)"


def test_the_tare_waits_for_a_law_that_averages_its_first_readings(mk3s):
    """An estimate 3 N·m off over its first 0.15 s (a law's start averaging), then right."""
    series = [np.full(2, 3.0)] * 150 + [np.zeros(2)] * 850
    waits = _hold_on(mk3s, series, start_steps=200)
    assert waits.events == () and np.allclose(waits.tare, 0.0, atol=0.01)
    early = _hold_on(mk3s, series)  # a tare over the first 50 ms breaks away on the rest
    assert early.events and early.events[0].action == "released (breakaway)"
