"""Robot model of the default robot file (the paper's robot): generated URDF, home pose, EE
kinematics and derivatives against finite differences. Robot files themselves: test_robot_file.py."""

import dataclasses
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from upright_cli import robot_file
from upright_cli import urdf as urdf_mod
from upright_cli.errors import RobotFileError, UprightError
from upright_cli.robot import CollisionSphere, RobotModel
from upright_cli.robot_file import load_robot_file

#: The paper's robot, written out independently of robots/thing.yaml.
JOINT_NAMES = ("base_x", "base_y", "base_yaw", "shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
               "wrist_1_joint", "wrist_2_joint", "wrist_3_joint")
HOME = np.array([-1.0, 1.0, 0.0, np.pi / 2, -np.pi / 4, np.pi / 2, -np.pi / 4, np.pi / 2, 0.417 * np.pi])
THING = load_robot_file("thing")


def urdf_text():
    return urdf_mod.urdf_text(THING)


def urdf_path():
    return urdf_mod.urdf_path(THING)


@pytest.fixture(scope="module")
def robot():
    return RobotModel()


def Rz(yaw):
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rel_err(A, B):
    """max |A - B| relative to max(1, max |B|)."""
    return np.max(np.abs(A - B)) / max(1.0, np.max(np.abs(B)))


def near_home(rng, n):
    q = HOME + 0.3 * rng.standard_normal((n, 9))
    q[:, 2] = rng.uniform(-np.pi, np.pi, n)  # any yaw
    return q


# ---- URDF and model ----------------------------------------------------------------------------

def test_urdf_loads_with_expected_joints(robot):
    path = urdf_path()
    assert path.is_file() and path.read_text() == urdf_text()
    model = pin.buildModelFromUrdf(str(path))
    assert model.nq == model.nv == 9
    assert tuple(model.names[1:]) == JOINT_NAMES
    assert robot.nq == robot.nv == 9
    assert tuple(robot.model.names[1:]) == JOINT_NAMES
    assert robot.model.frames[robot.ee_frame_id].name == "tray"


def test_urdf_content():
    root = ET.fromstring(urdf_text())
    links = {l.get("name"): l for l in root.iter("link")}
    joints = {j.get("name"): j for j in root.iter("joint")}
    assert "world_joint" not in joints and list(links).count("world") == 1
    assert "package://" not in urdf_text()
    meshes = [m.get("filename") for m in root.iter("mesh")]
    assert meshes and all(Path(f).is_absolute() and Path(f).is_file() for f in meshes)
    for name, l in links.items():  # every link has a valid inertial (pybullet)
        assert float(l.find("inertial/mass").get("value")) > 0, name
    chain = [("base_x", "prismatic", "1.0 0.0 0.0", "world"), ("base_y", "prismatic", "0.0 1.0 0.0", None),
             ("base_yaw", "revolute", "0.0 0.0 1.0", None)]
    for name, kind, axis, parent in chain:
        j = joints[name]
        assert j.get("type") == kind and j.find("axis").get("xyz") == axis
        if parent:
            assert j.find("parent").get("link") == parent
    assert joints["base_yaw"].find("child").get("link") == "base_link_mobile"
    assert joints["tray_joint"].find("parent").get("link") == "gripper"
    assert joints["gripper_joint"].find("parent").get("link") == "tool0"
    assert joints["arm_mount_joint"].find("parent").get("link") == "arch_link"
    assert links["base_link_mobile"].find("collision/geometry/box") is not None


def test_urdf_limits_match_limits(robot):
    lim = robot.limits
    np.testing.assert_allclose(robot.model.lowerPositionLimit, lim.q_min)
    np.testing.assert_allclose(robot.model.upperPositionLimit, lim.q_max)
    np.testing.assert_allclose(robot.model.velocityLimit, lim.v_max)
    np.testing.assert_allclose(lim.q_max, [10, 10, 10] + [2 * np.pi] * 6)
    np.testing.assert_allclose(lim.v_max, [1.1, 1.1, 2, 2, 2, 3, 3, 3, 3])
    np.testing.assert_allclose(lim.a_max, [2.5, 2.5, 1] + [10] * 6)
    np.testing.assert_allclose(lim.j_max, [20] * 3 + [80] * 6)
    for f in (lim.q_min, lim.q_max, lim.v_max, lim.a_max, lim.j_max):
        assert f.shape == (9,)
    with pytest.raises(dataclasses.FrozenInstanceError):
        lim.v_max = lim.a_max


