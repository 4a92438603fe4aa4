"""Closed-loop simulation: the balancing MPC driving the robot in PyBullet (docs/design.md §Simulation).

- PyBullet at 1 kHz, headless unless ``gui``; the robot is loaded from the same generated URDF
  as the controller, its nine joints velocity-controlled (the base joints are world-aligned).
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
- Every 10 ms of simulated time the MPC is updated from the measured q, v and the commanded
  acceleration; between updates the plan's jerk is integrated open-loop into acceleration and
  velocity commands. ``latency="measured"`` applies each new plan only once its measured
  compute time has elapsed in simulated time (the next update waits for the previous one).
- Object error (the paper's metric): with r(t) the CoM relative to the tray in the tray frame,
  ``error(t) = ‖r(t) - r(0)‖``, tracked at every physics step. An object is *dropped* once its
  CoM is below the tray surface or outside the tray's footprint (tray frame).
- Compute time is the wall time of the whole policy update call.
"""

from __future__ import annotations

import datetime as _dt
import math
import os
import re
import secrets
import signal
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from . import __version__
from .arrangement import TRAY_SIDE_LENGTHS, Arrangement, load_arrangement, resolve_arrangement
from .errors import UprightError, short_repr, check_output_dir
from .disturbances import NOMINAL, BaseVibration, Disturbances, TrackingLag, draw_body_errors, measured_vibration
from .obstacles import FORGET_BELOW
from .shapes import SHAPES, Box, Cylinder, Mesh
from .vocabulary import MODES

HALF_TRAY = TRAY_SIDE_LENGTHS[0] / 2
FAR_MARKER = (0.0, 0.0, -50.0)  # where an absent obstacle's marker waits [m]


#: Compute time is summarised over the updates of the first 6 s, as in the paper's Fig. 5
#: (runs last 10 s; later updates hold a robot that has arrived) [s].
COMPUTE_WINDOW_S = 6.0


def _compute_stats(walls) -> dict[str, float]:
    """mean, p95, max, min of update wall times given in [s], in [ms] (NaN when there are none)."""
    ms = np.array(walls) * 1e3 if len(walls) else np.array([math.nan])
    return {"mean": float(ms.mean()), "p95": float(np.percentile(ms, 95)), "max": float(ms.max()), "min": float(ms.min())}


@dataclass(frozen=True)
class SimOptions:
    """Everything that defines a run (recorded in the log's metadata).

    goal: EE goal offset from its initial position, world frame [m]; duration [s];
    mu_noise: relative standard deviation of seeded perturbations of the simulated friction
    coefficients (0: none); physics_dt, control_period [s]. latency: "none", "measured" or a
    fixed delay [s] between an update's state and its plan taking effect.
    mu_scale, mass_error, com_error [m], pose_error [m], vibration [m/s²], tracking_lag [s]:
    the simulator-only disturbances of :mod:`upright_cli.disturbances`.
    """

    arrangement: str = "bottle"
    robot: str | None = None  # a robot file or shipped robot's name; None: the default (docs/design.md §Robot files)
    mode: str | None = None
    goal: tuple[float, float, float] = (2.0, 0.0, -0.25)
    duration: float = 10.0
    solver: str | None = None
    config_path: str | None = None
    scenario: str | None = None
    out: str = "runs"
    name: str | None = None
    seed: int = 0
    mu_noise: float = 0.0
    gui: bool = False
    latency: str | float = "none"
    physics_dt: float = 0.001
    control_period: float = 0.01
    log_file: str | None = None  # exact log path (campaigns); default: a new name in ``out``
    mu_scale: float = 1.0
    mass_error: float = 0.0
    com_error: float = 0.0
    pose_error: float = 0.0
    vibration: float = 0.0
    tracking_lag: float | None = None

    def disturbances(self):
        """The run's :class:`~upright_cli.disturbances.Disturbances`."""
        return Disturbances(**{name: getattr(self, name) for name in NOMINAL})


#: Bounds of a run's options (docs/design.md §Input files).
MAX_DURATION = 3600.0  # [s]
MAX_GOAL = 20.0  # |goal offset component| [m]
MAX_SEED = 2**32 - 1
#: A run name is one file-name component: it can never point outside the output directory.
NAME_PATTERN = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.,+=-]{0,99}$")
LATENCIES = ("none", "measured")
MAX_LATENCY = 1.0  # a fixed delay [s]


