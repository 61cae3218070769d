"""The compiled steps (ffn.control.kernels, ffn.sim.fused) against their readable NumPy form.

Each reference below is the NumPy code the kernels replaced, kept as the specification: the
laws' references and the simulator's must come out the same to the bit, through delays,
monitor mixes, velocity filters, the start's running mean, a model-based estimate, the
exact sign, amends and resets. No timing here (docs/performance.md has the figures).

The faithful law's steady steps with eq. (3)'s friction (ffn.control.fused) sum their two
matrix products row by row in column order and take the C library's tanh, where NumPy's
BLAS sums in its own blocks and NumPy has its own tanh. The reference does the same on
those steps (:func:`in_order`, :func:`libm_tanh`), and the law must still equal it to the
bit; that these two primitives agree with NumPy's within their round-off is checked on
their own (test_fused_primitives_agree_with_numpy_within_round_off), since a difference
in the last bit, fed back through the law's state, grows over a replay as any
perturbation of the state does and says nothing more about the step.
"""

import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest

import ffn
from ffn.bench.figures import measure_figures
from ffn.control import make_law
from ffn.control.faithful import FaithfulLaw
from ffn.control.faithful_model import FaithfulModelLaw
from ffn.control.paper import PaperLaw
from ffn.control.servo_model import OUTPUTS
from ffn.demo import demo_push
from ffn.models.friction import FrictionModel
from ffn.models.gravity import GravityModel
from ffn.records import Estimates
from ffn.sim import MujocoBackend, PinocchioBackend, SimulatedArm, run_forcefree, true_estimates
from ffn.sim.servo import PPIServo
from ffn.timing import Timing


@dataclasses.dataclass(frozen=True, eq=False)
class RisingFriction(FrictionModel):
    """A friction model that is not eq. (3)'s own: the laws must evaluate it, not inline it."""

    def torque(self, dq):
        tau = super().torque(dq)
        tau += 0.3 * self.coulomb * np.exp(-np.square(np.asarray(dq) / 0.05))
        return tau


def in_order(matrix, vector):
    """``matrix @ vector`` with each row's products summed left to right (the fused order)."""
    total = np.zeros(matrix.shape[0])
    for c in range(matrix.shape[1]):
        total += matrix[:, c] * vector[c]
    return total


def libm_tanh(x):
    """tanh of each element by the C library (Python's math.tanh; numba calls the same)."""
    return np.array([math.tanh(v) for v in np.ravel(x)]).reshape(np.shape(x))


