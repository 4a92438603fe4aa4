"""Run names: the goal as it appears in them and a log file name no other run uses
(docs/design.md §Logs, reports, replay)."""

from __future__ import annotations

import datetime as _dt
import secrets
from pathlib import Path


def goal_text(goal) -> str:
    """A goal offset as it appears in run names: ``2_0_-0.25``."""
    return "_".join(f"{g:g}" for g in goal)


def log_path(out: str | Path, name: str) -> Path:
    """A new file name in the existing directory ``out`` that no other run uses:
    NAME-YYYYmmddTHHMMSS-XXXX.mcap."""
    out = Path(out)  # made when the run was set up
    stamp = _dt.datetime.now().strftime("%Y%m%dT%H%M%S")
    while True:
        path = out / f"{name}-{stamp}-{secrets.token_hex(2)}.mcap"
        if not path.exists():
            return path


def run_log_file(opt, robot_name: str, arrangement: str, mode: str) -> Path:
    """A run's log: the option ``log_file``'s exact path, or a new name in ``out`` from the
    option ``name`` or [robot-]arrangement-mode-gGOAL, or -tTASK with a task (the default robot's
    runs unprefixed)."""
    if opt.log_file:  # its folder was made when the run was set up
        return Path(opt.log_file)
    from ..robot_file import DEFAULT_ROBOT

    robot = "" if robot_name == DEFAULT_ROBOT else f"{robot_name}-"  # the default's names as before
    target = f"t{Path(opt.task).stem}" if opt.task else f"g{goal_text(opt.goal)}"
    return log_path(opt.out, opt.name or f"{robot}{arrangement}-{mode}-{target}")
