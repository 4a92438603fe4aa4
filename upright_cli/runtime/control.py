"""The controller process: the MPC on its own clock against a robot server (docs/design.md §Runtime).

One event loop and the MPC in a process of its own (:class:`PolicyProcess`):

- every 1/``command_rate`` [s] the plan in force is integrated into the commands at 1 ms steps
  through the command guard (:class:`~upright_cli.sim.commands.Commands`: limits, and braking
  once the plan has run out) and the velocity sent;
- every ``period`` [s] of wall time an update starts from x̂ = [q, v of the newest state,
  commanded a], planned from that state's stamp; its plan takes effect as soon as it comes. An
  update that ends after the next one was due is a **deadline miss**: the plan in force stays
  until it ends, and the next update starts at the next period boundary (missed ones are
  skipped);
- the server's states are read when a command or an update is due — the newest by stamp; an
  older or repeated one is ignored and counted (``stale_states``).

Robot time is the server's: the offset of the local clock is the smallest (receipt time − stamp)
seen, so a state's age is measured from its fastest possible delivery — a *leaky* minimum, which
rises by :data:`CLOCK_SLEW` of the time passed, so that it follows a robot clock that runs slow
(a simulated robot behind the wall clock on a loaded machine: the server counts how far,
``max_lag_ms``) instead of counting that lag as the age of every state. A robot on the wall
clock renews the minimum with every state and the leak costs nothing. When a state says the
server's watchdog is braking the robot, the commands restart from the measured q, v (a = 0), so
commands that come back take over smoothly. Ctrl-C / SIGTERM brake the commands to rest
(:data:`~upright_cli.runtime.server.AT_REST`), say BYE and exit 130; a server that sends no state
for ``server_timeout`` [s] ends the controller with an error (exit 2); STOP from the server ends
it normally.
"""

from __future__ import annotations

import math
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass

import numpy as np

from ..errors import UprightError
from ..lifetime import die_with_parent
from ..sim.commands import Commands
from ..sim.loop import jerk_from_plan, jerks_of_plans, mpc_stats
from . import protocol as P
from .server import AT_REST

#: Step at which the commands are integrated [s].
H = 0.001
#: How fast the clock offset may rise [s per s]: a robot clock running at half the wall clock's
#: rate or faster is followed (a stand-in robot that stalls for 100 ms shows the controller a
#: state 50 ms old, not 100); a delivery late by j [s] slows the estimate by j/2 until the next
#: state, never backwards.
CLOCK_SLEW = 0.5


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


class PolicyProcess:
    """The MPC in a process of its own, so that its updates and the command thread never wait
    for each other's Python lock (in one process a thread waking at 500 Hz beside the MPC
    slowed its updates from 3.2 to 5.5 ms median, 15 ms p95). Forked once the MPC is built and
    warmed up (where fork exists; elsewhere spawned with the MPC pickled). :meth:`update` sends
    (t [s], x̂ (3 nq,)) and waits for (UpdateResult, its Plan or None)."""

    def __init__(self, mpc):
        import multiprocessing as mp

        ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
        self._conn, child = ctx.Pipe()
        self.goal = mpc.problem.r_dw_w.copy()
        self.fallbacks = 0
        self._proc = ctx.Process(target=_serve_policy, args=(mpc, child, os.getpid()), name="upright-mpc", daemon=True)
        self._proc.start()
        child.close()

    def send(self, t: float, x_hat: np.ndarray, reference=None) -> None:
        """Start an update from x̂ (3 nq,) at robot time t [s]; ``reference``: a task's per-node
        reference for it (:meth:`upright_cli.mpc.MPC.set_reference`'s arguments), or None."""
        self._conn.send(("update", t, x_hat, reference))

    def ready(self, timeout: float) -> bool:
        """Whether the update's result has come, waiting up to ``timeout`` [s] for it."""
        return self._conn.poll(max(0.0, timeout))

    def receive(self):
        """(UpdateResult, Plan or None) of the update started; raises UprightError if it raised."""
        kind, *got = self._conn.recv()
        if kind == "error":
            raise UprightError(got[0])
        res, plan, self.fallbacks = got
        return res, plan

    def set_goal(self, r_dw_w: np.ndarray) -> None:
        self._conn.send(("goal", np.asarray(r_dw_w, float)))
        self.goal = np.asarray(r_dw_w, float).copy()

    def close(self) -> None:
        try:
            self._conn.send(("stop",))
        except (OSError, BrokenPipeError):
            pass
        self._proc.join(2.0)
        if self._proc.is_alive():
            self._proc.kill()