class ReferenceFaithful(FaithfulLaw):
    """FaithfulLaw's step as NumPy operations (the form before ffn.control.kernels).

    On a steady step (past the start, k >= max(start_steps, 1)) with eq. (3)'s own
    friction, the matrix products are :func:`in_order`'s and tanh is :func:`libm_tanh`.
    ``operands``, if a list, collects each such step's (matrix, vector) products and tanh
    arguments.
    """

    operands = None

    def reset(self) -> None:
        super().reset()
        self._ref_state = np.zeros(self._layout.size * self.n)
        self._ref_grav = np.zeros(self.n)
        self._ref_parts = None
        self._ref_bands = np.zeros((4, self.n))
        self._ordered = False

    def _product(self, matrix, vector):
        if self.operands is not None and self._ordered:
            self.operands.append(("product", matrix, vector.copy()))
        return in_order(matrix, vector) if self._ordered else matrix @ vector

    def _friction(self, dq):
        model = self.friction
        if not self._ordered:
            return model.torque(dq)
        inv_band = model._inv_band
        if inv_band and self.operands is not None:
            self.operands.append(("tanh", dq * inv_band))
        sgn = libm_tanh(dq * inv_band) if inv_band else np.sign(dq)
        sgn *= model.coulomb
        sgn += model.viscous * dq
        return sgn

    def _gravity(self, q):
        return (
            self._product(self.gravity.regressor.full(q).reshape(self.n, -1), self._gravity_pi)
            + self.gravity.b
        )

    def _step(self, q, dq, tau_monitor):
        tau_s = self.servo.monitor_scale * tau_monitor
        n, state, lay = self.n, self._ref_state, self._layout
        if not self._started:
            z0 = tau_s / self._k
            for i, value in enumerate((q, dq, q, q, dq, z0, np.zeros(n), tau_s, tau_s)):
                state[i * n : (i + 1) * n] = value
            lay.fill_queues(state, n, q, tau_s, z0)
            self._ref_grav = np.array(tau_s, dtype=float)
            self._ref_bands[0] = self.bands._zi[0] * dq
            self._ref_bands[1] = self.bands._zi[1] * dq
            self._started = True
        else:
            state[:n] = q
            state[n : 2 * n] = dq
            state[8 * n : 9 * n] = tau_s
        k = self._steps_done
        self._steps_done = k + 1
        plain = type(self.friction) is FrictionModel
        self._ordered = plain and k >= max(self.start_steps, 1)
        if k < self.start_steps and k > 0:
            gain = np.maximum(1.0 / (k + 1), self._monitor_gain)
            out = (self._at_zero @ state).reshape(-1, n)
            out += (self._per_gain @ state).reshape(-1, n) * gain
        else:
            out = self._product(self._linear, state).reshape(-1, n)
        frictions = self._friction(out[:2])
        fric = frictions[0]
        grav = self._gravity(out[2])
        target = (1.0 - self.cd) * fric
        target += (1.0 - self.cg) * grav
        shape = self.bands.flags(self.force_gain)
        if self.force_gain != 0.0:
            tau_f_hat = out[5] + frictions[1]
            tau_f_hat += self._ref_grav if not lay.d else self.gravity.torque(out[9])
            if self._model0 is not None:
                tau_f_hat += pin.rnea(self._model0, self._data0, out[9], out[10], out[8])
            if not shape & 2:
                target += self.force_gain * tau_f_hat
            self.tau_f_hat = tau_f_hat
        else:
            self._ref_parts = (out[5], frictions[1], self._ref_grav, out[9])
        e0 = out[6] + self._inv_w_e * target
        if shape:  # ffn.control.shaping: two second-order sections, transposed form II
            z, c, delta = self._ref_bands, self.bands.coef, np.zeros(n)
            if shape & 1:
                y = c[0] * dq + z[0]
                z[0] = c[1] * dq - c[3] * y + z[1]
                z[1] = c[2] * dq - c[4] * y
                delta -= c[10:] * y
            if shape & 2:
                y = c[5] * tau_f_hat + z[2]
                z[2] = c[6] * tau_f_hat - c[8] * y + z[3]
                z[3] = c[7] * tau_f_hat - c[9] * y
                delta += self.force_gain * y
            target += delta
            e0 += self._inv_w_e * delta
        fric_mean = self._friction(self._mv[0] * e0 + out[7])
        delta = (1.0 - self.cd) * (fric_mean - fric)
        target += delta
        e0 += self._inv_w_e * delta
        q_ahead = q if not lay.d else out[OUTPUTS]
        qd = q_ahead + e0
        self._sent = (q_ahead, out[6].copy(), qd)
        refs, targets = lay.references * n, lay.targets * n
        state[2 * n : 3 * n] = qd if not lay.d else state[refs : refs + n]
        state[3 * n : 4 * n] = q
        state[4 * n : 5 * n] = dq
        state[5 * n : 6 * n] = out[4]
        state[6 * n : 7 * n] = out[3]
        state[7 * n : 8 * n] = target if not lay.d else state[targets : targets + n]
        meant = target - out[3] if lay.d else target  # a delayed slot: less the bias
        lay.shift(state, n, qd, meant, out[OUTPUTS + (1 if lay.d else 0) :])
        self._ref_grav = grav
        return qd

    def external_torque_estimate(self):
        if self.force_gain != 0.0 or self._ref_parts is None:
            return np.array(self.tau_f_hat)
        part, friction, grav, q_mid = self._ref_parts
        tau = part + friction
        tau += grav if not self._layout.d else self.gravity.torque(q_mid)
        return tau

    def amend(self, qd_sent):
        q_ahead, e0_part, qd = self._sent
        sent = np.asarray(qd_sent, dtype=float)
        if np.array_equal(sent, qd):
            return
        target = (sent - q_ahead - e0_part) / self._inv_w_e
        n, state, lay = self.n, self._ref_state, self._layout
        if lay.d:
            target = target - state[6 * n : 7 * n]
        ref_slot = 2 if not lay.d else lay.references + lay.d - 1
        target_slot = 7 if not lay.d else lay.targets + lay.d - 1
        state[ref_slot * n : (ref_slot + 1) * n] = sent
        state[target_slot * n : (target_slot + 1) * n] = target
        self._sent = (q_ahead, e0_part, sent.copy())


