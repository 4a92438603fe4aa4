"""The controller process: the MPC on its own clock against a robot server (docs/design.md §Runtime).

Two threads:

- the **command thread** (the main one) takes in the server's states — the newest by stamp;
  an older or repeated one is ignored and counted (``stale_states``) — and every
  1/``command_rate`` [s] integrates the plan in force into the commands at 1 ms steps through the
  command guard (:class:`~upright_cli.sim.commands.Commands`: limits, and braking once the plan
  has run out) and sends the velocity;
- the **policy thread** updates the MPC every ``period`` [s] of wall time from
  x̂ = [q, v of the newest state, commanded a], planned from that state's stamp. A plan takes
  effect as soon as it is solved. An update that ends after the next one was due is a
  **deadline miss**: the plan in force stays until it ends, and the next update starts at the
  next period boundary (missed ones are skipped).

Robot time is the server's: the offset of the local clock is the smallest (receipt time − stamp)
seen, so a state's age is measured from its fastest possible delivery. When a state says the
server's watchdog is braking the robot, the commands restart from the measured q, v (a = 0), so
commands that come back take over smoothly. Ctrl-C / SIGTERM brake the commands to rest
(:data:`~upright_cli.runtime.server.AT_REST`), say BYE and exit 130; a server that sends no state
for ``server_timeout`` [s] ends the controller with an error (exit 2); STOP from the server ends
it normally.
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import time
from dataclasses import dataclass

import numpy as np

from ..errors import UprightError
from ..sim.commands import Commands
from ..sim.loop import _jerk
from . import protocol as P
from .server import AT_REST

#: Step at which the commands are integrated [s].
H = 0.001


@dataclass(frozen=True)
class ControlSettings:
    """period: between policy updates [s]; command_rate [Hz]; server_timeout: longest silence
    of the server before the controller gives up [s]; connect_timeout: longest wait for the
    server's WELCOME [s]."""

    period: float = 0.01
    command_rate: float = 125.0
    server_timeout: float = 0.5
    connect_timeout: float = 30.0


def spread(values) -> dict[str, float]:
    """median, p99, max of ``values`` (NaN when there are none)."""
    a = np.asarray(values, float) if len(values) else np.array([math.nan])
    return {"median": float(np.median(a)), "p99": float(np.percentile(a, 99)), "max": float(a.max())}


class ServerGone(UprightError):
    """The server stopped answering."""


