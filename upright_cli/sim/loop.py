"""The run loop: PyBullet stepped at 1 kHz, the MPC updated every control period, the metrics
tracked and everything logged (docs/design.md §One control step and the metrics,
§Interruptions and failures).

- Every ``control_period`` (10 ms) of simulated time the MPC is updated from
  x̂ = [measured q, measured v, commanded a] (3 nq,). Between updates the plan's jerk u (nq,)
  is integrated exactly into the commands at every physics step, held inside the robot's
  limits, and once the plan in force has run out the commands brake to rest
  (:mod:`upright_cli.sim.commands`).
- ``latency="measured"`` applies each new plan only once its measured compute time has
  elapsed in simulated time (the next update waits for the previous one); a number is a fixed
  delay [s]; ``"none"`` applies it at once.
- A tracking lag filters what the joint servos get; a base vibration adds a velocity [m/s] to
  the base's x, y (a physical disturbance, not a command) (:mod:`upright_cli.disturbances`).
- After every physics step: each object's error and drop (:mod:`upright_cli.sim.metrics`) and
  the scenario's events (:mod:`upright_cli.sim.tracker`).
- Compute time is the wall time of the whole policy update call.
- Ctrl-C or SIGTERM end the run early with a complete, readable log (its summary marked
  ``interrupted``); more signals while the log is finished are ignored.

``sim`` is a set-up :class:`~upright_cli.sim.simulation.Simulation`.
"""

from __future__ import annotations

import math
import os
import signal
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from .. import __version__
from ..disturbances import measured_vibration
from .commands import Commands
from .metrics import ObjectMetrics
from .naming import run_log_file
from .servo import ServoReferences
from .summary import SimSummary, compute_summaries
from .tracker import ScenarioTracker, obstacle_meta


class _Interrupt(BaseException):
    """SIGTERM, raised like KeyboardInterrupt so no ``except Exception`` on the way swallows it."""


def _ignore(signum, frame) -> None:
    """The handler of a signal that comes after the run was interrupted."""


class _Signals:
    """The run's SIGTERM and SIGINT handling. The first signal raises (:class:`_Interrupt` or
    KeyboardInterrupt) and silences both at once: a second one inside the interruption's handler
    would escape it (a campaign worker can get SIGTERM twice: from the campaign and as its
    parent dies). Between :meth:`hold` and :meth:`release` a signal is only noted, and raised on
    release — a signal mask would not do: another thread (BLAS, PyBullet) may take a
    process-directed signal the main thread blocks, and Python runs the handler anyway."""

    def __init__(self):
        self.saved: dict = {}
        self.holding = False
        self.pending: type[BaseException] | None = None

    def install(self) -> None:
        try:
            if os.name == "posix":
                self.saved[signal.SIGTERM] = signal.signal(signal.SIGTERM, self._on_term)
            if signal.getsignal(signal.SIGINT) is signal.default_int_handler:  # leave others' handlers be
                self.saved[signal.SIGINT] = signal.signal(signal.SIGINT, self._on_int)
        except ValueError:  # not the main thread: signals are not ours to handle
            pass

    def restore(self) -> None:
        for sig, handler in self.saved.items():
            signal.signal(sig, handler)

    def quiet(self) -> None:
        """Later signals do nothing (a handler that does nothing, not SIG_IGN: a signal already
        delivered but not yet handled would make Python print "ignored due to race condition")."""
        for sig in self.saved:
            signal.signal(sig, _ignore)

    def hold(self) -> None:
        self.holding = True

    def release(self) -> None:
        """End :meth:`hold`: a signal that came meanwhile is raised here."""
        self.holding = False
        if self.pending is not None:
            self.quiet()
            raise self.pending()

    def _raise(self, exc: type[BaseException]) -> None:
        if self.holding:
            self.pending = self.pending or exc
            return
        self.quiet()
        raise exc()

    def _on_term(self, signum, frame) -> None:
        self._raise(_Interrupt)

    def _on_int(self, signum, frame) -> None:
        self._raise(KeyboardInterrupt)


def simulate(sim, on_progress) -> SimSummary:
    """The run with its signal handling (:class:`_Signals`): SIGTERM ends it like Ctrl-C, and
    whatever happens the caller gets its own SIGTERM and SIGINT handlers back."""
    signals = _Signals()
    signals.install()
    try:
        return _run_logged(sim, on_progress, signals)
    finally:
        signals.restore()


def _log_file(sim) -> Path:
    """The run's log (:func:`~upright_cli.sim.naming.run_log_file`)."""
    return run_log_file(sim.opt, sim.robot.name, sim.arr.name, sim.cfg.mode)


