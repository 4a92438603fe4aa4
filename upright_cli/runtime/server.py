"""The robot server: the robot side of the interface, on the wall clock (docs/design.md §Runtime).

One thread, one tick every ``tick`` [s] (1 ms) of wall time, from the moment a controller
takes over (robot time 0) for ``duration`` [s]:

1. every message waiting is taken in (:meth:`RobotServer._take`, once a state period): a HELLO from a new controller
   is welcomed if none is active and refused if one is; a COMMAND from the active controller
   whose seq is newer than the last is *fresh*; a GOAL from any peer is forwarded to the active
   controller (:func:`_goal`); anything else — another version or size,
   numbers that are not finite, an old seq, a peer that is not the active controller — is
   dropped and counted under its reason, and never moves the robot;
2. the velocity to hold (:meth:`RobotServer._velocity`): the latest fresh command clipped to
   the robot's limits (|v| ≤ v_max; a joint at the end of its range may only move back), or,
   once no fresh command came for ``watchdog`` [s], the **watchdog's braking**: every joint to
   rest within its acceleration and jerk limits, from the velocity and acceleration it had
   (the command guard's braking, :meth:`~upright_cli.sim.commands.Commands.brake_jerk`),
   until every |v| ≤ :data:`AT_REST` [rad/s or m/s], then zero. Commands that return take
   over again only if they are within ``a_max · RESUME_S`` of the velocity held (a controller
   that comes back resets its commands to the measured state first);
3. the driver is commanded and advanced one tick; every ``state_period`` [s] the measured
   q, v are sent to the active controller, stamped with the robot time. The ticks of one state
   period run as a burst at its end (a robot's state is read when it is sent; the loop wakes at
   the state rate, not at 1 kHz: on this project's 2-core virtual machines every wake-up costs
   the hypervisor's time too);
4. every 10 ms the state, the command held and the driver's own records are logged.

A tick that runs more than a state period late is counted (``late_ticks``); the loop catches up,
never skipping a tick, so a simulated robot on a loaded machine runs behind the wall clock for a
while (the largest lag is ``max_lag_ms``). At the end the active
controller gets STOP and the summary is logged (and printed with ``--json``).
"""

from __future__ import annotations

import signal
import sys
import time
from collections import deque
from dataclasses import asdict, dataclass, field

import numpy as np

from ..sim.commands import Commands
from . import protocol as P

#: A joint slower than this is at rest [rad/s or m/s] (braking's approach is exponential).
AT_REST = 0.005
#: Commands that return after a watchdog stop take over only within a_max · RESUME_S of the
#: velocity held [s].
RESUME_S = 0.02
#: How often the server logs [s].
LOG_PERIOD = 0.01


@dataclass(frozen=True)
class ServerSettings:
    """duration: robot time to run for [s]; watchdog: longest wait for a fresh command before
    braking [s]; state_period [s]; tick: the loop's period [s]; wait: longest wait for the
    first controller [s]; release: how long an active controller that sends nothing keeps its
    place against another's HELLO [s]."""

    duration: float = 10.0
    watchdog: float = 0.05
    state_period: float = 0.002
    tick: float = 0.001
    wait: float = 60.0
    release: float = 1.0


@dataclass
class ServerStats:
    """What the server counted over its run (its summary)."""

    ticks: int = 0
    late_ticks: int = 0
    max_lag_ms: float = 0.0  # the robot clock's largest lag behind the wall clock [ms]
    states_sent: int = 0
    commands: int = 0  # fresh commands taken
    clipped_commands: int = 0
    watchdog_stops: int = 0
    braking_s: float = 0.0
    resume_refused: int = 0
    stale_injected: int = 0  # stale states sent on purpose (--echo-stale)
    controllers: int = 0  # controllers welcomed
    goals: int = 0  # new goals and tasks forwarded to the controller
    dropped: dict[str, int] = field(default_factory=dict)  # messages dropped, by reason
    events: list[dict] = field(default_factory=list)  # watchdog stops: when they fired, how long and far they braked


