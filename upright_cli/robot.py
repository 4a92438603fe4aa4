"""The robot the controller plans for: its pinocchio model, limits, EE kinematics and their derivatives.

The robot comes from a robot file (:mod:`upright_cli.robot_file`, docs/design.md §Robot files;
default ``thing``, the paper's Ridgeback + UR10) whose URDF :mod:`upright_cli.urdf` assembles.
Every joint of q is 1-DOF (nq = nv): a planar base contributes ``base_x``, ``base_y``
(prismatic, world-aligned) and ``base_yaw`` (revolute about z), then come the arm's joints from
its root to its flange. The tray link ``tray`` is frame e: its origin is the centre of the tray's
top surface, z normal to it. The tray body is the ``TRAY_SIDE_LENGTHS`` box of
:mod:`upright_cli.arrangement`, below the plane z = 0 of e.

Kinematic quantities follow pinocchio's LOCAL convention: twists and accelerations of frame
e are expressed in e, and rotation derivatives are right (body) perturbations,
``C_we(q + dq) ≈ C_we Exp(dtheta_dq dq)`` (as in :mod:`upright_cli.balancing`). Every
batched function takes a leading axis of N nodes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from .errors import UprightError
from .robot_file import (BASE_LINK, EE_LINK, WORLD_LINK, CollisionSphere, RobotDescription,  # noqa: F401 (re-exported)
                         load_robot_file)
from .urdf import urdf_path
from .vocabulary import skew

#: Largest tilt of the tray at home [deg]: the objects are placed on a level tray.
MAX_HOME_TILT_DEG = 1.0


@dataclass(frozen=True)
class Limits:
    """Joint limits, each shape (nq,) in q order.

    q_min, q_max: position [m | rad]; v_max: velocity [m/s | rad/s] (symmetric, |v| ≤ v_max);
    a_max: acceleration [m/s² | rad/s²]; j_max: jerk [m/s³ | rad/s³].
    """

    q_min: np.ndarray
    q_max: np.ndarray
    v_max: np.ndarray
    a_max: np.ndarray
    j_max: np.ndarray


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
    """Derivatives of :class:`EEKinematics` with respect to q, v, a, each shape (N, 3, nq).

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


def _batch(x, name: str, nq: int) -> np.ndarray:
    x = np.asarray(x, float)
    if x.ndim == 1:
        x = x[None]
    if x.ndim != 2 or x.shape[1] != nq:
        raise UprightError(f"{name}: expected shape (N, {nq}) or ({nq},), got {np.shape(x)}")
    return x


