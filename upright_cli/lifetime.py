"""Child processes that end with their parent: a campaign's workers and a real-time run's robot
server and controller must not outlive the command that started them (a killed campaign or
``sim --realtime`` leaves nothing running)."""

from __future__ import annotations

import os
import signal
import sys


def die_with_parent(parent_pid: int) -> None:
    """In a child: SIGTERM when the parent (``parent_pid``) dies (Linux; elsewhere nothing). The
    child's own SIGTERM handling then applies: a simulation finishes its log, the robot server
    brakes the robot, the controller brakes its commands."""
    import ctypes

    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(1)
