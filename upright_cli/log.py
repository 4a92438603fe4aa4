"""Run logs: one MCAP file per run, written as the run happens, and read back into pandas.

Messages are JSON with JSON Schemas; poses use Foxglove's well-known ``foxglove.FrameTransform``
schema so Foxglove shows them as frames. The writer does not chunk and flushes after every
control step: a run that is killed leaves every complete record on disk, and
:func:`read_run` streams records up to the first incomplete one. A run that ends normally
(or by Ctrl-C / SIGTERM, which the simulator turns into a normal finish) also gets the MCAP
summary and footer, so any MCAP tool can seek in it.

Topics:

- ``/robot/state``: t, q (9), v (9), a (9, the commanded acceleration the MPC is fed)
- ``/robot/command``: t, v (9), a (9), u (9): velocity sent to the joints, acceleration, jerk
- ``/ee/pose``: FrameTransform world -> tray (frame e)
- ``/objects/pose``: FrameTransform world -> object, one message per object
- ``/objects/error``: t, per-object error [m], dropped objects
- ``/mpc/stats``: t, success, status, iterations, cost, slack, violation, stage times [ms]
- ``/obstacles/pose``: FrameTransform world -> obstacle (true positions of balls and markers)
- ``/ball/estimate``: t, name, tracking, measured position, estimated r and v (null until seen)
- ``/run/summary``: the end-of-run summary (absent in an interrupted run)

Metadata ``config`` holds the resolved configuration (values JSON-encoded); the arrangement
file is the attachment ``arrangement.yaml``.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

import numpy as np

from .errors import UprightError


def _vec(n: int) -> dict:
    return {"type": "array", "items": {"type": "number"}, "minItems": n, "maxItems": n}


_TIME = {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}}
_XYZ = {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"}}
_XYZW = {"type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}}

#: Foxglove's FrameTransform (foxglove.dev/docs/visualization/message-schemas/frame-transform).
FRAME_TRANSFORM = {
    "title": "foxglove.FrameTransform",
    "description": "A transform between two reference frames in 3D space",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "parent_frame_id": {"type": "string"},
        "child_frame_id": {"type": "string"},
        "translation": _XYZ,
        "rotation": _XYZW,
    },
}

SCHEMAS = {
    "/robot/state": ("upright.RobotState", {"type": "object", "properties": {
        "t": {"type": "number"}, "q": _vec(9), "v": _vec(9), "a": _vec(9)}}),
    "/robot/command": ("upright.Command", {"type": "object", "properties": {
        "t": {"type": "number"}, "v": _vec(9), "a": _vec(9), "u": _vec(9)}}),
    "/ee/pose": ("foxglove.FrameTransform", FRAME_TRANSFORM),
    "/objects/pose": ("foxglove.FrameTransform", FRAME_TRANSFORM),
    "/objects/error": ("upright.ObjectError", {"type": "object", "properties": {
        "t": {"type": "number"}, "error_m": {"type": "object", "additionalProperties": {"type": "number"}},
        "dropped": {"type": "array", "items": {"type": "string"}}}}),
    "/mpc/stats": ("upright.MPCStats", {"type": "object", "properties": {
        "t": {"type": "number"}, "success": {"type": "boolean"}, "status": {"type": "string"},
        "qp_iterations": {"type": "integer"}, "cost": {"type": "number"}, "slack_max": {"type": "number"},
        "violation_max": {"type": "number"}, "linearise_ms": {"type": "number"}, "assemble_ms": {"type": "number"},
        "solve_ms": {"type": "number"}, "total_ms": {"type": "number"}, "applied_at": {"type": "number"}}}),
    "/obstacles/pose": ("foxglove.FrameTransform", FRAME_TRANSFORM),
    "/ball/estimate": ("upright.BallEstimate", {"type": "object", "properties": {
        "t": {"type": "number"}, "name": {"type": "string"}, "tracking": {"type": "boolean"},
        "measured": _vec(3), "r": {"type": ["array", "null"]}, "v": {"type": ["array", "null"]}}}),
    "/run/summary": ("upright.RunSummary", {"type": "object"}),
}


def frame_transform(t: float, parent: str, child: str, r, quat_xyzw) -> dict:
    """A FrameTransform message at time t [s]: translation r (3,) [m], rotation [x, y, z, w]."""
    sec = int(t)
    return {"timestamp": {"sec": sec, "nsec": int(round((t - sec) * 1e9))}, "parent_frame_id": parent,
            "child_frame_id": child, "translation": dict(zip("xyz", map(float, r))),
            "rotation": dict(zip("xyzw", map(float, quat_xyzw)))}


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def _nan_to_none(x):
    if isinstance(x, float) and not np.isfinite(x):
        return None
    return x


class RunLogWriter:
    """Writes one run's MCAP file. Use as a context manager; messages are flushed per step."""

    def __init__(self, path: Path):
        from mcap.writer import Writer

        self.path = Path(path)
        try:
            self._file: IO[bytes] = open(self.path, "xb")  # never overwrite another run
        except OSError as exc:
            raise UprightError(f"cannot create log '{self.path}': {exc.strerror}") from None
        self._writer = Writer(self._file, use_chunking=False)
        self._writer.start(profile="", library="upright")
        self._channels: dict[str, int] = {}
        for topic, (name, schema) in SCHEMAS.items():
            sid = self._writer.register_schema(name, "jsonschema", json.dumps(schema).encode())
            self._channels[topic] = self._writer.register_channel(topic, "json", sid)
        self._finished = False

    def metadata(self, name: str, values: dict) -> None:
        """Metadata record: every value JSON-encoded (MCAP metadata maps strings to strings)."""
        self._writer.add_metadata(name, {k: json.dumps(v, default=_json_default) for k, v in values.items()})

    def attach(self, name: str, media_type: str, data: bytes) -> None:
        now = time.time_ns()
        self._writer.add_attachment(now, now, name, media_type, data)

    def write(self, topic: str, t: float, message: dict) -> None:
        """One JSON message on ``topic`` at simulated time t [s] (log and publish time)."""
        ns = int(round(t * 1e9))
        try:
            payload = json.dumps(message, default=_json_default, allow_nan=False)
        except ValueError:  # NaN/inf (a failed update's cost, say) become null: JSON has neither
            payload = json.dumps(_sanitise(message), default=_json_default)
        self._writer.add_message(self._channels[topic], ns, payload.encode(), ns)

    def flush(self) -> None:
        self._file.flush()

    def close(self) -> None:
        if not self._finished:
            self._finished = True
            self._writer.finish()
            self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def _sanitise(m):
    if isinstance(m, dict):
        return {k: _sanitise(v) for k, v in m.items()}
    if isinstance(m, (list, tuple)):
        return [_sanitise(v) for v in m]
    if isinstance(m, np.ndarray):
        return _sanitise(m.tolist())
    return _nan_to_none(float(m)) if isinstance(m, (float, np.floating)) else m