def test_urdf_path_cache_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    p = urdf_path()
    assert p.parent == tmp_path / "upright" and p.read_text() == urdf_text()
    assert p == urdf_path()  # same content, same name
    assert not list(p.parent.glob("*.tmp"))


def test_missing_example_robot_data_is_a_one_line_error(monkeypatch):
    monkeypatch.setattr(robot_file, "_share_dirs", lambda: [])
    with pytest.raises(RobotFileError, match=r"thing.yaml: arm: field 'urdf.example_robot_data': example-robot-data is "
                                             r"not installed; install it with 'pip install example-robot-data'"):
        load_robot_file("thing")


# ---- home pose and mounting --------------------------------------------------------------------

def test_home(robot):
    assert robot.home.shape == (9,)
    np.testing.assert_allclose(robot.home, [-1, 1, 0, np.pi / 2, -np.pi / 4, np.pi / 2, -np.pi / 4, np.pi / 2,
                                            0.417 * np.pi])


def _T(R=np.eye(3), p=(0.0, 0.0, 0.0)):
    M = np.eye(4)
    M[:3, :3], M[:3, 3] = R, p
    return M


def _Rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _Ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _ur10_dh(q6):
    """UR10 flange in its DH base frame, from Universal Robots' published DH table (independent
    of any URDF): T_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)."""
    d = [0.1273, 0.0, 0.0, 0.163941, 0.1157, 0.0922]
    a = [0.0, -0.612, -0.5723, 0.0, 0.0, 0.0]
    alpha = [np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0]
    M = np.eye(4)
    for i in range(6):
        M = M @ _T(Rz(q6[i])) @ _T(p=(0.0, 0.0, d[i])) @ _T(p=(a[i], 0.0, 0.0)) @ _T(_Rx(alpha[i]))
    return M


def _tray_by_hand(q):
    """T_we composed by hand from the authors' mounting chain: base pose, arch link (0, 0, 0.278)
    yaw π/2, UR10 base (0.01, -0.27, 0.375) yaw π on it, the UR10's base_link -> DH base turn of
    π about z, the arm (DH), the gripper's 15° about tool0's z, and the tray at (0.0367, -0.0004,
    0.3086) rpy (0, -π/2, π) on the gripper (rpy: Rz(yaw) Ry(pitch) Rx(roll))."""
    return (_T(Rz(q[2]), (q[0], q[1], 0.0)) @ _T(Rz(np.pi / 2), (0.0, 0.0, 0.278))
            @ _T(Rz(np.pi), (0.01, -0.27, 0.375)) @ _T(Rz(np.pi)) @ _ur10_dh(q[3:])
            @ _T(Rz(np.radians(15.0))) @ _T(Rz(np.pi) @ _Ry(-np.pi / 2), (0.0367, -0.0004, 0.3086)))


def test_tray_at_home_matches_the_authors_robot(robot):
    """The paper's robot: tray 1.508 m ahead, 0.174 m left, 0.729 m up in the base frame, level."""
    M = _tray_by_hand(robot.home)
    base = np.r_[robot.home[:2], 0.0]
    np.testing.assert_allclose(M[:3, 3] - base, [1.508, 0.174, 0.729], atol=1e-3)
    assert np.degrees(np.arccos(M[2, 2])) < 0.1  # level within 0.1°
    r, C = robot.ee_pose(robot.home)
    np.testing.assert_allclose(r, M[:3, 3], atol=1e-9)  # the UR10 file rounds π/2 to 11 digits
    np.testing.assert_allclose(C, M[:3, :3], atol=1e-9)


def test_tray_pose_anywhere_matches_the_hand_chain(robot):
    rng = np.random.default_rng(7)
    for q in near_home(rng, 5):
        M = _tray_by_hand(q)
        r, C = robot.ee_pose(q)
        np.testing.assert_allclose(r, M[:3, 3], atol=1e-9)
        np.testing.assert_allclose(C, M[:3, :3], atol=1e-9)


