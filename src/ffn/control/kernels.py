"""The laws' per-step arithmetic, compiled: the same operations, in the same order, fused.

A controller step on a 6-axis arm is some forty NumPy operations on 6-vectors; each costs a
fixed 0.3-0.5 us of dispatch, far more than its arithmetic (docs/performance.md). The kernels
here do that elementwise work in one compiled call each (numba), operation for operation as
the readable NumPy form, so the results are the same to the bit: IEEE products and sums are
exact functions of their operands, and numba contracts none of them into fused multiply-adds
(no ``fastmath``). What stays in NumPy around these kernels is what numba would compute
differently: the matrix products (BLAS sums in its own order) and ``tanh`` (NumPy's
vectorised implementation), and Pinocchio's calls. ``tests/test_perf_equivalence.py``
replays every law against its readable form and checks the outputs bit for bit.

The faithful law's steady steps with eq. (3)'s friction run instead in ffn.control.fused,
which calls these kernels from two compiled calls and does the matrix products and ``tanh``
itself: its own summation order and the C library's tanh, so those steps differ from the
NumPy form in the last bits (ffn.control.fused; the test checks them bit for bit against
the readable form with the same two primitives, and the primitives against NumPy's within
their round-off).

The faithful law's buffer (:class:`FaithfulBuffer`) holds its state, the step's linear part,
the intermediate vectors and the constants in one array, so that a kernel takes few arguments
(each costs its own dispatch time) and the views NumPy writes into are made once.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numba
import numpy as np
import pinocchio as pin

from ffn._compiled import entry
from ffn.models.gravity import GravityModel

__all__ = [
    "FaithfulBuffer",
    "faithful_begin",
    "faithful_finish",
    "faithful_middle",
    "faithful_shape",
    "gravity_parts",
    "inputs_within",
    "paper_step",
]

# slots of FaithfulBuffer.idx
_N, _STATE, _OUT, _T2, _T1, _X, _DQM, _FRIC, _FRIC1, _TARGET, _E0, _GPREV, _TFH = range(13)
_GY, _GRAV, _COUL, _VISC, _IW, _MV0, _SCALE, _B = range(13, 21)
_D, _M, _REFS, _TARGETS, _MQ, _QROW, _QUEUE = range(21, 28)
_LIN, _PI, _EXTRA, _FZ, _COEF, _SROWS, _OROWS, _NPI, _PICOLS = range(28, 37)  # fused step's
#: Names of the n-vectors of FaithfulBuffer, in order after the state and the linear part.
_VECTORS = ("t2", "t1", "x", "dqm", "fric", "fric1", "target", "e0", "gprev", "tfh", "gy", "grav")
_CONSTANTS = ("coulomb", "viscous", "inv_w_e", "mv0", "monitor_scale", "offset")


class FaithfulBuffer:
    """The faithful law's state, linear part, work vectors and constants in one array.

    Args:
        n: joints.
        state_rows: n-vectors in the law's state (``StateLayout.size``).
        out_rows: n-vectors of the step's linear part.
        constants: Coulomb and viscous friction, 1 / w0, the mean-velocity coefficient
            mv0, the monitor's scale and the gravity estimate's offset b, each (n,).
        layout: (d, tail, references, targets, monitor queue) of the state's layout, in rows
            (tail: the rows after the targets, copied from the linear part's last rows).
        outputs: the linear part's rows before its queued ones (``OUTPUTS``).
        pi: the gravity estimate's parameters (:func:`gravity_parts`).

    The fused step (ffn.control.fused) also finds there the linear part joint by joint
    (:meth:`set_linear`), ``pi``'s entries that are not zero, the estimate's extra terms and
    the band limits' states and coefficients (ffn.control.shaping), which FaithfulLaw then
    shares.

    """

    def __init__(
        self,
        n: int,
        state_rows: int,
        out_rows: int,
        constants: tuple[np.ndarray, ...],
        layout: tuple[int, int, int, int, int],
        outputs: int,
        pi: np.ndarray,
    ) -> None:
        sizes = [state_rows * n, out_rows * n, 2 * n] + [n] * (len(_VECTORS) - 1)
        sizes += [n] * len(_CONSTANTS)
        k = len(sizes)
        # ffn.control.fused's: the linear part joint by joint, the gravity parameters pi
        # that are not zero (their columns at the end of idx), the estimate's extra terms,
        # the band limits' states and coefficients
        columns = np.flatnonzero(pi)
        sizes += [out_rows * n * state_rows, columns.shape[0], 2 * n, 4 * n, 10 + n]
        starts = np.concatenate(([0], np.cumsum(sizes)))
        self.buf = np.zeros(int(starts[-1]))
        d, m = layout[0], layout[1]
        queue_row = outputs + (1 if d else 0)
        rows = (state_rows, out_rows, columns.shape[0], _PICOLS + 1)
        self.idx = np.array(
            [n, *starts[:k], *layout, outputs, queue_row, *starts[k:-1], *rows, *columns],
            dtype=np.int64,
        )
        views = [self.buf[a:b] for a, b in itertools.pairwise(starts)]
        self.state, out = views[0], views[1]
        self.out_flat = out
        self.out = out.reshape(out_rows, n)
        for name, view in zip(_VECTORS, views[2:], strict=False):
            setattr(self, name, view)
        for value, view in zip(constants, views[2 + len(_VECTORS) : k], strict=True):
            view[:] = value
        self.joint_rows, pi_kept, self.extra, self.fz, self.coef = views[k:]
        pi_kept[:] = pi[columns]
        self.d, self.m = d, m
        self.friction_velocities = out[: 2 * n]  # rows 0 and 1 of the linear part
        self.q_mid, self.e0_part = self.out[2], self.out[6]
        self.q_ahead = self.out[outputs] if d else self.out[0]

    def set_linear(self, matrix: np.ndarray) -> bool:
        """Keep the linear part joint by joint, if each joint's rows read only its own state.

        ``joint_rows`` holds, for each row of ``matrix``, its entries in that joint's
        columns (row i, state row s: ``matrix[i, s n + i % n]``). False (nothing kept) if
        another entry is not zero.
        """
        n, rows = int(self.idx[_N]), matrix.shape[0]
        joint = np.arange(rows) % n
        own = joint[:, None] + n * np.arange(matrix.shape[1] // n)[None, :]
        kept = matrix[np.arange(rows)[:, None], own]
        others = matrix.copy()
        others[np.arange(rows)[:, None], own] = 0.0
        if others.any() or kept.size != self.joint_rows.size:
            return False
        self.joint_rows[:] = kept.ravel()
        return True

    @classmethod
    def for_law(cls, law: Any, outputs: int) -> FaithfulBuffer:
        """The buffer of a :class:`~ffn.control.faithful.FaithfulLaw` (its layout, constants)."""
        lay, friction = law._layout, law.friction
        return cls(
            law.n,
            lay.size,
            outputs + (1 if lay.d else 0) + lay.tail,
            (
                friction.coulomb,
                friction.viscous,
                law._inv_w_e,
                law._mv[0],
                law.servo.monitor_scale,
                law.gravity.b,
            ),
            (lay.d, lay.tail, lay.references, lay.targets, lay.monitor_queue),
            outputs,
            law._gravity_pi,
        )

    t2: np.ndarray  # tanh (or sign) of the friction velocities at out rows 0 and 1
    t1: np.ndarray  # tanh (or sign) of the coming period's mean-velocity friction argument
    x: np.ndarray  # that argument, scaled by the friction's inverse sign band
    dqm: np.ndarray  # the coming period's mean velocity
    fric: np.ndarray
    fric1: np.ndarray
    target: np.ndarray
    e0: np.ndarray
    gprev: np.ndarray  # gravity at the last period's middle
    tfh: np.ndarray  # the external-torque estimate, or its part without delayed gravity
    gy: np.ndarray  # the gravity regressor times its parameters, Y(q) pi (without b)
    grav: np.ndarray  # the gravity estimate at the coming period's middle, Y(q) pi + b


def gravity_parts(gravity: GravityModel) -> tuple[pin.Model, pin.Data, np.ndarray]:
    """What eq. (10) needs to be computed as GravityModel.torque does: Y(q) pi + b.

    The model and the parameters pi of ``gravity`` (``regressor.expand(a)``, the vector
    GravityModel multiplies by), with Pinocchio data of the caller's own.
    """
    regressor = gravity.regressor
    return regressor.model, regressor.model.createData(), regressor.expand(gravity.a)


@numba.njit("void(float64[::1], int64[::1], float64[:], float64[:], float64[:])", cache=True)
def _faithful_begin(  # pragma: no cover - compiled
    buf: np.ndarray, idx: np.ndarray, q: np.ndarray, dq: np.ndarray, tau_monitor: np.ndarray
) -> None:
    """The step's inputs into the state: q, dq and the monitor in joint units (scale x it)."""
    n, st, scale = idx[_N], idx[_STATE], idx[_SCALE]
    for j in range(n):
        buf[st + j] = q[j]
        buf[st + n + j] = dq[j]
        buf[st + 8 * n + j] = buf[scale + j] * tau_monitor[j]


@numba.njit(
    "void(float64[::1], int64[::1], float64[::1], float64, float64, float64, int64, float64)",
    cache=True,
)
def _faithful_middle(  # pragma: no cover - compiled
    buf: np.ndarray,
    idx: np.ndarray,
    extra: np.ndarray,
    one_cd: float,
    one_cg: float,
    force_gain: float,
    flags: int,
    inv_band: float,
) -> None:
    """From friction's tanh and gravity's Y pi to the target, e0 and the next tanh's argument.

    ``flags``: 1, the gravity of the external-torque estimate is ``extra[:n]`` (a delayed
    period's) rather than the last period's; 4, no gravity in it (a delayed period's, added
    when asked for); 2, ``extra[n:]`` (a model's H qdd + h) is added to the estimate; 8,
    the friction torques are given in ``fric`` and ``fric1`` (a friction model other than
    eq. (3)'s :class:`~ffn.models.friction.FrictionModel`).
    ``inv_band`` 0: the friction's sign is exact (``x`` is the velocity itself).
    """
    n = idx[_N]
    out, t2 = idx[_OUT], idx[_T2]
    fric, fric1, target, e0 = idx[_FRIC], idx[_FRIC1], idx[_TARGET], idx[_E0]
    tfh, gprev, coul, visc = idx[_TFH], idx[_GPREV], idx[_COUL], idx[_VISC]
    iw, mv0, dqm, x = idx[_IW], idx[_MV0], idx[_DQM], idx[_X]
    gy, grav, b = idx[_GY], idx[_GRAV], idx[_B]
    for j in range(n):
        g = buf[gy + j] + buf[b + j]
        buf[grav + j] = g
        if flags & 8:  # the law's friction model computed both (not eq. (3)'s own form)
            f, f1 = buf[fric + j], buf[fric1 + j]
        else:
            c, v = buf[coul + j], buf[visc + j]
            f = buf[t2 + j] * c + v * buf[out + j]
            f1 = buf[t2 + n + j] * c + v * buf[out + n + j]
            buf[fric + j] = f
            buf[fric1 + j] = f1
        tg = one_cd * f
        tg += one_cg * g
        # the last period's external torque: part, friction at its mean velocity, gravity
        tf = buf[out + 5 * n + j] + f1
        if flags & 1:
            tf += extra[j]
        elif not flags & 4:
            tf += buf[gprev + j]
        if flags & 2:
            tf += extra[n + j]
        buf[tfh + j] = tf
        if force_gain != 0.0:
            tg += force_gain * tf
        buf[target + j] = tg
        e = buf[out + 6 * n + j] + buf[iw + j] * tg
        buf[e0 + j] = e
        m = buf[mv0 + j] * e + buf[out + 7 * n + j]
        buf[dqm + j] = m
        buf[x + j] = m * inv_band if inv_band != 0.0 else m


@numba.njit(
    "void(float64[::1], int64[::1], float64[::1], float64[::1], float64, int64, float64)",
    cache=True,
)
def _faithful_shape(  # pragma: no cover - compiled
    buf: np.ndarray,
    idx: np.ndarray,
    fz: np.ndarray,
    coef: np.ndarray,
    force_gain: float,
    flags: int,
    inv_band: float,
) -> None:
    """The band limits of the target (FaithfulLaw's damping corner and force filter).

    Two second-order sections in transposed direct form II, one pair of states per joint
    in ``fz`` (the damping's high-pass of the measured velocity in ``fz[:2n]``, the force
    filter's low-pass of the external-torque estimate in ``fz[2n:]``); ``coef`` holds each
    section's b0, b1, b2, a1, a2 and then the damping gain per joint. ``flags``: 1, the
    high-pass damping term; 2, the filtered external torque times ``force_gain``. The
    target moves by their sum, and e0, the mean velocity and the next friction argument
    with it, as faithful_middle made them from the target.
    """
    n = idx[_N]
    st, out, target, e0 = idx[_STATE], idx[_OUT], idx[_TARGET], idx[_E0]
    iw, mv0, dqm, x, tfh = idx[_IW], idx[_MV0], idx[_DQM], idx[_X], idx[_TFH]
    for j in range(n):
        delta = 0.0
        if flags & 1:
            v = buf[st + n + j]  # the measured velocity
            y = coef[0] * v + fz[j]
            fz[j] = coef[1] * v - coef[3] * y + fz[n + j]
            fz[n + j] = coef[2] * v - coef[4] * y
            delta -= coef[10 + j] * y
        if flags & 2:
            f = buf[tfh + j]
            y = coef[5] * f + fz[2 * n + j]
            fz[2 * n + j] = coef[6] * f - coef[8] * y + fz[3 * n + j]
            fz[3 * n + j] = coef[7] * f - coef[9] * y
            delta += force_gain * y
        buf[target + j] += delta
        e = buf[e0 + j] + buf[iw + j] * delta
        buf[e0 + j] = e
        m = buf[mv0 + j] * e + buf[out + 7 * n + j]
        buf[dqm + j] = m
        buf[x + j] = m * inv_band if inv_band != 0.0 else m


@numba.njit("void(float64[::1], int64[::1], float64, float64[::1], boolean)", cache=True)
def _faithful_finish(  # pragma: no cover - compiled
    buf: np.ndarray, idx: np.ndarray, one_cd: float, qd: np.ndarray, given: bool
) -> None:
    """Friction at the mean velocity once more, the reference ``qd``, and the next step's past.

    ``given``: ``t1`` holds that friction torque itself (another friction model's).
    """
    n = idx[_N]
    st, out, t1, dqm = idx[_STATE], idx[_OUT], idx[_T1], idx[_DQM]
    fric, target, e0, gprev = idx[_FRIC], idx[_TARGET], idx[_E0], idx[_GPREV]
    coul, visc, iw, grav = idx[_COUL], idx[_VISC], idx[_IW], idx[_GRAV]
    d, tail, refs, targets, mq = idx[_D], idx[_M], idx[_REFS], idx[_TARGETS], idx[_MQ]
    ahead = st if d == 0 else out + idx[_QROW] * n
    for j in range(n):
        fm = buf[t1 + j] if given else buf[t1 + j] * buf[coul + j] + buf[visc + j] * buf[dqm + j]
        delta = one_cd * (fm - buf[fric + j])
        buf[target + j] += delta
        buf[e0 + j] += buf[iw + j] * delta
        qd[j] = buf[ahead + j] + buf[e0 + j]
    for j in range(n):
        buf[st + 2 * n + j] = qd[j] if d == 0 else buf[st + refs * n + j]
        buf[st + 3 * n + j] = buf[st + j]
        buf[st + 4 * n + j] = buf[st + n + j]
        buf[st + 5 * n + j] = buf[out + 4 * n + j]
        buf[st + 6 * n + j] = buf[out + 3 * n + j]
        buf[st + 7 * n + j] = buf[target + j] if d == 0 else buf[st + targets * n + j]
        buf[gprev + j] = buf[grav + j]
    if d:  # the queues move by one period: the newest reference and target join
        for start in (refs, targets):
            for i in range((d - 1) * n):
                buf[st + start * n + i] = buf[st + start * n + n + i]
        for j in range(n):
            buf[st + (refs + d - 1) * n + j] = qd[j]
            buf[st + (targets + d - 1) * n + j] = buf[target + j] - buf[out + 3 * n + j]
    queue = out + idx[_QUEUE] * n  # the tail: the monitor's queue, the filtered rest torque
    for i in range(tail * n):
        buf[st + mq * n + i] = buf[queue + i]


@numba.njit(
    "void(float64[:], float64[:], float64[:], float64[::1], float64[::1], float64[:, ::1], "
    "float64[::1], int64, float64[::1], boolean)",
    cache=True,
)
def _paper_step(  # pragma: no cover - compiled
    q: np.ndarray,
    dq: np.ndarray,
    tau_monitor: np.ndarray,
    sgn: np.ndarray,
    gy: np.ndarray,
    gains: np.ndarray,
    tau_g: np.ndarray,
    mode: int,
    qd: np.ndarray,
    given: bool,
) -> None:
    """Eq. (7) with eq. (9) from the friction's tanh (or sign) ``sgn`` and gravity's Y pi.

    ``gains`` rows: Coulomb and viscous friction, 1 / Kp, the monitor, friction and gravity
    gains of :class:`~ffn.control.paper.PaperLaw`, the gravity offset b and eq. (11)'s
    decay. ``mode``: 0, tau_g = g(q); 1, eq. (11)'s state ``tau_g`` settles at g(q); 2, it
    moves by one period towards g(q) (as :class:`~ffn.models.gravity.GravityTransient`).
    ``given``: ``sgn`` holds the friction torque itself (another friction model's).
    """
    for j in range(q.shape[0]):
        g = gy[j] + gains[6, j]
        if mode == 0:
            tg = g
        elif mode == 1:
            tg = g
            tau_g[j] = g
        else:
            step = g - tau_g[j]
            step *= gains[7, j]
            tg = tau_g[j] + step
            tau_g[j] = tg
        tau_d = sgn[j] if given else sgn[j] * gains[0, j] + gains[1, j] * dq[j]
        r = q[j] + gains[2, j] * dq[j]
        r += gains[3, j] * tau_monitor[j]
        r += gains[4, j] * tau_d
        r += gains[5, j] * tg
        qd[j] = r


@numba.njit("boolean(float64[:], float64[:], float64[:], float64[::1])", cache=True)
def _inputs_within(  # pragma: no cover - compiled
    q: np.ndarray, dq: np.ndarray, tau_monitor: np.ndarray, inv_limit: np.ndarray
) -> bool:
    """Whether q and dq are finite and sum((tau_monitor / limit)^2) <= 1 (a sufficient test).

    A sum of squares is finite only if every term is, and at most 1 only if every term is
    (in any order of summation): a True lets the step skip the joint-by-joint checks.
    """
    total = 0.0
    ratio = 0.0
    for j in range(q.shape[0]):
        total += q[j] * q[j] + dq[j] * dq[j]
        r = tau_monitor[j] * inv_limit[j]
        ratio += r * r
    return math.isfinite(total) and ratio <= 1.0


# entry points without numba's dispatch: only the laws call these, on arrays they made or
# checked (float64 vectors of the right length: ffn.control.law.LawBase.step)
faithful_begin = entry(_faithful_begin)
faithful_middle = entry(_faithful_middle)
faithful_finish = entry(_faithful_finish)
faithful_shape = entry(_faithful_shape)

paper_step = entry(_paper_step)
inputs_within = entry(_inputs_within)
