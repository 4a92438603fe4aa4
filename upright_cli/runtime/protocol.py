"""The robot interface's messages, version 1 (docs/design.md §Runtime).

Every message is one ZeroMQ frame: a 24-byte little-endian header and float64 arrays.

    header = magic b"UPRT" (4 s) | version (u8) | kind (u8) | nq (u16) | seq (u32) | flags (u32) | stamp (f64)

- ``seq``: the sender's message counter (per kind, starting at 1); a receiver drops a message
  whose seq is not larger than the last one it took of that kind (duplicated, out of order).
- ``stamp``: robot time [s], the server's clock (0 when the controller took over).
- ``flags``: per kind (below).

Kinds and their payloads (nq: the robot's joint count, in the header):

- ``HELLO`` (controller → server): no payload; flags = :func:`robot_digest` of the
  controller's robot. Asks to become the active controller.
- ``WELCOME`` (server → controller): q (nq): the robot's positions now. flags = the server's
  robot digest.
- ``REFUSED`` (server → controller): no payload; flags = a :class:`Refusal` code.
- ``STATE`` (server → controller): q (nq), v (nq) measured at ``stamp``; flags =
  :data:`BRAKING` while the watchdog brakes the robot, :data:`STOPPED` once it has brought it
  to rest.
- ``COMMAND`` (controller → server): v (nq) [rad/s or m/s]: the joint velocities to hold until
  the next command; stamp: the robot time the controller sent it for.
- ``BYE`` (controller → server): the controller leaves (after braking to rest).
- ``STOP`` (server → controller): the server ends its run; the controller exits 0.
- ``GOAL`` (any peer → server → the active controller): g (3): the end effector's new goal, as
  an offset [m, world frame] from where it was when the controller took over (``--goal``'s
  meaning). The server forwards it to the active controller and answers the sender with the
  same GOAL, or REFUSED (:attr:`Refusal.NO_CONTROLLER`) when no controller is active. Its
  header's nq is 3, whatever the robot's.
- ``TASK`` (any peer → server → the active controller): a task file's text (UTF-8: a task's
  YAML, or a joint path's CSV; docs/design.md §Tasks), to follow from where the robot is when
  it comes; forwarded and echoed like GOAL. Its header's nq is 0 and its flags the text's
  length in bytes (at most :data:`MAX_TEXT`); the controller answers nothing of its own and
  logs whether it took the task (``/runtime/events``).

A message whose magic, version, kind or size is wrong, or whose numbers are not finite, is
refused by :func:`decode` (:class:`BadMessage`, with the reason a receiver counts it under).
"""

from __future__ import annotations

import enum
import math
import struct
import zlib
from typing import NamedTuple

import numpy as np

from ..errors import UprightError

MAGIC = b"UPRT"
#: The message format's version; a receiver drops every other version.
VERSION = 1
HEADER = struct.Struct("<4sBBHIId")

#: STATE flags.
BRAKING = 1
STOPPED = 2


class Kind(enum.IntEnum):
    HELLO = 1
    WELCOME = 2
    REFUSED = 3
    STATE = 4
    COMMAND = 5
    BYE = 6
    STOP = 7
    GOAL = 8
    TASK = 9


class Refusal(enum.IntEnum):
    """Why a server refused a HELLO (the REFUSED message's flags)."""

    BUSY = 1  # another controller is active
    ROBOT = 2  # the controller's robot is not the server's (joint count or names)
    NO_CONTROLLER = 3  # a GOAL came and no controller is active to take it


#: How many arrays of nq numbers each kind carries.
ARRAYS = {Kind.HELLO: 0, Kind.WELCOME: 1, Kind.REFUSED: 0, Kind.STATE: 2, Kind.COMMAND: 1, Kind.BYE: 0, Kind.STOP: 0,
          Kind.GOAL: 1, Kind.TASK: 0}
#: Kinds whose arrays have a fixed length instead of the robot's nq.
WIDTH = {Kind.GOAL: 3}
#: Kinds that carry a text instead of arrays (its length in bytes in the flags).
TEXT = {Kind.TASK}
#: The longest text a message carries [bytes]: the longest input file (upright_cli.files).
MAX_TEXT = 1 << 20


class BadMessage(UprightError):
    """A message the receiver drops; ``reason`` is the counter it goes under
    (``version``, ``size``, ``kind``, ``non_finite``)."""

    def __init__(self, reason: str, detail: str):
        super().__init__(f"{reason}: {detail}")
        self.reason = reason

    def __reduce__(self):
        return type(self), (self.reason, str(self).split(": ", 1)[1])


