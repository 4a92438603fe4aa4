"""The two processes of a real-time run, set up from their options (docs/design.md §Runtime):
:func:`serve` (``upright robot-server``) and :func:`control` (``upright control``). Each checks
its input before anything is written, logs its own MCAP file, and returns its summary."""

from __future__ import annotations

import os
import signal
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from ..errors import UprightError
from ..files import check_output_dir
from ..mpc.solvers import single_blas_thread


def _log_target(out: str, name: str, log_file: str | None) -> Path:
    from ..sim.naming import log_path

    if log_file:
        check_output_dir(Path(log_file).parent)
        return Path(log_file)
    check_output_dir(Path(out))
    return log_path(out, name)


def _signals(handler) -> dict:
    saved = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            saved[sig] = signal.signal(sig, handler)
        except ValueError:  # not the main thread
            pass
    return saved


def _restore(saved: dict) -> None:
    for sig, h in saved.items():
        signal.signal(sig, h)


def serve(opt, driver: str, address: str, settings, keys: str | None = None, log_file: str | None = None,
          echo_stale: float = 0.0) -> dict:
    """Run a robot server (see :mod:`upright_cli.runtime.server`) for the run options ``opt``
    (a :class:`~upright_cli.sim.options.SimOptions`: robot, arrangement, goal for the scene,
    disturbances, out, name); returns its summary."""
    from ..log import RunLogWriter
    from ..robot import goal_from_offset, shared_robot
    from ..scene import FoxgloveScene
    from ..sim.options import check_options
    from .drivers import DriverSetup, driver_class
    from .drivers.base import SIMULATED_NICENESS
    from .keys import server_keys
    from .server import RobotServer, echo_stale_states, server_summary, stop_on_signal
    from .transport import ServerSocket, parse_address

    check_options(opt)
    single_blas_thread()  # the loop's core is the one it runs on: no BLAS threads beside it
    if opt.scenario:
        raise UprightError("option 'scenario': the robot server does not run scenarios yet (use the synchronous "
                           "`upright sim --scenario`)")
    addr = parse_address(address)
    robot = shared_robot(opt.robot)
    cls = driver_class(driver)
    server_key = server_keys(keys) if keys else None
    path = _log_target(opt.out, opt.name or f"server-{driver.replace(':', '_')}", log_file)
    setup = DriverSetup(robot, opt, settings.tick, robot.home.copy())
    drv = cls(setup)
    if drv.simulated and hasattr(os, "nice") and not os.environ.get("UPRIGHT_SERVER_SAME_PRIORITY"):
        os.nice(SIMULATED_NICENESS)  # a simulation may lag; the controller must not (Driver.simulated)
    try:
        sock = ServerSocket(addr, server_key)
    except BaseException:
        drv.close()
        raise
    r_d = goal_from_offset(robot, opt.goal, robot.home)
    arr = getattr(drv, "arr", None)
    try:
        with RunLogWriter(path, {"realtime": "server"}) as log:
            log.metadata("config", {"options": asdict(opt), "driver": driver, "address": str(addr),
                                    "server": asdict(settings), "robot": robot.name,
                                    "joint_names": list(robot.joint_names), "goal_w": r_d.tolist(),
                                    "authenticated": server_key is not None, "echo_stale": echo_stale})
            log.attach("robot.yaml", "application/yaml", robot.description.text.encode())
            if arr is not None:
                log.attach("arrangement.yaml", "application/yaml", arr.text.encode())
            scene = FoxgloveScene(robot, arr.bodies if arr is not None else (), [], r_d)
            server = RobotServer(drv, robot, sock, settings, log, scene)
            if echo_stale > 0:
                echo_stale_states(server, echo_stale, opt.seed)
            saved = _signals(lambda signum, frame: stop_on_signal(server, signum, frame))
            t_wall = time.perf_counter()
            try:
                server.run()
            finally:
                _restore(saved)
            summary = server_summary(server) | {"log": str(path), "wall_s": time.perf_counter() - t_wall,
                                          "driver": drv.summary(),
                                          "niceness": os.getpriority(os.PRIO_PROCESS, 0) if hasattr(os, "getpriority")
                                          else None}
            if hasattr(drv, "tray_position"):
                summary["goal_distance_m"] = float(np.linalg.norm(drv.tray_position() - r_d))
            if server.stats.controllers == 0:
                summary["end"] = "no controller"
            log.write("/run/summary", server.t, summary)
            log.metadata("summary", {"summary": summary})
    finally:
        sock.close()
        drv.close()
    if summary.get("end") == "no controller":
        raise UprightError(f"no controller connected to {addr} within {settings.wait:g} s (log: {path})")
    return summary