def _number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def option_problems(opt: SimOptions) -> list[tuple[str, str]]:
    """(option, problem) for every option of ``opt`` that is out of its type or bounds (empty if
    none). Checks values only; the files they name are read when the run is set up."""
    from .mpc.config import SOLVERS

    bad: list[tuple[str, str]] = []

    def need(ok: bool, name: str, problem: str):
        if not ok:
            bad.append((name, f"{problem} (got {short_repr(getattr(opt, name))})"))

    need(isinstance(opt.arrangement, str) and opt.arrangement.strip() != "", "arrangement", "must be a file or a shipped name")
    need(opt.robot is None or (isinstance(opt.robot, str) and opt.robot.strip() != ""), "robot",
         "must be a robot file or a shipped robot's name")
    need(opt.mode is None or opt.mode in MODES, "mode", f"must be one of {', '.join(MODES)}")
    goal_ok = isinstance(opt.goal, (tuple, list)) and len(opt.goal) == 3 and all(_number(g) for g in opt.goal)
    need(goal_ok and all(abs(g) <= MAX_GOAL for g in opt.goal), "goal", f"must be 3 finite numbers within ±{MAX_GOAL:g} m")
    need(_number(opt.duration) and 0 < opt.duration <= MAX_DURATION, "duration", f"must be in (0, {MAX_DURATION:g}] s")
    need(opt.solver is None or opt.solver in SOLVERS, "solver", f"must be one of {', '.join(SOLVERS)}")
    for name in ("config_path", "scenario", "log_file"):
        need(getattr(opt, name) is None or (isinstance(getattr(opt, name), str) and getattr(opt, name) != ""), name,
             "must be a path")
    need(isinstance(opt.out, str) and opt.out != "", "out", "must be a directory path")
    need(opt.name is None or (isinstance(opt.name, str) and NAME_PATTERN.match(opt.name) is not None), "name",
         "must be a plain file name: letters, digits and _ . , + = - (at most 100), no path separators")
    need(isinstance(opt.seed, int) and not isinstance(opt.seed, bool) and 0 <= opt.seed <= MAX_SEED, "seed",
         f"must be a whole number in [0, {MAX_SEED}]")
    need(_number(opt.mu_noise) and 0 <= opt.mu_noise <= 1, "mu_noise", "must be a number in [0, 1]")
    need(isinstance(opt.gui, bool), "gui", "must be true or false")
    need(opt.latency in LATENCIES or (_number(opt.latency) and 0 <= opt.latency <= MAX_LATENCY), "latency",
         f"must be one of {', '.join(LATENCIES)} or a delay in [0, {MAX_LATENCY:g}] s")
    need(_number(opt.mu_scale) and 0.01 <= opt.mu_scale <= 10, "mu_scale", "must be a number in [0.01, 10]")
    need(_number(opt.mass_error) and 0 <= opt.mass_error <= 0.9, "mass_error", "must be a number in [0, 0.9]")
    need(_number(opt.com_error) and 0 <= opt.com_error <= 0.1, "com_error", "must be in [0, 0.1] m")
    need(_number(opt.pose_error) and 0 <= opt.pose_error <= 0.1, "pose_error", "must be in [0, 0.1] m")
    need(_number(opt.vibration) and 0 <= opt.vibration <= 50, "vibration", "must be in [0, 50] m/s²")
    need(opt.tracking_lag is None or (_number(opt.tracking_lag) and 0 <= opt.tracking_lag <= 1), "tracking_lag",
         "must be null or in [0, 1] s")
    need(_number(opt.physics_dt) and 1e-4 <= opt.physics_dt <= 0.01, "physics_dt", "must be in [0.0001, 0.01] s")
    period_ok = _number(opt.control_period) and 0.001 <= opt.control_period <= 0.1
    if period_ok and _number(opt.physics_dt) and opt.physics_dt > 0:
        ratio = opt.control_period / opt.physics_dt
        period_ok = round(ratio) >= 1 and abs(ratio - round(ratio)) < 1e-6
    need(period_ok, "control_period", "must be in [0.001, 0.1] s and a whole number of physics_dt")
    return bad


def check_options(opt: SimOptions, source: str = "") -> None:
    """Raise :class:`UprightError` naming the first bad option of ``opt`` (prefixed with
    ``source``, e.g. a campaign file and run)."""
    bad = option_problems(opt)
    if bad:
        name, problem = bad[0]
        raise UprightError(f"{source}option '{name}': {problem}")


@dataclass
class SimSummary:
    """What a run measured; ``as_dict`` is the ``--json`` output."""

    log: str
    max_error_m: dict[str, float]
    dropped: list[str]
    goal_distance_m: float
    compute_ms: dict[str, float]  # updates in the first COMPUTE_WINDOW_S of the run (the paper's Fig. 5)
    sim_s: float
    wall_s: float
    updates: int = 0
    failed_updates: int = 0
    interrupted: bool = False
    warnings: list[str] = field(default_factory=list)
    scenario: dict | None = None  # clearances and projectile metrics (see ScenarioTracker)
    compute_ms_all: dict[str, float] | None = None  # every update of the run
    disturbances: dict | None = None  # settings, the drawn true bodies, the measured vibration

    def as_dict(self) -> dict:
        return asdict(self)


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


