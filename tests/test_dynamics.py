"""Dynamic identification (docs/dynamics.md) and the faithful-identified law."""

import json
import math

import numpy as np
import pinocchio as pin
import pytest

import ffn
from ffn.control import from_identification, make_law
from ffn.demo import run_demo
from ffn.errors import ConfigurationError
from ffn.ident import DynamicsConfig, identify_dynamics, load_model, save_model
from ffn.ident.consistency import consistent_parameters, min_eigenvalues, sample_postures
from ffn.ident.dynamic_regressor import DynamicRegressor
from ffn.ident.dynamics import _make_plans, _plans, bounds_for
from ffn.ident.excitation import plan_excitation
from ffn.sim import SimulatedArm
from ffn.sim.truth import dynamic_parameters


def _truth_full(robot):
    return np.concatenate([dynamic_parameters(robot), robot.model.armature])


@pytest.fixture(scope="module")
def mk3s_dynamics(mk3s):
    """The matched, noise-free MK3S identified once (commissioning skipped: it is exact)."""
    return identify_dynamics(mk3s, SimulatedArm(mk3s), commissioning=False)


@pytest.mark.parametrize("name", ["mk3s", "kr6r900", "ur5"])
def test_regressor_reproduces_rnea_with_the_urdf_parameters(name):
    robot = ffn.load_robot(name)
    model, data = robot.model, robot.model.createData()
    reg = DynamicRegressor.from_model(model, friction=False, offset=False)
    beta = reg.base_parameters(_truth_full(robot))
    rng = np.random.default_rng(7)
    q = rng.uniform(robot.lower_limits, robot.upper_limits, size=(6, robot.nq))
    dq, ddq = rng.standard_normal((2, 6, robot.nq))
    tau = np.concatenate([pin.rnea(model, data, *x) for x in zip(q, dq, ddq, strict=True)])
    scale = np.abs(tau).max()
    assert np.abs(reg.rows(q, dq, ddq) @ beta - tau).max() < 1e-10 * scale
    # any full vector with these base parameters gives the same torque: the round trip
    assert np.allclose(reg.base_parameters(reg.expand(beta)), beta, rtol=0, atol=1e-12)
    h = np.array(pin.crba(model, data, q[0]))
    assert np.allclose(reg.mass_matrix(beta, q[0]), np.triu(h) + np.triu(h, 1).T, atol=1e-10)
    assert reg.n_base < reg.n_full


def test_regressor_friction_and_offset_columns(mk3s):
    reg = DynamicRegressor.from_model(mk3s.model)
    assert reg.n_params == reg.n_base + 3 * mk3s.nq
    assert reg.parameter_names[reg.n_base :][0] == "D[joint1]"
    rows = reg.rows([mk3s.home], [[0.5, -0.5]], [[0.0, 0.0]]).reshape(2, -1)
    assert rows[0, reg.n_base] == 0.5 and rows[1, reg.n_base + 1] == -0.5
    assert rows[0, -2] == 1.0 and rows[1, -1] == 1.0  # the offset columns