def control(opt, address: str, settings, keys: str | None = None, log_file: str | None = None,
            goals=None) -> dict:
    """Run the controller (see :mod:`upright_cli.runtime.control`) for the run options ``opt``
    (robot, arrangement, mode, goal, solver, config, out, name) against the server at
    ``address``; ``goals``: an iterable of goal offsets (3,) read while running (stdin), or
    None. Returns its summary; raises UprightError if the server refuses or goes silent (the
    log is complete either way)."""
    import threading

    from ..arrangement import load_arrangement, resolve_arrangement
    from ..log import RunLogWriter
    from ..mpc import MPC, load_config
    from ..robot import goal_from_offset, home_state, shared_robot
    from ..sim.options import check_options
    from ..tasks import load_task, start_task
    from .control import Controller, PolicyProcess, ServerGone, connect, controller_summary, set_goal_offset
    from .keys import controller_keys
    from .transport import ControllerSocket, parse_address

    check_options(opt)
    single_blas_thread()  # two threads of our own on two cores, the server beside them: no BLAS threads
    if opt.scenario:
        raise UprightError("option 'scenario': the real-time controller does not run scenarios yet (use the "
                           "synchronous `upright sim --scenario`)")
    addr = parse_address(address)
    ckeys = controller_keys(keys) if keys else None
    robot = shared_robot(opt.robot)
    arr_path = resolve_arrangement(opt.arrangement)
    arr = load_arrangement(arr_path)
    base = cfg = load_config(opt.config_path, mode=opt.mode, solver=opt.solver)
    task = load_task(opt.task) if opt.task else None
    if task is not None:  # a task's weights are the MPC's from the start (the QP's constant parts hold them)
        _, cfg = start_task(task, robot, base, robot.home)
    path = _log_target(opt.out, opt.name or f"control-{arr.name}-{cfg.mode}", log_file)
    mpc = MPC(robot, arr, cfg, goal_from_offset(robot, opt.goal, robot.home))
    mpc.warm_up(home_state(robot, robot.home))
    sock = ControllerSocket(addr, ckeys)
    controller = Controller(None, robot, sock, settings)
    controller.configs = (base, cfg)
    try:
        q0 = connect(controller)
    except BaseException:
        sock.close()
        raise
    if task is not None:  # from where the robot is: a task's offsets are from there, its time from now
        controller.task, _ = start_task(task, robot, base, q0)
        mpc.set_reference(*controller.task.reference(0.0))
        mpc.warm_up(home_state(robot, q0))
    elif not np.allclose(q0, robot.home, atol=1e-6):  # the robot is elsewhere: the goal is relative to where it is
        mpc.set_goal(goal_from_offset(robot, opt.goal, q0))
        mpc.warm_up(home_state(robot, q0))
    controller.mpc = policy = PolicyProcess(mpc)
    failure = None
    with RunLogWriter(path, {"realtime": "controller"}) as log:
        controller.log = log
        log.metadata("config", {"options": asdict(opt), "address": str(addr), "control": asdict(settings),
                                "arrangement_file": str(arr_path), "arrangement": arr.name, "mode": cfg.mode,
                                "robot": robot.name, "joint_names": list(robot.joint_names),
                                "controller": cfg.model_dump(), "solver": mpc.solver_name,
                                "goal_w": policy.goal.tolist(), "authenticated": ckeys is not None})
        log.attach("arrangement.yaml", "application/yaml", arr.text.encode())
        if goals is not None:
            def read_goals():
                for g in goals:
                    set_goal_offset(controller, g, "stdin")
            threading.Thread(target=read_goals, name="upright-goals", daemon=True).start()
        saved = _signals(controller.on_signal)
        try:
            controller.end = controller.run(q0)
        except ServerGone as exc:
            controller.end, failure = "server gone", exc
        finally:
            _restore(saved)
            sock.close()
            policy.close()
        summary = controller_summary(controller) | {"log": str(path)}
        log.write("/run/summary", controller.robot_now() if np.isfinite(controller.offset) else 0.0, summary)
        log.metadata("summary", {"summary": summary})
    if failure is not None:
        raise UprightError(f"{failure} (the controller stopped; log: {path})")
    return summary
