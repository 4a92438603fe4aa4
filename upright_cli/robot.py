"""The mobile manipulator: combined URDF, limits, EE kinematics and their derivatives.

A velocity-controlled 9-DOF robot as the paper's authors built it (their robot description;
``docs/design.md`` §Robot): an omnidirectional base with world-aligned joints ``base_x``,
``base_y`` (prismatic) and ``base_yaw`` (revolute about z), chained in that order from the
``world`` link at ground level, carrying a UR10 arm (example-robot-data's
``ur10_robot.urdf``) whose flange ``tool0`` holds a gripper that holds the tray. The tray
link ``tray`` is frame e: its origin is the centre of the tray's top surface, z normal to it.

Configuration and velocity are both 9-vectors (nq = nv = 9, every joint 1-DOF)::

    q = [x, y, yaw, shoulder_pan, shoulder_lift, elbow, wrist_1, wrist_2, wrist_3]

Mounting chain (all fixed joints; xyz [m], rpy [rad], each in its parent's frame):

    base_link_mobile (the Ridgeback's top_link, at the base origin)
      -> arch_link       xyz (0, 0, 0.278)            rpy (0, 0, π/2)
      -> base_link (UR10) xyz (0.01, -0.27, 0.375)    rpy (0, 0, π)
         ... UR10 joints ... tool0
      -> gripper          xyz 0                       rpy (0, 0, 15°)
      -> tray             xyz (0.0367, -0.0004, 0.3086) rpy (0, -π/2, π)

so the arm's base sits at (0.27, 0.01, 0.653), yaw -π/2, in the base frame and the arm reaches
forward (+x of the base). At ``HOME`` the tray's top centre is 1.508 m ahead of, 0.174 m left
of and 0.729 m above the base origin, level within 0.06°. The tray body is the
``TRAY_SIDE_LENGTHS`` box of :mod:`upright_cli.arrangement`, below the plane z = 0 of e.

Kinematic quantities follow pinocchio's LOCAL convention: twists and accelerations of frame
e are expressed in e, and rotation derivatives are right (body) perturbations,
``C_we(q + dq) ≈ C_we Exp(dtheta_dq dq)`` (as in :mod:`upright_cli.balancing`). Every
batched function takes a leading axis of N nodes.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import os
import sys
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from .arrangement import TRAY_SIDE_LENGTHS
from .vocabulary import skew
from .errors import UprightError

#: Joint names in q order (the arm joints keep the UR10 URDF's names).
JOINT_NAMES: tuple[str, ...] = (
    "base_x", "base_y", "base_yaw",
    "shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
    "wrist_1_joint", "wrist_2_joint", "wrist_3_joint",
)
ARM_JOINT_NAMES = JOINT_NAMES[3:]
NQ = len(JOINT_NAMES)

#: Home configuration: base (x [m], y [m], yaw [rad]) then the six arm joints [rad].
HOME = np.array([-1.0, 1.0, 0.0, np.pi / 2, -np.pi / 4, np.pi / 2, -np.pi / 4, np.pi / 2, 0.417 * np.pi])

#: Fixed mounting joints (the authors' robot description): xyz [m], rpy [rad] in the parent frame.
ARCH_XYZ, ARCH_RPY = (0.0, 0.0, 0.278), (0.0, 0.0, np.pi / 2)  # arch_link on the base's top link
ARM_MOUNT_XYZ, ARM_MOUNT_RPY = (0.01, -0.27, 0.375), (0.0, 0.0, np.pi)  # UR10 base_link on arch_link
GRIPPER_RPY = (0.0, 0.0, np.deg2rad(15.0))  # gripper on tool0 (its mounting is turned 15° about z)
TRAY_XYZ, TRAY_RPY = (0.0367, -0.0004, 0.3086), (0.0, -np.pi / 2, np.pi)  # tray top centre on the gripper
#: Bodies drawn and collided in simulation (box side lengths and centres [m], in their link's
#: frame): the Ridgeback chassis (0.01 m clear of the ground, up to the arch) and the arch
#: column under the arm's base.
BASE_BOX_SIZE, BASE_BOX_CENTRE = (0.96, 0.79, 0.268), (0.0, 0.0, 0.01 + 0.268 / 2)
ARCH_BOX_SIZE, ARCH_BOX_CENTRE = (0.3, 0.3, 0.375), (0.01, -0.27, 0.375 / 2)
#: Link names of the base chain and the EE.
WORLD_LINK, BASE_LINK, ARCH_LINK, GRIPPER_LINK, EE_LINK = "world", "base_link_mobile", "arch_link", "gripper", "tray"

#: Position limit of each base joint (x [m], y [m], yaw [rad]).
BASE_POSITION_LIMIT = 10.0
#: URDF limits: position, velocity per joint (q order).
_URDF_Q_LIM = np.r_[np.full(3, BASE_POSITION_LIMIT), np.full(6, 2 * np.pi)]
_URDF_V_LIM = np.array([1.1, 1.1, 2.0, 2.0, 2.0, 3.0, 3.0, 3.0, 3.0])
#: Inertial given to massless links, so that every link has a valid one [kg], [kg m²].
_TINY_MASS, _TINY_INERTIA = 1e-3, 1e-6

_UR10_REL = "robots/ur_description/urdf/ur10_robot.urdf"
_PKG_PREFIX = "package://example-robot-data/"


# ---- limits and collision spheres -----------------------------------------------------------

@dataclass(frozen=True)
class Limits:
    """Joint limits, each shape (9,) in q order (base x, y, yaw, six arm joints).

    q_min, q_max: position [m | rad]; v_max: velocity [m/s | rad/s] (symmetric, |v| ≤ v_max);
    a_max: acceleration [m/s² | rad/s²]; j_max: jerk [m/s³ | rad/s³].
    """

    q_min: np.ndarray
    q_max: np.ndarray
    v_max: np.ndarray
    a_max: np.ndarray
    j_max: np.ndarray

    @classmethod
    def default(cls) -> Limits:
        a = np.r_[2.5, 2.5, 1.0, np.full(6, 10.0)]
        j = np.r_[np.full(3, 20.0), np.full(6, 80.0)]
        return cls(-_URDF_Q_LIM.copy(), _URDF_Q_LIM.copy(), _URDF_V_LIM.copy(), a, j)


@dataclass(frozen=True)
class CollisionSphere:
    """A sphere fixed to a link, for obstacle avoidance.

    name: identifier (also the pinocchio frame ``sphere_<name>``); frame: URDF link it is fixed to
    offset: centre in that link's coordinates, shape (3,) [m]; radius [m]
    """

    name: str
    frame: str
    offset: tuple[float, float, float]
    radius: float


#: The authors' collision spheres, moved into example-robot-data's link frames. Their UR10
#: description (the newer ur_description) puts the forearm and wrist_1 frames' z on the joint
#: axes with axial origin in the plane through the shoulder-pan axis; ours (the older one) has
#: forearm_link at the elbow, z along the forearm and y on the axis, 0.049 m out from that plane
#: (0.220941 - 0.1719). So their forearm centres (-0.2, 0, 0.06) and (-0.4, 0, 0.06) — 0.2 and
#: 0.4 m from the elbow toward the wrist, 0.06 m out — are (0, 0.011, 0.2) and (0, 0.011, 0.4)
#: here, and their wrist_1 centre at z -0.05 (0.1139 m out) is y 0.065 in our wrist_1_link.
#: Their wrist_3_link origin is the flange (their tool0 adds no offset); ours is 0.0922 m short
#: of it, tool0 being at (0, 0.0922, 0) in wrist_3_link, so the wrist-3 centre is put there.
#: Shoulder, the tray and the base frames are the same points in both descriptions.
_FOREARM_AXIAL = 0.220941 - 0.1719  # forearm_link's origin from the shoulder-pan plane [m]
SPHERES: tuple[CollisionSphere, ...] = (
    CollisionSphere("objects", EE_LINK, (0.0, 0.0, 0.07), 0.25),
    CollisionSphere("shoulder", "shoulder_link", (0.0, 0.0, 0.0), 0.15),
    CollisionSphere("wrist1", "wrist_1_link", (0.0, 0.163941 - 0.05 - _FOREARM_AXIAL, 0.0), 0.15),
    CollisionSphere("wrist3", "wrist_3_link", (0.0, 0.0922, 0.0), 0.15),  # at the flange (tool0)
    CollisionSphere("forearm1", "forearm_link", (0.0, 0.06 - _FOREARM_AXIAL, 0.2), 0.15),
    CollisionSphere("forearm2", "forearm_link", (0.0, 0.06 - _FOREARM_AXIAL, 0.4), 0.15),
    CollisionSphere("base", BASE_LINK, (0.0, 0.0, 0.0), 0.5),
)

#: Pairs of the robot's own spheres that must stay apart: the balanced objects against the
#: links that can swing into them (the wrist spheres touch the objects' sphere at home by
#: design, the tray being mounted on the wrist, so they are left out).
SELF_COLLISION_PAIRS: tuple[tuple[str, str], ...] = (
    ("objects", "shoulder"), ("objects", "forearm1"), ("objects", "forearm2"), ("objects", "base"),
)


# ---- URDF generation ------------------------------------------------------------------------

def _find_ur10_urdf() -> Path:
    """Locate example-robot-data's ``ur10_robot.urdf`` in the installed distribution."""
    candidates: list[Path] = []
    try:
        dist = importlib.metadata.distribution("example-robot-data")
        for f in dist.files or ():
            if str(f).replace("\\", "/").endswith(_UR10_REL):
                candidates.append(Path(dist.locate_file(f)))
    except importlib.metadata.PackageNotFoundError:
        pass
    # cmeel layout next to pinocchio: <site-packages>/cmeel.prefix/share/example-robot-data
    for parent in Path(pin.__file__).resolve().parents:
        if parent.name == "cmeel.prefix":
            candidates.append(parent / "share" / "example-robot-data" / _UR10_REL)
            break
    for sp in sys.path:
        candidates.append(Path(sp) / "cmeel.prefix" / "share" / "example-robot-data" / _UR10_REL)
    for c in candidates:
        if c.is_file():
            return c.resolve()
    raise UprightError("cannot find the UR10 model 'ur_description/urdf/ur10_robot.urdf' of example-robot-data; "
                       "install it with 'pip install example-robot-data'")


