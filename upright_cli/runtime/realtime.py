"""``upright sim --realtime``: the robot server and the controller as two processes on loopback,
one log (docs/design.md §Runtime).

The server (PyBullet driver) and the controller are started with the run's options on a free
loopback port; each writes its own log beside the final one; when both have ended, the two are
merged into the run's log — the server's truth (``/robot/*``, ``/ee/pose``, ``/objects/*``,
the 3-D scene) and the controller's view (``/mpc/stats``, ``/controller/command``), with both
sides' ``/runtime/events`` — and its summary is the synchronous run's plus a ``realtime`` block.
"""

from __future__ import annotations

import functools
import json
import os
import subprocess
import sys
import time
from dataclasses import asdict
from pathlib import Path

from ..disturbances import NOMINAL
from ..errors import UprightError
from ..files import check_output_dir
from ..lifetime import die_with_parent

#: The controller's topics in the merged log; every other topic comes from the server.
CONTROLLER_TOPICS = ("/mpc/stats", "/controller/command", "/runtime/events", "/task/reference")


def _args(opt, names) -> list[str]:
    """The command line that gives a child command the options ``names`` of ``opt``."""
    from ..sim.options import OPTIONS, cli_flags

    out = []
    for n in names:
        v = getattr(opt, n)
        if v is None or v is False:
            continue
        flag = cli_flags(n)[0]
        if v is True:
            out.append(flag)
        else:
            out += [flag, OPTIONS[n].text(v)]
    return out


_SERVER = ("robot", "arrangement", "goal", "seed", "mu_noise", *NOMINAL, "gui")  # the disturbances are the server's
_CONTROL = ("robot", "arrangement", "mode", "goal", "solver", "config_path", "control_period", "task")


def run_realtime(opt, on_progress=None, write_to=None):
    """The real-time run of ``opt`` (a :class:`~upright_cli.sim.options.SimOptions` with
    ``realtime``); returns its :class:`~upright_cli.sim.summary.SimSummary`."""
    from ..sim.options import check_options
    from .transport import free_port

    check_options(opt)
    for name, off in (("latency", "none"), ("compensate_latency", False), ("scenario", None)):
        if getattr(opt, name) != off:
            raise UprightError(f"option '{name}': not with --realtime (a real-time run's latency is real; scenarios "
                               "run in the synchronous sim only)")
    final = Path(write_to) if write_to is not None else _final_path(opt)
    check_output_dir(final.parent)
    port = free_port()
    address = f"127.0.0.1:{port}"
    part = {k: final.with_name(f".{final.stem}.{k}.mcap") for k in ("server", "controller")}
    for p in part.values():
        p.unlink(missing_ok=True)
    py = [sys.executable, "-m", "upright_cli.cli"]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    server_cmd = py + ["robot-server", "--driver", opt.physics, "--address", address, "--duration", f"{opt.duration:g}",
                       "--log-file", str(part["server"]), "--json", "--wait", "120"] + _args(opt, _SERVER)
    control_cmd = py + ["control", "--address", address, "--log-file", str(part["controller"]),
                        "--json"] + _args(opt, _CONTROL)
    t_wall, cpu0 = time.perf_counter(), cpu_times()
    own = {"stdout": subprocess.PIPE, "stderr": subprocess.PIPE, "env": env, "text": True,
           "preexec_fn": functools.partial(die_with_parent, os.getpid()) if os.name == "posix" else None}
    server = subprocess.Popen(server_cmd, **own)
    controller = subprocess.Popen(control_cmd, stdin=subprocess.DEVNULL, **own)
    try:
        s_out, s_err = server.communicate(timeout=opt.duration + 180)
        c_out, c_err = controller.communicate(timeout=30)
    except (KeyboardInterrupt, subprocess.TimeoutExpired):
        for p in (controller, server):
            p.terminate()
        for p in (controller, server):
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
        raise
    for name, proc, err in (("robot server", server, s_err), ("controller", controller, c_err)):
        if proc.returncode != 0:
            last = [ln for ln in err.strip().splitlines() if ln.strip()][-1:] or ["(no message)"]
            raise UprightError(f"the {name} of the real-time run failed (exit {proc.returncode}): {last[0]}")
    s_sum, c_sum = json.loads(s_out), json.loads(c_out)
    wall = time.perf_counter() - t_wall
    summary = _summary(opt, final, s_sum, c_sum, machine_load(cpu0, cpu_times()), wall)
    merge_logs(part["server"], part["controller"], final, summary.as_dict(), opt)
    for p in part.values():
        p.unlink(missing_ok=True)
    return summary


def _final_path(opt) -> Path:
    """The run's log, named as the synchronous run's would be."""
    from ..arrangement import load_arrangement, resolve_arrangement
    from ..mpc import load_config
    from ..robot import shared_robot
    from ..sim.naming import run_log_file

    arr = load_arrangement(resolve_arrangement(opt.arrangement))
    cfg = load_config(opt.config_path, mode=opt.mode, solver=opt.solver)
    return run_log_file(opt, shared_robot(opt.robot).name, arr.name, cfg.mode)


