"""Run logs: one MCAP file per run, written as the run happens, and read back into pandas.

Messages are JSON with JSON Schemas; poses use Foxglove's well-known ``foxglove.FrameTransform``
schema so Foxglove shows them as frames, and the 3-D content (robot description, link
transforms, scene entities; :mod:`upright_cli.scene`) uses Foxglove's schemas too, so a log
opened in Foxglove with ``docs/foxglove/upright-layout.json`` shows the robot, tray, objects
and obstacles moving. The writer ends a chunk (with its CRC) after every control step: a run
that is killed leaves every complete step on disk, and :func:`read_run` streams records up
to the first incomplete one, checking every CRC the file recorded (:class:`CorruptLog` when
one does not match; docs/design.md §Chunks and CRCs). A run that ends normally (or by Ctrl-C / SIGTERM, which the
simulator turns into a normal finish) also gets the MCAP summary and footer, so any MCAP tool
can seek in it.

Topics (one message per control step, 100 Hz, unless said otherwise):

- ``/robot/state``: t, q (nq), v (nq), a (nq, the commanded acceleration; with latency
  compensation the MPC is fed the one predicted for when its plan takes effect)
- ``/robot/command``: t, v (nq), a (nq), u (nq): velocity sent to the joints, acceleration,
  jerk; ``limited`` and ``braking``: whether the command guard held a command at a limit, and
  whether the commands were braking because the plan in force had run out
- ``/ee/pose``: FrameTransform world -> tray_measured: frame e as the simulator measures it
  (the URDF link ``tray`` is the same frame from forward kinematics, see ``/robot/tf``)
- ``/objects/pose``: FrameTransform world -> object, one message per object
- ``/objects/error``: t, per-object error [m], dropped objects
- ``/mpc/stats``: t, success, status, iterations, cost, slack, violation, stage times [ms],
  when the plan took effect (``applied_at``) and the time it planned for (``planned_for``),
  daqp's re-solves and whether piqp solved the update instead (``fallback``); in a real-time run
  also the age of the state it planned from (``state_age_ms``) and ``deadline_missed``
- ``/mpc/forces`` (synchronous runs, 10 Hz): t, node_t, source, residual, unbalanced, and per
  contact pair its points' normal_N and tangential_N (t1, t2) [N]: the contact forces at the
  plan's node 1, the plan's own or fitted to its motion with the real friction
  (:func:`upright_cli.sim.loop.forces_message`)
- ``/controller/command`` (real-time runs, 125 Hz): t, v, a (nq): the velocity the controller
  sent and its commanded acceleration; ``braking``: no plan covered the time
- ``/runtime/events`` (real-time runs): t, source (``server`` / ``controller``), event, detail:
  the watchdog's braking, controllers taking over and leaving
- ``/obstacles/pose``: FrameTransform world -> obstacle (true positions of balls and markers)
- ``/ball/estimate``: t, name, tracking, measured position, estimated r and v (null until seen)
- ``/robot_description``: std_msgs/String ``{"data": URDF}``, once at t = 0: the robot for
  viewers, meshes embedded (:func:`upright_cli.scene.foxglove_urdf`)
- ``/robot/tf_static``: foxglove.FrameTransforms, once at t = 0: the URDF's fixed joints,
  parent link -> child link
- ``/robot/tf``: foxglove.FrameTransforms: the URDF's nq moving joints, parent link -> child
  link, forward kinematics of the q of ``/robot/state``
- ``/scene``: foxglove.SceneUpdate, once at t = 0: tray, objects, obstacles and balls, goal,
  each in the frame that moves it (:func:`upright_cli.scene.scene_update`)
- ``/run/summary``: the end-of-run summary (``interrupted: true`` after Ctrl-C or SIGTERM; absent
  only in a killed run)

Metadata ``config`` holds the resolved configuration (values JSON-encoded); the arrangement
file is the attachment ``arrangement.yaml``, the robot file ``robot.yaml`` (schema 2 on) and the
URDF the simulator loaded ``robot.urdf``. ``/robot/state`` q, v, a have the robot's nq joints
(``config`` ``joint_names``; 9 before schema 2).
"""