# ------------------------------------------------------------------------------------------------
# Reading
# ------------------------------------------------------------------------------------------------


@dataclass
class RunData:
    """A run read back: configuration, attachments, one DataFrame per topic, and whether the
    file ended cleanly (``complete``) or was cut off (an interrupted or killed run)."""

    path: Path
    config: dict
    attachments: dict[str, bytes]
    frames: dict = field(default_factory=dict)
    complete: bool = True
    summary: dict | None = None

    def frame(self, topic: str):
        """The DataFrame of ``topic`` (empty if it has no messages)."""
        import pandas as pd

        return self.frames.get(topic, pd.DataFrame())


def _flatten(topic: str, msg: dict) -> dict:
    if topic in ("/ee/pose", "/objects/pose", "/obstacles/pose"):
        ts = msg["timestamp"]
        row = {"t": ts["sec"] + ts["nsec"] * 1e-9, "frame": msg["child_frame_id"]}
        row.update({f"r_{k}": v for k, v in msg["translation"].items()})
        row.update({f"q_{k}": v for k, v in msg["rotation"].items()})
        return row
    row = {}
    for k, v in msg.items():
        if isinstance(v, list) and v and all(isinstance(x, (int, float)) or x is None for x in v):
            row.update({f"{k}_{i}": x for i, x in enumerate(v)})
        elif isinstance(v, dict):
            row.update({f"{k}.{kk}": vv for kk, vv in v.items()})
        else:
            row[k] = v
    return row


def read_run(path: str | Path, topics=None) -> RunData:
    """Read a run log, complete or cut off. Raises :class:`UprightError` if it is not MCAP.

    topics: decode only these topics (all when None); the summary is always read."""
    import pandas as pd
    from mcap.records import Attachment, Channel, Footer, Message, Metadata
    from mcap.stream_reader import StreamReader

    path = Path(path)
    channels: dict[int, str] = {}
    rows: dict[str, list] = {}
    config: dict = {}
    attachments: dict[str, bytes] = {}
    complete = False
    summary = None
    try:
        with open(path, "rb") as f:
            try:
                for rec in StreamReader(f, skip_magic=False).records:
                    if isinstance(rec, Channel):
                        channels[rec.id] = rec.topic
                    elif isinstance(rec, Message):
                        topic = channels.get(rec.channel_id)
                        if topic == "/run/summary":
                            summary = json.loads(rec.data)
                        elif topic is not None and (topics is None or topic in topics):
                            rows.setdefault(topic, []).append(_flatten(topic, json.loads(rec.data)))
                    elif isinstance(rec, Metadata) and rec.name == "config":
                        config = {k: json.loads(v) for k, v in rec.metadata.items()}
                    elif isinstance(rec, Attachment):
                        attachments[rec.name] = rec.data
                    elif isinstance(rec, Footer):
                        complete = True
            except Exception:  # a cut-off record ends the readable part of the file
                if not channels:
                    raise UprightError(f"{path}: not a readable MCAP log (no valid MCAP records)") from None
    except OSError as exc:
        raise UprightError(f"{path}: cannot read ({exc.strerror})") from None
    frames = {topic: pd.DataFrame(r) for topic, r in rows.items()}
    return RunData(path, config, attachments, frames, complete, summary)
