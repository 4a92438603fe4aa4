"""A run log read one message at a time, for ``upright replay``: memory does not grow with the run.

:func:`upright_cli.log.read_run` turns every message into a pandas row and holds them all,
which suits reports (a few columns of many short runs) but not a replay of an hour-long run
(3600 s at 100 Hz is 360,000 steps of a dozen topics). Here the MCAP records are read in file
order, which is the order the simulator wrote them: the metadata and attachments first, then
the robot description at t = 0, then every control step's messages, in time order. Only the
topics asked for are decoded, one message at a time, and nothing is kept once it is yielded.

The records come from :func:`upright_cli.log.records`, the walk :func:`~upright_cli.log.read_run`
uses too: every CRC checked, and a record cut off by the end of the file ending the readable
part without an error (a killed run replays up to its last complete record). A
complete record whose content is not a JSON object, or whose time is not a finite number, is
bad input: :class:`~upright_cli.errors.FileError` naming the file, the topic and the time.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

from .errors import FileError, InputProblem, UprightError
from .files import open_regular


@dataclass(frozen=True)
class LogMessage:
    """One decoded message: its topic, its simulated time t [s] (the message's own ``t``, or
    for a ``foxglove.FrameTransform`` its ``timestamp``) and its JSON object."""

    topic: str
    t: float
    data: dict


def message_item(topic: str, t: float) -> str:
    """How a message is named in an error line (``FILE: ITEM: field 'F': PROBLEM``)."""
    return f"message on '{topic}' at t = {t:.3f} s"


def iter_messages(path: str | Path, topics: Iterable[str]) -> Iterator[LogMessage]:
    """The messages on ``topics`` of the run log at ``path``, in file order, decoded one at a time.

    Raises :class:`UprightError` if the file cannot be opened as a regular file or holds no
    valid MCAP record, :class:`FileError` for a complete message that is not a JSON object
    with a finite time."""
    from mcap.records import Channel, Message

    from .log import records

    wanted = frozenset(topics)
    source = str(path)
    try:
        with open_regular(path) as f:  # named by the user: a link to a log is followed
            channels: dict[int, str] = {}
            for rec in records(f, Path(source)):
                if isinstance(rec, Channel):
                    channels[rec.id] = rec.topic
                elif isinstance(rec, Message) and channels.get(rec.channel_id) in wanted:
                    yield _decoded(source, channels[rec.channel_id], rec)
    except InputProblem as p:
        raise UprightError(f"{source}: {p.problem}") from None


def has_messages(path: str | Path, topic: str) -> bool:
    """Whether the log at ``path`` has a message on ``topic`` (reading stops at the first one:
    for a run log, a few records in)."""
    from mcap.records import Channel, Message

    from .log import records

    try:
        with open_regular(path) as f:
            ids: set[int] = set()
            for rec in records(f, Path(str(path))):
                if isinstance(rec, Channel) and rec.topic == topic:
                    ids.add(rec.id)
                elif isinstance(rec, Message) and rec.channel_id in ids:
                    return True
    except InputProblem as p:
        raise UprightError(f"{path}: {p.problem}") from None
    return False


def _decoded(source: str, topic: str, rec) -> LogMessage:
    """The :class:`LogMessage` of one MCAP message record on ``topic``."""
    at = rec.log_time * 1e-9  # the writer's copy of the time, to name the message by
    try:
        data = json.loads(rec.data)
    except (ValueError, UnicodeDecodeError):
        raise FileError(source, message_item(topic, at), None, "not valid JSON") from None
    if not isinstance(data, dict):
        raise FileError(source, message_item(topic, at), None, f"expected a JSON object, got {type(data).__name__}")
    stamp = data.get("timestamp")
    if isinstance(stamp, dict):  # foxglove.FrameTransform: {sec, nsec}
        t, name = _finite(stamp.get("sec")) + _finite(stamp.get("nsec")) * 1e-9, "timestamp"
    else:
        t, name = _finite(data.get("t", at)), "t"
    if not math.isfinite(t):
        raise FileError(source, message_item(topic, at), name, "must be a finite number of seconds")
    return LogMessage(topic, t, data)


def _finite(x) -> float:
    """x as a float when it is a JSON number, else NaN (which the caller reports)."""
    if isinstance(x, (int, float)) and not isinstance(x, bool):
        return float(x)
    return math.nan