from __future__ import annotations

import json
import os
import struct
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from collections.abc import Iterator
from typing import IO, NamedTuple

import numpy as np

from .errors import InputProblem, UprightError
from .files import open_regular

#: Version of the log's layout (topics, their fields, the metadata records), written in every
#: log's ``upright`` metadata record (docs/design.md §Logs, reports, replay). Raise it when a
#: change would make an older reader misread a log; logs from before it was recorded read as 0.
LOG_SCHEMA = 2

#: Largest chunk before the writer ends it without waiting for the step's flush [bytes]
#: (the t = 0 records, the robot description with its meshes, are one such).
_CHUNK_BYTES = 1 << 18

#: The first bytes of every MCAP file (how a log upright wrote is told from another file).
MCAP_MAGIC = b"\x89MCAP0\r\n"


def _vec(n: int) -> dict:
    return {"type": "array", "items": {"type": "number"}, "minItems": n, "maxItems": n}


#: A vector of one entry per joint: as many as the run's robot has (config ``robot``)
_JOINTS = {"type": "array", "items": {"type": "number"}, "description": "one entry per joint of the run's robot"}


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

#: Foxglove's FrameTransforms: a list of FrameTransform.
FRAME_TRANSFORMS = {
    "title": "foxglove.FrameTransforms",
    "description": "An array of FrameTransform messages",
    "type": "object",
    "properties": {"transforms": {"type": "array", "items": FRAME_TRANSFORM}},
}


def _scene_update_schema() -> dict:
    """Foxglove's SceneUpdate (foxglove.dev/docs/visualization/message-schemas/scene-update)."""
    num, text, flag = {"type": "number"}, {"type": "string"}, {"type": "boolean"}
    pose = {"title": "foxglove.Pose", "type": "object", "properties": {"position": _XYZ, "orientation": _XYZW}}
    colour = {"title": "foxglove.Color", "type": "object", "properties": {k: num for k in "rgba"}}
    colours = {"type": "array", "items": colour}
    points = {"type": "array", "items": _XYZ}
    indices = {"type": "array", "items": {"type": "integer", "minimum": 0}}

    def prim(title: str, **props) -> dict:
        return {"type": "array", "items": {"title": title, "type": "object", "properties": {"pose": pose, **props}}}

    entity = {"title": "foxglove.SceneEntity", "type": "object", "properties": {
        "timestamp": _TIME, "frame_id": text, "id": text, "lifetime": _TIME, "frame_locked": flag,
        "metadata": {"type": "array", "items": {"title": "foxglove.KeyValuePair", "type": "object",
                                                "properties": {"key": text, "value": text}}},
        "arrows": prim("foxglove.ArrowPrimitive", shaft_length=num, shaft_diameter=num, head_length=num,
                       head_diameter=num, color=colour),
        "cubes": prim("foxglove.CubePrimitive", size=_XYZ, color=colour),
        "spheres": prim("foxglove.SpherePrimitive", size=_XYZ, color=colour),
        "cylinders": prim("foxglove.CylinderPrimitive", size=_XYZ, bottom_scale=num, top_scale=num, color=colour),
        "lines": prim("foxglove.LinePrimitive", type={"type": "integer"}, thickness=num, scale_invariant=flag,
                      points=points, color=colour, colors=colours, indices=indices),
        "triangles": prim("foxglove.TriangleListPrimitive", points=points, color=colour, colors=colours,
                          indices=indices),
        "texts": prim("foxglove.TextPrimitive", billboard=flag, font_size=num, scale_invariant=flag, color=colour,
                      text=text),
        "models": prim("foxglove.ModelPrimitive", scale=_XYZ, color=colour, override_color=flag, url=text,
                       media_type=text, data={"type": "string", "contentEncoding": "base64"}),
    }}
    deletion = {"title": "foxglove.SceneEntityDeletion", "type": "object",
                "properties": {"timestamp": _TIME, "type": {"type": "integer"}, "id": text}}
    return {"title": "foxglove.SceneUpdate", "description": "An update to the entities displayed in a 3D scene",
            "type": "object", "properties": {"deletions": {"type": "array", "items": deletion},
                                             "entities": {"type": "array", "items": entity}}}


