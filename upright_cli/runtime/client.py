"""``upright goal`` and ``upright task``: a new goal or task for the running controller, through
the robot server (docs/design.md §Runtime; the GOAL and TASK messages of
:mod:`~upright_cli.runtime.protocol`)."""

from __future__ import annotations

import time

import numpy as np

from ..errors import UprightError
from . import protocol as P


def send_goal(address: str, offset, keys: str | None = None, timeout: float = 2.0) -> None:
    """Send the goal ``offset`` (3,) [m, world] to the robot server at ``address`` and wait up to
    ``timeout`` [s] for it to be passed on; raises UprightError when the server refuses it (no
    controller active) or does not answer. ``keys``: a CURVE key folder (``upright keys DIR``),
    whose controller key the server must have authorized."""
    _deliver(address, P.encode(P.Kind.GOAL, 1, 0.0, np.asarray(offset, float)), P.Kind.GOAL, "goal", keys, timeout)


def send_task(address: str, text: str, keys: str | None = None, timeout: float = 2.0) -> None:
    """Send a task's text (checked by :func:`upright_cli.tasks.files.parse_task` first) to the
    robot server at ``address``, as :func:`send_goal` sends a goal."""
    _deliver(address, P.encode_text(P.Kind.TASK, 1, 0.0, text), P.Kind.TASK, "task", keys, timeout)


def _deliver(address: str, frame: bytes, kind: P.Kind, what: str, keys: str | None, timeout: float) -> None:
    """Send ``frame`` and wait for the server's echo of its ``kind`` (or its refusal)."""
    from .keys import controller_keys
    from .transport import ControllerSocket, parse_address

    addr = parse_address(address)
    sock = ControllerSocket(addr, controller_keys(keys) if keys else None)
    try:
        sock.send(frame)
        t_end = time.monotonic() + timeout
        while (left := t_end - time.monotonic()) > 0:
            if not sock.poll(left * 1e3):
                continue
            frame = sock.receive()
            try:
                msg = P.decode(frame) if frame is not None else None
            except P.BadMessage:
                continue
            if msg is None:
                continue
            if msg.kind == kind:
                return
            if msg.kind == P.Kind.REFUSED:
                raise UprightError(f"the robot server at {addr} has no active controller to give the {what} to "
                                   "(start `upright control` first)")
        raise UprightError(f"no robot server answered at {addr} within {timeout:g} s (is `upright robot-server` "
                           "running there, with the same --address and --keys?)")
    finally:
        sock.close()
