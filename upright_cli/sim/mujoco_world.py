"""The MuJoCo world: the same robot, tray, objects and contacts as the PyBullet world, in a
second, independent contact model (docs/design.md §Two physics engines).

- The robot is MuJoCo's own import of the generated URDF the controller and PyBullet use
  (visual meshes dropped: MuJoCo reads no Collada; collision meshes kept; fixed links kept as
  bodies so the tray is its own body), each joint given a geared motor's reflected inertia
  (:data:`ARMATURE`). Its joints follow the velocity command and its integral through a
  computed-torque servo, τ = M_rr (a_ref + kp (q_ref − q) + kv (v_ref − v)) + b_r (M_rr the
  robot's joint-space inertia, b_r its gravity and Coriolis forces, a_ref the commanded
  acceleration, kp = ω², kv = 2ω, critically damped at ω = 2π·40 Hz): the arm tracks its
  command as PyBullet's velocity motors do, and what the tray carries acts on it only through
  the contacts. So a difference between the engines is the contact model's, not the servos'.
- Robot links collide with objects and balls but not with each other or the ground, as in
  PyBullet (the base rides on its joints).
- Contacts (docs/design.md §Two physics engines for why): elliptic friction cones,
  ``impratio`` :data:`IMPRATIO`, ``condim`` 3 (no torsional or rolling friction per point, as
  PyBullet and the planner: a patch resists twisting through its several contact points, which
  MuJoCo's multi-point convex collision makes), ``solref`` :data:`SOLREF`. Every contact pair
  the arrangement lists is an explicit MuJoCo pair whose friction is the PyBullet world's
  (the product of the per-body coefficients of :func:`~upright_cli.sim.world.simulated_friction`),
  so both engines are given the same μ per contact; contacts the file does not list (a toppled
  object hitting another) take the smaller of the two coefficients.
- Objects are free bodies whose frame is the object's own (reference point, C_wo), their
  inertial frame at the true CoM with the true principal inertias
  (:func:`~upright_cli.sim.bodies.true_inertial`); fixtures are welded to the tray (children
  of the tray body without a joint).
- Headless only (no ``--gui``); obstacle markers are not drawn (nothing collides with them).
  A ball is added to the model when it is launched (the model is recompiled, the state kept).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..arrangement import Arrangement
from ..errors import UprightError
from ..shapes import SHAPES, Box, Cylinder
from .bodies import true_inertial

#: Servo bandwidth of the robot's joints [rad/s] (critically damped).
SERVO_OMEGA = 2 * np.pi * 40.0
KP, KV = SERVO_OMEGA**2, 2.0 * SERVO_OMEGA
#: Reflected rotor inertia of every joint [kg m² or kg]: the order of a geared arm joint's
#: (a rotor of ~1e-4 kg m² through a ~100:1 gear). Without it the wrist's links (5e-4 kg m²)
#: are far lighter than what the tray carries, and the contacts' forces shake them.
ARMATURE = 1.0
#: Ratio of frictional to normal impedance: > 1 makes friction stiffer than the normal
#: direction, the setting MuJoCo recommends against slip of grasped or resting objects.
IMPRATIO = 100.0
#: Contact time constant [s] and damping ratio: twice the 1 ms step, the stiffest MuJoCo keeps stable.
SOLREF = (0.002, 1.0)
#: Collision bits: robot links (type 2, affinity 0) touch objects and balls (affinity 3) but
#: not each other or the ground (type 1, affinity 1).
ROBOT_BITS, OBJECT_BITS, GROUND_BITS = (2, 0), (1, 3), (1, 1)
#: Why --gui is refused with MuJoCo.
NO_GUI = "the MuJoCo world runs headless: run without --gui and watch the log with `upright replay`, or use --physics pybullet"
EXTRA_HINT = "pip install 'upright-cli[mujoco]'"


def import_mujoco():
    """``import mujoco``, or a one-line error saying how to install it."""
    try:
        import mujoco
    except ImportError:
        raise UprightError(f"--physics mujoco needs MuJoCo, which is not installed: {EXTRA_HINT}") from None
    return mujoco


def robot_urdf_for_mujoco(urdf_text: str) -> str:
    """The URDF with its visual elements removed and MuJoCo's compiler told to keep absolute
    mesh paths and fixed links (the tray stays a body of its own)."""
    text = re.sub(r"<visual\b.*?</visual>", "", urdf_text, flags=re.S)
    ext = '<mujoco><compiler strippath="false" fusestatic="false" discardvisual="false"/></mujoco>'
    return text.replace("</robot>", ext + "</robot>")


def _quat_wxyz(C: np.ndarray) -> list[float]:
    import pinocchio as pin

    x, y, z, w = pin.Quaternion(np.asarray(C, float)).coeffs()
    return [float(w), float(x), float(y), float(z)]


def _options(mj, spec, dt: float) -> None:
    o = spec.option
    o.timestep = dt
    o.gravity = [0.0, 0.0, -9.81]
    o.integrator = mj.mjtIntegrator.mjINT_IMPLICITFAST
    o.cone = mj.mjtCone.mjCONE_ELLIPTIC
    o.impratio = IMPRATIO
    o.fricmix = mj.mjtFricMix.mjFRICMIX_MIN
    ground = spec.worldbody.add_geom(name="ground", type=mj.mjtGeom.mjGEOM_PLANE, size=[0, 0, 1])
    ground.contype, ground.conaffinity = GROUND_BITS
    ground.friction = [1.0, 0.0, 0.0]
    ground.solref = list(SOLREF)

def _robot(spec, joint_names) -> None:
    for geom in spec.geoms:
        if geom.parent.name == "tray":
            geom.name = "tray_geom"
        if geom.name != "ground":
            geom.contype, geom.conaffinity = ROBOT_BITS
            geom.condim = 3
            geom.friction = [1.0, 0.0, 0.0]
            geom.solref = list(SOLREF)
    for name in joint_names:
        spec.joint(name).armature = ARMATURE

def _add_object(mj, spec, b, mu: float, errors) -> str:
    """Object ``b``'s body (its name returned), a fixture at its pose in the tray frame e, a
    free object placed in the world once the robot's pose is known
    (:meth:`MujocoWorld._place_objects`)."""
    t = true_inertial(b, errors)
    parent = spec.body("tray") if b.fixture else spec.worldbody
    body = parent.add_body(name=f"object:{b.name}")
    if b.fixture:  # in the tray's frame for good
        body.pos, body.quat = t.r_oe_e.tolist(), _quat_wxyz(b.C_eo)
    else:
        body.add_freejoint(name=f"free:{b.name}")
    body.explicitinertial = True
    body.mass = t.mass
    body.ipos = t.com_o.tolist()
    body.iquat = _quat_wxyz(t.C_oi)
    body.inertia = t.principal.tolist()
    prim = SHAPES[b.shape].primitive(b.dims)
    geom = body.add_geom(name=f"geom:{b.name}")
    if isinstance(prim, Box):
        geom.type, geom.size = mj.mjtGeom.mjGEOM_BOX, (np.array(prim.size) / 2).tolist()
    elif isinstance(prim, Cylinder):
        geom.type, geom.size = mj.mjtGeom.mjGEOM_CYLINDER, [prim.radius, prim.height / 2, 0.0]
    else:
        mesh = spec.add_mesh(name=f"mesh:{b.name}")
        mesh.uservert = prim.vertices.ravel().tolist()
        mesh.userface = prim.triangles.ravel().tolist()
        geom.type, geom.meshname = mj.mjtGeom.mjGEOM_MESH, mesh.name
    geom.contype, geom.conaffinity = OBJECT_BITS
    geom.condim = 3
    geom.friction = [mu, 0.0, 0.0]
    geom.solref = list(SOLREF)
    geom.mass = 0.0  # the body's inertia is explicit
    return body.name

def _pairs(spec, arr: Arrangement, mu: dict[str, float]) -> None:
    """Every listed contact an explicit pair with the PyBullet world's μ; its bodies'
    automatic contacts excluded so it is not counted twice."""
    for c in arr.contacts:
        names = [("tray" if n == "tray" else f"object:{n}") for n in c.pair]
        geoms = [("tray_geom" if n == "tray" else f"geom:{n}") for n in c.pair]
        value = float(np.prod([mu.get(n, 1.0) for n in c.pair]))
        spec.add_exclude(bodyname1=names[0], bodyname2=names[1])
        spec.add_pair(geomname1=geoms[0], geomname2=geoms[1], condim=3,
                           friction=[value, value, 0.0, 0.0, 0.0], solref=list(SOLREF))


class MujocoWorld:
    """The MuJoCo scene: ground, robot, objects. The interface is the PyBullet
    :class:`~upright_cli.sim.world.World`'s; poses are read back in world coordinates."""

    def __init__(self, arr: Arrangement, urdf: Path, q0: np.ndarray, joint_names, gui: bool = False,
                 physics_dt: float = 0.001, mu: dict[str, float] | None = None, errors=None):
        if gui:  # the robot server's mujoco driver; a run's options refuse it first (sim.options)
            raise UprightError(f"option 'gui': {NO_GUI}")
        mj = import_mujoco()
        self.mj = mj
        try:
            spec = mj.MjSpec.from_string(robot_urdf_for_mujoco(Path(urdf).read_text()))
        except (ValueError, OSError) as exc:  # a mesh format MuJoCo does not read, mostly
            raise UprightError(f"robot '{urdf}': MuJoCo cannot load it ({str(exc).splitlines()[0]})") from None
        self.spec = spec
        self.joint_names = list(joint_names)
        _options(mj, spec, physics_dt)
        _robot(spec, self.joint_names)
        mu = mu or {}
        self.bodies = {b.name: _add_object(mj, spec, b, mu.get(b.name, 1.0), errors) for b in arr.bodies}
        _pairs(spec, arr, mu)
        self.balls: dict[str, str] = {}
        self.markers: dict[str, tuple] = {}
        self.model = spec.compile()
        self.data = mj.MjData(self.model)
        self._index()
        self.data.qpos[self._qadr] = q0
        mj.mj_forward(self.model, self.data)
        self._place_objects(arr, errors)
        self._v_ref = np.zeros(len(self.joint_names))  # the last command's velocity (for a_ref)
        mj.mj_forward(self.model, self.data)

    def _place_objects(self, arr: Arrangement, errors) -> None:
        """Each free object at rest on the tray at the start, exactly touching (its reference
        point at r_ew_w + C_we r_oe_e, moved by its placement error)."""
        r_ew_w, C_we = self.tray_pose()
        for b in arr.bodies:
            if b.fixture:
                continue
            r_oe_e = true_inertial(b, errors).r_oe_e
            adr = self.model.jnt_qposadr[self.model.joint(f"free:{b.name}").id]
            self.data.qpos[adr:adr + 3] = r_ew_w + C_we @ r_oe_e
            self.data.qpos[adr + 3:adr + 7] = _quat_wxyz(C_we @ b.C_eo)  # at rest: a new MjData's qvel is 0

    def _index(self) -> None:
        """Addresses into the compiled model (again after a recompile)."""
        m = self.model
        ids = [m.joint(n).id for n in self.joint_names]
        self._qadr = np.array([m.jnt_qposadr[j] for j in ids])
        self._dadr = np.array([m.jnt_dofadr[j] for j in ids])
        self._tray = m.body("tray").id
        self._objects = {n: m.body(b).id for n, b in self.bodies.items()}
        self._balls = {n: m.body(b).id for n, b in self.balls.items()}

    # ---- the World interface -------------------------------------------------------------------

    def add_marker(self, name: str, radius: float, position) -> None:
        """Obstacles are measured, not felt, and this world draws nothing: remembered only."""
        self.markers[name] = (radius, position)

    def move_marker(self, name: str, position) -> None:
        self.markers[name] = (self.markers[name][0], position)

    def launch_ball(self, name: str, radius: float, mass: float, r0, v0) -> None:
        """A real ball at r0 (3,) [m] with velocity v0 (3,) [m/s]: the model is recompiled with
        it, the state of everything else kept."""
        mj = self.mj
        body = self.spec.worldbody.add_body(name=f"ball:{name}", pos=list(map(float, r0)))
        body.add_freejoint(name=f"ballfree:{name}")
        g = body.add_geom(name=f"ballgeom:{name}", type=mj.mjtGeom.mjGEOM_SPHERE, size=[radius, 0, 0], mass=mass)
        g.contype, g.conaffinity = OBJECT_BITS
        g.friction = [0.5, 0.0, 0.0]
        g.solref = [SOLREF[0], 0.3]  # under-damped: the ball bounces a little, as PyBullet's restitution 0.6
        self.balls[name] = body.name
        self.model, self.data = self.spec.recompile(self.model, self.data)
        self._index()
        adr = self.model.jnt_dofadr[self.model.joint(f"ballfree:{name}").id]
        self.data.qvel[adr:adr + 3] = list(map(float, v0))
        mj.mj_forward(self.model, self.data)

    def ball_position(self, name: str) -> np.ndarray:
        return self.data.xpos[self._balls[name]].copy()

    def ball_touches(self, name: str) -> tuple[bool, bool]:
        """(touches the tray or an object, touches another part of the robot) right now."""
        m, d = self.model, self.data
        ball = self._balls[name]
        objects = set(self._objects.values())
        tray = robot = False
        for c in d.contact[:d.ncon]:
            b1, b2 = m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]
            if ball not in (b1, b2):
                continue
            other = b2 if b1 == ball else b1
            if other == self._tray or other in objects:
                tray = True
            elif other != 0 and other not in self._balls.values():
                robot = True
        return tray, robot

    def tray_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """r_ew_w (3,), C_we (3, 3) of the tray frame e."""
        return self.tray_state()[:2]

    def tray_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """r_ew_w (3,) [m], C_we (3, 3) and the linear velocity v_ew_w (3,) [m/s] of the tray frame e."""
        v = np.zeros(6)
        self.mj.mj_objectVelocity(self.model, self.data, self.mj.mjtObj.mjOBJ_BODY, self._tray, v, 0)
        d = self.data
        return d.xpos[self._tray].copy(), d.xmat[self._tray].reshape(3, 3).copy(), v[3:].copy()

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.data.qpos[self._qadr].copy(), self.data.qvel[self._dadr].copy()

    def command(self, v: np.ndarray, q: np.ndarray) -> None:
        """Joint velocity command v (nq,) [rad/s or m/s]; q (nq,) is its integral (the servo's
        position reference). The torque is the computed-torque law of the module's docstring,
        from the inertia and bias forces of the state now (mj_step1 of the last step); a_ref is
        the change of v over the step."""
        m, d, dof = self.model, self.data, self._dadr
        a_ref = (v - self._v_ref) / m.opt.timestep
        self._v_ref = np.array(v, dtype=float)
        acc = np.zeros(m.nv)  # the robot's desired acceleration; its tree shares no inertia with the objects'
        acc[dof] = a_ref + KP * (q - d.qpos[self._qadr]) + KV * (v - d.qvel[dof])
        tau = np.zeros(m.nv)
        self.mj.mj_mulM(m, d, tau, acc)
        d.qfrc_applied[dof] = tau[dof] + d.qfrc_bias[dof]

    def step(self) -> None:
        """One physics step. mj_step leaves the kinematics (poses, velocities) at the state it
        started from; split as step2 then step1, the same integration leaves them at the new
        state, which is what every query after a step must read (the PyBullet world's do)."""
        self.mj.mj_step2(self.model, self.data)
        self.mj.mj_step1(self.model, self.data)

    def com_positions(self) -> dict[str, np.ndarray]:
        """CoM position r_ow_w (3,) of every object [m]."""
        return {n: self.data.xipos[i].copy() for n, i in self._objects.items()}

    def object_poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Reference-point position (3,) and orientation quaternion [x, y, z, w] of every object."""
        d = self.data
        return {n: (d.xpos[i].copy(), np.r_[d.xquat[i][1:], d.xquat[i][0]]) for n, i in self._objects.items()}

    def close(self) -> None:
        """Nothing to release: the model and data are freed with the object."""