class RobotModel:
    """Pinocchio model of a robot file's robot (default: the paper's), built once.

    description: the :class:`~upright_cli.robot_file.RobotDescription`; name: its name
    nq = nv: joints of q; joint_names, home: (nq,); limits: :class:`Limits`; planar: a planar base
    ee_frame_id: pinocchio frame ``tray``; spheres: the collision spheres, whose centres are
    pinocchio frames ``sphere_<name>``; self_collision: pairs of sphere names kept apart
    """

    def __init__(self, description: RobotDescription | None = None):
        desc = load_robot_file() if description is None else description
        self.description, self.name, self.planar = desc, desc.name, desc.planar
        self.urdf_path = urdf_path(desc)
        self.model = pin.buildModelFromUrdf(str(self.urdf_path))
        self.joint_names = tuple(self.model.names[1:])
        if self.joint_names != desc.joint_names or self.model.nq != self.model.nv:
            raise desc.error("arm", "joints", f"the assembled model's joints are {self.joint_names} "
                             f"(nq={self.model.nq}, nv={self.model.nv}), not the file's {desc.joint_names}")
        self.nq, self.nv = self.model.nq, self.model.nv
        self.home = np.array([j.home for j in desc.joints])
        m = self.model
        self.limits = Limits(m.lowerPositionLimit.copy(), m.upperPositionLimit.copy(), m.velocityLimit.copy(),
                             np.array([j.acceleration for j in desc.joints]), np.array([j.jerk for j in desc.joints]))
        self.ee_frame_id = self.model.getFrameId(EE_LINK)
        self.base_link = desc.base_link
        self.spheres = desc.spheres
        self.self_collision = desc.self_collision
        ids = []
        for s in desc.spheres:
            link_id = self.model.getFrameId(s.frame)
            link = self.model.frames[link_id]
            placement = link.placement * pin.SE3(np.eye(3), np.asarray(s.offset, float))
            ids.append(self.model.addFrame(
                pin.Frame(f"sphere_{s.name}", link.parentJoint, link_id, placement, pin.OP_FRAME)))
        self.sphere_frame_ids = tuple(ids)
        self.sphere_radii = np.array([s.radius for s in desc.spheres])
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
        r, C = self.ee_pose(self.home)
        tilt = float(np.degrees(np.arccos(np.clip(C[2, 2], -1.0, 1.0))))
        if tilt > MAX_HOME_TILT_DEG:
            raise desc.error("home", None, f"the tray is tilted {tilt:.1f} deg at home (at most "
                             f"{MAX_HOME_TILT_DEG:g}): the objects are placed on a level tray")
        if r[2] <= 0.0:
            raise desc.error("home", None, f"the tray is {r[2]:.3f} m high at home, not above the ground")

    # ---- single configuration ----

    def ee_pose(self, q) -> tuple[np.ndarray, np.ndarray]:
        """r_ew_w (3,) [m] and C_we (3, 3) at one configuration q (nq,)."""
        pin.forwardKinematics(self.model, self.data, np.asarray(q, float))
        M = pin.updateFramePlacement(self.model, self.data, self.ee_frame_id)
        return M.translation.copy(), M.rotation.copy()

    # ---- batched ----

    def ee_kinematics(self, q, v, a, derivatives: bool = True, spheres: bool = False) -> EEKinematics:
        """EE kinematics at N nodes from q, v, a, each shape (N, nq) (or (nq,) for N = 1).

        Per node, pinocchio's C++ does the joint-level work — one forward pass (with its
        derivatives when asked) and, for the derivatives, the frame's LOCAL Jacobian J and
        ``∂V/∂q``, ``∂A/∂q``, ``∂A/∂v`` of its twist V = [v_lin; omega] and spatial acceleration
        A = [a_lin; alpha] — and everything after it is computed for all nodes at once
        (docs/design.md §Batched linearisation):

        - ``V = J v`` and ``A = J a + ½ (∂A/∂v) v`` (A is linear in a and quadratic in v, so
          ``(∂A/∂v) v`` is twice its velocity-product part);
        - the classical acceleration ``a_e = a_lin + omega × v_lin``, so
          ``d a_e = d a_lin + [omega]× d v_lin - [v_lin]× d omega`` (d v_lin / dv = J_lin,
          d omega / dv = J_ang);
        - spheres: the collision spheres' centres (and, with derivatives, their Jacobians), as
          :meth:`sphere_positions` gives them, from the same forward pass.

        Without derivatives, pinocchio's forward pass gives V and A directly.
        """
        q, v, a = _batch(q, "q", self.nq), _batch(v, "v", self.nq), _batch(a, "a", self.nq)
        N = len(q)
        if not (len(v) == N and len(a) == N):
            raise UprightError(f"ee_kinematics: q, v, a have {len(q)}, {len(v)}, {len(a)} nodes")
        model, data, fid = self.model, self.data, self.ee_frame_id
        He = np.empty((N, 4, 4))
        if spheres:
            joints = self._sphere_joints[0]
            H = np.empty((N, len(joints), 4, 4))
            # references into data.oMi, which every forward pass updates in place: indexing the
            # vector per node and joint cost as much as reading the placements (0.16 -> 0.07 ms)
            placed = [data.oMi[j] for j in joints]
        if not derivatives:
            vel = np.empty((N, 6))
            acc = np.empty((N, 6))
            for k in range(N):
                pin.forwardKinematics(model, data, q[k], v[k], a[k])
                He[k] = pin.updateFramePlacement(model, data, fid).homogeneous
                vel[k] = pin.getFrameVelocity(model, data, fid, pin.LOCAL).vector
                acc[k] = pin.getFrameAcceleration(model, data, fid, pin.LOCAL).vector
                if spheres:  # the same pass places the spheres' joints (a merit needs no second one)
                    H[k] = [M.homogeneous for M in placed]
            r, C = He[:, :3, 3], He[:, :3, :3]
            v_lin, omega = vel[:, :3], vel[:, 3:]
            sph = self._spheres_from(H[..., :3, :3], H[..., :3, 3], None) if spheres else None
            return EEKinematics(r, C, v_lin, omega, acc[:, :3] + _cross(omega, v_lin), acc[:, 3:], None, sph)
        D = np.empty((4, N, 6, self.nv))  # dV/dq, dA/dq, dA/dv, J
        if spheres:
            Jw = np.empty((N, 6, self.nv))
        for k in range(N):
            pin.computeForwardKinematicsDerivatives(model, data, q[k], v[k], a[k])
            D[:, k] = pin.getFrameAccelerationDerivatives(model, data, fid, pin.LOCAL)
            He[k] = pin.updateFramePlacement(model, data, fid).homogeneous
            if spheres:  # one homogeneous-matrix copy per joint: the cheapest read here
                Jw[k] = data.J
                H[k] = [M.homogeneous for M in placed]
        dv_dq, da_dq, da_dv, J = D
        r, C = He[:, :3, 3], He[:, :3, :3]
        vel = (J @ v[..., None])[..., 0]
        acc = (J @ a[..., None] + 0.5 * (da_dv @ v[..., None]))[..., 0]
        v_lin, omega = vel[:, :3], vel[:, 3:]
        W, V = skew(omega), skew(v_lin)
        a_e = acc[:, :3] + (W @ v_lin[..., None])[..., 0]  # omega × v_lin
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
        (N, S, 3, nq), from the placements R (N, J, 3, 3), t (N, J, 3) of their parent joints."""
        which = self._sphere_joints[1]
        R, t = R[:, which], t[:, which]
        p = np.einsum("nsij,sj->nsi", R, self._sphere_local) + t
        if Jw is None:
            return p, None
        Jl, Ja = Jw[:, None, :3], Jw[:, None, 3:]
        return p, (Jl - skew(p) @ Ja) * self._sphere_mask[None, :, None, :]


    def sphere_positions(self, q, jacobians: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """Sphere centres r_sw_w, shape (N, S, 3) [m], and d r_sw_w / dq, shape (N, S, 3, nq)
        (world frame), for q shape (N, nq) or (nq,).

        With data.J the WORLD joint Jacobian columns (linear v_O, angular w, at the world
        origin), a point p moves with ``dp = (J_lin - [p]× J_ang) dq`` over its supporting joints.
        """
        q = _batch(q, "q", self.nq)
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



def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b of (N, 3) vectors (np.cross's axis handling costs ten times the arithmetic here)."""
    return np.stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1], a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                     a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]], axis=1)