def _fmt(v) -> str:
    """Space-separated floats at full precision (repr round-trips exactly)."""
    return " ".join(repr(float(x)) for x in np.ravel(v))


def _inertial(parent: ET.Element, mass: float = _TINY_MASS, inertia: float = _TINY_INERTIA) -> None:
    el = ET.SubElement(parent, "inertial")
    ET.SubElement(el, "mass", value=_fmt(mass))
    ET.SubElement(el, "origin", xyz="0 0 0", rpy="0 0 0")
    ET.SubElement(el, "inertia", ixx=_fmt(inertia), ixy="0", ixz="0", iyy=_fmt(inertia), iyz="0", izz=_fmt(inertia))


def _link(robot: ET.Element, name: str, box: tuple | None = None, box_xyz=(0.0, 0.0, 0.0)) -> ET.Element:
    """A link with a tiny inertial and, optionally, a box visual and collision."""
    link = ET.SubElement(robot, "link", name=name)
    if box is not None:
        for tag in ("visual", "collision"):
            el = ET.SubElement(link, tag)
            ET.SubElement(el, "origin", xyz=_fmt(box_xyz), rpy="0 0 0")
            ET.SubElement(ET.SubElement(el, "geometry"), "box", size=_fmt(box))
    _inertial(link)
    return link


