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
