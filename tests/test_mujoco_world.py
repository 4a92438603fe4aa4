"""The MuJoCo world (upright_cli.sim.mujoco_world): the same robot, objects and contacts as
PyBullet's, checked against pinocchio, the arrangement file and the other engine."""

import numpy as np
import pinocchio as pin
import pytest
from click.testing import CliRunner

pytest.importorskip("mujoco")

from upright_cli.arrangement import load_arrangement, resolve_arrangement  # noqa: E402
from upright_cli.cli import main  # noqa: E402
from upright_cli.robot import shared_robot  # noqa: E402
from upright_cli.sim import SimOptions, run_simulation  # noqa: E402
from upright_cli.sim.mujoco_world import MujocoWorld  # noqa: E402
from upright_cli.sim.simulation import Simulation  # noqa: E402
from upright_cli.sim.bodies import true_inertial  # noqa: E402
from upright_cli.sim.world import friction_assignment  # noqa: E402


def _world(name, mu=None, errors=None):
    robot = shared_robot(None)
    arr = load_arrangement(resolve_arrangement(name))
    return robot, arr, MujocoWorld(arr, robot.urdf_path, robot.home, robot.joint_names, mu=mu, errors=errors)


def test_tray_pose_is_pinocchios_of_the_measured_joints():
    """MuJoCo's own URDF import, moved by its servos, against pinocchio's forward kinematics of
    the joint angles MuJoCo reports: same joints in the same order, same tray frame."""
    robot, _, world = _world("bottle")
    v = np.array([0.2, -0.1, 0.3, 0.2, -0.2, 0.3, 0.4, -0.3, 0.5])
    q_ref = robot.home.copy()
    for _ in range(400):
        q_ref = q_ref + 0.001 * v
        world.command(v, q_ref)
        world.step()
    q, dq = world.joint_state()
    assert np.abs(q - robot.home).max() > 0.1  # it moved
    d = robot.model.createData()
    pin.framesForwardKinematics(robot.model, d, q)
    tray = d.oMf[robot.model.getFrameId("tray")]
    r, C = world.tray_pose()
    np.testing.assert_allclose(r, tray.translation, atol=1e-9)
    np.testing.assert_allclose(C, tray.rotation, atol=1e-9)
    # the servos follow the commanded velocity, and its integral within one step's travel (as PyBullet's)
    np.testing.assert_allclose(dq, v, atol=1e-3)
    assert np.all(np.abs(q - q_ref) <= 1.5 * 0.001 * np.abs(v))


@pytest.mark.parametrize("name", ["arch", "cups", "stack3", "wedge"])
def test_resting_objects_do_not_creep(name):
    """Held still for 2 s, every object stays put in the tray frame: after the first 0.5 s of
    settling (micrometres of contact penetration) it creeps less than 3 µm/s (the wedge's
    block on its 15° slope 2 µm/s, the rest < 0.03 µm/s): 0.03 mm in a 10 s run at most."""
    robot, arr, world = _world(name)

    def in_tray():
        r, C = world.tray_pose()
        return {n: C.T @ (p - r) for n, (p, _) in world.object_poses().items()}

    start = in_tray()
    for k in range(2000):
        world.command(np.zeros(robot.nq), robot.home)
        world.step()
        if k == 499:
            settled = in_tray()
    end = in_tray()
    for n in end:
        assert np.linalg.norm(settled[n] - start[n]) < 2e-5, n  # penetration settling only
        assert np.linalg.norm(end[n] - settled[n]) / 1.5 < 3e-6, n


def test_listed_contacts_get_the_pybullet_worlds_friction():
    """Each contact the file lists is one explicit MuJoCo pair whose sliding friction is the
    product of the two bodies' PyBullet coefficients, i.e. the file's mu."""
    _, arr, _ = _world("wedge")
    mu, warnings = friction_assignment(arr, 0.7)
    assert not warnings
    _, _, world = _world("wedge", mu=mu)
    m = world.model
    assert m.npair == len(arr.contacts)
    for i, c in enumerate(arr.contacts):
        assert m.pair_friction[i, 0] == pytest.approx(0.7 * c.mu, rel=1e-9)
        assert m.pair_dim[i] == 3
    assert m.nexclude == len(arr.contacts)