SCENE_UPDATE = _scene_update_schema()

#: The ROS message Foxglove's URDF layer reads a robot description from (topic ``/robot_description``).
STD_STRING = {"title": "std_msgs/String", "type": "object", "properties": {"data": {"type": "string"}}}

SCHEMAS = {
    "/robot/state": ("upright.RobotState", {"type": "object", "properties": {
        "t": {"type": "number"}, "q": _JOINTS, "v": _JOINTS, "a": _JOINTS}}),
    "/robot/command": ("upright.Command", {"type": "object", "properties": {
        "t": {"type": "number"}, "v": _JOINTS, "a": _JOINTS, "u": _JOINTS, "limited": {"type": "boolean"},
        "braking": {"type": "boolean"}}}),
    "/ee/pose": ("foxglove.FrameTransform", FRAME_TRANSFORM),
    "/objects/pose": ("foxglove.FrameTransform", FRAME_TRANSFORM),
    "/objects/error": ("upright.ObjectError", {"type": "object", "properties": {
        "t": {"type": "number"}, "error_m": {"type": "object", "additionalProperties": {"type": "number"}},
        "dropped": {"type": "array", "items": {"type": "string"}}}}),
    "/mpc/stats": ("upright.MPCStats", {"type": "object", "properties": {
        "t": {"type": "number"}, "success": {"type": "boolean"}, "status": {"type": "string"},
        "qp_iterations": {"type": "integer"}, "cost": {"type": "number"}, "slack_max": {"type": "number"},
        "violation_max": {"type": "number"}, "linearise_ms": {"type": "number"}, "assemble_ms": {"type": "number"},
        "solve_ms": {"type": "number"}, "line_search_ms": {"type": "number"}, "total_ms": {"type": "number"},
        "applied_at": {"type": "number"},
        "planned_for": {"type": "number"},
        "resolves": {"type": "integer"}, "fallback": {"type": "boolean"},
        "state_age_ms": {"type": "number"}, "deadline_missed": {"type": "boolean"}}}),
    "/mpc/forces": ("upright.ContactForces", {"type": "object", "properties": {
        "t": {"type": "number"}, "node_t": {"type": "number"}, "source": {"type": "string"},
        "residual": {"type": ["number", "null"]}, "unbalanced": {"type": "boolean"},
        "contacts": {"type": "array", "items": {"type": "object", "properties": {
            "between": {"type": "array", "items": {"type": "string"}},
            "normal_N": {"type": "array", "items": {"type": "number"}},
            "tangential_N": {"type": "array", "items": _vec(2)}}}}}}),
    "/controller/command": ("upright.ControllerCommand", {"type": "object", "properties": {
        "t": {"type": "number"}, "v": _JOINTS, "a": _JOINTS, "braking": {"type": "boolean"}}}),
    "/runtime/events": ("upright.RuntimeEvent", {"type": "object", "properties": {
        "t": {"type": "number"}, "source": {"type": "string"}, "event": {"type": "string"},
        "detail": {"type": "string"}}}),
    "/obstacles/pose": ("foxglove.FrameTransform", FRAME_TRANSFORM),
    "/task/reference": ("upright.TaskReference", {"type": "object", "properties": {
        "t": {"type": "number"}, "kind": {"type": "string"}, "active": {"type": "integer"},
        "r_d": {"type": "array", "items": _vec(3), "description": "the tray reference at each node [m, world]"},
        "q_d": {"type": "array", "items": _JOINTS, "description": "a joint path's reference at each node"}}}),
    "/ball/estimate": ("upright.BallEstimate", {"type": "object", "properties": {
        "t": {"type": "number"}, "name": {"type": "string"}, "tracking": {"type": "boolean"},
        "measured": _vec(3), "r": {"type": ["array", "null"]}, "v": {"type": ["array", "null"]}}}),
    "/robot_description": ("std_msgs/String", STD_STRING),
    "/robot/tf_static": ("foxglove.FrameTransforms", FRAME_TRANSFORMS),
    "/robot/tf": ("foxglove.FrameTransforms", FRAME_TRANSFORMS),
    "/scene": ("foxglove.SceneUpdate", SCENE_UPDATE),
    "/run/summary": ("upright.RunSummary", {"type": "object"}),
}

