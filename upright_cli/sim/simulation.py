"""One run set up: inputs validated, controller built, world loaded (docs/design.md
§Simulation, §Interruptions and failures).

:class:`Simulation` separates set-up, where bad input fails with one-line errors before
anything is written, from :meth:`Simulation.run` (:mod:`upright_cli.sim.loop`). The robot
starts at home (or the scenario's start) with the objects at rest on the tray; the goal r_d
(3,) [m] is the EE's initial position plus the option's world-frame offset, or with a task
(:mod:`upright_cli.tasks`) where the task ends, the task giving the reference of every update.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..arrangement import load_arrangement, resolve_arrangement
from ..balancing import com_box_warnings
from ..disturbances import draw_body_errors
from ..errors import UprightError
from ..files import check_output_dir
from ..friction import level_balance
from ..robot_file import input_warnings
from ..tasks import start_task
from .bodies import placement_overlaps
from .loop import simulate
from .options import SimOptions, check_options, log_identity
from .summary import SimSummary
from .world import make_world, simulated_friction


def _check_display() -> None:
    """PyBullet's GUI needs an X display on Linux; without one it prints a page of errors."""
    import sys

    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise UprightError("--gui needs a display and none is set (DISPLAY is empty); run without --gui "
                           "and watch the log with `upright replay`")


class Simulation:
    """One run, set up (inputs validated, controller built, world loaded) and ready to :meth:`run`."""

    def __init__(self, opt: SimOptions, write_to: str | Path | None = None):
        """``write_to``: write the log to this file instead, the log still recording the run's
        own options and path (a campaign worker on another machine: its driver writes the log
        where it belongs)."""
        from ..mpc import MPC, load_config
        from ..robot import goal_from_offset, home_state, shared_robot

        check_options(opt)
        #: the keys the run adds to its log's ``upright`` record (options digest, campaign)
        self.log_keys = log_identity(opt)
        if opt.gui:
            _check_display()
        self.write_to = Path(write_to) if write_to is not None else None
        out_dir = self.write_to.parent if write_to is not None else (
            Path(opt.log_file).parent if opt.log_file else Path(opt.out))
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
            from ..scenario import load_scenario

            self.scenario = load_scenario(opt.scenario)
            self.q_home = self.scenario.start(robot)  # its own start (e.g. the authors' throws)
            self.obstacles = self.scenario.controller_obstacles(cfg.projectile.constraint)
            self.throws = self.scenario.throws(goal_from_offset(robot, (0.0, 0.0, 0.0), self.q_home), self.rng)
        self.r_d = goal_from_offset(robot, opt.goal, self.q_home)
        self.task = None
        if opt.task:
            self.task, cfg = start_task(opt.task, robot, cfg, self.q_home)
            self.cfg = cfg
            self.r_d = self.task.final_point
        self.mpc = MPC(robot, arr, cfg, self.r_d, self.obstacles)
        if self.task is not None:  # the warm-up's QP is then the first update's
            self.mpc.set_reference(*self.task.reference(0.0))
        self.mpc.warm_up(home_state(robot, self.q_home))
        self.disturbances = opt.disturbances()
        mu, self.warnings = simulated_friction(arr, opt.mu_scale, opt.mu_noise, self.rng)
        self.warnings += input_warnings(robot.description, arr)
        self.warnings += com_box_warnings(arr, self.mpc.bc)
        if self.task is not None:
            self.warnings += self.task.warnings
        level = level_balance(arr)
        if not level.balanceable:  # no controller can help: say so before the run, not after the drop
            self.warnings.append(f"arrangement '{arr.name}' cannot rest on a level tray at any mu: {level.reason}; "
                                 "it will fall as soon as the run starts (see `upright inspect`)")
        if self.mpc.solver_name == "osqp" and self.mpc.bc.mode not in ("none",):
            self.warnings.append("solver osqp (first-order) rarely reaches the accuracy the balancing QP needs: expect "
                                 "most updates to fail after its iteration limit; piqp or clarabel solve it")
        self.mu = mu
        # every input is valid now: make the output directory, so a failure to is reported before the run
        check_output_dir(out_dir)
        # the objects' true bodies: the controller keeps the file's (its MPC is built above)
        self.body_errors = draw_body_errors(self.disturbances, [b.name for b in arr.bodies],
                                            {b.name: b.parent for b in arr.bodies}, opt.seed)
        self.warnings += placement_overlaps(arr, self.body_errors)
        self.world = make_world(opt.physics, arr, robot.urdf_path, self.q_home, robot.joint_names, opt.gui,
                                opt.physics_dt, mu, self.body_errors)
        if self.scenario is not None:
            for o in self.scenario.static + self.scenario.sudden:
                self.world.add_marker(o.name, o.radius, o.position(0.0))

    def run(self, on_progress=None) -> SimSummary:
        """Simulate, logging as it goes; ``on_progress(sim_time)`` after every control step.
        Ctrl-C or SIGTERM end the run early with a complete, readable log."""
        try:
            return simulate(self, on_progress)
        except OSError as exc:  # the disk filled up or went away under the log, mostly
            log = getattr(self, "log_file", None)
            if exc.filename is not None and (log is None or str(exc.filename) != str(log)):
                raise UprightError(f"{exc.filename}: {exc.strerror or exc}") from None
            raise UprightError(f"cannot write the run's log '{log or self.opt.out}': {exc.strerror or exc}") from None
        finally:
            self.world.close()  # idempotent; the run closes it too


def run_simulation(opt: SimOptions, on_progress=None, write_to: str | Path | None = None) -> SimSummary:
    """Set up and run one closed-loop simulation (see :class:`Simulation`), or with
    ``opt.realtime`` the real-time run (:func:`upright_cli.runtime.realtime.run_realtime`)."""
    if opt.realtime:
        from ..runtime.realtime import run_realtime

        return run_realtime(opt, on_progress, write_to)
    return Simulation(opt, write_to).run(on_progress)