@pytest.mark.parametrize("name", ["mk3s", "kr6r900", "talos_arm"])
def test_planned_motion_respects_limits_and_the_floor(name):
    """The TALOS arm hangs below its base (a shoulder) and has no floor within reach."""
    robot = ffn.load_robot(name)
    cfg = DynamicsConfig()
    center, bounds = bounds_for(robot, cfg)
    assert bounds.floor_m == (cfg.floor_margin_m if name != "talos_arm" else -np.inf)
    reg = DynamicRegressor.from_model(robot.model)
    plan = plan_excitation(
        reg, center, bounds, harmonics=5, frequency_hz=0.1, samples=30,
        row_weights=np.ones(robot.nq), starts=3, iterations=2, seed=0,
    )  # fmt: skip
    traj = plan.trajectory
    t = np.linspace(0.0, traj.duration_s, 4001)
    q, dq, ddq = traj.state(t)
    assert np.all(q >= bounds.lower - 1e-12) and np.all(q <= bounds.upper + 1e-12)
    assert np.all(q >= robot.lower_limits) and np.all(q <= robot.upper_limits)
    assert np.all(np.abs(dq) <= bounds.velocity * (1 + 1e-9))
    assert np.all(np.abs(ddq) <= bounds.acceleration * (1 + 1e-9))
    assert np.all(bounds.velocity <= np.asarray(robot.model.velocityLimit))
    # starts and ends at rest where it began
    for k in (0, -1):
        assert np.allclose(q[k], center, atol=1e-9)
        assert np.allclose(dq[k], 0, atol=1e-9) and np.allclose(ddq[k], 0, atol=1e-9)
    # every frame that moves stays above the floor margin, checked on the planned path
    model, data = robot.model, robot.model.createData()
    pin.framesForwardKinematics(model, data, center)
    start = np.array([data.oMf[i].translation[2] for i in range(model.nframes)])
    floor = np.minimum(bounds.floor_m, start)
    for qk in q[::20]:
        pin.framesForwardKinematics(model, data, qk)
        z = np.array([data.oMf[i].translation[2] for i in range(model.nframes)])
        assert np.all(z >= floor - 1e-6)
    assert plan.condition_number <= plan.start_condition_number * (1 + 1e-9)


def test_identification_recovers_the_urdf_base_parameters(mk3s, mk3s_dynamics):
    found = mk3s_dynamics
    reg = found.regressor
    true = reg.base_parameters(_truth_full(mk3s))
    # the matched arm's semi-implicit Euler evaluates friction at the velocity half a servo
    # step old, which no continuous model has: 0.1 % is what that leaves (docs/dynamics.md)
    assert np.all(np.abs(found.beta - true) <= 3e-3 * np.abs(true) + 2e-4 * np.abs(true).max())
    for q in sample_postures(mk3s.lower_limits, mk3s.upper_limits, 20, 3):
        h_true = reg.mass_matrix(true, q)
        assert np.linalg.norm(found.dynamics().mass_matrix(q) - h_true) < 2e-3 * np.linalg.norm(
            h_true
        )
    est = found.estimates(mk3s)
    assert np.allclose(est.friction.viscous, mk3s.friction.viscous, rtol=2e-3)
    assert np.allclose(est.friction.coulomb, mk3s.friction.coulomb, rtol=2e-3)
    assert np.allclose(est.gravity.b, mk3s.offset, rtol=0.02, atol=1e-3)
    assert found.heldout_torque_error_pct < 0.05
    assert found.ls_min_eigenvalue > 0 and found.consistent.moved_sigma < 1e-3


def test_an_arm_identified_again_reuses_its_plans_and_no_caller_can_change_them(
    mk3s, mk3s_dynamics
):
    cfg, reg = DynamicsConfig(), mk3s_dynamics.regressor
    again = _plans(mk3s, reg, cfg, None, True)
    assert all(a is b for a, b in zip(again, mk3s_dynamics.plans, strict=True))
    fresh = _make_plans(mk3s, reg, cfg, None)  # the planner is deterministic: same motions
    for old, new in zip(again, fresh, strict=True):
        assert np.array_equal(old.trajectory.sine, new.trajectory.sine)
        assert np.array_equal(old.trajectory.cosine, new.trajectory.cosine)
    with pytest.raises(ValueError, match="read-only"):
        again[0].trajectory.sine[0, 0] = 1.0
    other = _plans(mk3s, reg, DynamicsConfig(seed=5), None, True)  # other settings: planned
    assert not np.array_equal(other[0].trajectory.sine, again[0].trajectory.sine)


