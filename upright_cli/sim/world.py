"""The PyBullet world, and the choice of engine (:func:`make_world`): ground, robot and objects, and the friction PyBullet is given
(docs/design.md §Simulation).

- PyBullet at 1 kHz, headless unless ``gui``; the robot is loaded from the same generated URDF
  as the controller, its joints velocity-controlled (the base joints are world-aligned).
  The joint motors track the velocity command and, with a small gain, its integral — as a real
  velocity-controlled arm's servo does; a pure velocity constraint lets the heavy UR10 links
  sag by millimetres per second under gravity, tilting the tray on its own.
- Contacts use friction anchors (no creep of resting objects) and meshes (the wedge) have no
  collision margin, so objects at rest stay put to ~0.05 mm.
- Objects are free rigid bodies with the arrangement's mass, CoM and inertia (principal axes
  given to PyBullet), starting at rest exactly touching; fixtures are welded to the tray.
  Cylinders are true cylinders here: the planner's square patch is its own approximation.
- Friction: PyBullet multiplies the two bodies' coefficients, so the tray gets 1 and each
  object the value that makes every product match the file (least squares in log space; a
  warning names the pairs no assignment can match).
- Poses are read back in world coordinates: positions (3,) [m], rotations C_wx (3, 3) or
  quaternions [x, y, z, w].
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..arrangement import Arrangement
from ..errors import UprightError
from ..palette import BALL_RGBA, CYLINDER_RGBA, OBJECT_RGBA, OBSTACLE_RGBA
from ..shapes import SHAPES, Box, Cylinder, Mesh
from .bodies import true_inertial

FAR_MARKER = (0.0, 0.0, -50.0)  # where an absent obstacle's marker waits [m]


def friction_assignment(arr: Arrangement, scale: float = 1.0) -> tuple[dict[str, float], list[str]]:
    """Per-body PyBullet friction coefficients whose pairwise products reproduce every
    contact's ``scale`` × mu (tray fixed at 1), and a warning for each contact they cannot match."""
    names = [b.name for b in arr.bodies]
    idx = {n: i for i, n in enumerate(names)}
    rows, rhs = [], []
    for c in arr.contacts:
        row = np.zeros(len(names))
        for n in c.pair:
            if n in idx:
                row[idx[n]] += 1.0
        rows.append(row)
        rhs.append(math.log(max(scale * c.mu, 1e-6)))
    if rows:
        logmu, *_ = np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)
    else:
        logmu = np.zeros(len(names))
    mu = {n: float(math.exp(v)) for n, v in zip(names, logmu)}
    warnings = []
    for c in arr.contacts:
        got, want = math.prod(mu.get(n, 1.0) for n in c.pair), scale * c.mu
        if abs(got - want) > 1e-6 * max(1.0, want):
            warnings.append(f"contact [{c.first}, {c.second}]: simulated mu {got:.4g} instead of {want:.4g} "
                            "(PyBullet multiplies per-body coefficients; no assignment matches every pair)")
    return mu, warnings


def simulated_friction(arr: Arrangement, scale: float, noise: float, rng: np.random.Generator
                       ) -> tuple[dict[str, float], list[str]]:
    """The per-body PyBullet friction of a run (:func:`friction_assignment` of ``scale`` × the
    file's mu), each coefficient then multiplied by max(0.05, 1 + noise · N(0, 1)) drawn from
    ``rng`` when ``noise`` > 0; and the assignment's warnings."""
    mu, warnings = friction_assignment(arr, scale)
    if noise > 0:
        mu = {n: float(m * max(0.05, 1 + noise * rng.standard_normal())) for n, m in mu.items()}
    return mu, warnings