#: Topics whose messages hold one FrameTransform, and those holding a list of them.
_POSE_TOPICS = ("/ee/pose", "/objects/pose", "/obstacles/pose")
_TRANSFORM_LIST_TOPICS = ("/robot/tf_static", "/robot/tf")


def frame_transform(t: float, parent: str, child: str, r, quat_xyzw, digits: int | None = None) -> dict:
    """A FrameTransform message at time t [s]: translation r (3,) [m], rotation [x, y, z, w];
    ``digits``: round both to that many decimals (full precision when None)."""
    sec = int(t)
    if digits is None:
        r, quat_xyzw = map(float, r), map(float, quat_xyzw)
    else:
        r, quat_xyzw = (round(float(v), digits) for v in r), (round(float(v), digits) for v in quat_xyzw)
    return {"timestamp": {"sec": sec, "nsec": int(round((t - sec) * 1e9))}, "parent_frame_id": parent,
            "child_frame_id": child, "translation": dict(zip("xyz", r)), "rotation": dict(zip("xyzw", quat_xyzw))}


_COMPACT = (",", ":")  # no spaces after separators: a tenth of the log's bytes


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

    def __init__(self, path: Path, upright: dict | None = None):
        """upright: more keys for the ``upright`` metadata record (the run's options_digest and
        campaign, :func:`upright_cli.sim.options.log_identity`)."""
        from mcap.writer import CompressionType, Writer

        self.path = Path(path)
        try:
            self._file: IO[bytes] = open(self.path, "xb")  # never overwrite another run
        except OSError as exc:
            raise UprightError(f"cannot create log '{self.path}': {exc.strerror}") from None
        # Chunks with CRCs, flushed after every control step (flush below): a killed run loses at
        # most the step in progress, and a reader can tell a damaged chunk from a good one.
        # Uncompressed: a step's chunk is a few kB, which compresses poorly on its own.
        # (Writer.flush, which ends a chunk on demand, is why pyproject asks for mcap 1.6.)
        self._writer = Writer(self._file, chunk_size=_CHUNK_BYTES, compression=CompressionType.NONE,
                              use_chunking=True, enable_crcs=True, enable_data_crcs=True)
        self._writer.start(profile="", library="upright")
        from . import __version__
        from .provenance import machine, software

        self._channels: dict[str, int] = {}
        self.metadata("upright", {"log_schema": LOG_SCHEMA, "version": __version__, "software": software(),
                                  "machine": machine(), **(upright or {})})
        for topic, (name, schema) in SCHEMAS.items():
            sid = self._writer.register_schema(name, "jsonschema", json.dumps(schema).encode())
            self._channels[topic] = self._writer.register_channel(topic, "json", sid)
        self._finished = False

    def metadata(self, name: str, values: dict) -> None:
        """Metadata record: every value JSON-encoded as messages are (strict JSON, NaN/±inf as
        null; MCAP metadata maps strings to strings)."""
        def encode(v):
            try:
                return json.dumps(v, default=_json_default, allow_nan=False, separators=_COMPACT)
            except ValueError:
                return json.dumps(json_safe(v), default=_json_default, separators=_COMPACT)

        self._writer.add_metadata(name, {k: encode(v) for k, v in values.items()})

    def attach(self, name: str, media_type: str, data: bytes) -> None:
        now = time.time_ns()
        self._writer.add_attachment(now, now, name, media_type, data)

    def write(self, topic: str, t: float, message: dict) -> None:
        """One JSON message on ``topic`` at simulated time t [s] (log and publish time)."""
        ns = int(round(t * 1e9))
        try:
            payload = json.dumps(message, default=_json_default, allow_nan=False, separators=_COMPACT)
        except ValueError:  # NaN/inf (a failed update's cost, say) become null: JSON has neither
            payload = json.dumps(json_safe(message), default=_json_default, separators=_COMPACT)
        self._writer.add_message(self._channels[topic], ns, payload.encode(), ns)

    def flush(self) -> None:
        """End the chunk in progress and hand it to the OS: every record so far is on disk
        whole, with its CRC, if the process is killed next."""
        self._writer.flush()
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