def _resolved_config(sim) -> dict:
    """The log's ``config`` metadata: the options and everything the set-up resolved from them."""
    opt, arr, cfg, mpc = sim.opt, sim.arr, sim.cfg, sim.mpc
    return {"options": asdict(opt), "arrangement_file": str(sim.arr_path), "arrangement": arr.name, "mode": cfg.mode,
            "robot": sim.robot.name, "robot_file": sim.robot.description.source, "joint_names": list(sim.robot.joint_names),
            "goal_offset": list(opt.goal), "goal_w": sim.r_d.tolist(), "solver": mpc.solver_name,
            "controller": cfg.model_dump(), "seed": opt.seed, "friction_sim": sim.mu, "version": __version__,
            "balancing_formulation": "cone" if mpc.cone else "forces",
            "scenario": sim.scenario.source if sim.scenario else None,
            "task": sim.task.task.source if sim.task else None,
            "obstacles": obstacle_meta(sim),
            "disturbances": sim.disturbances.as_dict() | {"drawn": sim.body_errors.as_dict()}}


def _run_logged(sim, on_progress, signals: _Signals) -> SimSummary:
    """Open the log (signals held meanwhile), run the loop until its end or an interruption,
    and log the summary."""
    from ..log import RunLogWriter
    from ..scene import FoxgloveScene

    path = _log_file(sim)
    resolved = _resolved_config(sim)
    t_wall0 = time.perf_counter()
    tracker = ScenarioTracker(sim)
    sim.log_file = path
    # the log comes into being with its config and attachments, signals held meanwhile: an
    # interruption finds either no log or one whose summary it can write
    signals.hold()  # (a run that fails here ends; simulate then restores the caller's handlers)
    with RunLogWriter(sim.write_to or path, sim.log_keys) as log:  # elsewhere for a remote worker; the log records path
        loop = scene = None
        try:
            log.metadata("config", resolved)
            log.attach("arrangement.yaml", "application/yaml", sim.arr.text.encode())
            log.attach("robot.yaml", "application/yaml", sim.robot.description.text.encode())
            signals.release()  # a signal held back is raised here, inside the handler below
            # the 3-D scene (meshes read and embedded) takes a moment: a Ctrl-C or SIGTERM during
            # it still ends the log with an interrupted run's summary
            scene = FoxgloveScene(sim.robot, sim.arr.bodies, resolved["obstacles"], sim.r_d)
            scene.start(log)  # robot description, fixed-joint transforms and scene entities, at t = 0
            loop = _ControlLoop(sim, tracker, log, scene, on_progress)
            loop.run()
        except (KeyboardInterrupt, _Interrupt):
            signals.quiet()
            if loop is None:  # stopped before the first step: a summary of the robot at rest
                loop = _ControlLoop(sim, tracker, log, scene, on_progress)
            loop.interrupted = True
        summary = loop.summary(path, resolved["disturbances"], t_wall0)
        final = summary.as_dict() | {"dropped_at": loop.dropped}
        log.write("/run/summary", loop.t, final)
        log.metadata("summary", {"summary": final})  # indexed: a report reads it without the messages
    return summary