class World:
    """The PyBullet scene: ground, robot, objects. Poses are read back in world coordinates."""

    def __init__(self, arr: Arrangement, urdf: Path, q0: np.ndarray, joint_names, gui: bool = False,
                 physics_dt: float = 0.001, mu: dict[str, float] | None = None, errors=None):
        """errors: the objects' true bodies (:class:`~upright_cli.disturbances.BodyErrors`);
        None: exactly the arrangement's."""
        import pybullet_data

        from .._quiet import import_pybullet

        p = import_pybullet()
        self.p = p
        self.cid = p.connect(p.GUI if gui else p.DIRECT)
        if self.cid < 0:
            raise UprightError("cannot start PyBullet (for --gui a display is needed)")
        pc = dict(physicsClientId=self.cid)
        self.pc = pc
        p.setGravity(0, 0, -9.81, **pc)
        p.setTimeStep(physics_dt, **pc)
        p.setAdditionalSearchPath(pybullet_data.getDataPath(), **pc)
        self.plane = p.loadURDF("plane.urdf", **pc)
        self._load_robot(urdf, q0, joint_names)
        r_ew_w, C_we = self.tray_pose()
        self.bodies: dict[str, int] = {}
        self.markers: dict[str, int] = {}
        self.balls: dict[str, int] = {}
        self._com_o: dict[str, np.ndarray] = {}
        self._C_io: dict[str, np.ndarray] = {}
        mu = mu or {}
        for b in arr.bodies:
            self._add_object(b, r_ew_w, C_we, mu.get(b.name, 1.0), errors)

    def _load_robot(self, urdf: Path, q0: np.ndarray, joint_names) -> None:
        """The robot at q0, its base kept off the ground, its tray link given friction 1."""
        p, pc = self.p, self.pc
        self.robot = p.loadURDF(str(urdf), useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE, **pc)
        index = {p.getJointInfo(self.robot, i, **pc)[1].decode(): i for i in range(p.getNumJoints(self.robot, **pc))}
        links = {p.getJointInfo(self.robot, i, **pc)[12].decode(): i for i in range(p.getNumJoints(self.robot, **pc))}
        self.joints = [index[n] for n in joint_names]
        self.tray_link = links["tray"]
        for j, q in zip(self.joints, q0):
            p.resetJointState(self.robot, j, float(q), 0.0, **pc)
        # the base rides on its joints: it must not scrape the ground
        for link in range(-1, p.getNumJoints(self.robot, **pc)):
            p.setCollisionFilterPair(self.robot, self.plane, link, -1, 0, **pc)
        p.changeDynamics(self.robot, self.tray_link, lateralFriction=1.0, spinningFriction=0.0, rollingFriction=0.0,
                         restitution=0.0, frictionAnchor=1, **pc)

    def _add_object(self, b, r_ew_w: np.ndarray, C_we: np.ndarray, mu: float, errors) -> None:
        """Object ``b`` at rest on the tray at (r_ew_w, C_we), with PyBullet friction ``mu``;
        a fixture is welded to the tray."""
        from scipy.spatial.transform import Rotation

        p, pc = self.p, self.pc
        col, vis = self._shapes(b)
        t = true_inertial(b, errors)
        c_o, lam, R = t.com_o, t.principal, t.C_oi
        r_w = r_ew_w + C_we @ t.r_oe_e
        C_wo = C_we @ b.C_eo
        body = p.createMultiBody(
            baseMass=t.mass, baseCollisionShapeIndex=col, baseVisualShapeIndex=vis,
            basePosition=r_w.tolist(), baseOrientation=Rotation.from_matrix(C_wo).as_quat().tolist(),
            baseInertialFramePosition=c_o.tolist(), baseInertialFrameOrientation=Rotation.from_matrix(R).as_quat().tolist(),
            **pc)
        p.changeDynamics(body, -1, localInertiaDiagonal=lam.tolist(), lateralFriction=mu,
                         spinningFriction=0.0, rollingFriction=0.0, restitution=0.0, frictionAnchor=1, **pc)
        if isinstance(SHAPES[b.shape].primitive(b.dims), Mesh):  # a mesh's default margin floats what rests on it
            p.changeDynamics(body, -1, collisionMargin=0.0, **pc)
        if b.fixture:
            # constraint frames are relative to the links' inertial frames
            ls = p.getLinkState(self.robot, self.tray_link, computeForwardKinematics=True, **pc)
            r_c, q_c = p.getBasePositionAndOrientation(body, **pc)
            inv_r, inv_q = p.invertTransform(ls[0], ls[1])
            rel_r, rel_q = p.multiplyTransforms(inv_r, inv_q, r_c, q_c)
            weld = p.createConstraint(self.robot, self.tray_link, body, -1, p.JOINT_FIXED, [0, 0, 0], rel_r, [0, 0, 0],
                                      rel_q, [0, 0, 0, 1], **pc)
            p.changeConstraint(weld, maxForce=1e6, **pc)
        self.bodies[b.name] = body
        self._com_o[b.name] = c_o
        self._C_io[b.name] = R

    def add_marker(self, name: str, radius: float, position) -> None:
        """A sphere the robot must avoid, drawn but not colliding (its clearance is measured, not
        felt); ``position`` None hides it below the ground."""
        p, pc = self.p, self.pc
        vis = p.createVisualShape(p.GEOM_SPHERE, radius=radius, rgbaColor=list(OBSTACLE_RGBA), **pc)
        pos = FAR_MARKER if position is None else position
        self.markers[name] = p.createMultiBody(baseMass=0, baseVisualShapeIndex=vis, basePosition=list(pos), **pc)

    def move_marker(self, name: str, position) -> None:
        pos = FAR_MARKER if position is None else position
        self.p.resetBasePositionAndOrientation(self.markers[name], list(pos), [0, 0, 0, 1], **self.pc)

    def launch_ball(self, name: str, radius: float, mass: float, r0, v0) -> None:
        """A real ball at r0 (3,) [m] with velocity v0 (3,) [m/s]: it can hit the tray and objects."""
        p, pc = self.p, self.pc
        col = p.createCollisionShape(p.GEOM_SPHERE, radius=radius, **pc)
        vis = p.createVisualShape(p.GEOM_SPHERE, radius=radius, rgbaColor=list(BALL_RGBA), **pc)
        b = p.createMultiBody(baseMass=mass, baseCollisionShapeIndex=col, baseVisualShapeIndex=vis,
                              basePosition=list(map(float, r0)), **pc)
        p.changeDynamics(b, -1, restitution=0.6, lateralFriction=0.5, linearDamping=0.0, angularDamping=0.0, **pc)
        p.resetBaseVelocity(b, list(map(float, v0)), [0, 0, 0], **pc)
        self.balls[name] = b

    def ball_position(self, name: str) -> np.ndarray:
        return np.array(self.p.getBasePositionAndOrientation(self.balls[name], **self.pc)[0])

    def ball_touches(self, name: str) -> tuple[bool, bool]:
        """(touches the tray or an object, touches another part of the robot) right now."""
        b, pc = self.balls[name], self.pc
        tray = bool(self.p.getContactPoints(b, self.robot, -1, self.tray_link, **pc)) or any(
            self.p.getContactPoints(b, o, **pc) for o in self.bodies.values())
        robot = any(c[4] != self.tray_link for c in self.p.getContactPoints(b, self.robot, **pc))
        return tray, robot

    def _shapes(self, b):
        """PyBullet collision and visual shapes of a body, from its shape's primitive."""
        p, pc = self.p, self.pc
        prim = SHAPES[b.shape].primitive(b.dims)
        colour = list(CYLINDER_RGBA if isinstance(prim, Cylinder) else OBJECT_RGBA)
        if isinstance(prim, Box):
            half = (np.array(prim.size) / 2).tolist()
            return (p.createCollisionShape(p.GEOM_BOX, halfExtents=half, **pc),
                    p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=colour, **pc))
        if isinstance(prim, Cylinder):
            return (p.createCollisionShape(p.GEOM_CYLINDER, radius=prim.radius, height=prim.height, **pc),
                    p.createVisualShape(p.GEOM_CYLINDER, radius=prim.radius, length=prim.height, rgbaColor=colour, **pc))
        verts = prim.vertices.tolist()
        return (p.createCollisionShape(p.GEOM_MESH, vertices=verts, **pc),
                p.createVisualShape(p.GEOM_MESH, vertices=verts, indices=prim.triangles.ravel().tolist(),
                                    rgbaColor=colour, **pc))

    def tray_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """r_ew_w (3,), C_we (3, 3) of the tray frame e."""
        return self.tray_state()[:2]

    def tray_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """r_ew_w (3,) [m], C_we (3, 3) and the linear velocity v_ew_w (3,) [m/s] of the tray
        frame e, from one link-state query (each physics step needs all three)."""
        s = self.p.getLinkState(self.robot, self.tray_link, computeLinkVelocity=True, computeForwardKinematics=True,
                                **self.pc)
        return np.array(s[4]), np.array(self.p.getMatrixFromQuaternion(s[5], **self.pc)).reshape(3, 3), np.array(s[6])

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        states = self.p.getJointStates(self.robot, self.joints, **self.pc)
        return np.array([s[0] for s in states]), np.array([s[1] for s in states])

    def command(self, v: np.ndarray, q: np.ndarray) -> None:
        """Joint velocity command v (nq,) [rad/s or m/s]; q (nq,) is its integral (the servo's
        position reference)."""
        n = len(self.joints)
        self.p.setJointMotorControlArray(self.robot, self.joints, self.p.POSITION_CONTROL, targetPositions=q.tolist(),
                                         targetVelocities=v.tolist(), positionGains=[0.5] * n, velocityGains=[1.0] * n,
                                         forces=[1e5] * n, **self.pc)

    def step(self) -> None:
        self.p.stepSimulation(**self.pc)

    def com_positions(self) -> dict[str, np.ndarray]:
        """CoM position r_ow_w (3,) of every object [m]."""
        return {n: np.array(self.p.getBasePositionAndOrientation(b, **self.pc)[0]) for n, b in self.bodies.items()}

    def object_poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Reference-point position (3,) and orientation quaternion [x, y, z, w] of every object."""
        import pinocchio as pin  # its quaternion is ~30 times quicker than scipy's Rotation here

        out = {}
        for n, b in self.bodies.items():
            r_c, q_i = self.p.getBasePositionAndOrientation(b, **self.pc)
            C_wo = np.reshape(self.p.getMatrixFromQuaternion(q_i, **self.pc), (3, 3)) @ self._C_io[n].T
            out[n] = (np.array(r_c) - C_wo @ self._com_o[n], pin.Quaternion(C_wo).coeffs().copy())
        return out

    def close(self) -> None:
        try:
            self.p.disconnect(**self.pc)
        except Exception:  # already gone (GUI closed by the user)
            pass


def make_world(physics: str, arr: Arrangement, urdf: Path, q0: np.ndarray, joint_names, gui: bool = False,
               physics_dt: float = 0.001, mu: dict[str, float] | None = None, errors=None):
    """The world of ``physics`` (:data:`~upright_cli.vocabulary.PHYSICS`): this module's PyBullet
    :class:`World`, or :class:`~upright_cli.sim.mujoco_world.MujocoWorld` (same arguments, same
    interface)."""
    if physics == "mujoco":
        from .mujoco_world import MujocoWorld

        return MujocoWorld(arr, urdf, q0, joint_names, gui, physics_dt, mu, errors)
    return World(arr, urdf, q0, joint_names, gui, physics_dt, mu, errors)


def log_truth(log, t: float, world: World, r_ew_w: np.ndarray, C_we: np.ndarray, err: dict, dropped) -> None:
    """What the simulator knows at time t [s] and the controller does not: the tray's pose
    (r_ew_w (3,) [m], C_we (3, 3)) on ``/ee/pose``, every object's pose on ``/objects/pose``, their
    errors ``err`` [m] and the names ``dropped`` on ``/objects/error`` (the synchronous loop and
    the PyBullet robot server log the same)."""
    import pinocchio as pin

    from ..log import frame_transform

    log.write("/ee/pose", t, frame_transform(t, "world", "tray_measured", r_ew_w, pin.Quaternion(C_we).coeffs()))
    for n, (r, quat) in world.object_poses().items():
        log.write("/objects/pose", t, frame_transform(t, "world", n, r, quat))
    log.write("/objects/error", t, {"t": t, "error_m": err, "dropped": sorted(dropped)})