def json_safe(m):
    """``m`` with numpy arrays as lists and NaN/±inf as None, nested dicts, lists and tuples
    included: what strict JSON can carry."""
    if isinstance(m, dict):
        return {k: json_safe(v) for k, v in m.items()}
    if isinstance(m, (list, tuple)):
        return [json_safe(v) for v in m]
    if isinstance(m, np.ndarray):
        return json_safe(m.tolist())
    return _nan_to_none(float(m)) if isinstance(m, (float, np.floating)) else m


# ------------------------------------------------------------------------------------------------
# Reading
# ------------------------------------------------------------------------------------------------


@dataclass
class RunData:
    """A run read back: configuration, attachments, one DataFrame per topic, whether the file
    ended cleanly (``complete``) or was cut off (an interrupted or killed run), and the
    :data:`LOG_SCHEMA` it was written with (0: before versions were recorded), and the
    ``upright`` metadata, JSON-decoded (several records of that name merge, the later winning:
    a campaign adds ``campaign`` and ``options_digest`` to the writer's own)."""

    path: Path
    config: dict
    attachments: dict[str, bytes]
    frames: dict = field(default_factory=dict)
    complete: bool = True
    summary: dict | None = None
    log_schema: int = 0
    upright: dict = field(default_factory=dict)

    def frame(self, topic: str):
        """The DataFrame of ``topic`` (empty if it has no messages)."""
        import pandas as pd

        return self.frames.get(topic, pd.DataFrame())


def _transform_row(msg: dict) -> dict:
    ts = msg["timestamp"]
    row = {"t": ts["sec"] + ts["nsec"] * 1e-9, "frame": msg["child_frame_id"], "parent": msg["parent_frame_id"]}
    row.update({f"r_{k}": v for k, v in msg["translation"].items()})
    row.update({f"q_{k}": v for k, v in msg["rotation"].items()})
    return row


def _rows(topic: str, msg: dict) -> list[dict]:
    """DataFrame rows of one message: a row per transform for transform topics (columns t,
    frame (child), parent, r_x..r_z, q_x..q_w), else one row with arrays spread into columns
    ``name_i`` and objects into ``name.key``."""
    if topic in _POSE_TOPICS:
        return [_transform_row(msg)]
    if topic in _TRANSFORM_LIST_TOPICS:
        return [_transform_row(m) for m in msg["transforms"]]
    row = {}
    for k, v in msg.items():
        if isinstance(v, list) and v and all(isinstance(x, (int, float)) or x is None for x in v):
            row.update({f"{k}_{i}": x for i, x in enumerate(v)})
        elif isinstance(v, dict):
            row.update({f"{k}.{kk}": vv for kk, vv in v.items()})
        else:
            row[k] = v
    return [row]


def read_run(path: str | Path | IO[bytes], topics=None, *, name: str | Path | None = None) -> RunData:
    """Read a run log, complete or cut off. Raises :class:`UprightError` if it is not MCAP.

    path: the log's path (a regular file, a link to one is followed: the user named it), or a
    binary file already opened by the caller (:func:`upright_cli.files.open_regular`), which is
    read from its start; ``name`` then names it in messages and in :attr:`RunData.path`.
    topics: decode only these topics (all when None); the summary is always read. With
    ``topics=()`` a complete log is read through its index — the metadata (the summary's copy
    among them) and the attachments, not one message — which is what makes a report of a
    thousand logs fast; a log without that (cut off, or older) is read through."""
    if isinstance(path, (str, os.PathLike)):
        try:
            with open_regular(path) as f:
                return read_run(f, topics, name=name or path)
        except InputProblem as p:
            raise UprightError(f"{path}: {p.problem}") from None
    return _read(path, Path(name if name is not None else getattr(path, "name", "log")), topics)


class CorruptLog(UprightError):
    """A log whose bytes are damaged: a CRC the writer recorded does not match what is read
    (a chunk's, the data section's or the summary section's), or a finished log (it ends with
    the closing magic) has a record that cannot be read. Not a cut-off log: a killed run's
    last, partly written chunk is where the readable part ends, not damage."""