def test_robot_cli_json(robot):
    import json

    from click.testing import CliRunner

    from upright_cli.cli import main

    res = CliRunner().invoke(main, ["robot", "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    assert [j["name"] for j in d["joints"]] == list(JOINT_NAMES)
    np.testing.assert_allclose(d["home"], robot.home)
    t = d["tray_at_home"]
    M = _tray_by_hand(robot.home)
    np.testing.assert_allclose(t["position_world"], M[:3, 3], atol=1e-9)
    np.testing.assert_allclose(t["position_base"], M[:3, 3] - np.r_[robot.home[:2], 0.0], atol=1e-9)
    assert np.linalg.norm(np.array(t["position_base"]) - [1.508, 0.174, 0.729]) < 0.01
    assert abs(t["rpy_deg"][0]) < 0.1 and abs(t["rpy_deg"][1]) < 0.1
    assert {s["name"] for s in d["spheres"]} == {s.name for s in robot.spheres}


def test_arm_mount(robot):
    """The UR10's base_link at (0.27, 0.01, 0.653) yaw -π/2 in the base frame (arch link included)."""
    pin.framesForwardKinematics(robot.model, robot.data, robot.home)
    M = robot.data.oMf[robot.model.getFrameId("base_link")]
    np.testing.assert_allclose(M.translation, np.array([-1.0, 1.0, 0.0]) + [0.27, 0.01, 0.653], atol=1e-12)
    np.testing.assert_allclose(M.rotation, Rz(-np.pi / 2), atol=1e-12)
    q = robot.home.copy()
    q[2] = 0.6
    pin.framesForwardKinematics(robot.model, robot.data, q)
    M = robot.data.oMf[robot.model.getFrameId("base_link")]
    np.testing.assert_allclose(M.translation, q[:3] * [1, 1, 0] + Rz(0.6) @ [0.27, 0.01, 0.653], atol=1e-12)
    np.testing.assert_allclose(M.rotation, Rz(0.6 - np.pi / 2), atol=1e-12)


@pytest.mark.parametrize("yaw", [0.0, 0.8, -2.5])
def test_base_joints_world_aligned(robot, yaw):
    q = robot.home.copy()
    q[2] = yaw
    r0, C0 = robot.ee_pose(q)
    for i, e in ((0, [1, 0, 0]), (1, [0, 1, 0])):
        dq = np.zeros(9)
        dq[i] = 1.0
        r1, C1 = robot.ee_pose(q + dq)
        np.testing.assert_allclose(r1 - r0, e, atol=1e-12)
        np.testing.assert_allclose(C1, C0, atol=1e-12)


# ---- EE kinematics -----------------------------------------------------------------------------

def test_batch_shapes_and_flags(robot):
    rng = np.random.default_rng(1)
    q, v, a = near_home(rng, 4), rng.standard_normal((4, 9)), rng.standard_normal((4, 9))
    k = robot.ee_kinematics(q, v, a)
    k0 = robot.ee_kinematics(q, v, a, derivatives=False)
    assert k0.derivatives is None
    assert k.r_ew_w.shape == (4, 3) and k.C_we.shape == (4, 3, 3)
    for f in ("v_e", "omega_e", "a_e", "alpha_e"):
        assert getattr(k, f).shape == (4, 3)
        np.testing.assert_allclose(getattr(k, f), getattr(k0, f), atol=1e-12)
    for d in k.derivatives:
        assert d.shape == (4, 3, 9)
    k1 = robot.ee_kinematics(q[2], v[2], a[2])
    assert k1.r_ew_w.shape == (1, 3) and k1.derivatives.da_dq.shape == (1, 3, 9)
    np.testing.assert_allclose(k1.derivatives.da_dq[0], k.derivatives.da_dq[2], atol=1e-12)
    r, C = robot.ee_pose(q[2])
    np.testing.assert_allclose(r, k.r_ew_w[2], atol=1e-12)
    np.testing.assert_allclose(C, k.C_we[2], atol=1e-12)
    # classical acceleration as pinocchio defines it
    pin.forwardKinematics(robot.model, robot.data, q[2], v[2], a[2])
    a_cl = pin.getFrameClassicalAcceleration(robot.model, robot.data, robot.ee_frame_id, pin.LOCAL)
    np.testing.assert_allclose(k.a_e[2], a_cl.linear, atol=1e-12)
    with pytest.raises(UprightError):
        robot.ee_kinematics(q[:, :8], v, a)
    with pytest.raises(UprightError):
        robot.ee_kinematics(q, v[:3], a)


def test_ee_values_along_trajectory(robot):
    """v, omega, a, alpha match finite differences of the pose along q(t) = q0 + v0 t + a0 t²/2."""
    rng = np.random.default_rng(2)
    q0, v0, a0 = near_home(rng, 1)[0], rng.standard_normal(9), rng.standard_normal(9)
    h = 1e-4

    def state(t):
        return q0 + v0 * t + 0.5 * a0 * t**2, v0 + a0 * t, a0

    for t in (0.0, 0.37):
        k = robot.ee_kinematics(*state(t), derivatives=False)
        (r_m, C_m), (r_0, C_0), (r_p, C_p) = (robot.ee_pose(state(t + s)[0]) for s in (-h, 0.0, h))
        np.testing.assert_allclose(k.r_ew_w[0], r_0, atol=1e-12)
        v_e = C_0.T @ (r_p - r_m) / (2 * h)
        omega_e = pin.log3(C_m.T @ C_p) / (2 * h)
        a_e = C_0.T @ (r_p - 2 * r_0 + r_m) / h**2
        np.testing.assert_allclose(k.v_e[0], v_e, atol=1e-6)
        np.testing.assert_allclose(k.omega_e[0], omega_e, atol=1e-6)
        np.testing.assert_allclose(k.a_e[0], a_e, atol=1e-5)
        k_m = robot.ee_kinematics(*state(t - h), derivatives=False)
        k_p = robot.ee_kinematics(*state(t + h), derivatives=False)
        np.testing.assert_allclose(k.alpha_e[0], (k_p.omega_e[0] - k_m.omega_e[0]) / (2 * h), atol=1e-6)
        assert np.linalg.norm(k.a_e) > 0.1 and np.linalg.norm(k.alpha_e) > 0.1  # not trivially zero


def _central(f, x, h):
    """Central differences of f: (9,) -> array (...), returned shape (..., 9)."""
    cols = []
    for i in range(9):
        dx = np.zeros(9)
        dx[i] = h
        cols.append(f(x + dx, x - dx) / (2 * h))
    return np.stack(cols, axis=-1)


def test_ee_derivatives(robot):
    rng = np.random.default_rng(3)
    h = 1e-6
    for q, v, a in zip(near_home(rng, 3), rng.standard_normal((3, 9)), rng.standard_normal((3, 9))):
        d = robot.ee_kinematics(q, v, a).derivatives

        def kin(q_, v_, a_):
            return robot.ee_kinematics(q_, v_, a_, derivatives=False)

        def diff(field, arg):
            def f(xp, xm):
                args_p, args_m = [q, v, a], [q, v, a]
                args_p[arg], args_m[arg] = xp, xm
                return getattr(kin(*args_p), field)[0] - getattr(kin(*args_m), field)[0]
            return _central(f, [q, v, a][arg], h)

        def dtheta(qp, qm):
            C_p, C_m = kin(qp, v, a).C_we[0], kin(qm, v, a).C_we[0]
            return pin.log3(C_m.T @ C_p)  # right perturbation: C_m^T C_p = Exp(2 h dtheta)

        checks = {
            "dr_dq": diff("r_ew_w", 0), "dtheta_dq": _central(dtheta, q, h),
            "domega_dq": diff("omega_e", 0), "domega_dv": diff("omega_e", 1),
            "dalpha_dq": diff("alpha_e", 0), "dalpha_dv": diff("alpha_e", 1), "dalpha_da": diff("alpha_e", 2),
            "da_dq": diff("a_e", 0), "da_dv": diff("a_e", 1), "da_da": diff("a_e", 2),
        }
        for name, fd in checks.items():
            assert rel_err(getattr(d, name)[0], fd) <= 1e-6, name
        assert np.allclose(diff("omega_e", 2), 0.0, atol=1e-9)  # omega does not depend on a


# ---- collision spheres -------------------------------------------------------------------------

def test_sphere_definitions(robot):
    expected = {"objects": ("tray", 0.25), "shoulder": ("shoulder_link", 0.15), "wrist1": ("wrist_1_link", 0.15),
                "wrist3": ("wrist_3_link", 0.15), "forearm1": ("forearm_link", 0.15),
                "forearm2": ("forearm_link", 0.15), "base": ("base_link_mobile", 0.5)}
    assert {s.name: (s.frame, s.radius) for s in robot.spheres} == expected
    assert all(isinstance(s, CollisionSphere) for s in robot.spheres)
    objects = next(s for s in robot.spheres if s.name == "objects")
    np.testing.assert_allclose(objects.offset, [0, 0, 0.07])
    # sphere centres at home: the objects sphere 7 cm above the tray; the forearm ones 0.2 and
    # 0.4 m from the elbow toward wrist 1 and 0.06 m out from the shoulder-pan plane, wrist 1's
    # 0.05 m back from the wrist-2 axis plane (the authors' placements); the base's at its origin
    p, _ = robot.sphere_positions(robot.home, jacobians=False)
    names = [s.name for s in robot.spheres]
    r, C = robot.ee_pose(robot.home)
    np.testing.assert_allclose(p[0, names.index("objects")], r + C[:, 2] * 0.07, atol=1e-9)
    pin.framesForwardKinematics(robot.model, robot.data, robot.home)
    elbow = robot.data.oMf[robot.model.getFrameId("forearm_link")].translation
    wrist = robot.data.oMf[robot.model.getFrameId("wrist_1_link")].translation
    pan = robot.data.oMf[robot.model.getFrameId("shoulder_link")]
    axis = pan.rotation @ [0, 1, 0]  # the lift/elbow/wrist-1 axes at home (shoulder_link's y)
    u = (wrist - elbow) / np.linalg.norm(wrist - elbow)
    for name, along in (("forearm1", 0.2), ("forearm2", 0.4)):
        c = p[0, names.index(name)]
        np.testing.assert_allclose((c - elbow) @ u, along, atol=1e-9)
        np.testing.assert_allclose((c - pan.translation) @ axis, 0.06, atol=1e-9)
    np.testing.assert_allclose((p[0, names.index("wrist1")] - pan.translation) @ axis, 0.163941 - 0.05, atol=1e-9)
    np.testing.assert_allclose(p[0, names.index("base")], [-1, 1, 0.0], atol=1e-12)
    tool0 = robot.data.oMf[robot.model.getFrameId("tool0")].translation
    np.testing.assert_allclose(p[0, names.index("wrist3")], tool0, atol=1e-9)  # the authors' flange
    for s, fid in zip(robot.spheres, robot.sphere_frame_ids):
        np.testing.assert_allclose(robot.data.oMf[fid].translation, p[0, names.index(s.name)], atol=1e-12)


def test_sphere_jacobians(robot):
    rng = np.random.default_rng(4)
    q = near_home(rng, 3)
    p, J = robot.sphere_positions(q)
    S = len(robot.spheres)
    assert p.shape == (3, S, 3) and J.shape == (3, S, 3, 9)
    p0, none = robot.sphere_positions(q, jacobians=False)
    assert none is None
    np.testing.assert_allclose(p0, p, atol=1e-12)
    h = 1e-6
    for n in range(3):
        fd = _central(lambda qp, qm: robot.sphere_positions(qp, False)[0][0] - robot.sphere_positions(qm, False)[0][0],
                      q[n], h)
        assert rel_err(J[n], fd) <= 1e-6
    # the EE pass places the spheres from its own forward kinematics, with or without
    # derivatives (a merit evaluation needs no second pass): the same centres and Jacobians
    v, a = rng.standard_normal((2, 3, robot.nq))
    with_d = robot.ee_kinematics(q, v, a, spheres=True).spheres
    without = robot.ee_kinematics(q, v, a, derivatives=False, spheres=True).spheres
    np.testing.assert_allclose(with_d[0], p, atol=1e-12)
    np.testing.assert_allclose(with_d[1], J, atol=1e-12)
    np.testing.assert_allclose(without[0], p, atol=1e-12)
    assert without[1] is None


# ---- the other shipped robots: their tray poses against independently composed chains ------------

def _panda_flange(q7):
    """Panda flange (panda_link8) in panda_link0, from Franka's published modified-DH table
    (independent of any URDF): T_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i), then d = 0.107."""
    a = [0.0, 0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088]
    d = [0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.0]
    alpha = [0.0, -np.pi / 2, np.pi / 2, np.pi / 2, -np.pi / 2, np.pi / 2, np.pi / 2]
    M = np.eye(4)
    for i in range(7):
        M = M @ _T(_Rx(alpha[i])) @ _T(p=(a[i], 0.0, 0.0)) @ _T(Rz(q7[i])) @ _T(p=(0.0, 0.0, d[i]))
    return M @ _T(p=(0.0, 0.0, 0.107))


def _ur10_on_pedestal(q):
    """robots/ur10.yaml by hand: pedestal 0.7 m, arm turned -90 deg, the paper's gripper and tray."""
    return (_T(Rz(-np.pi / 2), (0.0, 0.0, 0.7)) @ _T(Rz(np.pi)) @ _ur10_dh(q)
            @ _T(Rz(np.radians(15.0))) @ _T(Rz(np.pi) @ _Ry(-np.pi / 2), (0.0367, -0.0004, 0.3086)))


def _panda_with_bracket(q):
    """robots/panda.yaml by hand: the tray 0.2 m out along the flange axis, 5 cm to its -x, z = flange -x."""
    return _panda_flange(q) @ _T(_Ry(-np.pi / 2), (-0.05, 0.0, 0.2))


@pytest.mark.parametrize("name, nq, by_hand", [("ur10", 6, _ur10_on_pedestal), ("panda", 7, _panda_with_bracket)])
def test_fixed_base_arms_match_their_published_kinematics(name, nq, by_hand):
    from upright_cli.robot import shared_robot

    robot = shared_robot(name)
    assert (robot.nq, robot.nv, robot.planar) == (nq, nq, False) and robot.home.shape == (nq,)
    rng = np.random.default_rng(3)
    lo, hi = robot.limits.q_min, robot.limits.q_max
    for q in [robot.home] + [np.clip(robot.home + 0.4 * rng.standard_normal(nq), lo, hi) for _ in range(4)]:
        M = by_hand(q)
        r, C = robot.ee_pose(q)
        np.testing.assert_allclose(r, M[:3, 3], atol=1e-6)  # the URDFs round their constants to ~1e-7
        np.testing.assert_allclose(C, M[:3, :3], atol=1e-6)
    _, C = robot.ee_pose(robot.home)
    assert np.degrees(np.arccos(C[2, 2])) < 0.1  # level at home
    # the generic EE derivatives hold for these chains too
    q = robot.home + 0.1 * rng.standard_normal(nq)
    k = robot.ee_kinematics(q, np.zeros(nq), np.zeros(nq))
    h = 1e-6
    for j in range(nq):
        e = np.zeros(nq)
        e[j] = h
        fd = (robot.ee_pose(q + e)[0] - robot.ee_pose(q - e)[0]) / (2 * h)
        np.testing.assert_allclose(k.derivatives.dr_dq[0, :, j], fd, atol=1e-7)


def test_robot_cli_describes_the_panda():
    import json

    from click.testing import CliRunner

    from upright_cli.cli import main

    res = CliRunner().invoke(main, ["robot", "--robot", "panda", "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    assert (d["name"], d["base"], d["nq"]) == ("panda", "fixed", 7)
    assert [j["name"] for j in d["joints"]] == [f"panda_joint{i}" for i in range(1, 8)]
    assert d["joints"][3]["position"] == pytest.approx([-3.0718, -0.0698])  # the URDF's, the file gives none
    assert d["joints"][0]["acceleration"] == 15 and all(j["type"] == "revolute" for j in d["joints"])
    M = _panda_with_bracket(np.array(d["home"]))
    np.testing.assert_allclose(d["tray_at_home"]["position_world"], M[:3, 3], atol=1e-6)
    np.testing.assert_allclose(d["tray_at_home"]["position_world"], [0.6, 0.0, 0.5], atol=1e-3)
    assert d["self_collision"] == [["objects", "shoulder"], ["objects", "elbow"]]