class RobotServer:
    """The server loop over one driver and one socket (see the module docstring).

    driver: a :class:`~upright_cli.runtime.drivers.Driver`; robot: its RobotModel; sock: a
    :class:`~upright_cli.runtime.transport.ServerSocket`; log: a RunLogWriter (or None);
    scene: a FoxgloveScene for the log's 3-D content (or None); say: where a log line goes.
    """

    def __init__(self, driver, robot, sock, settings: ServerSettings, log=None, scene=None, say=None):
        self.driver, self.robot, self.sock, self.s = driver, robot, sock, settings
        self.log, self.scene = log, scene
        self.say = say or (lambda line: print(f"robot-server: {line}", file=sys.stderr, flush=True))
        self.nq, self.lim = robot.nq, robot.limits
        self.digest = P.robot_digest(robot.joint_names)
        self.stats = ServerStats()
        self.active: bytes | None = None
        self.last_seq = 0
        self.last_fresh = -np.inf  # wall time [s, since t0] of the last fresh command (-inf: none yet)
        self.last_heard = -np.inf
        self.v_cmd = np.zeros(self.nq)  # the fresh command in force, clipped
        self.pending: deque[tuple[float, np.ndarray]] = deque()  # fresh commands not yet due: (robot time, v)
        self.v_held = np.zeros(self.nq)  # what the driver holds now
        self.a_held = np.zeros(self.nq)  # its rate of change over the last tick [per s]
        self.brake: Commands | None = None  # the watchdog's braking, while it brakes
        self.brake_from: dict | None = None
        self.clipping = False
        self.seq = 0
        self.t = 0.0
        self.stopping: str | None = None  # why the loop ends early (a signal)

    def _drop(self, reason: str) -> None:
        self.stats.dropped[reason] = self.stats.dropped.get(reason, 0) + 1

    def _send(self, peer: bytes, kind: P.Kind, *arrays, flags: int = 0) -> None:
        self.seq += 1
        self.sock.send(peer, P.encode(kind, self.seq, self.t, *arrays, flags=flags, nq=self.nq))

    def _take(self, now: float) -> None:
        """Every message waiting (see the module docstring)."""
        while (got := self.sock.receive()) is not None:
            peer, frame = got
            try:
                msg = P.decode(frame, self.nq)
            except P.BadMessage as exc:
                self._drop(exc.reason)
                continue
            if msg.kind == P.Kind.HELLO:
                _hello(self, peer, msg, now)
            elif msg.kind in (P.Kind.GOAL, P.Kind.TASK):
                _goal(self, peer, msg)
            elif peer != self.active:
                self._drop("not_active")
            elif msg.kind == P.Kind.COMMAND:
                if msg.seq <= self.last_seq:
                    self._drop("stale")
                    continue
                self.last_seq, self.last_heard = msg.seq, now
                self._command(msg.arrays[0], now, msg.stamp)
            elif msg.kind == P.Kind.BYE:
                self.say(f"t={self.t:.3f} s: the controller left")
                self.active, self.last_fresh = None, -np.inf
                self.pending.clear()
                self._start_braking("left")
            else:
                self._drop("kind")

    def _command(self, v: np.ndarray, now: float, stamp: float) -> None:
        """A fresh command, sent for robot time ``stamp`` [s] and received at ``now`` [s of wall
        time since the start]: clipped to the limits; after a watchdog stop it takes over only
        near the velocity held. It is held from robot time min(stamp, now): at once on a robot
        that keeps up with the wall clock; on a simulated one that fell behind it, when the
        simulation reaches the time it was sent for, so that catching up replays the commands
        as the controller timed them instead of holding the newest over the past."""
        q, _ = self.driver.read()
        clipped = np.clip(v, -self.lim.v_max, self.lim.v_max)
        clipped = np.where(((q >= self.lim.q_max) & (clipped > 0)) | ((q <= self.lim.q_min) & (clipped < 0)), 0.0, clipped)
        if np.any(clipped != v):
            self.stats.clipped_commands += 1
            if not self.clipping:
                j = int(np.argmax(np.abs(clipped - v)))
                self.say(f"t={self.t:.3f} s: command clipped to the robot's limits (joint {self.robot.joint_names[j]}: "
                         f"{v[j]:.4g} -> {clipped[j]:.4g}); further clips are counted")
            self.clipping = True
        else:
            self.clipping = False
        if self.brake is not None:
            if np.any(np.abs(clipped - self.v_held) > self.lim.a_max * RESUME_S):
                self.stats.resume_refused += 1
                return
            self._end_braking("commands returned")
        self.pending.append((min(stamp, now), clipped))
        self.last_fresh = now
        self.stats.commands += 1

    def _start_braking(self, why: str) -> None:
        if self.brake is not None:
            return
        q, _ = self.driver.read()
        self.brake = Commands(q, self.lim, self.s.tick)
        self.brake.v = self.v_held.copy()
        self.brake.a = np.clip(self.a_held, -self.lim.a_max, self.lim.a_max)
        tray = getattr(self.driver, "tray_position", None)  # a simulated robot knows where its tray is
        self.brake_from = {"t": self.t, "why": why, "q": q, "tray": tray() if tray else None}
        if why == "watchdog":
            self.stats.watchdog_stops += 1
            self.say(f"t={self.t:.3f} s: watchdog: no fresh command for {self.s.watchdog * 1e3:.0f} ms; braking every "
                     "joint to rest")
        self._event("braking", why)

    def _end_braking(self, why: str) -> None:
        if not self.brake_from.get("recorded"):
            _braked(self, why)
        self.say(f"t={self.t:.3f} s: braking ended ({why}) after {self.t - self.brake_from['t']:.3f} s")
        self._event("braking_ended", why)
        self.brake = self.brake_from = None

    def _event(self, event: str, detail: str) -> None:
        if self.log is not None:
            self.log.write("/runtime/events", self.t, {"t": self.t, "source": "server", "event": event, "detail": detail})

    def _velocity(self, now: float) -> np.ndarray:
        """The velocity (nq,) to hold for the next tick."""
        while self.pending and self.pending[0][0] <= self.t + 1e-9:
            self.v_cmd = self.pending.popleft()[1]
        if self.brake is None and np.isfinite(self.last_fresh) and now - self.last_fresh > self.s.watchdog:
            self._start_braking("watchdog")
        if self.brake is None and self.stopping is not None:
            self._start_braking(self.stopping)
        if self.brake is None:
            return self.v_cmd
        self.stats.braking_s += self.s.tick
        if np.all(np.abs(self.brake.v) <= AT_REST):
            if np.any(self.brake.v != 0):
                self.brake.v[:] = 0.0
                self.brake.a[:] = 0.0
                self.say(f"t={self.t:.3f} s: robot at rest after braking {self.t - self.brake_from['t']:.3f} s")
                _braked(self, "at rest")
                self._event("at_rest", self.brake_from["why"])
            self.v_cmd = np.zeros(self.nq)
            return self.brake.v
        self.brake.step(None)
        return self.brake.v

    def state_flags(self) -> int:
        if self.brake is None:
            return 0
        return P.STOPPED if np.all(self.brake.v == 0) else P.BRAKING

    def run(self) -> ServerStats:
        """Wait for a controller, then run ``duration`` of robot time on the wall clock."""
        s, stats = self.s, self.stats
        if not _wait_for_controller(self):
            return stats
        self.driver.start(self.log, 0.0)
        if self.scene is not None and self.log is not None:
            self.scene.start(self.log)
        n_ticks = int(round(s.duration / s.tick))
        state_every = max(1, int(round(s.state_period / s.tick)))
        log_every = max(1, int(round(LOG_PERIOD / s.tick)))
        t0 = time.monotonic()
        for k in range(n_ticks + 1):
            self.t = k * s.tick
            if k % log_every == 0:
                _record(self)
            if k == n_ticks or (self.stopping is not None and self.brake is not None
                                and np.all(self.brake.v == 0)):
                break
            if k % state_every == 0:  # ticks run in bursts of one state period: half the wake-ups of 1 kHz
                due = t0 + (k + state_every - 1) * s.tick
                while (wait := due - time.monotonic()) > 0:
                    time.sleep(wait)
            now = time.monotonic() - t0
            if k * s.tick - now < -s.tick * state_every:
                stats.late_ticks += 1
            if k % state_every == 0:  # messages once a burst: a command waits at most a state period
                stats.max_lag_ms = max(stats.max_lag_ms, (now - (k + state_every - 1) * s.tick) * 1e3)
                self._take(now)
            v = self._velocity(now)
            self.a_held = (v - self.v_held) / s.tick
            self.v_held = np.array(v, dtype=float)
            self.driver.command(self.v_held)
            self.driver.advance()
            stats.ticks += 1
            if (k + 1) % state_every == 0 and self.active is not None:
                self.t = (k + 1) * s.tick
                self._send_state()
        if self.brake is not None:
            self._end_braking("run ended")
        if self.active is not None:
            for _ in range(3):  # a lost STOP only costs the controller its timeout
                self._send(self.active, P.Kind.STOP)
        return stats

    def _send_state(self) -> None:
        q, qd = self.driver.read()
        self.seq += 1
        frame = P.encode(P.Kind.STATE, self.seq, self.t, q, qd, flags=self.state_flags())
        self.sock.send(self.active, frame)
        self.stats.states_sent += 1
        p = getattr(self, "_stale_p", 0.0)
        if p > 0:
            self._sent = (self._sent + [frame])[-11:]
            if self._stale_rng.random() < p:
                self.sock.send(self.active, frame)
                self.sock.send(self.active, self._sent[0])
                self.stats.stale_injected += 2



