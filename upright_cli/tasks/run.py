"""A task during a run (docs/design.md §Tasks): the per-node reference it gives the MPC at each
update, its progress (which waypoint is active) and what it measured.

Measured at every control step (the states the controller sees): the tracking error — for a
tray path, while it lasts, the distance of the tray from r_d(t); for waypoints its distance from the segment
between the previous waypoint (the start, first) and the active one; for a joint path, while it lasts, the tray's
distance from the tray position of q_d(t) and the largest revolute joint error [rad] — and when
the task was complete: the last waypoint's dwell over, or, for a path, the first time after its
end that the tray is within the task's tolerance of the end point.
"""

from __future__ import annotations

import numpy as np

from ..robot import goal_from_offset, joint_kind
from .files import EEPathTask, JointPathTask, TaskError, TaskFile, WaypointsTask, load_task
from .paths import JointTrajectory, nominal_duration, nominal_speed, offsets, progress


def _stats(x: list[float]) -> dict[str, float] | None:
    """mean, p95, max of tracking errors (None before any was measured)."""
    if not x:
        return None
    a = np.asarray(x)
    return {"mean": float(a.mean()), "p95": float(np.percentile(a, 95)), "max": float(a.max())}


def _segment_distance(r: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Distance [m] of the point r from the segment a–b (3,)."""
    d = b - a
    L2 = float(d @ d)
    s = 0.0 if L2 == 0 else min(1.0, max(0.0, float((r - a) @ d) / L2))
    return float(np.linalg.norm(r - (a + s * d)))


class TaskRun:
    """One run's task. robot: its RobotModel; q0 (nq,): the start; r0 (3,) [m]: the tray's start
    position, world frame; taus (N+1,): the horizon's node offsets [s]; t0: the run's time [s] at
    which the task starts (0 in a simulation; a task sent to a running controller starts when it
    comes), the times it reports being from then. Raises :class:`TaskError` for a joint path that
    does not fit the robot (its joints, their limits)."""

    def __init__(self, task: TaskFile, robot, q0: np.ndarray, r0: np.ndarray, taus: np.ndarray, t0: float = 0.0):
        self.task, self.spec, self.robot, self.t0 = task, task.spec, robot, float(t0)
        self.r0, self.taus = np.asarray(r0, float), np.asarray(taus, float)
        self.errors_m: list[float] = []
        self.errors_rad: list[float] = []
        self.completed_at: float | None = None
        self.stopped_at: float | None = None  # when something else replaced the task (a real-time goal) [s]
        self.warnings: list[str] = []
        self.active = 0  # the waypoint being approached
        self._within_since: float | None = None  # since when the tray has been within its tolerance
        self.reached: list[float] = []  # the times waypoints were reached [s]
        if isinstance(self.spec, WaypointsTask):
            self.targets = self.r0 + np.array([w.position for w in self.spec.waypoints])
        elif isinstance(self.spec, EEPathTask):
            self.T_n = nominal_duration(self.spec.path)
            self.end_time = self.T_n + min(self.spec.ramp, self.T_n)
        else:
            self.trajectory = _bind_joint_path(task, robot)
            self.revolute = np.array([joint_kind(robot.model, i) == "revolute" for i in range(robot.nq)])
            self.end_time = self.trajectory.end
            gap = float(np.abs(self.trajectory(np.zeros(1))[0][0] - q0).max())
            if gap > 0.01:
                self.warnings.append(f"task {task.source}: the joint path starts {gap:.3g} (rad or m) from the robot's "
                                     "start in some joint; the robot heads there first")

    # ---- the reference -------------------------------------------------------------------------

    def tray_at(self, times) -> np.ndarray:
        """The tray reference r_d (K, 3) [m, world] at times (K,) [s] (the active waypoint for
        waypoints: it changes only as the tray gets there)."""
        times = np.asarray(times, float)
        if isinstance(self.spec, WaypointsTask):
            return np.tile(self.targets[self.active], (len(times), 1))
        if isinstance(self.spec, EEPathTask):
            return self.r0 + offsets(self.spec.path, progress(times, self.T_n, self.spec.ramp))
        return self._tray_of(*self.trajectory(times))

    def _tray_of(self, q_d: np.ndarray, v_d: np.ndarray, a_d: np.ndarray) -> np.ndarray:
        """The tray positions (K, 3) [m, world] of joint-path states, each (K, nq)."""
        return self.robot.ee_kinematics(q_d, v_d, a_d, derivatives=False).r_ew_w

    def reference(self, t: float) -> tuple[np.ndarray, ...]:
        """(r_d (N+1, 3) [m], q_d, v_d, a_d, u_d (N+1, nq) or None) for the update at time t [s]:
        the nodes at t + taus (:meth:`upright_cli.mpc.MPC.set_reference`'s arguments). A joint
        path's jerk reference is the one that carries a_d from node to node, (a_d,k+1 − a_d,k)/dt:
        the MPC holds a jerk per node interval, and the path's own jerk changes inside one when
        the update's time is not on the path's samples (sampling it at the nodes kept the tray
        of a replayed plan 2.5 cm off)."""
        times = t - self.t0 + self.taus
        if isinstance(self.spec, JointPathTask):
            q_d, v_d, a_d = self.trajectory(times)
            u_d = np.zeros_like(a_d)
            u_d[:-1] = np.diff(a_d, axis=0) / np.diff(self.taus)[:, None]
            return self._tray_of(q_d, v_d, a_d), q_d, v_d, a_d, u_d
        return self.tray_at(times), None, None, None, None

    @property
    def final_point(self) -> np.ndarray:
        """Where the task ends, r (3,) [m, world]: the last waypoint, or the path's end."""
        if isinstance(self.spec, WaypointsTask):
            return self.targets[-1]
        return self.tray_at(np.array([self.end_time + 1.0]))[0]

    # ---- progress and measurement --------------------------------------------------------------

    def observe(self, t: float, r_ew_w: np.ndarray, q: np.ndarray) -> None:
        """At a control step at the run's time t [s]: the tray at r_ew_w (3,) [m], the joints at q (nq,)."""
        r = np.asarray(r_ew_w, float)
        t = t - self.t0
        if isinstance(self.spec, WaypointsTask):
            self._waypoints(t, r)
            return
        if t <= self.end_time + 1e-9:  # tracking is along the path; after it the task is to settle
            if isinstance(self.spec, JointPathTask):
                state = self.trajectory(np.array([t]))
                self.errors_rad.append(float(np.abs(q - state[0][0])[self.revolute].max(initial=0.0)))
                r_d = self._tray_of(*state)[0]
            else:
                r_d = self.tray_at(np.array([t]))[0]
            self.errors_m.append(float(np.linalg.norm(r - r_d)))
        if self.completed_at is None and t >= self.end_time and np.linalg.norm(r - self.final_point) <= self.spec.tolerance:
            self.completed_at = t

    def _waypoints(self, t: float, r: np.ndarray) -> None:
        """Waypoint progress: the active one is reached once the tray has stayed within its
        tolerance for its dwell; the next becomes active then (the last stays the reference)."""
        if self.completed_at is not None:
            return
        k = self.active
        target = self.targets[k]
        self.errors_m.append(_segment_distance(r, self.r0 if k == 0 else self.targets[k - 1], target))
        w = self.spec.waypoints[k]
        if np.linalg.norm(r - target) > w.tolerance:
            self._within_since = None
            return
        self._within_since = t if self._within_since is None else self._within_since
        if t - self._within_since >= w.dwell - 1e-9:
            self.reached.append(t)
            self._within_since = None
            if k == len(self.targets) - 1:
                self.completed_at = t
            else:
                self.active = k + 1

    def log_message(self, t: float, r_d: np.ndarray, q_d: np.ndarray | None) -> dict:
        """The ``/task/reference`` message of the update at t [s]: the reference per node."""
        m = {"t": t, "kind": self.spec.kind, "active": self.active, "r_d": r_d}
        if q_d is not None:
            m["q_d"] = q_d
        return m

    def summary(self) -> dict:
        """The summary's ``task`` block."""
        out = {"kind": self.spec.kind, "file": self.task.source, "name": self.task.name,
               "tracking_error_m": _stats(self.errors_m),
               "time_to_complete_s": self.completed_at, "stopped_at_s": self.stopped_at}
        if isinstance(self.spec, WaypointsTask):
            out |= {"waypoints_reached": len(self.reached), "waypoints": len(self.targets),
                    "reached_at_s": list(self.reached)}
        elif isinstance(self.spec, EEPathTask):
            out |= {"shape": self.spec.path.shape, "path_speed_mps": nominal_speed(self.spec.path),
                    "period_s": getattr(self.spec.path, "period", None), "path_end_s": self.end_time}
        else:
            out |= {"tracking_error_rad": _stats(self.errors_rad), "path_end_s": self.end_time,
                    "joint_weight": self.spec.joint_weight}
        return out


#: The controller weight each kind of task sets for its run, and the task's key that gives it: a
#: joint path's joint-position weight (which otherwise regularises to zero), a tray path's
#: EE-position weight (docs/design.md §Tasks).
TASK_WEIGHTS = {"joint_path": ("joint_position", "joint_weight"), "ee_path": ("ee_position", "tray_weight")}


def start_task(path, robot, cfg, q0: np.ndarray, t0: float = 0.0) -> tuple[TaskRun, object]:
    """A run's task from the file at ``path`` (or a loaded :class:`TaskFile`) for ``robot``
    starting at q0 (nq,) at the run's time t0 [s], and the
    controller configuration ``cfg`` it runs with (its :data:`TASK_WEIGHTS` weight set). The one
    place ``sim``, ``plan``, ``bench`` and the real-time controller set a task up."""
    task = path if isinstance(path, TaskFile) else load_task(path)
    if task.kind in TASK_WEIGHTS:
        weight, key = TASK_WEIGHTS[task.kind]
        cfg = cfg.model_copy(update={"weights": cfg.weights.model_copy(update={weight: getattr(task.spec, key)})})
    taus = np.arange(cfg.n_nodes + 1) * cfg.dt
    return TaskRun(task, robot, q0, goal_from_offset(robot, (0.0, 0.0, 0.0), q0), taus, t0), cfg


def _bind_joint_path(task: TaskFile, robot) -> JointTrajectory:
    """The joint path's samples in the robot's joint order, checked against its joints and limits."""
    s, source = task.samples, task.source
    names = tuple(robot.joint_names)
    q, v = s.q, s.v
    if s.joints is None:
        if q.shape[1] != robot.nq:
            raise TaskError(source, None, "q", f"{q.shape[1]} joints per point; robot '{robot.name}' has {robot.nq} "
                            f"({', '.join(names)})")
    else:
        missing = [n for n in names if n not in s.joints]
        extra = [n for n in s.joints if n not in names]
        if missing or extra:
            what = f"no column q:{missing[0]}" if missing else f"column q:{extra[0]} is no joint of the robot"
            raise TaskError(source, "header", None, f"{what}: robot '{robot.name}' has {robot.nq} joints "
                            f"({', '.join(names)})")
        order = [s.joints.index(n) for n in names]
        q, v = q[:, order], None if v is None else v[:, order]
    lim = robot.limits
    # 1 % slack: a plan meets the limits at its nodes, and between them its cubic overshoots a little
    # (0.07 % in velocity for the paper's plan); the MPC holds the limits whatever the reference
    slack_q = 0.01 * np.minimum(lim.q_max - lim.q_min, 1.0)
    for j in range(robot.nq):
        out = np.flatnonzero((q[:, j] < lim.q_min[j] - slack_q[j]) | (q[:, j] > lim.q_max[j] + slack_q[j]))
        if len(out):
            i = int(out[0])
            raise TaskError(source, f"t = {s.t[i]:g} s", f"q:{names[j]}", f"{q[i, j]:.6g} is outside the joint's limits "
                            f"[{lim.q_min[j]:.6g}, {lim.q_max[j]:.6g}]")
        if v is not None and np.any(np.abs(v[:, j]) > 1.01 * lim.v_max[j]):
            i = int(np.flatnonzero(np.abs(v[:, j]) > 1.01 * lim.v_max[j])[0])
            raise TaskError(source, f"t = {s.t[i]:g} s", f"v:{names[j]}", f"{v[i, j]:.6g} is beyond the joint's velocity "
                            f"limit {lim.v_max[j]:.6g}")
    return JointTrajectory(s.t, q, v)