class Message(NamedTuple):
    """A decoded message: kind, seq, flags, stamp [s] and its arrays (each (nq,)), or for a
    :data:`TEXT` kind its text."""

    kind: Kind
    seq: int
    flags: int
    stamp: float
    arrays: tuple[np.ndarray, ...]
    text: str = ""


def robot_digest(joint_names) -> int:
    """A 32-bit digest of the robot's joint names, in order (CRC-32 of them joined by NUL):
    a controller and a server with different robots refuse each other."""
    return zlib.crc32("\0".join(joint_names).encode())


def encode(kind: Kind, seq: int, stamp: float, *arrays, flags: int = 0, nq: int | None = None) -> bytes:
    """One message; every array has nq entries (nq given for kinds without arrays)."""
    arrs = [np.ascontiguousarray(a, dtype="<f8") for a in arrays]
    if len(arrs) != ARRAYS[kind]:
        raise ValueError(f"{kind.name} carries {ARRAYS[kind]} arrays, not {len(arrs)}")
    n = len(arrs[0]) if arrs else (nq or 0)
    if any(len(a) != n for a in arrs):
        raise ValueError("arrays of different lengths")
    return HEADER.pack(MAGIC, VERSION, int(kind), n, seq & 0xFFFFFFFF, flags & 0xFFFFFFFF, float(stamp)) + \
        b"".join(a.tobytes() for a in arrs)


def encode_text(kind: Kind, seq: int, stamp: float, text: str) -> bytes:
    """One message of a :data:`TEXT` kind carrying ``text`` (UTF-8, at most :data:`MAX_TEXT` bytes)."""
    data = text.encode()
    if kind not in TEXT or len(data) > MAX_TEXT:
        raise ValueError(f"{kind.name} carries no text" if kind not in TEXT else
                         f"a text of {len(data)} bytes; at most {MAX_TEXT}")
    return HEADER.pack(MAGIC, VERSION, int(kind), 0, seq & 0xFFFFFFFF, len(data), float(stamp)) + data


def decode(buf: bytes, nq: int | None = None) -> Message:
    """The message in ``buf``; raises :class:`BadMessage` for one of another format, another
    version, an unknown kind, a size that is not its kind's (with ``nq`` given: for that many
    joints), or numbers that are not finite."""
    if len(buf) < HEADER.size:
        raise BadMessage("size", f"{len(buf)} bytes, shorter than the {HEADER.size}-byte header")
    magic, version, kind, n, seq, flags, stamp = HEADER.unpack_from(buf)
    if magic != MAGIC:
        raise BadMessage("version", f"not an upright message (magic {magic!r})")
    if version != VERSION:
        raise BadMessage("version", f"message format version {version}, this side speaks {VERSION}")
    try:
        kind = Kind(kind)
    except ValueError:
        raise BadMessage("kind", f"unknown message kind {kind}") from None
    if kind in TEXT:
        return _text(kind, buf, n, seq, flags, stamp)
    if kind in WIDTH:
        if n != WIDTH[kind]:
            raise BadMessage("size", f"{kind.name} of {n} numbers, expected {WIDTH[kind]}")
    elif nq is not None and ARRAYS[kind] and n != nq:
        raise BadMessage("size", f"{kind.name} for {n} joints, the robot has {nq}")
    want = HEADER.size + 8 * n * ARRAYS[kind]
    if len(buf) != want:
        raise BadMessage("size", f"{kind.name} of {len(buf)} bytes, expected {want}")
    arrays = tuple(np.frombuffer(buf, "<f8", n, HEADER.size + 8 * n * i).copy() for i in range(ARRAYS[kind]))
    if not math.isfinite(stamp) or not all(np.isfinite(a).all() for a in arrays):
        raise BadMessage("non_finite", f"{kind.name} with a number that is not finite")
    return Message(kind, seq, flags, stamp, arrays)


def _text(kind: Kind, buf: bytes, n: int, seq: int, flags: int, stamp: float) -> Message:
    """A :data:`TEXT` kind's message: its header's nq 0, its flags the text's length."""
    if n != 0 or flags > MAX_TEXT or len(buf) != HEADER.size + flags:
        raise BadMessage("size", f"{kind.name} of {len(buf)} bytes, its header says {flags} of text and nq {n}")
    if not math.isfinite(stamp):
        raise BadMessage("non_finite", f"{kind.name} with a stamp that is not finite")
    try:
        text = buf[HEADER.size:].decode()
    except UnicodeDecodeError:
        raise BadMessage("size", f"{kind.name} whose text is not UTF-8") from None
    return Message(kind, seq, flags, stamp, (), text)