def _joint(robot: ET.Element, name: str, kind: str, parent: str, child: str, xyz=(0, 0, 0), rpy=(0, 0, 0),
           axis=None, lower=None, upper=None, velocity=None, effort=1000.0) -> ET.Element:
    j = ET.SubElement(robot, "joint", name=name, type=kind)
    ET.SubElement(j, "parent", link=parent)
    ET.SubElement(j, "child", link=child)
    ET.SubElement(j, "origin", xyz=_fmt(xyz), rpy=_fmt(rpy))
    if axis is not None:
        ET.SubElement(j, "axis", xyz=_fmt(axis))
        ET.SubElement(j, "limit", lower=_fmt(lower), upper=_fmt(upper), velocity=_fmt(velocity), effort=_fmt(effort))
    return j


def _robot_tree(ur_path: Path) -> ET.Element:
    """The combined robot (base chain, arch, UR10, gripper, tray) as an element tree."""
    share = ur_path.parents[3]  # .../share/example-robot-data
    ur = ET.parse(ur_path).getroot()
    robot = ET.Element("robot", name="upright_mobile_ur10")
    _link(robot, WORLD_LINK)
    _link(robot, "base_x_link")
    _link(robot, "base_y_link")
    _link(robot, BASE_LINK, BASE_BOX_SIZE, BASE_BOX_CENTRE)
    _link(robot, ARCH_LINK, ARCH_BOX_SIZE, ARCH_BOX_CENTRE)
    _joint(robot, "base_x", "prismatic", WORLD_LINK, "base_x_link", axis=(1, 0, 0),
           lower=-_URDF_Q_LIM[0], upper=_URDF_Q_LIM[0], velocity=_URDF_V_LIM[0])
    _joint(robot, "base_y", "prismatic", "base_x_link", "base_y_link", axis=(0, 1, 0),
           lower=-_URDF_Q_LIM[1], upper=_URDF_Q_LIM[1], velocity=_URDF_V_LIM[1])
    _joint(robot, "base_yaw", "revolute", "base_y_link", BASE_LINK, axis=(0, 0, 1),
           lower=-_URDF_Q_LIM[2], upper=_URDF_Q_LIM[2], velocity=_URDF_V_LIM[2])

    arm_limits = {n: (_URDF_Q_LIM[3 + i], _URDF_V_LIM[3 + i]) for i, n in enumerate(ARM_JOINT_NAMES)}
    for el in ur:
        if el.tag == "link" and el.get("name") == "world":
            continue
        if el.tag == "joint" and el.get("name") == "world_joint":
            continue
        if el.tag not in ("link", "joint"):  # gazebo plugins, position-interface transmissions
            continue
        el = _copy(el)
        if el.tag == "link":
            for mesh in el.iter("mesh"):
                fn = mesh.get("filename", "")
                if fn.startswith(_PKG_PREFIX):
                    p = share / fn[len(_PKG_PREFIX):]
                    if not p.is_file():
                        raise UprightError(f"example-robot-data: mesh '{p}' referenced by '{ur_path}' is missing")
                    mesh.set("filename", str(p))
            mass = el.find("inertial/mass")
            if mass is None or float(mass.get("value", "0")) <= 0.0:
                for old in el.findall("inertial"):
                    el.remove(old)
                _inertial(el)
        elif el.get("name") in arm_limits:
            lim, vel = arm_limits[el.get("name")]
            limit = el.find("limit")
            limit.set("lower", _fmt(-lim))
            limit.set("upper", _fmt(lim))
            limit.set("velocity", _fmt(vel))
        robot.append(el)
    _joint(robot, "arch_joint", "fixed", BASE_LINK, ARCH_LINK, xyz=ARCH_XYZ, rpy=ARCH_RPY)
    _joint(robot, "arm_mount_joint", "fixed", ARCH_LINK, "base_link", xyz=ARM_MOUNT_XYZ, rpy=ARM_MOUNT_RPY)
    _link(robot, GRIPPER_LINK)
    _joint(robot, "gripper_joint", "fixed", "tool0", GRIPPER_LINK, rpy=GRIPPER_RPY)
    tl = TRAY_SIDE_LENGTHS
    _link(robot, EE_LINK, tl, (0.0, 0.0, -tl[2] / 2))
    _joint(robot, "tray_joint", "fixed", GRIPPER_LINK, EE_LINK, xyz=TRAY_XYZ, rpy=TRAY_RPY)
    return robot