class ReferenceFaithfulModel(ReferenceFaithful, FaithfulModelLaw):
    """The model-based variant on the reference step."""


class ReferencePaper(PaperLaw):
    """PaperLaw's step as NumPy operations."""

    def _step(self, q, dq, tau_monitor):
        tau_d = self.friction.torque(dq)
        tau_g = self._gravity_torque(q)
        qd = q + self._inv_kp * dq
        qd += self._k_monitor * tau_monitor
        qd += self._k_friction * tau_d
        qd += self._k_gravity * tau_g
        return qd


#: (law, cf, cd, cg, tuning, timing): every branch of the faithful step and both of the paper law.
CASES = {
    "paper": ("paper", 1.0, 0.5, 0.2, {}, Timing()),
    "paper-light": ("paper", 0.5, 0.0, 0.0, {}, Timing()),
    "faithful": ("faithful", 1.0, 0.5, 0.2, {}, Timing()),
    "faithful-light": ("faithful", 0.5, 0.0, 0.0, {}, Timing()),
    "delays": ("faithful", 1.0, 0.5, 0.2, {"reference_delay": 2, "monitor_delay": 1}, Timing()),
    "mix": ("faithful", 0.7, 0.5, 0.2, {"reference_delay": 1, "monitor_mix": 0.3}, Timing()),
    "filter": ("faithful", 1.0, 0.5, 0.2, {"velocity_filter_s": 5e-4}, Timing()),
    "all": (
        "faithful",
        0.6,
        0.5,
        0.2,
        {"velocity_filter_s": 5e-4, "reference_delay": 1, "monitor_delay": 2, "monitor_mix": 0.4},
        Timing(),
    ),
    "last-4ms": ("faithful", 0.8, 0.3, 0.1, {"monitor_delay": 1}, Timing(4e-3, 2.5e-4, "last")),
    "part": (
        "faithful",
        1.0,
        0.5,
        0.2,
        {"reference_delay": 1, "reference_delay_samples": 2},
        Timing(),
    ),
    "part-filter": (
        "faithful",
        0.7,
        0.5,
        0.2,
        {"velocity_filter_s": 5e-4, "reference_delay_samples": 3, "monitor_mix": 0.3},
        Timing(),
    ),
    "part-last": (
        "faithful",
        1.0,
        0.3,
        0.1,
        {"reference_delay_samples": 1},
        Timing(1e-3, 2.5e-4, "last"),
    ),
    "last-sample": (
        "faithful",
        0.8,
        0.3,
        0.1,
        {"reference_delay_samples": 3, "monitor_delay_samples": 2, "monitor_delay": 1},
        Timing(1e-3, 2.5e-4, "last"),
    ),
    "model": ("faithful-model", 0.5, 0.5, 0.2, {}, Timing()),
}
# the tuned cases again without the start's running mean (it lasts 200 steps at 1 ms, past
# this replay's reset): their steady steps, which ffn.control.fused computes
CASES |= {
    f"{case}-steady": (*CASES[case][:4], dict(CASES[case][4], average_start=False), Timing())
    for case in ("delays", "mix", "filter", "all", "part", "part-filter")
}
CASES["last-sample-steady"] = (
    *CASES["last-sample"][:4],
    dict(CASES["last-sample"][4], average_start=False),
    CASES["last-sample"][5],
)
REFERENCES = {"paper": ReferencePaper, "faithful": ReferenceFaithful}


def _estimate_variants(robot):
    est = true_estimates(robot)
    g, f = est.gravity, est.friction
    exact_sign = Estimates(
        friction=FrictionModel.create(f.viscous, f.coulomb, robot.nq, 0.0),
        gravity=GravityModel.create(g.regressor, g.a, g.b, None),
    )
    other = Estimates(friction=RisingFriction.create(f.viscous, f.coulomb, robot.nq), gravity=g)
    return {"true": est, "exact sign, no transient": exact_sign, "another friction": other}