class World:
    """The PyBullet scene: ground, robot, objects. Poses are read back in world coordinates."""

    def __init__(self, arr: Arrangement, urdf: Path, q0: np.ndarray, joint_names, gui: bool = False,
                 physics_dt: float = 0.001, mu: dict[str, float] | None = None, errors=None):
        """errors: the objects' true bodies (:class:`~upright_cli.disturbances.BodyErrors`);
        None: exactly the arrangement's."""
        import pybullet_data

        from ._quiet import import_pybullet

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
        r_ew_w, C_we = self.tray_pose()
        self.bodies: dict[str, int] = {}
        self.markers: dict[str, int] = {}
        self.balls: dict[str, int] = {}
        self._com_o: dict[str, np.ndarray] = {}
        self._C_io: dict[str, np.ndarray] = {}
        mu = mu or {}
        from scipy.spatial.transform import Rotation

        for b in arr.bodies:
            col, vis = self._shapes(b)
            f = errors.mass_factor.get(b.name, 1.0) if errors is not None else 1.0  # true mass and inertia: f × nominal
            # principal axes of the inertia about the CoM, in the object frame
            I_o = f * (b.C_eo.T @ b.inertia_e @ b.C_eo)
            lam, R = np.linalg.eigh(I_o)
            if np.linalg.det(R) < 0:
                R[:, 0] *= -1
            c_o = b.C_eo.T @ (b.com_e - b.r_oe_e)
            r_oe_e = b.r_oe_e
            if errors is not None:
                c_o = c_o + errors.com_offset_o.get(b.name, np.zeros(3))
                shift = errors.pose_offset_e.get(b.name, np.zeros(2))
                r_oe_e = r_oe_e + np.array([shift[0], shift[1], 0.0])
            r_w = r_ew_w + C_we @ r_oe_e
            C_wo = C_we @ b.C_eo
            body = p.createMultiBody(
                baseMass=f * b.mass, baseCollisionShapeIndex=col, baseVisualShapeIndex=vis,
                basePosition=r_w.tolist(), baseOrientation=Rotation.from_matrix(C_wo).as_quat().tolist(),
                baseInertialFramePosition=c_o.tolist(), baseInertialFrameOrientation=Rotation.from_matrix(R).as_quat().tolist(),
                **pc)
            p.changeDynamics(body, -1, localInertiaDiagonal=lam.tolist(), lateralFriction=mu.get(b.name, 1.0),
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
        vis = p.createVisualShape(p.GEOM_SPHERE, radius=radius, rgbaColor=[0.9, 0.2, 0.2, 0.5], **pc)
        pos = FAR_MARKER if position is None else position
        self.markers[name] = p.createMultiBody(baseMass=0, baseVisualShapeIndex=vis, basePosition=list(pos), **pc)

    def move_marker(self, name: str, position) -> None:
        pos = FAR_MARKER if position is None else position
        self.p.resetBasePositionAndOrientation(self.markers[name], list(pos), [0, 0, 0, 1], **self.pc)

    def launch_ball(self, name: str, radius: float, mass: float, r0, v0) -> None:
        """A real ball at r0 (3,) [m] with velocity v0 (3,) [m/s]: it can hit the tray and objects."""
        p, pc = self.p, self.pc
        col = p.createCollisionShape(p.GEOM_SPHERE, radius=radius, **pc)
        vis = p.createVisualShape(p.GEOM_SPHERE, radius=radius, rgbaColor=[0.95, 0.85, 0.2, 1.0], **pc)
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
        colour = [0.85, 0.35, 0.55, 1.0] if isinstance(prim, Cylinder) else [0.75, 0.6, 0.35, 1.0]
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
        s = self.p.getLinkState(self.robot, self.tray_link, computeForwardKinematics=True, **self.pc)
        return np.array(s[4]), np.array(self.p.getMatrixFromQuaternion(s[5], **self.pc)).reshape(3, 3)

    def tray_velocity(self) -> np.ndarray:
        """Linear velocity (3,) [m/s] of the tray link in the world."""
        s = self.p.getLinkState(self.robot, self.tray_link, computeLinkVelocity=True, computeForwardKinematics=True,
                                **self.pc)
        return np.array(s[6])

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
        from scipy.spatial.transform import Rotation

        out = {}
        for n, b in self.bodies.items():
            r_c, q_i = self.p.getBasePositionAndOrientation(b, **self.pc)
            C_wo = Rotation.from_quat(q_i).as_matrix() @ self._C_io[n].T
            out[n] = (np.array(r_c) - C_wo @ self._com_o[n], Rotation.from_matrix(C_wo).as_quat())
        return out

    def close(self) -> None:
        try:
            self.p.disconnect(**self.pc)
        except Exception:  # already gone (GUI closed by the user)
            pass


def object_errors(r_ew_w, C_we, coms: dict, r0_e: dict) -> tuple[dict[str, float], dict[str, np.ndarray]]:
    """Per object: ‖r(t) - r(0)‖ [m] and r(t) = C_weᵀ (r_ow_w - r_ew_w) (3,)."""
    err, rel = {}, {}
    for n, r in coms.items():
        rel[n] = C_we.T @ (r - r_ew_w)
        err[n] = float(np.linalg.norm(rel[n] - r0_e[n]))
    return err, rel


def is_dropped(r_oe_e: np.ndarray) -> bool:
    """Off the tray: CoM below the tray surface or outside its footprint (tray frame)."""
    return bool(r_oe_e[2] < 0.0 or abs(r_oe_e[0]) > HALF_TRAY or abs(r_oe_e[1]) > HALF_TRAY)


def goal_text(goal) -> str:
    """A goal offset as it appears in run names: ``2_0_-0.25``."""
    return "_".join(f"{g:g}" for g in goal)


def log_path(out: str | Path, name: str) -> Path:
    """A new file name in the existing directory ``out`` that no other run uses:
    NAME-YYYYmmddTHHMMSS-XXXX.mcap."""
    out = Path(out)  # made when the run was set up
    stamp = _dt.datetime.now().strftime("%Y%m%dT%H%M%S")
    while True:
        path = out / f"{name}-{stamp}-{secrets.token_hex(2)}.mcap"
        if not path.exists():
            return path


def _check_display() -> None:
    """PyBullet's GUI needs an X display on Linux; without one it prints a page of errors."""
    import sys

    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise UprightError("--gui needs a display and none is set (DISPLAY is empty); run without --gui "
                           "and watch the log with `upright replay`")


class _Interrupt(BaseException):
    """SIGTERM, raised like KeyboardInterrupt so no ``except Exception`` on the way swallows it."""


class Simulation:
    """One run, set up (inputs validated, controller built, world loaded) and ready to :meth:`run`."""

    def __init__(self, opt: SimOptions):
        from .mpc import MPC, load_config
        from .planning import goal_from_offset, home_state, shared_robot

        check_options(opt)
        if opt.gui:
            _check_display()
        out_dir = Path(opt.log_file).parent if opt.log_file else Path(opt.out)
        check_output_dir(out_dir, create=False)  # made once every input is valid
        self.opt = opt
        self.arr_path = resolve_arrangement(opt.arrangement)
        self.arr = arr = load_arrangement(self.arr_path)
        self.cfg = cfg = load_config(opt.config_path, mode=opt.mode, solver=opt.solver)
        self.scenario = None
        self.obstacles = ()
        robot = shared_robot(opt.robot)
        self.robot = robot
        if opt.vibration > 0 and not robot.planar:
            raise UprightError(f"option 'vibration': it shakes the mobile base, and robot '{robot.name}' has a fixed base "
                               "(use a robot with a planar base, or no vibration)")
        self.rng = np.random.default_rng(opt.seed)
        self.throws = ()
        self.q_home = robot.home.copy()
        if opt.scenario:
            from .scenario import load_scenario

            self.scenario = load_scenario(opt.scenario)
            self.q_home = self.scenario.start(robot)  # its own start (e.g. the authors' throws)
            self.obstacles = self.scenario.controller_obstacles(cfg.projectile.constraint)
            self.throws = self.scenario.throws(goal_from_offset(robot, (0.0, 0.0, 0.0), self.q_home), self.rng)
        self.r_d = goal_from_offset(robot, opt.goal, self.q_home)
        self.mpc = MPC(robot, arr, cfg, self.r_d, self.obstacles)
        self.mpc.warm_up(home_state(robot, self.q_home))
        self.disturbances = opt.disturbances()
        mu, self.warnings = friction_assignment(arr, opt.mu_scale)
        if self.mpc.solver_name == "osqp" and self.mpc.bc.mode not in ("none",):
            self.warnings.append("solver osqp (first-order) rarely reaches the accuracy the balancing QP needs: expect "
                                 "most updates to fail after its iteration limit; piqp or clarabel solve it")
        if opt.mu_noise > 0:
            mu = {n: float(m * max(0.05, 1 + opt.mu_noise * self.rng.standard_normal())) for n, m in mu.items()}
        self.mu = mu
        # every input is valid now: make the output directory, so a failure to is reported before the run
        check_output_dir(out_dir)
        # the objects' true bodies: the controller keeps the file's (its MPC is built above)
        self.body_errors = draw_body_errors(self.disturbances, [b.name for b in arr.bodies],
                                            {b.name: b.parent for b in arr.bodies}, opt.seed)
        self.world = World(arr, robot.urdf_path, self.q_home, robot.joint_names, opt.gui, opt.physics_dt, mu,
                           self.body_errors)
        if self.scenario is not None:
            for o in self.scenario.static + self.scenario.sudden:
                self.world.add_marker(o.name, o.radius, o.position(0.0))

    def run(self, on_progress=None) -> SimSummary:
        """Simulate, logging as it goes; ``on_progress(sim_time)`` after every control step.
        Ctrl-C or SIGTERM end the run early with a complete, readable log."""
        try:
            return _run(self, on_progress)
        except OSError as exc:  # the disk filled up or went away under the log, mostly
            log = getattr(self, "log_file", None)
            if exc.filename is not None and (log is None or str(exc.filename) != str(log)):
                raise UprightError(f"{exc.filename}: {exc.strerror or exc}") from None
            raise UprightError(f"cannot write the run's log '{log or self.opt.out}': {exc.strerror or exc}") from None
        finally:
            self.world.close()  # idempotent; the run closes it too


def run_simulation(opt: SimOptions, on_progress=None) -> SimSummary:
    """Set up and run one closed-loop simulation (see :class:`Simulation`)."""
    return Simulation(opt).run(on_progress)


def _obstacle_meta(sim: "Simulation") -> list[dict]:
    out = []
    if sim.scenario is None:
        return out
    for o in sim.scenario.static:
        out.append({"name": o.name, "kind": "static", "position": o.r_ow_w.tolist(), "radius": o.radius})
    for o in sim.scenario.sudden:
        out.append({"name": o.name, "kind": "sudden", "radius": o.radius, "at": o.at, "moves_to": o.moves_to.tolist(),
                    "position": None if o.position_before is None else o.position_before.tolist()})
    for th in sim.throws:
        out.append({"name": th.spec.name, "kind": "projectile", "radius": th.spec.radius, "launch_time": th.spec.launch_time,
                    "r0": th.r0_w.tolist(), "v0": th.v0_w.tolist()})
    return out


class ScenarioTracker:
    """Runs a scenario's events inside a simulation and measures how close things came.

    - Sudden obstacles jump at their time; static and sudden ones are markers (no contact).
    - Each throw becomes a real ball at its launch time. Every control step its position is
      measured with Gaussian noise; once a measurement is above ``visible_above`` the ball is
      tracked by a :class:`~upright_cli.estimation.BallEstimator`, whose estimate is handed to
      the MPC's :class:`~upright_cli.obstacles.Projectile` of the same name.
    - Clearance: the distance between the ball and the tray's collision sphere (the "objects"
      sphere, r 0.25 at 0.07 above the tray), every physics step, and the distance of every
      robot sphere to every static or sudden obstacle, every control step. "Initial" values are
      those of the robot standing still at home: the ballistic launch path against the tray
      sphere's initial position.
    """

    def __init__(self, sim: "Simulation"):
        from .estimation import BallEstimator
        from .obstacles import Projectile, ballistic

        self.sim, self.world, self.robot = sim, sim.world, sim.robot
        self.scenario = sim.scenario
        self.throws = {th.spec.name: th for th in sim.throws}
        self.launched: set[str] = set()
        pc = sim.cfg.projectile
        self.estimators = {n: BallEstimator(sigma=pc.measurement_std or max(th.spec.measurement_noise, 1e-4),
                                            q=pc.process_noise, gravity_above=pc.gravity_above, nis_gate=pc.nis_gate,
                                            process_model=pc.process_model, measure_velocity=pc.measure_velocity)
                           for n, th in self.throws.items()}
        self.first_seen: dict[str, float] = {}
        self.forgotten: set[str] = set()  # balls that fell below FORGET_BELOW: never avoided again
        self.projectiles = {o.name: o for o in sim.mpc.obstacles if isinstance(o, Projectile)}
        idx = [i for i, sp in enumerate(self.robot.spheres) if sp.name == "objects"][0]
        self.tray_sphere = self.robot.spheres[idx]
        self.radii = np.array([sp.radius for sp in self.robot.spheres])
        self.min_ball = {n: math.inf for n in self.throws}
        self.hit = {n: False for n in self.throws}  # the ball touched the tray or an object
        self.hit_robot = {n: False for n in self.throws}  # ... or another part of the robot
        self.min_obstacle = {o.name: math.inf for o in (self.scenario.static + self.scenario.sudden)} if self.scenario else {}
        # the robot standing still: the tray sphere's centre at home, the ballistic path against it
        r_e0, C_e0 = self.world.tray_pose()
        c0 = r_e0 + C_e0 @ np.asarray(self.tray_sphere.offset, float)
        self.initial = {}
        tau = np.arange(0.0, 4.0, 1e-4)
        for n, th in self.throws.items():
            d = np.linalg.norm(ballistic(th.r0_w, th.v0_w, tau) - c0, axis=1) - th.spec.radius - self.tray_sphere.radius
            hit = np.nonzero(d < 0)[0]
            self.initial[n] = {"penetration_m": float(max(0.0, -d.min())),
                               "collision_after_launch_s": float(tau[hit[0]]) if len(hit) else None}
        self.rng = np.random.default_rng(sim.opt.seed + 7919)  # measurement noise, apart from launch noise

    def physics_step(self, t: float, r_ew_w: np.ndarray, C_we: np.ndarray) -> None:
        """After the physics step that ends at time t, with the tray at (r_ew_w, C_we) then:
        launches, jumps, ball clearance."""
        for o in (self.scenario.sudden if self.scenario else ()):
            if abs(t - o.at) < 0.5 * self.sim.opt.physics_dt:
                self.world.move_marker(o.name, o.position(t))
        for n, th in self.throws.items():
            if n not in self.launched and t >= th.spec.launch_time - 1e-12:
                self.world.launch_ball(n, th.spec.radius, th.spec.mass, th.r0_w, th.v0_w)
                self.launched.add(n)
            if n in self.launched:
                centre = r_ew_w + C_we @ np.asarray(self.tray_sphere.offset, float)
                d = np.linalg.norm(self.world.ball_position(n) - centre) - th.spec.radius \
                    - self.tray_sphere.radius
                self.min_ball[n] = min(self.min_ball[n], float(d))
                tray, robot = self.world.ball_touches(n)
                self.hit[n] |= tray
                self.hit_robot[n] |= robot

    def control_step(self, t: float, q: np.ndarray, log) -> None:
        """Before the MPC update at time t: measure and estimate balls; clearance to markers; log."""
        from .log import frame_transform

        for n, th in self.throws.items():
            if n not in self.launched:
                continue
            r_true = self.world.ball_position(n)
            z = r_true + th.spec.measurement_noise * self.rng.standard_normal(3)
            est = self.estimators[n]
            if est.initialised or z[2] > th.spec.visible_above:
                if not est.initialised:
                    self.first_seen[n] = t
                est.update(t, z)
                if est.r[2] < FORGET_BELOW and est.v[2] < 0:  # the authors' switch-off, for good
                    self.forgotten.add(n)
                self.projectiles[n].estimate = None if n in self.forgotten else (t, est.r, est.v)
            log.write("/obstacles/pose", t, frame_transform(t, "world", n, r_true, [0, 0, 0, 1]))
            log.write("/ball/estimate", t, {"t": t, "name": n, "tracking": est.initialised, "measured": z,
                                            "r": est.r if est.initialised else None, "v": est.v if est.initialised else None})
        if self.min_obstacle:
            r_s, _ = self.robot.sphere_positions(q[None], jacobians=False)
            for o in self.scenario.static + self.scenario.sudden:
                p = o.position(t)
                if p is None:
                    continue
                d = np.linalg.norm(r_s[0] - p, axis=1) - self.radii - o.radius
                self.min_obstacle[o.name] = min(self.min_obstacle[o.name], float(d.min()))
                log.write("/obstacles/pose", t, frame_transform(t, "world", o.name, p, [0, 0, 0, 1]))

    def summary(self) -> dict:
        out = {"projectiles": {}, "obstacle_clearance_m": {n: (None if math.isinf(d) else d)
                                                           for n, d in self.min_obstacle.items()}}
        for n, th in self.throws.items():
            init = self.initial[n]
            seen = self.first_seen.get(n)
            hit_t = init["collision_after_launch_s"]
            out["projectiles"][n] = {
                "collision_after_launch_s": hit_t,
                "first_seen_s": seen,
                "reaction_time_s": None if (hit_t is None or seen is None) else th.spec.launch_time + hit_t - seen,
                "penetration_initial_m": init["penetration_m"],
                "penetration_actual_m": max(0.0, -self.min_ball[n]) if not math.isinf(self.min_ball[n]) else 0.0,
                "clearance_min_m": None if math.isinf(self.min_ball[n]) else self.min_ball[n],
                "hit_tray_or_objects": self.hit[n],
                "hit_rest_of_robot": self.hit_robot[n],
            }
        return out


def _run(sim: Simulation, on_progress) -> SimSummary:
    """The run with its signal handling: SIGTERM ends it like Ctrl-C, and whatever happens the
    caller gets its own SIGTERM and SIGINT handlers back."""

    def on_term(signum, frame):
        raise _Interrupt()

    def on_int(signum, frame):  # the first Ctrl-C stops the run; more must not cut its log short
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        raise KeyboardInterrupt

    saved = {}
    try:
        if os.name == "posix":
            saved[signal.SIGTERM] = signal.signal(signal.SIGTERM, on_term)
        if signal.getsignal(signal.SIGINT) is signal.default_int_handler:  # leave others' handlers be
            saved[signal.SIGINT] = signal.signal(signal.SIGINT, on_int)
    except ValueError:  # not the main thread: signals are not ours to handle
        pass

    def quiet():  # once interrupted, more signals must not cut the log short (a campaign worker
        for sig in saved:  # can get SIGTERM twice: from the campaign and as its parent dies)
            signal.signal(sig, signal.SIG_IGN)

    try:
        return _run_logged(sim, on_progress, quiet)
    finally:
        for sig, handler in saved.items():
            signal.signal(sig, handler)


def _run_logged(sim: Simulation, on_progress, on_interrupted) -> SimSummary:
    from .log import RunLogWriter, frame_transform
    from .scene import FoxgloveScene

    opt, arr, cfg, mpc, world, r_d, mu = sim.opt, sim.arr, sim.cfg, sim.mpc, sim.world, sim.r_d, sim.mu
    warnings, arr_path = sim.warnings, sim.arr_path
    if opt.log_file:  # its folder was made when the run was set up
        path = Path(opt.log_file)
    else:
        from .robot_file import DEFAULT_ROBOT

        robot = "" if sim.robot.name == DEFAULT_ROBOT else f"{sim.robot.name}-"  # the default's names as before
        path = log_path(opt.out, opt.name or f"{robot}{arr.name}-{cfg.mode}-g{goal_text(opt.goal)}")
    resolved = {"options": asdict(opt), "arrangement_file": str(arr_path), "arrangement": arr.name, "mode": cfg.mode,
                "robot": sim.robot.name, "robot_file": sim.robot.description.source, "joint_names": list(sim.robot.joint_names),
                "goal_offset": list(opt.goal), "goal_w": r_d.tolist(), "solver": mpc.solver_name,
                "controller": cfg.model_dump(), "seed": opt.seed, "friction_sim": mu, "version": __version__,
                "balancing_formulation": "cone" if mpc.cone else "forces",
                "scenario": sim.scenario.source if sim.scenario else None,
                "obstacles": _obstacle_meta(sim),
                "disturbances": sim.disturbances.as_dict() | {"drawn": sim.body_errors.as_dict()}}
    steps_per_update = int(round(opt.control_period / opt.physics_dt))
    n_steps = int(round(opt.duration / opt.physics_dt))
    h = opt.physics_dt

    t_wall0 = time.perf_counter()
    tracker = ScenarioTracker(sim)
    compute, failures = [], 0
    max_err = {b.name: 0.0 for b in arr.bodies}
    dropped: dict[str, float] = {}
    interrupted = False
    t = 0.0
    v_tray, base_speed = [], []  # every physics step: the tray's velocity, the base's commanded speed
    sim.log_file = path
    with RunLogWriter(path) as log:
        log.metadata("config", resolved)
        log.attach("arrangement.yaml", "application/yaml", arr.text.encode())
        log.attach("robot.yaml", "application/yaml", sim.robot.description.text.encode())
        scene = FoxgloveScene(sim.robot, arr.bodies, resolved["obstacles"], r_d)
        scene.start(log)  # robot description, fixed-joint transforms and scene entities, at t = 0
        try:
            r_ew_w, C_we = world.tray_pose()
            r0_e = {n: C_we.T @ (r - r_ew_w) for n, r in world.com_positions().items()}
            q_cmd, _ = world.joint_state()
            v_cmd = np.zeros(sim.robot.nq)
            a_cmd = np.zeros(sim.robot.nq)
            plan, pending, next_update = None, [], 0  # pending: (plan, time it takes effect), in order
            lag = TrackingLag(opt.tracking_lag, h, q_cmd) if opt.tracking_lag is not None else None
            vib = BaseVibration(opt.vibration, opt.seed, h) if opt.vibration > 0 else None
            err = {n: 0.0 for n in r0_e}  # object errors of the latest physics step
            tracker.physics_step(0.0, r_ew_w, C_we)  # launches at t = 0
            for step in range(n_steps + 1):
                t = step * h
                if step == next_update and step < n_steps:
                    q, v = world.joint_state()
                    tracker.control_step(t, q, log)
                    x_hat = np.r_[q, v, a_cmd]
                    w0 = time.perf_counter()
                    res = mpc.update(t, x_hat)
                    wall = time.perf_counter() - w0
                    compute.append((t, wall))
                    failures += not res.success
                    delay = wall if opt.latency == "measured" else 0.0 if opt.latency == "none" else opt.latency
                    apply_at = t + delay
                    if res.success:
                        pending.append((mpc.plan_, apply_at))
                    wait = steps_per_update
                    if opt.latency == "measured":  # the next update starts when this one is done
                        wait = steps_per_update * max(1, math.ceil(wall / opt.control_period - 1e-9))
                    next_update = step + wait
                    scene.control_step(log, t, q)
                    _log_control_step(log, frame_transform, t, q, v, a_cmd, world, r_ew_w, C_we, res, wall,
                                      apply_at, err, dropped)
                while pending and t >= pending[0][1] - 1e-12:
                    plan = pending.pop(0)[0]
                if step == n_steps:
                    if on_progress:
                        on_progress(t)  # the bar ends at 100 %
                    break
                u = plan.command(t)[0] if plan is not None else np.zeros(sim.robot.nq)
                q_cmd = q_cmd + h * v_cmd + h * h / 2 * a_cmd + h**3 / 6 * u
                v_cmd = v_cmd + h * a_cmd + h * h / 2 * u
                a_cmd = a_cmd + h * u
                v_ref, q_ref = lag.step(step, v_cmd) if lag is not None else (v_cmd, q_cmd)
                base_speed.append(float(np.hypot(v_cmd[0], v_cmd[1])) if sim.robot.planar else 0.0)
                if vib is not None:  # a physical disturbance of the base, not a command
                    dv = vib.velocity(t, base_speed[-1])
                    v_ref, q_ref = v_ref.copy(), q_ref.copy()
                    v_ref[:2] += dv
                    # the base's x, y servo tracks velocity alone while it shakes: its stiff position
                    # term would turn the disturbance into a resonance (3x the level at the EE)
                    q_ref[:2] = world.joint_state()[0][:2] + h * v_ref[:2]
                world.command(v_ref, q_ref)
                if step % steps_per_update == 0:
                    log.write("/robot/command", t, {"t": t, "v": v_cmd, "a": a_cmd, "u": u})
                world.step()
                v_tray.append(world.tray_velocity())
                if vib is not None:
                    vib.observe(v_tray[-1], base_speed[-1])
                r_ew_w, C_we = world.tray_pose()
                tracker.physics_step(t + h, r_ew_w, C_we)
                err, rel = object_errors(r_ew_w, C_we, world.com_positions(), r0_e)
                for n, e in err.items():
                    max_err[n] = max(max_err[n], e)
                    if n not in dropped and is_dropped(rel[n]):
                        dropped[n] = t + h
                if on_progress and step % steps_per_update == 0:
                    on_progress(t)
        except (KeyboardInterrupt, _Interrupt):
            interrupted = True
            on_interrupted()
        r_ew_w, C_we = world.tray_pose()
        world.close()
        summary = SimSummary(
            log=str(path), max_error_m={n: float(e) for n, e in max_err.items()}, dropped=sorted(dropped),
            goal_distance_m=float(np.linalg.norm(r_ew_w - r_d)),
            compute_ms=_compute_stats([w for tu, w in compute if tu < COMPUTE_WINDOW_S]),
            compute_ms_all=_compute_stats([w for _, w in compute]),
            sim_s=float(t), wall_s=float(time.perf_counter() - t_wall0), updates=len(compute), failed_updates=failures,
            interrupted=interrupted, warnings=list(warnings))
        if failures:
            summary.warnings.append(f"{failures} of {len(compute)} policy updates failed (previous plan kept; "
                                    "the statuses are in /mpc/stats)")
        summary.scenario = tracker.summary() if sim.scenario is not None else None
        summary.disturbances = resolved["disturbances"] | {"measured": measured_vibration(v_tray, base_speed, h)}
        log.write("/run/summary", t, summary.as_dict() | {"dropped_at": dropped})
    return summary


def _log_control_step(log, frame_transform, t, q, v, a_cmd, world, r_ew_w, C_we, res, wall, apply_at, err, dropped):
    """Log the state at a control step; ``err`` are the object errors the loop has just
    computed for this very state."""
    from scipy.spatial.transform import Rotation

    log.write("/robot/state", t, {"t": t, "q": q, "v": v, "a": a_cmd})
    log.write("/ee/pose", t, frame_transform(t, "world", "tray_measured", r_ew_w, Rotation.from_matrix(C_we).as_quat()))
    for n, (r, quat) in world.object_poses().items():
        log.write("/objects/pose", t, frame_transform(t, "world", n, r, quat))
    log.write("/objects/error", t, {"t": t, "error_m": err, "dropped": sorted(dropped)})
    log.write("/mpc/stats", t, {"t": t, "success": res.success, "status": res.status, "qp_iterations": res.qp_iterations,
                                "cost": res.cost, "slack_max": res.slack_max, "violation_max": res.violation_max,
                                "linearise_ms": res.t_linearise * 1e3, "assemble_ms": res.t_assemble * 1e3,
                                "solve_ms": res.t_solve * 1e3, "total_ms": wall * 1e3, "applied_at": apply_at})
    log.flush()