class Controller:
    """One controller run (see the module docstring).

    mpc: a warmed-up :class:`~upright_cli.mpc.MPC`; robot: its RobotModel; sock: a
    :class:`~upright_cli.runtime.transport.ControllerSocket`; log: a RunLogWriter or None.
    """

    def __init__(self, mpc, robot, sock, settings: ControlSettings, log=None, say=None):
        self.mpc, self.robot, self.sock, self.s, self.log = mpc, robot, sock, settings, log
        self.say = say or (lambda line: print(f"control: {line}", file=sys.stderr, flush=True))
        self.nq = robot.nq
        self.digest = P.robot_digest(robot.joint_names)
        self.lock = threading.RLock()
        self.seq = 0
        self.offset = math.inf  # local clock − robot time [s]
        self.state: tuple[float, np.ndarray, np.ndarray, int] | None = None  # newest (stamp, q, v, flags)
        self.last_state_seq = 0
        self.last_state_local = None
        self.plan = None
        self.cmd: Commands | None = None
        self.tau = 0.0  # robot time the commands have been integrated to [s]
        self.stop = threading.Event()
        self.stopping: str | None = None  # a signal's name: brake, then leave
        self.pending_goal: np.ndarray | None = None
        self.records: list[tuple[str, float, dict]] = []  # the policy thread's log messages, written by the main thread
        # what the run measures
        self.updates: list[tuple[float, float]] = []  # (robot time, wall time [s]) of every update
        self.failures = self.misses = self.stale_states = self.commands_sent = self.resets = 0
        self.starts: list[float] = []  # local start time of every update [s]
        self.ages: list[float] = []  # age of the state each update used [s]
        self.gaps: list[float] = []  # between consecutive commands sent [s]
        self.end = "running"

    # -- connection -------------------------------------------------------------------------

    def _send(self, kind: P.Kind, *arrays, stamp: float = 0.0) -> None:
        self.seq += 1
        self.sock.send(P.encode(kind, self.seq, stamp, *arrays, flags=self.digest if kind == P.Kind.HELLO else 0,
                                nq=self.nq))

    def connect(self) -> np.ndarray:
        """HELLO until the server welcomes (its q (nq,) returned) or refuses (UprightError)."""
        t_end = time.monotonic() + self.s.connect_timeout
        while time.monotonic() < t_end:
            self._send(P.Kind.HELLO)
            t_retry = time.monotonic() + 0.2
            while time.monotonic() < t_retry:
                if not self.sock.poll(20):
                    continue
                frame = self.sock.receive()
                try:
                    msg = P.decode(frame, self.nq)
                except P.BadMessage as exc:
                    raise UprightError(f"the robot server at {self.sock.address} answered with a bad message ({exc})") \
                        from None
                if msg.kind == P.Kind.WELCOME:
                    if msg.flags != self.digest:
                        raise UprightError(f"the robot server at {self.sock.address} serves another robot "
                                           "(its joint names differ): start both with the same --robot")
                    return msg.arrays[0]
                if msg.kind == P.Kind.REFUSED:
                    why = {P.Refusal.BUSY: "another controller is active there",
                           P.Refusal.ROBOT: "it serves another robot (start both with the same --robot)"}.get(
                        msg.flags, f"refusal {msg.flags}")
                    raise UprightError(f"the robot server at {self.sock.address} refused this controller: {why}")
        raise UprightError(f"no robot server answered at {self.sock.address} within {self.s.connect_timeout:g} s "
                           "(start `upright robot-server` first, with the same --address)")

    # -- states -----------------------------------------------------------------------------

    def robot_now(self) -> float:
        return time.monotonic() - self.offset

    def _take(self) -> bool:
        """Every message waiting; False once the server said STOP."""
        while (frame := self.sock.receive()) is not None:
            now = time.monotonic()
            try:
                msg = P.decode(frame, self.nq)
            except P.BadMessage:
                continue
            if msg.kind == P.Kind.STOP:
                return False
            if msg.kind != P.Kind.STATE:
                continue
            with self.lock:
                newest = self.state[0] if self.state is not None else -math.inf
                if msg.stamp <= newest or msg.seq <= self.last_state_seq:
                    self.stale_states += 1
                    continue
                self.offset = min(self.offset, now - msg.stamp)
                self.state = (msg.stamp, msg.arrays[0], msg.arrays[1], msg.flags)
                self.last_state_seq, self.last_state_local = msg.seq, now
                if msg.flags & (P.BRAKING | P.STOPPED):  # the watchdog has the robot: start again from it
                    self._reset(msg.arrays[0], msg.arrays[1])
        return True

    def _reset(self, q: np.ndarray, v: np.ndarray) -> None:
        c = Commands(q, self.robot.limits, H)
        c.v = np.clip(v, -self.robot.limits.v_max, self.robot.limits.v_max)
        if self.cmd is not None:
            c.limited_steps, c.braking_steps = self.cmd.limited_steps, self.cmd.braking_steps
        if self.cmd is None or np.any(np.abs(self.cmd.v - c.v) > AT_REST):
            self.resets += 1
        self.cmd, self.plan = c, None

    # -- the policy thread ------------------------------------------------------------------

    def _policy(self) -> None:
        P_ = self.s.period
        T0 = time.monotonic()
        k = 0
        while not self.stop.is_set():
            due = T0 + k * P_
            wait = due - time.monotonic()
            if wait > 0 and self.stop.wait(wait):
                return
            with self.lock:
                if self.pending_goal is not None:
                    self.mpc.set_goal(self.pending_goal)
                    self.pending_goal = None
                st, a = self.state, (self.cmd.a.copy() if self.cmd is not None else None)
                stopping = self.stopping
            if st is None or a is None or stopping:
                k += 1
                continue
            stamp, q, v, _ = st
            start = time.monotonic()
            age = (start - self.offset) - stamp
            w0 = time.perf_counter()
            try:
                res = self.mpc.update(stamp, np.r_[q, v, a])
            except Exception as exc:  # never lose the run to one update
                self.say(f"policy update failed: {type(exc).__name__}: {exc}")
                res = None
            wall = time.perf_counter() - w0
            done = time.monotonic()
            late = done > due + P_
            with self.lock:
                if res is not None and res.success and self.state is not None and self.state[3] == 0:
                    self.plan = self.mpc.plan_
                self.updates.append((stamp, wall))
                self.starts.append(start)
                self.ages.append(age)
                self.failures += res is None or not res.success
                self.misses += late
                if res is not None:
                    self.records.append(("/mpc/stats", stamp, _stats(stamp, res, wall, age, late, done - self.offset)))
            k = max(k + 1, math.ceil((done - T0) / P_ - 1e-9))

    # -- the command thread -----------------------------------------------------------------

    def _integrate(self, tau: float) -> None:
        """The commands integrated from ``self.tau`` to robot time tau [s] at :data:`H` steps."""
        n = int(round((tau - self.tau) / H))
        if n > 200:  # a stall: what was due long ago is not worth replaying
            self.tau += (n - 200) * H
            n = 200
        for _ in range(max(0, n)):
            u = None if self.stopping else _jerk(self.plan, self.tau, self.nq)
            self.cmd.step(u)
            self.tau += H

    def run(self, q0: np.ndarray) -> str:
        """Command the robot until the server stops (``"stopped"``), a signal brakes it to rest
        (``"interrupted"``); raises :class:`ServerGone` when the server goes silent."""
        period = 1.0 / self.s.command_rate
        t_start = time.monotonic()
        self.cmd = Commands(q0, self.robot.limits, H)
        while self.state is None:  # the first state fixes the clock
            if time.monotonic() - t_start > self.s.server_timeout:
                raise ServerGone(f"the robot server at {self.sock.address} welcomed this controller but sent no state "
                                 f"for {self.s.server_timeout:g} s")
            if self.sock.poll(5) and not self._take():
                return "stopped"
        self.tau = self.state[0]
        thread = threading.Thread(target=self._policy, name="upright-policy", daemon=True)
        thread.start()
        try:
            return self._command_loop(period)
        finally:
            self.stop.set()
            thread.join(2.0)

    def _command_loop(self, period: float) -> str:
        next_cmd = time.monotonic()
        last_sent = None
        while True:
            wait = next_cmd - time.monotonic()
            if wait > 0 and self.sock.poll(wait * 1e3 if wait > 1e-3 else 0):
                pass
            elif wait > 0:
                time.sleep(wait)
            if not self._take():
                return "stopped"
            now = time.monotonic()
            if now - self.last_state_local > self.s.server_timeout:
                raise ServerGone(f"the robot server at {self.sock.address} stopped sending state (none for "
                                 f"{now - self.last_state_local:.2f} s)")
            self._write_records()
            if now < next_cmd:
                continue
            tau = now - self.offset
            with self.lock:
                self._integrate(tau)
                v = self.cmd.v.copy()
                a = self.cmd.a.copy()
                braking = self.plan is None or not self.plan.covers(tau)
            self._send(P.Kind.COMMAND, v, stamp=tau)
            self.commands_sent += 1
            if last_sent is not None:
                self.gaps.append(now - last_sent)
            last_sent = now
            if self.log is not None:
                self.log.write("/controller/command", tau, {"t": tau, "v": v, "a": a, "braking": bool(braking)})
            if self.stopping and np.all(np.abs(v) <= AT_REST):
                self._send(P.Kind.COMMAND, np.zeros(self.nq), stamp=tau)
                self._send(P.Kind.BYE)
                return "interrupted"
            next_cmd += period
            if next_cmd < now:  # behind by more than a period: the next one now
                next_cmd = now

    def _write_records(self) -> None:
        if self.log is None:
            return
        with self.lock:
            records, self.records = self.records, []
        for topic, t, msg in records:
            self.log.write(topic, t, msg)
        if records:
            self.log.flush()

    def set_goal(self, r_dw_w: np.ndarray) -> None:
        """A new goal (3,) [m, world], taken by the next update."""
        with self.lock:
            self.pending_goal = np.asarray(r_dw_w, float)

    def on_signal(self, signum, frame) -> None:
        if self.stopping is None:
            self.stopping = signal.Signals(signum).name
            self.say(f"{self.stopping}: braking the robot to rest, then leaving")

    def summary(self) -> dict:
        """The controller's side of the run: the ``realtime`` block and the compute times."""
        from ..sim.summary import compute_summaries

        with self.lock:
            self._write_records()
            compute_ms, compute_ms_all = compute_summaries(self.updates)
            return {
                "end": self.end, "updates": len(self.updates), "failed_updates": self.failures,
                "fallback_updates": self.mpc.fallbacks, "compute_ms": compute_ms, "compute_ms_all": compute_ms_all,
                "goal_w": self.mpc.problem.r_dw_w.tolist(),
                "realtime": {
                    "period_ms": spread(np.diff(self.starts) * 1e3), "deadline_misses": self.misses,
                    "updates": len(self.updates), "state_age_ms": spread(np.array(self.ages) * 1e3),
                    "command_gaps_ms": spread(np.array(self.gaps) * 1e3), "stale_states": self.stale_states,
                    "commands_sent": self.commands_sent, "resets": self.resets}}


def _stats(t: float, res, wall: float, age: float, late: bool, applied_at: float) -> dict:
    return {"t": t, "success": res.success, "status": res.status, "qp_iterations": res.qp_iterations, "cost": res.cost,
            "slack_max": res.slack_max, "violation_max": res.violation_max, "linearise_ms": res.t_linearise * 1e3,
            "assemble_ms": res.t_assemble * 1e3, "solve_ms": res.t_solve * 1e3,
            "line_search_ms": res.t_line_search * 1e3, "total_ms": wall * 1e3, "applied_at": applied_at,
            "planned_for": t, "resolves": res.resolves, "fallback": res.fallback, "state_age_ms": age * 1e3,
            "deadline_missed": late}