def _hello(self, peer: bytes, msg: P.Message, now: float) -> None:
    if msg.flags != self.digest:
        self._drop("robot")
        self.sock.send(peer, P.encode(P.Kind.REFUSED, 0, self.t, flags=P.Refusal.ROBOT, nq=self.nq))
        return
    if peer == self.active:  # its WELCOME was lost: again
        self._send(peer, P.Kind.WELCOME, self.driver.read()[0], flags=self.digest)
        return
    if self.active is not None and now - self.last_heard < self.s.release:
        self._drop("busy")
        self.sock.send(peer, P.encode(P.Kind.REFUSED, 0, self.t, flags=P.Refusal.BUSY, nq=self.nq))
        return
    self.active, self.last_seq, self.last_heard, self.last_fresh = peer, 0, now, -np.inf
    self.stats.controllers += 1
    self.say(f"t={self.t:.3f} s: controller {self.stats.controllers} took over")
    self._send(peer, P.Kind.WELCOME, self.driver.read()[0], flags=self.digest)

def _braked(self, ended: str) -> None:
    """Record a braking that ended (``ended``: at rest, or why not): when it began, why, how long
    it took [s], how far each joint and (a simulated robot's) the tray travelled meanwhile."""
    b = self.brake_from
    q, _ = self.driver.read()
    tray = getattr(self.driver, "tray_position", None)
    self.stats.events.append({
        "t": b["t"], "why": b["why"], "ended": ended, "braking_s": self.t - b["t"],
        "joint_travel": np.abs(q - b["q"]).tolist(),
        "tray_travel_m": float(np.linalg.norm(tray() - b["tray"])) if tray else None})
    b["recorded"] = True