def _copy(el: ET.Element) -> ET.Element:
    return ET.fromstring(ET.tostring(el))


@lru_cache(maxsize=1)
def urdf_text() -> str:
    """The combined URDF (base chain, UR10 with absolute mesh paths, tray), as XML text."""
    robot = _robot_tree(_find_ur10_urdf())
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


def _cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "upright"


@lru_cache(maxsize=1)
def urdf_path() -> Path:
    """Write :func:`urdf_text` to ``$XDG_CACHE_HOME/upright/`` (default ``~/.cache/upright/``) under a
    name holding a hash of its content, atomically, and return the path. Pinocchio and pybullet
    both load this file."""
    text = urdf_text()
    digest = hashlib.sha256(text.encode()).hexdigest()[:12]
    d = _cache_dir()
    path = d / f"mobile_ur10_{digest}.urdf"
    if path.is_file() and path.read_text() == text:
        return path
    try:
        d.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=d, prefix=".mobile_ur10_", suffix=".tmp")
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    except OSError as e:
        raise UprightError(f"cannot write the robot URDF to '{path}': {e}") from e
    return path


# ---- kinematics -----------------------------------------------------------------------------

class EEKinematics(NamedTuple):
    """EE (tray frame e) kinematics at N nodes; vectors in e unless named ``_w``.

    r_ew_w: position, shape (N, 3) [m]; C_we: orientation, shape (N, 3, 3)
    v_e: linear velocity of the origin, (N, 3) [m/s]; omega_e: angular velocity, (N, 3) [rad/s]
    a_e: classical linear acceleration of the origin, (N, 3) [m/s²]
    alpha_e: angular acceleration, (N, 3) [rad/s²]
    derivatives: :class:`EEDerivatives` or None
    """

    r_ew_w: np.ndarray
    C_we: np.ndarray
    v_e: np.ndarray
    omega_e: np.ndarray
    a_e: np.ndarray
    alpha_e: np.ndarray
    derivatives: EEDerivatives | None
    spheres: tuple[np.ndarray, np.ndarray] | None = None  # (r_sw_w, d r_sw_w / dq), see sphere_positions