def test_com_offset_and_inertia_scale_move_the_engine_body_exactly(tmp_path):
    """The body MuJoCo reports (its compiled inertial frame) is the file's moved by exactly the
    offset and with inertias scaled; the controller's model is the file's."""
    base = dict(arrangement="arch", duration=0.01, out=str(tmp_path), physics="mujoco")
    sim = Simulation(SimOptions(**base, com_offset=(0.01, -0.02, 0.03), com_offset_object="top", inertia_scale=0.5))
    nominal = Simulation(SimOptions(**base))
    m, m0 = sim.world.model, nominal.world.model
    for b in sim.arr.bodies:
        i, i0 = m.body(f"object:{b.name}").id, m0.body(f"object:{b.name}").id
        shift = np.array([0.01, -0.02, 0.03]) if b.name == "top" else np.zeros(3)
        np.testing.assert_allclose(m.body_ipos[i], m0.body_ipos[i0] + shift, atol=1e-12)
        np.testing.assert_allclose(m0.body_ipos[i0], b.C_eo.T @ (b.com_e - b.r_oe_e), atol=1e-12)
        np.testing.assert_allclose(m.body_inertia[i], 0.5 * m0.body_inertia[i0], rtol=1e-12)
        assert m.body_mass[i] == pytest.approx(b.mass, rel=1e-12)
        # the CoM in the world is the frame's origin moved by C_wo c_o
        d = sim.world.data
        np.testing.assert_allclose(d.xipos[i], d.xpos[i] + d.xmat[i].reshape(3, 3) @ m.body_ipos[i], atol=1e-12)
    np.testing.assert_array_equal(sim.mpc.bc.com_e, nominal.mpc.bc.com_e)
    np.testing.assert_array_equal(sim.mpc.bc.inertia_e, nominal.mpc.bc.inertia_e)


def test_true_inertial_is_what_both_engines_build():
    """The principal frame of :func:`true_inertial` reassembles the file's inertia in o."""
    arr = load_arrangement(resolve_arrangement("wedge"))
    for b in arr.bodies:
        t = true_inertial(b, None)
        np.testing.assert_allclose(t.C_oi @ np.diag(t.principal) @ t.C_oi.T, b.C_eo.T @ b.inertia_e @ b.C_eo,
                                   atol=1e-15)
        assert np.linalg.det(t.C_oi) == pytest.approx(1.0)


def test_a_launched_ball_keeps_the_state_and_hits_the_tray():
    """Launching a ball recompiles the model: the robot and objects keep their state exactly,
    and the ball, dropped onto the tray, is reported touching it."""
    robot, _, world = _world("bottle")
    for _ in range(50):
        world.command(np.zeros(robot.nq), robot.home)
        world.step()
    q, _ = world.joint_state()
    before = world.object_poses()["bottle"][0]
    r_tray, _ = world.tray_pose()
    world.launch_ball("b", 0.02, 0.05, r_tray + np.array([0.1, 0.1, 0.3]), [0.0, 0.0, -1.0])
    np.testing.assert_array_equal(world.joint_state()[0], q)
    np.testing.assert_array_equal(world.object_poses()["bottle"][0], before)
    touched = False
    for _ in range(400):
        world.command(np.zeros(robot.nq), robot.home)
        world.step()
        touched = touched or world.ball_touches("b")[0]
    assert touched


@pytest.mark.parametrize("physics", ["pybullet", "mujoco"])
def test_short_run_keeps_the_bottle_and_none_spills_it(physics, tmp_path):
    """The same 2 s to goal 1 in either engine: robust keeps the bottle within a few mm, the
    unconstrained controller throws it off (an error 20 times larger and above 2 cm)."""
    base = dict(arrangement="bottle", goal=(-2.0, 1.0, 0.0), duration=2.0, out=str(tmp_path), physics=physics)
    kept = run_simulation(SimOptions(**base, mode="robust"))
    spilt = run_simulation(SimOptions(**base, mode="none"))
    assert kept.dropped == [] and kept.failed_updates == 0
    assert kept.max_error_m["bottle"] < 0.005
    assert spilt.max_error_m["bottle"] > max(0.02, 20 * kept.max_error_m["bottle"])


@pytest.mark.parametrize("args, needle", [
    (["--physics", "bullet"], "--physics"),
    (["--physics", "mujoco", "--gui"], "runs headless"),
])
def test_bad_physics_options_exit_2(tmp_path, args, needle):
    r = CliRunner().invoke(main, ["sim", "-d", "0.01", "--out", str(tmp_path), *args])
    assert r.exit_code == 2 and needle in r.output and "Traceback" not in r.output, r.output
    assert not list(tmp_path.glob("*.mcap"))