def _serve_policy(mpc, conn, parent: int) -> None:
    import signal as _signal

    _signal.signal(_signal.SIGINT, _signal.SIG_IGN)  # the controller's own process handles Ctrl-C
    # a SIGKILLed controller cannot close the pipe, and a forked child holds the controller's end
    # of it too, so no EOF would ever come: it dies with its parent instead (a test's killed
    # controller left its MPC process running)
    _signal.signal(_signal.SIGTERM, _signal.SIG_DFL)
    die_with_parent(parent)
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg[0] == "stop":
            return
        if msg[0] == "goal":
            mpc.set_goal(msg[1])
            continue
        try:
            if msg[3] is not None:
                mpc.set_reference(*msg[3])
            res = mpc.update(msg[1], msg[2])
            conn.send(("ok", res, mpc.plan_ if res.success else None, mpc.fallbacks))
        except Exception as exc:  # never lose the run to one update
            conn.send(("error", f"{type(exc).__name__}: {exc}"))


class ServerGone(UprightError):
    """The server stopped answering."""


class Controller:
    """One controller run (see the module docstring).

    mpc: a :class:`PolicyProcess` (or anything with its update, set_goal, goal, fallbacks); robot: its RobotModel; sock: a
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
        self.stopping: str | None = None  # a signal's name: brake, then leave
        self.pending_goal: tuple[np.ndarray, str] | None = None  # r_dw_w (3,) [m] and what it was given as
        self.q0 = robot.home  # where the robot was when this controller took over (goals are offsets from it)
        self.task, self.configs = None, None  # a TaskRun or None; (config as given, the MPC's): what a task must fit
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
            if msg.kind in (P.Kind.GOAL, P.Kind.TASK):
                _order(self, msg)
                continue
            if msg.kind != P.Kind.STATE:
                continue
            with self.lock:
                newest = self.state[0] if self.state is not None else -math.inf
                if msg.stamp <= newest or msg.seq <= self.last_state_seq:
                    self.stale_states += 1
                    continue
                if self.last_state_local is not None:
                    self.offset += CLOCK_SLEW * (now - self.last_state_local)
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

    # -- the loop ---------------------------------------------------------------------------

    def _integrate(self, tau: float) -> None:
        """The commands integrated from ``self.tau`` to robot time tau [s] at :data:`H` steps."""
        n = int(round((tau - self.tau) / H))
        if n > 200:  # a stall: what was due long ago is not worth replaying
            self.tau += (n - 200) * H
            n = 200
        if n > 0 and not self.stopping:  # the plan's jerks for all n steps at once, where it covers them all
            U, brake = jerks_of_plans([(self.plan, -math.inf)], self.tau + H * np.arange(n), self.nq)
            if not brake.any():
                self.cmd, self.tau, n = self.cmd.ahead(U), self.tau + n * H, 0  # (closed form where no limit is met)
        for _ in range(max(0, n)):
            u = None if self.stopping else jerk_from_plan(self.plan, self.tau, self.nq)
            self.cmd.step(u)
            self.tau += H

    def run(self, q0: np.ndarray) -> str:
        """Command the robot until the server stops (``"stopped"``), a signal brakes it to rest
        (``"interrupted"``); raises :class:`ServerGone` when the server goes silent."""
        t_start = time.monotonic()
        self.q0 = np.asarray(q0, float)
        self.cmd = Commands(q0, self.robot.limits, H)
        while self.state is None:  # the first state fixes the clock
            if time.monotonic() - t_start > self.s.server_timeout:
                raise ServerGone(f"the robot server at {self.sock.address} welcomed this controller but sent no state "
                                 f"for {self.s.server_timeout:g} s")
            if self.sock.poll(5) and not self._take():
                return "stopped"
        self.tau = self.state[0]
        return self._loop()

    def _loop(self) -> str:
        """One thread, three timers: a command every 1/command_rate, an update every period
        (sent to the policy process; its result is picked up when it comes), the server's
        silence. The socket is read when a command or an update is due, so the thread wakes
        at about 325 Hz, not at the state rate."""
        period, P_ = 1.0 / self.s.command_rate, self.s.period
        T0 = next_cmd = time.monotonic()
        k = 0  # the update due next is due at T0 + k P_
        busy = None  # (due, start, stamp, age) of the update in progress
        last_sent = None
        while True:
            now = time.monotonic()
            due = T0 + k * P_
            wake = min(next_cmd, due) if busy is None else next_cmd
            if busy is not None and self.mpc.ready(max(0.0, wake - now)):
                busy = self._result(busy)
                k = max(k + 1, math.ceil((time.monotonic() - T0) / P_ - 1e-9))
                continue
            if busy is None and wake > now:
                time.sleep(wake - now)
            now = time.monotonic()
            if not self._take():
                return "stopped"
            if now - self.last_state_local > self.s.server_timeout:
                raise ServerGone(f"the robot server at {self.sock.address} stopped sending state (none for "
                                 f"{now - self.last_state_local:.2f} s)")
            if busy is None and now >= due and not self.stopping:
                busy = self._start_update(due, now)
                if busy is None:
                    k += 1
            if now >= next_cmd:
                v = self._command(now)
                if last_sent is not None:
                    self.gaps.append(now - last_sent)
                last_sent = now
                if self.stopping and np.all(np.abs(v) <= AT_REST):
                    self._send(P.Kind.COMMAND, np.zeros(self.nq), stamp=now - self.offset)
                    self._send(P.Kind.BYE)
                    return "interrupted"
                next_cmd = max(next_cmd + period, now)  # behind by more than a period: the next one now

    def _start_update(self, due: float, now: float):
        with self.lock:
            goal, self.pending_goal = self.pending_goal, None
        if goal is not None:  # a goal ends a task
            stop_task(self, now - self.offset)
            self.mpc.set_goal(goal[0])
            if self.log is not None:
                t = now - self.offset
                self.log.write("/runtime/events", t, {"t": t, "source": "controller", "event": "goal", "detail": goal[1]})
        stamp, q, v, _ = self.state
        self.mpc.send(stamp, np.r_[q, v, self.cmd.a], task_reference(self, stamp, q))
        return (due, now, stamp, max(0.0, (now - self.offset) - stamp))  # < 0: the leaky offset a little high

    def _result(self, busy):
        """The update in progress has its result: the plan takes effect (unless the watchdog has
        the robot), the update is accounted; returns None (no update in progress)."""
        due, start, stamp, age = busy
        try:
            res, plan = self.mpc.receive()
        except UprightError as exc:  # never lose the run to one update
            self.say(f"policy update failed: {exc}")
            res = plan = None
        done = time.monotonic()
        late = done > due + self.s.period
        wall = done - start
        if plan is not None and self.state[3] == 0:
            self.plan = plan
        self.updates.append((stamp, wall))
        self.starts.append(start)
        self.ages.append(age)
        self.failures += res is None or not res.success
        self.misses += late
        if res is not None and self.log is not None:
            self.log.write("/mpc/stats", stamp, mpc_stats(stamp, res, wall, done - self.offset, stamp,
                                                          state_age_ms=age * 1e3, deadline_missed=late))
            self.log.flush()
        return None

    def _command(self, now: float) -> np.ndarray:
        tau = now - self.offset
        self._integrate(tau)
        v, a = self.cmd.v.copy(), self.cmd.a.copy()
        braking = self.plan is None or not self.plan.covers(tau)
        self._send(P.Kind.COMMAND, v, stamp=tau)
        self.commands_sent += 1
        if self.log is not None:
            self.log.write("/controller/command", tau, {"t": tau, "v": v, "a": a, "braking": bool(braking)})
        return v

    def on_signal(self, signum, frame) -> None:
        if self.stopping is None:
            self.stopping = signal.Signals(signum).name
            self.say(f"{self.stopping}: braking the robot to rest, then leaving")



def task_reference(self, stamp: float, q: np.ndarray):
    """The task's reference for the update from the state measured at robot time ``stamp`` [s]
    (the task's time: 0 when the controller took over), its progress observed at the measured
    q (nq,) first and the reference logged; None without a task."""
    if self.task is None or self.task.stopped_at is not None:
        return None
    self.task.observe(stamp, self.robot.ee_pose(q)[0], q)
    reference = self.task.reference(stamp)
    if self.log is not None:
        self.log.write("/task/reference", stamp, self.task.log_message(stamp, reference[0], reference[1]))
    return reference


def set_goal_offset(self, offset: tuple[float, float, float], source: str) -> bool:
    """A new goal for the EE, as an offset (3,) [m, world] from where it was when this
    controller took over (``--goal``'s meaning), taken by the next update; ``source``
    (``stdin``, ``message``) is logged with it. False (and a line saying why) when the
    offset is outside ``--goal``'s bounds."""
    from ..robot import goal_from_offset
    from ..sim.options import OPTIONS

    text = OPTIONS["goal"].text(offset)
    problem = OPTIONS["goal"].problem(offset)
    if problem:
        self.say(f"goal {text} from {source} ignored: {problem}")
        return False
    with self.lock:  # (stdin's goals come from a thread of their own; the loop logs the goal when it takes it)
        self.pending_goal = (goal_from_offset(self.robot, offset, self.q0), f"{text} from {source}")
    self.say(f"new goal offset {text} (from {source})")
    return True


def _order(self, msg: P.Message) -> None:
    """A GOAL or TASK message, taken as `upright goal` and `upright task` sent it."""
    if msg.kind == P.Kind.TASK:
        set_task(self, msg.text, "message")
    else:
        set_goal_offset(self, tuple(float(x) for x in msg.arrays[0]), "message")


def set_task(self, text: str, source: str) -> bool:
    """A task's text (a TASK message's) to follow from the robot's newest state on, from the
    next update; ``source`` is logged with it. False (and a line saying why, also logged) when
    it does not parse or needs other weights than the MPC's (a joint path's joint weight, a tray
    path's tray weight: constant parts of the QP, fixed when the controller started — start it
    with a task of that kind, ``upright control --task``)."""
    from ..tasks import start_task
    from ..tasks.files import parse_task

    stamp, q = (self.state[0], self.state[1]) if self.state is not None else (0.0, self.q0)
    given, running = self.configs
    try:
        run, cfg = start_task(parse_task(text, f"task from {source}"), self.robot, given, q, t0=stamp)
        if cfg.weights != running.weights:
            raise UprightError(f"a {run.spec.kind} task needs other weights than this controller's MPC has "
                               f"({cfg.weights} against {running.weights}); start `upright control --task` with one")
    except UprightError as exc:
        self.say(f"task from {source} ignored: {exc}")
        _event(self, stamp, "task ignored", str(exc))
        return False
    stop_task(self, stamp)
    self.task = run
    self.say(f"new {run.spec.kind} task from {source}, from t = {stamp:.2f} s")
    _event(self, stamp, "task", f"{run.spec.kind} from {source}")
    return True


def _event(self, t: float, event: str, detail: str) -> None:
    """A controller's ``/runtime/events`` record at robot time t [s] (none without a log)."""
    if self.log is not None:
        self.log.write("/runtime/events", t, {"t": t, "source": "controller", "event": event, "detail": detail})


def stop_task(self, t: float) -> None:
    """The task (if any) stops at robot time t [s]: a goal given meanwhile replaces it."""
    if self.task is not None and self.task.stopped_at is None:
        self.task.stopped_at = t
        self.say(f"task {self.task.task.source} stopped at {t:.2f} s: a goal replaces it")


def _task_summary(self) -> dict:
    """The summary's ``task`` block and the tray's distance from where the task ends, at the
    last measured state [m] (the server's own goal distance is its --goal's); empty without a task."""
    if self.task is None:
        return {}
    q = self.state[1] if self.state is not None else self.q0
    return {"task": self.task.summary(), "task_distance_m": float(np.linalg.norm(self.robot.ee_pose(q)[0]
                                                                                - self.task.final_point))}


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


def controller_summary(self) -> dict:
    """The controller's side of the run: the ``realtime`` block and the compute times."""
    from ..sim.summary import compute_summaries

    compute_ms, compute_ms_all = compute_summaries(self.updates)
    return {
        "end": self.end, "updates": len(self.updates), "failed_updates": self.failures,
        "fallback_updates": self.mpc.fallbacks, "compute_ms": compute_ms, "compute_ms_all": compute_ms_all,
        "goal_w": self.mpc.goal.tolist(),
        **_task_summary(self),
        "realtime": {
            "period_ms": spread(np.diff(self.starts) * 1e3), "deadline_misses": self.misses,
            "updates": len(self.updates), "state_age_ms": spread(np.array(self.ages) * 1e3),
            "command_gaps_ms": spread(np.array(self.gaps) * 1e3), "stale_states": self.stale_states,
            "commands_sent": self.commands_sent, "resets": self.resets}}
