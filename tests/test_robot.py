"""The registry, the loaders and the MK3S's reconciliation with the paper's numbers."""

import re

import numpy as np
import pinocchio as pin
import pytest

import ffn
from ffn.errors import ConfigurationError, RobotNotFoundError

G = 9.81
L1, L2, M1, M2 = 0.25, 0.215, 2.86, 2.19  # section 3.1


@pytest.mark.parametrize("name", ffn.registry_names())
def test_every_registry_robot_loads_with_consistent_defaults(name):
    robot = ffn.load_robot(name)
    n = robot.nq
    assert len(robot.joint_names) == n
    assert robot.home.shape == (n,)
    assert np.all(robot.home >= robot.lower_limits) and np.all(robot.home <= robot.upper_limits)
    assert robot.model.existFrame(robot.tip_frame)
    for arr in (robot.servo.kp, robot.servo.kv, robot.servo.ktau, robot.servo.ti):
        assert arr.shape == (n,) and np.all(arr > 0)
    assert not robot.home.flags.writeable
    # The servo was tuned at home: its nominal inertia is the joint inertia there.
    diag = np.diag(pin.crba(robot.model, robot.model.createData(), robot.home))
    np.testing.assert_allclose(robot.servo.ktau, diag, rtol=1e-5)


def test_registry_holds_the_issue_robots():
    assert {"mk3s", "kr6r900", "ur5", "panda"} <= set(ffn.registry_names())


def test_panda_fingers_are_locked():
    panda = ffn.load_robot("panda")
    assert panda.nq == 7
    assert not any("finger" in n for n in panda.joint_names)


def test_example_robot_data_name_and_urdf_path_load_with_generic_defaults(tmp_path):
    ur3 = ffn.load_robot("ur3")  # an example-robot-data arm outside the registry
    assert "ur3" not in ffn.registry_names()
    assert ur3.nq == 6 and "generic" in ur3.description
    robot = ffn.load_robot(ffn.robot.registry_path() / "mk3s" / "mk3s.urdf")
    assert robot.nq == 2 and robot.tip_frame == "tip"


def test_unknown_robot_names_the_known_ones():
    with pytest.raises(RobotNotFoundError, match=r"unknown robot 'ur55'.*mk3s"):
        ffn.load_robot("ur55")
    with pytest.raises(RobotNotFoundError, match="URDF file not found"):
        ffn.load_robot("/nonexistent/arm.urdf")


def test_bad_registry_file_is_a_configuration_error(tmp_path, monkeypatch):
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "robot.toml").write_text('name = "bad"\n[model]\nurdf = "none.urdf"\n')
    monkeypatch.setenv("FFN_ROBOTS_PATH", str(tmp_path))
    with pytest.raises(ConfigurationError, match=r"none\.urdf"):
        ffn.load_robot("bad")


def test_mk3s_home_tip_is_at_0_3_0_3(mk3s):
    np.testing.assert_allclose(mk3s.frame_position(mk3s.home), [0.3, 0.0, 0.3], atol=1e-6)


def _closed_form_gravity(q, lc1, lc2):
    c1, c12 = np.cos(q[0]), np.cos(q[0] + q[1])
    return np.array([G * ((M1 * lc1 + M2 * L1) * c1 + M2 * lc2 * c12), G * M2 * lc2 * c12])


def test_mk3s_gravity_equals_the_closed_form_two_link_formula(mk3s):
    rng = np.random.default_rng(1)
    data = mk3s.model.createData()
    lc1 = mk3s.model.inertias[1].lever[0]
    lc2 = mk3s.model.inertias[2].lever[0]
    assert lc2 == pytest.approx(L2 / 2)
    for _ in range(50):
        q = rng.uniform(mk3s.lower_limits, mk3s.upper_limits)
        g = pin.computeGeneralizedGravity(mk3s.model, data, q)
        np.testing.assert_allclose(g, _closed_form_gravity(q, lc1, lc2), rtol=1e-12, atol=1e-12)


def test_mk3s_reproduces_the_papers_numbers_in_monitor_units(mk3s):
    """a = (0.114, 0.041) and Ktau x scale = H_ii(home): the unit reconciliation holds."""
    s = mk3s.servo.monitor_scale
    lc1 = mk3s.model.inertias[1].lever[0]
    a1 = G * (M1 * lc1 + M2 * L1) / s[0]
    a2 = G * M2 * (L2 / 2) / s[1]
    assert a1 == pytest.approx(0.114, rel=1e-4)
    assert a2 == pytest.approx(0.041, rel=1e-4)
    np.testing.assert_allclose(mk3s.servo.ktau / s, [0.017426, 0.036952], rtol=1e-5)
    np.testing.assert_allclose(mk3s.friction.viscous / s, [0.345, 0.141], rtol=1e-12)
    np.testing.assert_allclose(mk3s.friction.coulomb / s, [0.0046, 0.0193], rtol=1e-12)
    np.testing.assert_allclose(mk3s.offset / s, [0.0012, 0.0317], rtol=1e-12)


def test_a_robot_file_says_where_its_floor_is_and_a_bad_floor_is_refused(tmp_path, monkeypatch):
    """[model] floor_z_m: 0 by default (the arm stands on it), "none" for an arm without one."""
    assert ffn.load_robot("kr6r900").floor_z_m == 0.0
    assert ffn.load_robot("talos_arm").floor_z_m is None  # on a humanoid's shoulder
    text = (ffn.robot.registry_path() / "mk3s" / "robot.toml").read_text()
    urdf = ffn.robot.registry_path() / "mk3s" / "mk3s.urdf"
    text = text.replace("[model]\n", "[model]\nfloor_z_m = FLOOR\n", 1)
    text = re.sub(r"(?m)^urdf = .*$", f'urdf = "{urdf}"', text)
    text = re.sub(r"(?m)^name = .*$", 'name = "arm"', text)
    monkeypatch.setenv("FFN_ROBOTS_PATH", str(tmp_path))
    (tmp_path / "arm").mkdir()
    for value, expected in (("-0.4", -0.4), ('"none"', None)):
        (tmp_path / "arm" / "robot.toml").write_text(text.replace("FLOOR", value))
        assert ffn.load_robot("arm").floor_z_m == expected
    for value in ("nan", '"below"', "true"):
        (tmp_path / "arm" / "robot.toml").write_text(text.replace("FLOOR", value))
        with pytest.raises(ConfigurationError, match=r"floor_z_m = .*a finite height"):
            ffn.load_robot("arm")