def _chunk_record_bytes(chunk) -> int:
    """The bytes a Chunk record takes in the file: opcode (1), length (8), start and end time,
    uncompressed size (8 each), CRC (4), compression (4 + its name), records length (8), data."""
    return 1 + 8 + 8 + 8 + 8 + 4 + 4 + len(chunk.compression.encode()) + 8 + len(chunk.data)


def _finished(f: IO[bytes]) -> bool:
    """Whether the file ends with MCAP's closing magic (the writer's last bytes)."""
    size = os.fstat(f.fileno()).st_size
    if size < 2 * len(MCAP_MAGIC):
        return False
    f.seek(size - len(MCAP_MAGIC))
    return f.read(len(MCAP_MAGIC)) == MCAP_MAGIC


def _read(f: IO[bytes], path: Path, topics) -> RunData:
    """:func:`read_run` of the open file ``f`` (``path``: its name, for messages). Every CRC
    the writer recorded is checked: a chunk's before its records are used, the data section's
    at its end, the summary section's at the footer (older logs have none: 0, not checked)."""
    import pandas as pd
    from mcap.records import Attachment, Channel, Footer, Message, Metadata

    if topics is not None and len(topics) == 0:
        indexed = _read_indexed(f, path)
        if indexed is not None:
            return indexed
    channels: dict[int, str] = {}
    rows: dict[str, list] = {}
    config: dict = {}
    attachments: dict[str, bytes] = {}
    complete = False
    summary = None
    upright: dict[str, str] = {}

    def use(rec) -> None:
        nonlocal summary, complete, config
        if isinstance(rec, Channel):
            channels[rec.id] = rec.topic
        elif isinstance(rec, Message):
            topic = channels.get(rec.channel_id)
            if topic == "/run/summary":
                summary = json.loads(rec.data)
            elif topic is not None and (topics is None or topic in topics):
                rows.setdefault(topic, []).extend(_rows(topic, json.loads(rec.data)))
        elif isinstance(rec, Metadata) and rec.name == "config":
            config = {k: json.loads(v) for k, v in rec.metadata.items()}
        elif isinstance(rec, Metadata) and rec.name == "upright":
            upright.update(rec.metadata)  # checked below: errors here mean a cut-off file
        elif isinstance(rec, Attachment):
            attachments[rec.name] = rec.data
        elif isinstance(rec, Footer):
            complete = True

    try:
        for rec in records(f, path):
            try:
                use(rec)
            except (ValueError, UnicodeDecodeError, KeyError, TypeError, IndexError):
                # a whole record (its CRC held) whose content is not what upright writes
                raise CorruptLog(f"{path}: corrupt: a {type(rec).__name__} record upright cannot read "
                                 "(not the JSON it writes)") from None
        if complete and not _summary_crc_ok(f):
            raise CorruptLog(f"{path}: corrupt: CRC mismatch in the summary section")
    except OSError as exc:
        raise UprightError(f"{path}: cannot read ({exc.strerror})") from None
    frames = {topic: pd.DataFrame(r) for topic, r in rows.items()}
    return RunData(path, config, attachments, frames, complete, summary, *_upright(path, upright))