def _pair(robot, est, case):
    law, cf, cd, cg, tuning, timing = CASES[case]
    if law.startswith("faithful") and tuning:
        tuning = {"average_start": True, **tuning}
    kw = {"cf": cf, "cd": cd, "cg": cg, "timing": timing}
    if law == "faithful-model":
        fast = make_law(law, robot.servo, est, model=robot.model, **kw)
        return fast, ReferenceFaithfulModel(robot.servo, est, model=robot.model, **kw)
    fast = make_law(law, robot.servo, est, **kw, **tuning)
    return fast, REFERENCES[law](robot.servo, est, **kw, **tuning)


TURNTABLE = """<?xml version="1.0"?>
<robot name="turntable">
  <link name="base"/>
  <joint name="j" type="revolute"><parent link="base"/><child link="arm"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="100" velocity="5"/></joint>
  <link name="arm"><inertial><origin xyz="0.2 0 0"/><mass value="5"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/></inertial></link>
  <joint name="tip_joint" type="fixed"><parent link="arm"/><child link="tip"/>
    <origin xyz="0.4 0 0"/></joint>
  <link name="tip"/>
</robot>
"""


@pytest.fixture(scope="module", params=["mk3s", "kr6r900", "one joint"])
def recorded(request, mk3s, kr6, tmp_path_factory):
    """A run's readings on the MK3S, the KR 6 and a one-joint arm (a flat regressor row)."""
    if request.param == "one joint":
        path = tmp_path_factory.mktemp("urdf") / "pendulum.urdf"
        path.write_text(TURNTABLE)
        robot = ffn.load_robot(path)
    else:
        robot = mk3s if request.param == "mk3s" else kr6
    run = run_forcefree(
        robot, cf=1.0, cd=0.5, cg=0.2, duration_s=0.3, force=demo_push(robot), law="paper"
    )
    return robot, run


@pytest.mark.parametrize("case", list(CASES))
def test_compiled_laws_equal_their_numpy_form_bit_for_bit(recorded, case):
    robot, run = recorded
    rng = np.random.default_rng(3)
    for est in _estimate_variants(robot).values():
        fast, ref = _pair(robot, est, case)
        for i in range(run.q.shape[0]):
            mon = run.tau_monitor[i] + 0.01 * rng.normal(size=robot.nq)
            if i == 100:  # every joint within its limit, the sum of squares not: served
                mon = 0.9 * fast.monitor_limit
            qd = fast.step(run.q[i], run.dq[i], mon)
            assert np.array_equal(qd, ref.step(run.q[i], run.dq[i], mon)), (case, i)
            if hasattr(ref, "external_torque_estimate"):
                assert np.array_equal(
                    fast.external_torque_estimate(), ref.external_torque_estimate()
                )
            if i % 37 == 5 and hasattr(ref, "amend"):
                fast.amend(qd + 1e-4)
                ref.amend(qd + 1e-4)
            if i == 150:
                fast.reset()
                ref.reset()


def test_fused_primitives_agree_with_numpy_within_round_off(recorded):
    """The fused step's two primitives against NumPy's, on the operands of a replay.

    A sum of m products computed in any order, with or without fused multiply-adds, is
    within gamma_m sum(|a_i x_i|) of the exact sum, gamma_m = m u / (1 - m u), u = 2^-53
    (Higham, Accuracy and Stability of Numerical Algorithms, section 3.1): in_order's and
    NumPy's BLAS's are within twice that of each other. The C library's tanh is within 2
    ulp of the exact value (glibc's table of known errors gives 2 for double tanh; 1.97
    measured against long double on 200000 arguments) and NumPy's within 2 too (1.17
    measured): within 4 ulp of each other (3 measured).
    """
    robot, run = recorded
    u = 2.0**-53
    for est in list(_estimate_variants(robot).values())[:2]:  # eq. (3)'s friction
        for case in ("faithful", "all-steady"):
            _, ref = _pair(robot, est, case)
            ref.operands = []
            for i in range(run.q.shape[0]):
                ref.step(run.q[i], run.dq[i], run.tau_monitor[i])
            assert len(ref.operands) >= 2 * (run.q.shape[0] - 1)  # every steady step's two
            for kind, *ops in ref.operands:
                if kind == "product":
                    matrix, vector = ops
                    m = matrix.shape[1]
                    bound = 2.0 * m * u / (1.0 - m * u) * (np.abs(matrix) @ np.abs(vector))
                    assert np.all(np.abs(in_order(matrix, vector) - matrix @ vector) <= bound)
                else:
                    (x,) = ops
                    assert np.all(
                        np.abs(libm_tanh(x) - np.tanh(x)) <= 4 * np.spacing(np.abs(np.tanh(x)))
                    )