def _goal(self, peer: bytes, msg: P.Message) -> None:
    """A new goal or task from any peer (a goal or task client, or the controller's own user):
    forwarded to the active controller and echoed to the sender, or refused when no controller
    is active."""
    if self.active is None:
        self._drop("no_controller")
        self.sock.send(peer, P.encode(P.Kind.REFUSED, 0, self.t, flags=P.Refusal.NO_CONTROLLER, nq=self.nq))
        return
    self.stats.goals += 1
    if msg.kind == P.Kind.TASK:
        self.say(f"t={self.t:.3f} s: a task ({len(msg.text)} characters) for the controller")
        self._event("task", f"{len(msg.text)} characters")
        frame = P.encode_text(P.Kind.TASK, self.seq + 1, self.t, msg.text)
    else:
        from ..sim.options import OPTIONS

        g = OPTIONS["goal"].text(msg.arrays[0])
        self.say(f"t={self.t:.3f} s: new goal offset {g} for the controller")
        self._event("goal", g)
        frame = P.encode(P.Kind.GOAL, self.seq + 1, self.t, msg.arrays[0], nq=self.nq)
    self.seq += 1
    for to in {self.active, peer}:  # one message, to the controller and (once) to the sender
        self.sock.send(to, frame)


def _record(self) -> None:
    if self.log is None:
        return
    q, v = self.driver.read()
    t = self.t
    self.log.write("/robot/state", t, {"t": t, "q": q, "v": v, "a": self.a_held})
    self.log.write("/robot/command", t, {"t": t, "v": self.v_held, "a": self.a_held, "u": np.zeros(self.nq),
                                         "limited": self.clipping, "braking": self.brake is not None})
    if self.scene is not None:
        self.scene.control_step(self.log, t, q)
    self.driver.record(self.log, t)
    self.log.flush()

def server_summary(self) -> dict:
    d = asdict(self.stats)
    if self.sock.zap is not None:
        d["dropped"]["unauthenticated"] = self.sock.zap.refused
    d["duration_s"] = self.t
    d["interrupted"] = self.stopping
    return d

def echo_stale_states(self, probability: float, seed: int) -> None:
    """Fault injection: after a state, with ``probability``, the same message again and the
    one sent 20 ms before (a duplicated and a delayed state; the controller must ignore both)."""
    self._stale_rng = np.random.default_rng([seed, 7])
    self._stale_p = probability
    self._sent: list[bytes] = []

def _wait_for_controller(self) -> bool:
    """Until a controller takes over (True) or ``wait`` [s] pass (False)."""
    t_end = time.monotonic() + self.s.wait
    while self.active is None:
        if self.stopping is not None or time.monotonic() > t_end:
            return False
        if self.sock.poll(20):
            self._take(0.0)
    return True


def stop_on_signal(self, signum, frame) -> None:
    """SIGINT / SIGTERM: brake the robot to rest, then end the run."""
    if self.stopping is None:
        self.stopping = signal.Signals(signum).name
        self.say(f"{self.stopping}: braking to rest, then stopping")