def cpu_times() -> tuple[int, int, int] | None:
    """(busy, steal, total) time of all the machine's cores so far [clock ticks], from
    /proc/stat (Linux); None elsewhere."""
    try:
        with open("/proc/stat") as f:
            fields = [int(x) for x in f.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    user, nice, system, idle, iowait, irq, softirq, steal = (fields + [0] * 8)[:8]
    return user + nice + system + irq + softirq, steal, user + nice + system + idle + iowait + irq + softirq + steal


def machine_load(before, after) -> dict | None:
    """What the machine did while the run ran [% of all cores' time]: ``busy`` (any process of
    ours or not) and ``steal`` (a virtual machine's time the hypervisor gave to others: on this
    project's 2-core machines, what real timing suffers most from, docs/design.md §Runtime)."""
    if before is None or after is None or after[2] <= before[2]:
        return None
    total = after[2] - before[2]
    return {"busy_pct": 100.0 * (after[0] - before[0]) / total, "steal_pct": 100.0 * (after[1] - before[1]) / total}


def _summary(opt, path, s, c, machine, command_s):
    from ..sim.summary import SimSummary

    d = s["driver"]
    warnings = []
    rt = dict(c["realtime"])
    rt["watchdog_stops"] = s["watchdog_stops"]
    rt["machine"] = machine
    rt["command_s"] = command_s  # wall time of the whole command, both processes' set-up included [s]
    rt["server"] = {k: s.get(k) for k in ("ticks", "late_ticks", "max_lag_ms", "niceness", "states_sent", "commands", "clipped_commands", "dropped",
                                      "resume_refused", "stale_injected", "events")}
    if c["failed_updates"]:
        warnings.append(f"{c['failed_updates']} of {c['updates']} policy updates failed (previous plan kept)")
    if rt["deadline_misses"]:
        warnings.append(f"{rt['deadline_misses']} of {rt['updates']} policy updates missed their deadline")
    if s["watchdog_stops"]:
        warnings.append(f"the server's watchdog stopped the robot {s['watchdog_stops']} times")
    return SimSummary(
        log=str(path), max_error_m=d["max_error_m"], dropped=d["dropped"],
        goal_distance_m=c.get("task_distance_m", s["goal_distance_m"]), task=c.get("task"),
        compute_ms=c["compute_ms"], compute_ms_all=c["compute_ms_all"], sim_s=s["duration_s"], wall_s=s["wall_s"],
        updates=c["updates"], failed_updates=c["failed_updates"], warnings=warnings,
        fallback_updates=c["fallback_updates"], disturbances=d["disturbances"], realtime=rt)


def merge_logs(server_log: Path, controller_log: Path, final: Path, summary: dict, opt) -> None:
    """One log of the run from the two processes' logs (see the module docstring)."""
    from mcap.records import Attachment, Channel, Message, Metadata

    from ..log import RunLogWriter, records
    from ..sim.options import log_identity

    messages, attachments, configs = [], [], {}
    for path, source in ((server_log, "server"), (controller_log, "controller")):
        channels = {}
        with open(path, "rb") as f:
            for rec in records(f, path):
                if isinstance(rec, Channel):
                    channels[rec.id] = rec.topic
                elif isinstance(rec, Message):
                    topic = channels[rec.channel_id]
                    mine = topic in CONTROLLER_TOPICS if source == "controller" else (
                        topic not in CONTROLLER_TOPICS or topic == "/runtime/events")
                    if mine and topic != "/run/summary":
                        messages.append((rec.log_time, topic, rec.data))
                elif isinstance(rec, Attachment) and source == "server":
                    attachments.append(rec)
                elif isinstance(rec, Metadata) and rec.name == "config":
                    configs[source] = {k: json.loads(v) for k, v in rec.metadata.items()}
    messages.sort(key=lambda m: m[0])
    with RunLogWriter(final, log_identity(opt) | {"realtime": "merged"}) as log:
        c = configs.get("controller", {})
        log.metadata("config", {"options": asdict(opt), "arrangement_file": c.get("arrangement_file"),
                                "arrangement": c.get("arrangement"), "mode": c.get("mode"), "robot": c.get("robot"),
                                "joint_names": c.get("joint_names"), "goal_offset": list(opt.goal),
                                "goal_w": c.get("goal_w"), "solver": c.get("solver"), "controller": c.get("controller"),
                                "seed": opt.seed, "realtime": {"server": configs.get("server"), "controller": c},
                                "obstacles": [], "scenario": None, "task": opt.task})
        for a in attachments:
            log.attach(a.name, a.media_type, a.data)
        for ns, topic, data in messages:
            log.write(topic, ns / 1e9, json.loads(data))
        log.write("/run/summary", summary["sim_s"], summary)
        log.metadata("summary", {"summary": summary})