class ReferenceServo(PPIServo):
    def torque(self, qd, q, dq, tau_external):
        g = self.gains
        e_v = g.kp * (qd - q) - dq
        tau = self._k * (e_v + self.z)
        self.z = self.z + self._dt_ti * e_v
        return tau


class ReferenceBackend(PinocchioBackend):
    def step(self, tau_motor, tau_external, dt):
        tau = tau_motor - self.friction.torque(self._v)
        tau -= self.offset
        if tau_external is not None:
            tau += tau_external
        acc = pin.aba(self.model, self.data, self._q, self._v, tau)
        self.acceleration = acc
        self._v = self._v + dt * acc
        self._q = self._q + dt * self._v


class ReferenceMujoco(MujocoBackend):
    def external_torque(self, force_world, frame):
        body, point = self.frame_point(frame)
        mj, aux = self._mj, self._aux
        aux.qpos[:] = self._q
        mj.mj_kinematics(self.model, aux)
        mj.mj_comPos(self.model, aux)
        world = aux.xpos[body] + aux.xmat[body].reshape(3, 3) @ point
        jac = np.zeros((3, self.model.nv))
        mj.mj_jac(self.model, aux, jac, None, world, body)
        return np.asarray(force_world @ jac)

    def step(self, tau_motor, tau_external, dt):
        tau = tau_motor - self.friction.torque(self._v)
        tau -= self.offset
        if tau_external is not None:
            tau += tau_external
        self._qfrc[:] = tau
        if dt != self._timestep:
            self._opt.timestep = self._timestep = dt
        self._step(self.model, self.data)
        self._q = self._qpos.copy()
        self._v = self._qvel.copy()


@pytest.mark.parametrize("physics", ["pinocchio", "mujoco"])
def test_compiled_simulator_equals_its_numpy_form_bit_for_bit(kr6, physics):
    fast_backend, ref_backend = (
        (None, ReferenceBackend(kr6))
        if physics == "pinocchio"
        else (MujocoBackend(kr6), ReferenceMujoco(kr6))
    )
    fast = SimulatedArm(kr6, force=demo_push(kr6), backend=fast_backend)
    ref = SimulatedArm(
        kr6,
        force=demo_push(kr6),
        servo=ReferenceServo(kr6.servo, Timing().servo_period_s),
        backend=ref_backend,
    )
    for i in range(300):
        qd = kr6.home + 0.01 * np.sin(0.01 * i)
        for arm in (fast, ref):
            arm.write_reference(qd)
            arm.wait()
        assert np.array_equal(fast.read_state()[0], ref.read_state()[0])
        assert np.array_equal(fast.read_state()[1], ref.read_state()[1])
        assert np.array_equal(fast.read_torque_monitor(), ref.read_torque_monitor())


def test_figures_carry_ratios_and_p99_per_law_and_backends():
    doc = measure_figures("mk3s", ("paper",), rounds=2).as_dict()
    (step,) = doc["steps"]
    assert step["law"] == "paper" and step["ratio_to_floor"] > 0
    assert step["step_p99_us"] >= step["step_us"] > 0
    assert step["ratio_to_floor_p99"] == pytest.approx(step["step_p99_us"] / doc["floor_p99_us"])
    assert [b["backend"] for b in doc["backends"]] == ["pinocchio", "mujoco"]
    for backend in doc["backends"]:
        assert backend["period_p99_us"] >= backend["period_us"] > 0
        assert backend["realtime_factor"] == pytest.approx(1e3 / backend["period_us"])
    assert doc["realtime_factor"] == doc["backends"][0]["realtime_factor"]