def records(f: IO[bytes], path: Path) -> Iterator:
    """Every MCAP record of the open log ``f`` in file order (the order the run wrote them),
    chunks opened: the one walk of a log that :func:`read_run` and the replay's stream share.

    Each chunk's CRC is checked before any of its records is yielded, the data section's at
    its end. The chunk a killed run was writing, or any record cut off by the end of the file,
    ends the walk quietly: that is where the readable part ends. Raises :class:`CorruptLog`
    when a CRC does not match or a finished log (closing magic present) has an unreadable
    record, :class:`UprightError` when not one record is readable."""
    from mcap.records import Channel, Chunk
    from mcap.stream_reader import CRCValidationError, StreamReader, breakup_chunk

    size = os.fstat(f.fileno()).st_size
    f.seek(0)
    good = 0  # where the last whole record ends [bytes from the start]
    channels = False
    try:
        for rec in StreamReader(f, skip_magic=False, emit_chunks=True, validate_crcs=True).records:
            if isinstance(rec, Chunk):
                at = f.tell() - _chunk_record_bytes(rec)
                if f.tell() >= size and not rec.compression and len(rec.data) < rec.uncompressed_size:
                    return  # the chunk a killed run was writing: the readable part ends here
                try:
                    inner = breakup_chunk(rec, validate_crc=True)
                except CRCValidationError:
                    raise CorruptLog(f"{path}: corrupt: CRC mismatch in chunk at offset {at}") from None
            else:
                inner = [rec]
            good = f.tell()
            for r in inner:
                channels = channels or isinstance(r, Channel)
                yield r
            f.seek(good)  # the consumer may have read elsewhere in the file
    except CorruptLog:
        raise
    except CRCValidationError:  # DataEnd: something outside the chunks changed
        raise CorruptLog(f"{path}: corrupt: CRC mismatch in the data section (a record outside the "
                         "message chunks)") from None
    except Exception:  # a cut-off record ends the readable part of the file
        if good and _finished(f):  # a finished log has no cut-off record: this one is damaged
            raise CorruptLog(f"{path}: corrupt: unreadable record at offset {good}") from None
        if not channels:
            raise UprightError(f"{path}: not a readable MCAP log (no valid MCAP records)") from None


#: The Footer record's bytes: opcode, length, summary start, summary offset start, CRC.
_FOOTER_BYTES = 1 + 8 + 8 + 8 + 4
#: The DataEnd record's bytes: opcode, length, data section CRC.
_DATA_END_BYTES = 1 + 8 + 4
_OP_DATA_END, _OP_FOOTER = 0x0F, 0x02


class _Tail(NamedTuple):
    """Where a finished log's sections are [bytes from the start] and the CRCs it recorded."""

    data_end: int  # the DataEnd record's offset
    data_crc: int  # the data section's CRC (0: not recorded)
    summary_start: int  # 0: no summary section
    summary_offsets: int  # where the summary offset records start (0: none)
    footer: int  # the Footer record's offset
    summary_crc: int  # the summary section's CRC (0: not recorded)


def _tail(f: IO[bytes]) -> _Tail | None:
    """The footer and DataEnd of a finished log (None if the file does not end like one)."""
    size = os.fstat(f.fileno()).st_size
    footer = size - len(MCAP_MAGIC) - _FOOTER_BYTES
    if footer < len(MCAP_MAGIC) + _DATA_END_BYTES:
        return None
    f.seek(footer)
    op, length, summary_start, summary_offsets, summary_crc = struct.unpack("<BQQQI", f.read(_FOOTER_BYTES))
    if op != _OP_FOOTER or length != _FOOTER_BYTES - 9 or f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
        return None
    data_end = (summary_start or footer) - _DATA_END_BYTES
    if not len(MCAP_MAGIC) <= data_end < footer:
        return None
    f.seek(data_end)
    op, length, data_crc = struct.unpack("<BQI", f.read(_DATA_END_BYTES))
    if op != _OP_DATA_END or length != 4:
        return None
    return _Tail(data_end, data_crc, summary_start, summary_offsets, footer, summary_crc)


def _crc_of(f: IO[bytes], start: int, end: int) -> int:
    """CRC-32 of the file's bytes [start, end), read in blocks."""
    f.seek(start)
    crc, left = 0, end - start
    while left > 0:
        block = f.read(min(left, 1 << 20))
        if not block:
            break
        crc, left = zlib.crc32(block, crc), left - len(block)
    return crc


def _summary_crc_ok(f: IO[bytes]) -> bool:
    """The summary section and the footer up to its CRC hash to the CRC the footer records
    (true when none is recorded)."""
    t = _tail(f)
    if t is None or t.summary_crc == 0:
        return True
    start = t.summary_start or t.footer
    return _crc_of(f, start, t.footer + _FOOTER_BYTES - 4) == t.summary_crc


def _records_between(f: IO[bytes], start: int, end: int) -> list:
    """The MCAP records in the file's bytes [start, end)."""
    from mcap.stream_reader import StreamReader

    f.seek(start)
    out = []
    if start >= end:
        return out
    for rec in StreamReader(f, skip_magic=True).records:
        out.append(rec)
        if f.tell() >= end:
            break
    return out