class EEDerivatives(NamedTuple):
    """Derivatives of :class:`EEKinematics` with respect to q, v, a, each shape (N, 3, 9).

    dr_dq: d r_ew_w / dq (world frame); dtheta_dq: right perturbation of C_we,
    ``C_we(q + dq) ≈ C_we Exp(dtheta_dq dq)``; the rest are derivatives of the e-frame
    quantities omega_e, alpha_e, a_e (d omega / da = 0, not stored).
    """

    dr_dq: np.ndarray
    dtheta_dq: np.ndarray
    domega_dq: np.ndarray
    domega_dv: np.ndarray
    dalpha_dq: np.ndarray
    dalpha_dv: np.ndarray
    dalpha_da: np.ndarray
    da_dq: np.ndarray
    da_dv: np.ndarray
    da_da: np.ndarray


def _batch(x, name: str) -> np.ndarray:
    x = np.asarray(x, float)
    if x.ndim == 1:
        x = x[None]
    if x.ndim != 2 or x.shape[1] != NQ:
        raise UprightError(f"{name}: expected shape (N, {NQ}) or ({NQ},), got {np.shape(x)}")
    return x


class RobotModel:
    """Pinocchio model of the mobile manipulator, built once from :func:`urdf_path`.

    nq = nv = 9; home: (9,); limits: :class:`Limits`; ee_frame_id: pinocchio frame ``tray``;
    spheres: the collision spheres, whose centres are pinocchio frames ``sphere_<name>``.
    """

    def __init__(self):
        self.urdf_path = urdf_path()
        self.model = pin.buildModelFromUrdf(str(self.urdf_path))
        names = tuple(self.model.names[1:])
        if names != JOINT_NAMES or self.model.nq != NQ or self.model.nv != NQ:
            raise UprightError(f"robot model: unexpected joints {names} (nq={self.model.nq}, nv={self.model.nv})")
        self.nq, self.nv = self.model.nq, self.model.nv
        self.home = HOME.copy()
        self.limits = Limits.default()
        self.ee_frame_id = self.model.getFrameId(EE_LINK)
        self.spheres = SPHERES
        ids = []
        for s in SPHERES:
            link_id = self.model.getFrameId(s.frame)
            link = self.model.frames[link_id]
            placement = link.placement * pin.SE3(np.eye(3), np.asarray(s.offset, float))
            ids.append(self.model.addFrame(
                pin.Frame(f"sphere_{s.name}", link.parentJoint, link_id, placement, pin.OP_FRAME)))
        self.sphere_frame_ids = tuple(ids)
        self.sphere_radii = np.array([s.radius for s in SPHERES])
        # sphere centres relative to their parent joints, and which velocity columns move them
        self._sphere_joint = np.array([self.model.frames[i].parentJoint for i in ids])
        joints, which = np.unique(self._sphere_joint, return_inverse=True)
        self._sphere_joints = (tuple(int(j) for j in joints), which)  # distinct parent joints, index per sphere
        self._sphere_local = np.array([self.model.frames[i].placement.translation for i in ids])  # (S, 3)
        mask = np.zeros((len(ids), self.nv), bool)
        for k, j in enumerate(self._sphere_joint):
            for s in self.model.supports[int(j)][1:]:
                jm = self.model.joints[s]
                mask[k, jm.idx_v : jm.idx_v + jm.nv] = True
        self._sphere_mask = mask
        self.data = self.model.createData()

    # ---- single configuration ----

    def ee_pose(self, q) -> tuple[np.ndarray, np.ndarray]:
        """r_ew_w (3,) [m] and C_we (3, 3) at one configuration q (9,)."""
        pin.forwardKinematics(self.model, self.data, np.asarray(q, float))
        M = pin.updateFramePlacement(self.model, self.data, self.ee_frame_id)
        return M.translation.copy(), M.rotation.copy()

    # ---- batched ----

    def ee_kinematics(self, q, v, a, derivatives: bool = True, spheres: bool = False) -> EEKinematics:
        """EE kinematics at N nodes from q, v, a, each shape (N, 9) (or (9,) for N = 1).

        With omega, v_lin the LOCAL twist and alpha, a_lin the LOCAL spatial acceleration, the
        classical acceleration is ``a_e = a_lin + omega × v_lin``, so
        ``d a_e = d a_lin + [omega]× d v_lin - [v_lin]× d omega`` (d v_lin / dv = J_lin,
        d omega / dv = J_ang, J the LOCAL frame Jacobian = d a / d a).

        spheres (with derivatives): also the collision spheres' centres and Jacobians, as
        :meth:`sphere_positions` gives them, from the same forward pass (pinocchio's derivative
        routine already fills the joint placements and Jacobians).
        """
        q, v, a = _batch(q, "q"), _batch(v, "v"), _batch(a, "a")
        N = len(q)
        if not (len(v) == N and len(a) == N):
            raise UprightError(f"ee_kinematics: q, v, a have {len(q)}, {len(v)}, {len(a)} nodes")
        model, data, fid = self.model, self.data, self.ee_frame_id
        r = np.empty((N, 3))
        C = np.empty((N, 3, 3))
        vel = np.empty((N, 6))
        acc = np.empty((N, 6))
        if derivatives:
            dv_dq = np.empty((N, 6, self.nv))
            da_dq = np.empty((N, 6, self.nv))
            da_dv = np.empty((N, 6, self.nv))
            J = np.empty((N, 6, self.nv))
            if spheres:
                joints = self._sphere_joints[0]
                H, Jw = np.empty((N, len(joints), 4, 4)), np.empty((N, 6, self.nv))
                oMi = data.oMi
            for k in range(N):
                pin.computeForwardKinematicsDerivatives(model, data, q[k], v[k], a[k])
                if spheres:  # one homogeneous-matrix copy per joint: the cheapest read here
                    Jw[k] = data.J
                    for i, j in enumerate(joints):
                        H[k, i] = oMi[j].homogeneous
                dv_dq[k], da_dq[k], da_dv[k], J[k] = pin.getFrameAccelerationDerivatives(model, data, fid, pin.LOCAL)
                M = pin.updateFramePlacement(model, data, fid)
                r[k], C[k] = M.translation, M.rotation
                vel[k] = pin.getFrameVelocity(model, data, fid, pin.LOCAL).vector
                acc[k] = pin.getFrameAcceleration(model, data, fid, pin.LOCAL).vector
        else:
            for k in range(N):
                pin.forwardKinematics(model, data, q[k], v[k], a[k])
                M = pin.updateFramePlacement(model, data, fid)
                r[k], C[k] = M.translation, M.rotation
                vel[k] = pin.getFrameVelocity(model, data, fid, pin.LOCAL).vector
                acc[k] = pin.getFrameAcceleration(model, data, fid, pin.LOCAL).vector
        v_lin, omega = vel[:, :3], vel[:, 3:]
        a_e = acc[:, :3] + np.cross(omega, v_lin)
        if not derivatives:
            return EEKinematics(r, C, v_lin, omega, a_e, acc[:, 3:], None)
        W, V = skew(omega), skew(v_lin)
        Jl, Ja = J[:, :3], J[:, 3:]
        d = EEDerivatives(
            dr_dq=C @ Jl,
            dtheta_dq=Ja,
            domega_dq=dv_dq[:, 3:],
            domega_dv=Ja,
            dalpha_dq=da_dq[:, 3:],
            dalpha_dv=da_dv[:, 3:],
            dalpha_da=Ja,
            da_dq=da_dq[:, :3] + W @ dv_dq[:, :3] - V @ dv_dq[:, 3:],
            da_dv=da_dv[:, :3] + W @ Jl - V @ Ja,
            da_da=Jl,
        )
        sph = self._spheres_from(H[..., :3, :3], H[..., :3, 3], Jw) if spheres else None
        return EEKinematics(r, C, v_lin, omega, a_e, acc[:, 3:], d, sph)

    def _spheres_from(self, R, t, Jw):
        """Sphere centres (N, S, 3) and, if Jw (N, 6, nv) is given, their world Jacobians
        (N, S, 3, 9), from the placements R (N, J, 3, 3), t (N, J, 3) of their parent joints."""
        which = self._sphere_joints[1]
        R, t = R[:, which], t[:, which]
        p = np.einsum("nsij,sj->nsi", R, self._sphere_local) + t
        if Jw is None:
            return p, None
        Jl, Ja = Jw[:, None, :3], Jw[:, None, 3:]
        return p, (Jl - skew(p) @ Ja) * self._sphere_mask[None, :, None, :]

    def sphere_positions(self, q, jacobians: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """Sphere centres r_sw_w, shape (N, S, 3) [m], and d r_sw_w / dq, shape (N, S, 3, 9)
        (world frame), for q shape (N, 9) or (9,).

        With data.J the WORLD joint Jacobian columns (linear v_O, angular w, at the world
        origin), a point p moves with ``dp = (J_lin - [p]× J_ang) dq`` over its supporting joints.
        """
        q = _batch(q, "q")
        N = len(q)
        model, data = self.model, self.data
        joints = self._sphere_joints[0]
        R = np.empty((N, len(joints), 3, 3))
        t = np.empty((N, len(joints), 3))
        Jw = np.empty((N, 6, self.nv)) if jacobians else None
        for k in range(N):
            if jacobians:
                Jw[k] = pin.computeJointJacobians(model, data, q[k])
            else:
                pin.forwardKinematics(model, data, q[k])
            for i, j in enumerate(joints):
                M = data.oMi[j]
                R[k, i], t[k, i] = M.rotation, M.translation
        return self._spheres_from(R, t, Jw)



# ---- description ------------------------------------------------------------------------------

def describe(robot: RobotModel) -> dict:
    """What the tool makes of the robot, as plain data (``upright robot --json``).

    joints: name, kind, limits (position [m | rad], velocity, acceleration, jerk) in q order;
    home: q (9,); tray_at_home: position of e in the base frame b and the world frame w [m] and
    the roll-pitch-yaw of C_be [deg]; spheres: each collision sphere's link, offset [m], radius
    [m] and centre at home in the world frame [m].
    """
    lim, model = robot.limits, robot.model
    kinds = {0: "prismatic", 1: "prismatic", 2: "revolute"}
    joints = [{"name": n, "type": kinds.get(i, "revolute"), "position": [float(lim.q_min[i]), float(lim.q_max[i])],
               "velocity": float(lim.v_max[i]), "acceleration": float(lim.a_max[i]), "jerk": float(lim.j_max[i])}
              for i, n in enumerate(JOINT_NAMES)]
    q = robot.home
    pin.framesForwardKinematics(model, robot.data, q)
    M_wb = robot.data.oMf[model.getFrameId(BASE_LINK)]
    M_we = robot.data.oMf[robot.ee_frame_id]
    M_be = M_wb.actInv(M_we)
    r_s, _ = robot.sphere_positions(q, jacobians=False)
    spheres = [{"name": s.name, "link": s.frame, "offset": [float(x) for x in s.offset], "radius": s.radius,
                "position_world_at_home": [float(x) for x in r_s[0, i]]} for i, s in enumerate(robot.spheres)]
    return {
        "joints": joints,
        "home": [float(x) for x in q],
        "tray_at_home": {"position_base": [float(x) for x in M_be.translation],
                         "position_world": [float(x) for x in M_we.translation],
                         "rpy_deg": [float(np.degrees(x)) + 0.0 for x in pin.rpy.matrixToRpy(M_be.rotation)]},
        "spheres": spheres,
        "urdf": str(robot.urdf_path),
    }