class _ControlLoop:
    """One run's loop and its state between steps: the commands (:class:`Commands`)
    integrated from the plan in force, the plans waiting for their time to take effect, and
    what the run measures (largest object errors [m], drop times [s], update wall times [s])."""

    def __init__(self, sim, tracker: ScenarioTracker, log, scene, on_progress):
        opt = sim.opt
        self.sim, self.opt, self.world, self.mpc = sim, opt, sim.world, sim.mpc
        self.tracker, self.log, self.scene, self.on_progress = tracker, log, scene, on_progress
        self.h = opt.physics_dt
        self.steps_per_update = int(round(opt.control_period / opt.physics_dt))
        self.n_steps = int(round(opt.duration / opt.physics_dt))
        self.compute: list[tuple[float, float]] = []  # every update: (its time, its wall time) [s]
        self.failures = 0
        self.metrics = ObjectMetrics([b.name for b in sim.arr.bodies])
        self.dropped = self.metrics.dropped  # object: drop time [s]
        self.interrupted = False
        self.t = 0.0
        self.v_tray = []  # every physics step: the tray's velocity
        # the commands, at rest where the robot stands (made here: a run stopped before its
        # first step still has a summary, with nothing limited or braked)
        self.cmd = Commands(self.world.joint_state()[0], sim.robot.limits, self.h)
        self.servo = ServoReferences(opt.tracking_lag, opt.vibration, opt.seed, self.h, self.cmd.q, sim.robot.planar)
        self.ran_out_at: float | None = None  # when the plan in force first ran out [s]
        self._last_wall = 0.0  # the previous update's compute time [s] (measured latency's prediction)

    def run(self) -> None:
        """Every physics step to the run's end, each preceded by the control step due then."""
        self._start()
        for step in range(self.n_steps + 1):
            self.t = t = step * self.h
            if step == self.next_update and step < self.n_steps:
                self.control_step(step, t)
            while self.pending and t >= self.pending[0][1] - 1e-12:
                self.plan = self.pending.pop(0)[0]
            if step == self.n_steps:
                if self.on_progress:
                    self.on_progress(t)  # the bar ends at 100 %
                break
            self.physics_step(step, t)
            if self.on_progress and step % self.steps_per_update == 0:
                self.on_progress(t)

    def _start(self) -> None:
        """The state at t = 0: the objects' r(0), no plan, the disturbances' state."""
        world = self.world
        self.r_ew_w, self.C_we = world.tray_pose()
        self.metrics.start(self.r_ew_w, self.C_we, world.com_positions())
        self.plan, self.pending, self.next_update = None, [], 0  # pending: (plan, time it takes effect), in order
        self.tracker.physics_step(0.0, self.r_ew_w, self.C_we)  # launches at t = 0

    def control_step(self, step: int, t: float) -> None:
        """The MPC updated at t from x̂ = [measured q, measured v, commanded a] (or, with
        compensation, from x̂ predicted for when the plan takes effect); a successful plan
        queued for the time it takes effect; the state logged."""
        q, v = self.world.joint_state()
        self.tracker.control_step(t, q, self.log)
        w0 = time.perf_counter()
        lead = self._lead()
        t_plan, x_hat = (t, np.r_[q, v, self.cmd.a]) if lead == 0 else (t + lead, self._predicted(step, lead, q, v))
        task = self.sim.task
        if task is not None:  # the reference is the controller's work: timed with the update
            task.observe(t, self.r_ew_w, q)
            reference = task.reference(t_plan)
            self.mpc.set_reference(*reference)
        res = self.mpc.update(t_plan, x_hat)
        wall = time.perf_counter() - w0
        self._last_wall = wall
        self.compute.append((t, wall))
        self.failures += not res.success
        apply_at = t + self._delay(wall)
        if res.success:
            self.pending.append((self.mpc.plan_, apply_at))
        self.next_update = step + self._wait(wall)
        self.scene.control_step(self.log, t, q)
        if task is not None:
            self.log.write("/task/reference", t, task.log_message(t, reference[0], reference[1]))
        _log_control_step(self.log, t, q, v, self.cmd.a, self.world, self.r_ew_w, self.C_we, res, wall, apply_at,
                          self.metrics.err, self.dropped, t_plan)
        if res.success and step % (FORCES_EVERY * self.steps_per_update) == 0:  # after the update's timing
            try:
                self.log.write("/mpc/forces", t, forces_message(t, self.mpc, self.mpc.plan_))
            except Exception:  # noqa: BLE001 (a diagnostic's failure must not end a run: the message is left out)
                pass

    def _lead(self) -> float:
        """How far ahead [s] an update plans with latency compensation: the fixed latency, or
        with measured latency the previous update's compute time in whole physics steps
        (0 without compensation)."""
        latency = self.opt.latency
        if not self.opt.compensate_latency or latency == "none":
            return 0.0
        lead = self._last_wall if latency == "measured" else float(latency)
        return math.ceil(lead / self.h - 1e-9) * self.h

    def _predicted(self, step: int, lead: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The state [q, v, a] (3 nq,) expected ``lead`` [s] after physics step ``step``: the measured q, v plus the change
        the commands will make by then (each physics step's jerk from the plan that will be in
        force, the plans already queued included, through the same guard), and the commanded a
        then. The commands are the controller's own, so it knows them; the measured part
        carries the tracking error as it is now."""
        plans = [(self.plan, -math.inf)] + list(self.pending)
        # the times of the steps ahead exactly as the loop computes them (step · h): a plan's node
        # boundary then falls on the same step here as there
        taus = (step + np.arange(int(round(lead / self.h)))) * self.h
        U, brake = jerks_of_plans(plans, taus, len(q))
        if not brake.any():
            cmd = self.cmd.ahead(U)
        else:  # a plan runs out on the way: braking, step by step
            cmd = self.cmd.copy()
            for u, b in zip(U, brake):
                cmd.step(None if b else u)
        return np.r_[q + (cmd.q - self.cmd.q), v + (cmd.v - self.cmd.v), cmd.a]

    def _delay(self, wall: float) -> float:
        """The latency [s] between an update's state and its plan taking effect, for an update
        that took ``wall`` [s]."""
        latency = self.opt.latency
        return wall if latency == "measured" else 0.0 if latency == "none" else latency

    def _wait(self, wall: float) -> int:
        """Physics steps to the next update: one control period, or with measured latency as
        many whole periods as this update took."""
        if self.opt.latency == "measured":  # the next update starts when this one is done
            return self.steps_per_update * max(1, math.ceil(wall / self.opt.control_period - 1e-9))
        return self.steps_per_update

    def physics_step(self, step: int, t: float) -> None:
        """From t to t + h: the commands integrated and sent to the servos, PyBullet stepped, the
        scenario's events and the objects' errors updated."""
        world = self.world
        u, limited, braking = self._integrate(t)
        v_ref, q_ref = self._servo_references(step, t)
        world.command(v_ref, q_ref)
        if step % self.steps_per_update == 0:
            self.log.write("/robot/command", t, {"t": t, "v": self.cmd.v, "a": self.cmd.a, "u": u, "limited": limited,
                                                 "braking": braking})
        world.step()
        self.r_ew_w, self.C_we, v_tray = world.tray_state()
        self.v_tray.append(v_tray)
        self.servo.observe(v_tray)
        self.tracker.physics_step(t + self.h, self.r_ew_w, self.C_we)
        self._measure(t + self.h)

    def _integrate(self, t: float) -> tuple[np.ndarray, bool, bool]:
        """One physics step of the commands: the plan's jerk at t (zero before the first plan),
        or braking once the plan in force has run out; (the jerk used (nq,), whether a limit
        held a command, whether it braked)."""
        u = jerk_from_plan(self.plan, t, self.sim.robot.nq)
        braking = u is None
        if braking and self.ran_out_at is None:
            self.ran_out_at = t
        return (*self.cmd.step(u), braking)

    def _servo_references(self, step: int, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(v_ref, q_ref) (nq,) for the joint servos (:class:`~upright_cli.sim.servo.ServoReferences`)."""
        return self.servo.references(step, t, self.cmd.v, self.cmd.q, lambda: self.world.joint_state()[0])

    def _measure(self, t: float) -> None:
        """Every object's error after the physics step that ends at t; an object off the tray is
        dropped at t."""
        self.metrics.measure(t, self.r_ew_w, self.C_we, self.world.com_positions())

    def summary(self, path: Path, disturbances: dict, t_wall0: float) -> SimSummary:
        """The run's summary, once it has ended (the world is closed here); ``disturbances``
        are the logged settings and drawn bodies, ``t_wall0`` the run's start [s, perf_counter]."""
        sim, world = self.sim, self.world
        r_ew_w, _ = world.tray_pose()
        world.close()
        compute_ms, compute_ms_all = compute_summaries(self.compute)
        updates, fallbacks, braking_s = len(self.compute), sim.mpc.fallbacks, self.cmd.braking_steps * self.h
        warnings = list(sim.warnings)
        if self.failures:
            warnings.append(f"{self.failures} of {updates} policy updates failed (previous plan kept; "
                            "the statuses are in /mpc/stats)")
        if fallbacks:  # solved, so not failed; but a run full of them had plans that disagreed
            warnings.append(f"{fallbacks} of {updates} policy updates were solved by the fallback solver piqp after "
                            "daqp failed on the condensed QP (slower; consecutive plans that differ a lot do this; "
                            "the statuses are in /mpc/stats)")
        if self.ran_out_at is not None:
            warnings.append(f"the plan in force ran out at {self.ran_out_at:.2f} s (no update succeeded for a "
                            f"horizon): the commands braked to rest for {braking_s:.2f} s")
        # a run stopped between a step's command and its physics has one speed more than velocities
        base_speed = self.servo.base_speed
        steps = min(len(self.v_tray), len(base_speed))
        return SimSummary(
            log=str(path), max_error_m={n: float(e) for n, e in self.metrics.max_err.items()}, dropped=sorted(self.dropped),
            goal_distance_m=float(np.linalg.norm(r_ew_w - sim.r_d)), compute_ms=compute_ms, compute_ms_all=compute_ms_all,
            sim_s=float(self.t), wall_s=float(time.perf_counter() - t_wall0), updates=updates,
            failed_updates=self.failures, interrupted=self.interrupted, warnings=warnings,
            fallback_updates=fallbacks, commands_limited_s=self.cmd.limited_steps * self.h, braking_s=braking_s,
            scenario=self.tracker.summary() if sim.scenario is not None else None,
            task=sim.task.summary() if sim.task is not None else None,
            disturbances=disturbances | {"measured": measured_vibration(self.v_tray[:steps], base_speed[:steps], self.h)})


def jerk_from_plan(plan, t: float, nq: int) -> np.ndarray | None:
    """The jerk (nq,) the commands get at t from the plan in force: zero before the first plan,
    None (brake) once the plan has run out."""
    if plan is None:
        return np.zeros(nq)
    return plan.jerk(t) if plan.covers(t) else None


def jerks_of_plans(plans, taus: np.ndarray, nq: int) -> tuple[np.ndarray, np.ndarray]:
    """The jerks (K, nq) the commands get at the times ``taus`` (K,) from the plans that will be
    in force then (``plans``: (plan or None, the time it takes effect), in that order), as
    :func:`jerk_from_plan` gives them one by one, and where they brake instead (bool (K,): the plan in
    force has run out; its jerk row is left zero)."""
    U = np.zeros((len(taus), nq))
    brake = np.zeros(len(taus), bool)
    owner = np.searchsorted(np.array([at for _, at in plans]), taus + 1e-12, side="right") - 1
    for i, (plan, _) in enumerate(plans):
        sel = np.flatnonzero(owner == i)
        if plan is None or not len(sel):
            continue
        rel = taus[sel] - plan.t0
        out = ~plan.covers(taus[sel])
        brake[sel[out]] = True
        U[sel[~out]] = plan.U[np.clip(np.floor(rel[~out] / plan.dt).astype(int), 0, len(plan.U) - 1)]
    return U, brake


def _log_control_step(log, t, q, v, a_cmd, world, r_ew_w, C_we, res, wall, apply_at, err, dropped, t_plan):
    """Log the state at a control step; ``err`` are the object errors the loop has just
    computed for this very state, ``t_plan`` the time the update planned from [s] (t, or
    later with latency compensation)."""
    from .world import log_truth

    log.write("/robot/state", t, {"t": t, "q": q, "v": v, "a": a_cmd})
    log_truth(log, t, world, r_ew_w, C_we, err, dropped)
    log.write("/mpc/stats", t, mpc_stats(t, res, wall, apply_at, t_plan))
    log.flush()


#: Every how many updates ``/mpc/forces`` is logged (10: at 10 Hz): a least-squares force fit
#: per message where the plan has no force variables, a millisecond or two.
FORCES_EVERY = 10


def forces_message(t: float, mpc, plan) -> dict:
    """The ``/mpc/forces`` message of the update at time t [s]: the contact forces at the plan's
    node 1 (the first the plan chooses; :func:`~upright_cli.mpc.forces.plan_forces`), per contact
    pair its points' normal and tangential (t1, t2) forces [N], whether they are the plan's own
    (``planned``) or fitted to its motion with the real friction (``recovered``), and that fit's
    residual (``unbalanced``: no real forces balance the node)."""
    from ..mpc.forces import plan_forces

    f = plan_forces(mpc, plan, slice(1, 2))
    normal, tangential = f.normal_N[0], f.tangential_N[0]
    contacts = []
    for ci, c in enumerate(f.contacts):
        pts = np.flatnonzero(f.layout.contact == ci)
        contacts.append({"between": list(c.pair), "normal_N": normal[pts], "tangential_N": tangential[pts]})
    return {"t": t, "node_t": plan.t0 + plan.dt, "source": f.source, "residual": float(f.residual[0]),
            "unbalanced": bool(f.unbalanced[0]), "contacts": contacts}


def mpc_stats(t: float, res, wall: float, applied_at: float, planned_for: float, **extra) -> dict:
    """The ``/mpc/stats`` message of the update at time t [s] (its UpdateResult ``res``, its
    compute time ``wall`` [s], when its plan took effect and the time it planned from [s]);
    ``extra``: fields of a real-time run's controller (state_age_ms, deadline_missed)."""
    return {"t": t, "success": res.success, "status": res.status, "qp_iterations": res.qp_iterations, "cost": res.cost,
            "slack_max": res.slack_max, "violation_max": res.violation_max, "linearise_ms": res.t_linearise * 1e3,
            "assemble_ms": res.t_assemble * 1e3, "solve_ms": res.t_solve * 1e3,
            "line_search_ms": res.t_line_search * 1e3, "total_ms": wall * 1e3, "applied_at": applied_at,
            "planned_for": planned_for, "resolves": res.resolves, "fallback": res.fallback} | extra