def test_consistency_correction_gives_positive_definite_mass_matrices(mk3s):
    reg = DynamicRegressor.from_model(mk3s.model, friction=False, offset=False)
    true = reg.base_parameters(_truth_full(mk3s))
    bad = true.copy()
    bad[reg.names.index("Ia[joint2]")] = -0.5  # a negative motor inertia: H22 < 0 somewhere
    postures = sample_postures(mk3s.lower_limits, mk3s.upper_limits, 100, 0)
    assert min_eigenvalues(reg, bad, postures).min() < 0
    fit = consistent_parameters(reg, bad, np.diag((1e-3 * np.abs(true) + 1e-4) ** 2))
    assert min_eigenvalues(reg, fit.beta, postures).min() > 0
    bodies = mk3s.model.njoints - 1
    for j in range(bodies):
        pseudo = pin.PseudoInertia.FromDynamicParameters(fit.full[10 * j : 10 * j + 10])
        assert fit.full[10 * j] > 0 and np.linalg.eigvalsh(pseudo.toMatrix()).min() > -1e-12
    assert np.all(fit.armature(bodies) >= 0)
    assert fit.moved_sigma > 1  # it had to move


def test_the_law_meets_eq6_at_half_the_inertia(mk3s, mk3s_dynamics):
    found = mk3s_dynamics
    result = run_demo(
        mk3s,
        law="faithful-identified",
        cases=((0.5, 0.0, 0.0),),
        estimates=found.estimates(mk3s),
        tuning={"dynamics": found.dynamics()},
    )
    case = result.cases[0]
    assert case.stable and case.nrmse <= 0.05
    assert case.cf_realised == 0.5  # no model-free bound: the identified H scales inertia


def test_the_law_is_built_from_an_identified_arm_model(mk3s, mk3s_dynamics, tmp_path):
    model = mk3s_dynamics.arm_model(mk3s)
    law = from_identification(model, cf=0.5, cd=0.0, cg=0.0, law="faithful-identified")
    assert law.needs == "identified" and law.model_based and law.cf_realised == 0.5
    with pytest.raises(ConfigurationError, match="identified dynamics"):
        from_identification(
            model.__class__(model.servo, model.timing, model.estimates),
            cf=0.5, cd=0.0, cg=0.0, law="faithful-identified",
        )  # fmt: skip
    with pytest.raises(ConfigurationError, match="needs dynamics="):
        make_law("faithful-identified", mk3s.servo, model.estimates, cf=0.5, cd=0, cg=0)
    # the model file keeps the dynamics; a file without them still loads
    path = save_model(tmp_path / "m.json", mk3s, model)
    loaded = load_model(path, mk3s)
    assert loaded.dynamics is not None
    assert np.allclose(loaded.dynamics.full, model.dynamics.full, rtol=1e-15, atol=0)
    assert np.allclose(loaded.dynamics.beta_std, model.dynamics.beta_std)
    q = mk3s.home
    assert np.allclose(loaded.dynamics.mass_matrix(q), model.dynamics.mass_matrix(q))
    doc = json.loads(path.read_text())
    assert math.isclose(
        doc["dynamics"]["heldout_torque_error_pct"], mk3s_dynamics.heldout_torque_error_pct
    )
    del doc["dynamics"]
    path.write_text(json.dumps(doc))
    assert load_model(path, mk3s).dynamics is None


def test_a_damaged_dynamics_section_is_refused(mk3s, mk3s_dynamics, tmp_path):
    path = save_model(tmp_path / "m.json", mk3s, mk3s_dynamics.arm_model(mk3s))
    doc = json.loads(path.read_text())
    doc["dynamics"]["full"][0] = -1.0  # a negative mass
    path.write_text(json.dumps(doc))
    with pytest.raises(ConfigurationError, match="mass"):
        load_model(path, mk3s)
    doc["dynamics"]["full"] = doc["dynamics"]["full"][:-1]
    path.write_text(json.dumps(doc))
    with pytest.raises(ConfigurationError, match=r"dynamics\.full"):
        load_model(path, mk3s)