# ---- description ------------------------------------------------------------------------------

def joint_kind(model, i: int) -> str:
    """'prismatic' or 'revolute': the kind of joint i of q (pinocchio's joint i + 1)."""
    return "prismatic" if model.joints[i + 1].shortname().startswith("JointModelP") else "revolute"


def describe(robot: RobotModel) -> dict:
    """What the tool makes of the robot, as plain data (``upright robot --json``).

    joints: name, kind, limits (position [m | rad], velocity, acceleration, jerk) in q order;
    home: q (nq,); tray_at_home: position of e in the base frame b (the world, for a fixed
    base) and the world frame w [m] and
    the roll-pitch-yaw of C_be [deg]; spheres: each collision sphere's link, offset [m], radius
    [m] and centre at home in the world frame [m].
    """
    lim, model = robot.limits, robot.model
    joints = [{"name": n, "type": joint_kind(model, i), "position": [float(lim.q_min[i]), float(lim.q_max[i])],
               "velocity": float(lim.v_max[i]), "acceleration": float(lim.a_max[i]), "jerk": float(lim.j_max[i])}
              for i, n in enumerate(robot.joint_names)]
    q = robot.home
    pin.framesForwardKinematics(model, robot.data, q)
    M_wb = robot.data.oMf[model.getFrameId(robot.base_link)]
    M_we = robot.data.oMf[robot.ee_frame_id]
    M_be = M_wb.actInv(M_we)
    r_s, _ = robot.sphere_positions(q, jacobians=False)
    spheres = [{"name": s.name, "link": s.frame, "offset": [float(x) for x in s.offset], "radius": s.radius,
                "position_world_at_home": [float(x) for x in r_s[0, i]]} for i, s in enumerate(robot.spheres)]
    desc = robot.description
    return {
        "name": robot.name,
        "file": desc.source,
        "description": desc.description,
        "base": "planar" if robot.planar else "fixed",
        "nq": robot.nq,
        "arm": {"urdf": str(desc.arm_urdf), "root": desc.arm_root, "flange": desc.arm_flange},
        "joints": joints,
        "home": [float(x) for x in q],
        "tray_at_home": {"position_base": [float(x) for x in M_be.translation],
                         "position_world": [float(x) for x in M_we.translation],
                         "rpy_deg": [float(np.degrees(x)) + 0.0 for x in pin.rpy.matrixToRpy(M_be.rotation)]},
        "spheres": spheres,
        "self_collision": [list(p) for p in robot.self_collision],
        "urdf": str(robot.urdf_path),
    }


# ---- the robot service: one model per robot file, and the states and goals runs start from ----

def goal_from_offset(robot, offset, q_home=None) -> np.ndarray:
    """r_dw_w: the initial EE position (at ``q_home``, default the robot's home) plus ``offset``
    (3,) [m], world frame."""
    r_ew_w, _ = robot.ee_pose(robot.home if q_home is None else q_home)
    return r_ew_w + np.asarray(offset, float)


def home_state(robot, q_home=None) -> np.ndarray:
    """x = [q_home, 0, 0], shape (3 nq,) (``q_home`` default: the robot's home)."""
    return np.r_[robot.home if q_home is None else q_home, np.zeros(2 * robot.nq)]


_ROBOTS: dict = {}


def shared_robot(robot=None) -> RobotModel:
    """One robot model per robot file per process (building one parses its file and writes its
    URDF). robot: a robot file's path or a shipped robot's name (None: the default robot), or a
    :class:`~upright_cli.robot_file.RobotDescription`."""
    desc = robot if isinstance(robot, RobotDescription) else load_robot_file(robot)
    if desc not in _ROBOTS:
        _ROBOTS[desc] = RobotModel(desc)
    return _ROBOTS[desc]