def _indexed_metadata(f: IO[bytes], tail: _Tail) -> tuple[dict[str, dict[str, str]], dict[str, bytes]] | None:
    """(metadata by name, attachments by name) of a finished log, read through the summary
    section's metadata and attachment indexes, found by its summary offsets: only those two
    groups and the records they point at are read, not the chunk index (a record per control
    step, which mcap's own summary read parses whole). None without summary offsets."""
    from mcap.opcode import Opcode
    from mcap.records import Attachment, AttachmentIndex, Metadata, MetadataIndex, SummaryOffset

    if tail.summary_offsets == 0:
        return None
    groups = {r.group_opcode: r for r in _records_between(f, tail.summary_offsets, tail.footer)
              if isinstance(r, SummaryOffset)}
    meta: dict[str, dict[str, str]] = {}
    attachments: dict[str, bytes] = {}
    for opcode, kind in ((Opcode.METADATA_INDEX, MetadataIndex), (Opcode.ATTACHMENT_INDEX, AttachmentIndex)):
        g = groups.get(opcode)
        indexes = [] if g is None else [r for r in _records_between(f, g.group_start, g.group_start + g.group_length)
                                        if isinstance(r, kind)]
        for index in sorted(indexes, key=lambda r: r.offset):  # file order: a later record wins
            rec = _records_between(f, index.offset, index.offset + index.length)[0]
            if isinstance(rec, Metadata):
                meta.setdefault(rec.name, {}).update(rec.metadata)
            elif isinstance(rec, Attachment):
                attachments[rec.name] = rec.data
    return meta, attachments


def _read_indexed(f: IO[bytes], path: Path) -> RunData | None:
    """A complete log's metadata, summary and attachments through its summary section's
    indexes, or None when the caller must read it through instead: the log has no such index
    or no ``summary`` metadata, or its bytes do not match the CRCs it recorded (the data
    section's, which covers every chunk, and the summary section's), or it recorded no data
    section CRC (older logs): then the read through, which checks each chunk and says where
    the damage is, gives the answer, so both ways of reading a log agree."""
    try:
        tail = _tail(f)
        if tail is None or tail.data_crc == 0 or tail.data_crc != _crc_of(f, 0, tail.data_end):
            return None
        if not _summary_crc_ok(f):
            return None
        found = _indexed_metadata(f, tail)
        if found is None:
            return None
        meta, attachments = found
        if "summary" not in meta or "config" not in meta:
            return None
    except Exception:  # anything unexpected: the full read decides
        return None
    try:
        summary = json.loads(meta["summary"]["summary"])
        config = {k: json.loads(v) for k, v in meta["config"].items()}
    except (KeyError, TypeError, ValueError):
        return None
    return RunData(path, config, attachments, {}, True, summary, *_upright(path, meta.get("upright", {})))


def _upright(path: Path, record: dict[str, str]) -> tuple[int, dict]:
    """(log schema, the values decoded) of a log's ``upright`` metadata; a value that is not
    JSON is kept as its text (the reader of that key says what it expected)."""
    schema = _log_schema(path, record["log_schema"]) if "log_schema" in record else 0
    values = {}
    for k, v in record.items():
        try:
            values[k] = json.loads(v)
        except ValueError:
            values[k] = v
    return schema, values


def _log_schema(path: Path, text) -> int:
    """The log schema a metadata value names; a newer one than this reader knows is an error
    (its fields may mean something else), not a misread."""
    try:
        schema = json.loads(text)
    except (TypeError, ValueError):
        schema = None
    if not isinstance(schema, int) or isinstance(schema, bool) or schema < 1:
        raise UprightError(f"{path}: metadata 'upright' field 'log_schema': expected a version number "
                           f"(got {str(text)[:40]!r})")
    if schema > LOG_SCHEMA:
        raise UprightError(f"{path}: written with log schema {schema}, newer than this upright reads "
                           f"({LOG_SCHEMA}); upgrade upright (pip install -U upright) to read it")
    return schema
