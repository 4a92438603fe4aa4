"""Task files (``tasks/*.yaml``, or a joint path's CSV itself): what the tray should do beyond
reaching one goal point (docs/design.md §Tasks; the keys in docs/configuration.md).

```yaml
kind: waypoints            # tray positions as offsets from its start [m], reached in turn
waypoints:
  - {position: [1.5, 0.0, 0.0], tolerance: 0.03, dwell: 1.0}   # tolerance [m], dwell [s]

kind: ee_path              # a time-parameterised tray path
path: {shape: circle, radius: 0.75, period: 8.0, laps: 1, heading_deg: 90, direction: ccw}
#     {shape: line, to: [1.0, 0.0, 0.0], period: 6.0, laps: 2}       start -> to -> start
#     {shape: polyline, points: [[1, 0, 0], [1, 1, 0]], speed: 0.5}  from the start [m/s]
ramp: 1.0                  # the path's speed rises from rest over this time, and falls at its end [s]

kind: joint_path           # a joint-space trajectory, tracked with the balancing constraints kept
file: plan.csv             # columns t, q:<joint> for every joint, optionally v:<joint> (or `points:`)
joint_weight: 1000.0       # w_q on ‖q − q_d‖² beside the tray's w_r (the configuration's ee_position)
```

A CSV file given as the task is a joint path with the defaults. Everything here is checked
without a robot; :mod:`upright_cli.tasks.run` checks the rest against the robot's joints and
limits when a run is set up.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal, Union

import numpy as np
from pydantic import Field

from .. import inputs
from ..errors import FileError, InputProblem, short_repr
from ..files import read_text
from ..vocabulary import LONGEST_OFFSET_M, LONGEST_RUN_S, Strict
from .paths import nominal_duration, nominal_speed, path_length

#: Bounds of a task's numbers (docs/design.md §Input files). Offsets are bounded as ``--goal``'s.
MAX_OFFSET = LONGEST_OFFSET_M  # |offset component| [m]
MAX_CSV_BYTES = 64 << 20  # a joint path's CSV: a million rows of a few joints
MAX_SPEED = 5.0  # nominal path speed [m/s]: past any mobile manipulator carrying a tray
MAX_WAYPOINTS = 1000
MAX_PATH_POINTS = 1_000_000  # rows of a joint path

Offset = inputs.length(MAX_OFFSET)
Vec3 = Annotated[list[Offset], Field(min_length=3, max_length=3)]
Seconds = Annotated[float, Field(gt=0, le=LONGEST_RUN_S)]


class TaskError(FileError):
    """A task file is malformed, or does not fit the robot."""


class WaypointSpec(Strict):
    position: Vec3
    tolerance: float = Field(0.03, gt=0, le=1.0)  # [m]
    dwell: float = Field(0.5, ge=0, le=LONGEST_RUN_S)  # [s]


class WaypointsTask(Strict):
    kind: Literal["waypoints"]
    description: str = ""
    duration: Seconds | None = None  # a run's duration when --duration is not given
    waypoints: Annotated[list[WaypointSpec], Field(min_length=1, max_length=MAX_WAYPOINTS)]


class Circle(Strict):
    """A horizontal circle through the start: its centre ``radius`` away in the direction
    ``heading_deg`` (world xy plane, from +x), run ``laps`` times in ``period`` each."""

    shape: Literal["circle"]
    radius: inputs.length(MAX_OFFSET / 2, 0.0, positive=True)
    period: Seconds
    laps: float = Field(1.0, gt=0, le=1000)
    heading_deg: float = Field(90.0, ge=-360, le=360)
    direction: Literal["ccw", "cw"] = "ccw"


class Line(Strict):
    """From the start to ``to`` and back (a cosine in time), ``laps`` times in ``period`` each."""

    shape: Literal["line"]
    to: Vec3
    period: Seconds
    laps: float = Field(1.0, gt=0, le=1000)


class Polyline(Strict):
    """From the start through ``points`` in turn at ``speed``."""

    shape: Literal["polyline"]
    points: Annotated[list[Vec3], Field(min_length=1, max_length=MAX_WAYPOINTS)]
    speed: float = Field(gt=0, le=MAX_SPEED)  # [m/s]


class EEPathTask(Strict):
    kind: Literal["ee_path"]
    description: str = ""
    duration: Seconds | None = None  # a run's duration when --duration is not given
    path: Annotated[Union[Circle, Line, Polyline], Field(discriminator="shape")]
    ramp: float = Field(1.0, ge=0, le=60)  # [s]
    tray_weight: float = Field(100.0, gt=0, le=1e9)  # w_r: the configuration's ee_position for the run
    tolerance: float = Field(0.03, gt=0, le=1.0)  # [m]: done once this near the path's end after it


class JointPoint(Strict):
    t: float = Field(ge=0, le=LONGEST_RUN_S)
    q: Annotated[list[float], Field(min_length=1, max_length=64)]
    v: Annotated[list[float], Field(min_length=1, max_length=64)] | None = None


class JointPathTask(Strict):
    kind: Literal["joint_path"]
    description: str = ""
    duration: Seconds | None = None  # a run's duration when --duration is not given
    file: str | None = None
    points: Annotated[list[JointPoint], Field(min_length=2, max_length=MAX_WAYPOINTS)] | None = None
    joint_weight: float = Field(1000.0, ge=0, le=1e9)
    tolerance: float = Field(0.03, gt=0, le=1.0)  # [m]


#: The schema of each ``kind``.
SCHEMAS = {"waypoints": WaypointsTask, "ee_path": EEPathTask, "joint_path": JointPathTask}
_ENTRIES = {"waypoints": inputs.Entries("waypoint", lambda e: None), "points": inputs.Entries("point", lambda e: None)}
_EXPECTED = "with a kind (waypoints, ee_path or joint_path)"
#: A task file as the input loader sees it, one per kind (the document's ``kind`` picks it).
KINDS = {k: inputs.Kind(m, TaskError, _ENTRIES, _EXPECTED) for k, m in SCHEMAS.items()}


@dataclass(frozen=True)
class JointSamples:
    """A joint-space path as given: times t (n,) [s], increasing; positions q (n, nq) by
    ``joints`` (names, or None where the file gave none: the robot's order); velocities v
    (n, nq) or None."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray | None
    joints: tuple[str, ...] | None


@dataclass(frozen=True)
class TaskFile:
    """A loaded task: its source, its text, its validated spec and, for a joint path, its samples."""

    source: str
    text: str
    spec: WaypointsTask | EEPathTask | JointPathTask
    samples: JointSamples | None = None

    @property
    def kind(self) -> str:
        return self.spec.kind

    @property
    def name(self) -> str:
        """The task's name in run names and reports: the file's stem."""
        return Path(self.source).stem


def default_duration(task: TaskFile) -> float:
    """How long a run of ``task`` lasts when no duration is given [s]: the file's ``duration``;
    without one, a path's end plus 3 s to settle, or 10 s per waypoint and its dwell."""
    spec = task.spec
    if spec.duration is not None:
        return float(spec.duration)
    if isinstance(spec, WaypointsTask):
        return float(sum(10.0 + w.dwell for w in spec.waypoints))
    if isinstance(spec, EEPathTask):
        T_n = nominal_duration(spec.path)
        return T_n + min(spec.ramp, T_n) + 3.0
    return float(task.samples.t[-1]) + 3.0


def joint_path_csv(t: np.ndarray, q: np.ndarray, v: np.ndarray | None, joints) -> str:
    """The CSV of a joint path (what :func:`parse_csv` reads): times t (n,) [s], positions q
    (n, nq) and velocities v (n, nq) or None of the named joints, every number as Python's
    shortest round-tripping repr."""
    header = ["t"] + [f"q:{n}" for n in joints] + ([f"v:{n}" for n in joints] if v is not None else [])
    cols = [np.asarray(t, float)[:, None], np.asarray(q, float)] + ([np.asarray(v, float)] if v is not None else [])
    rows = np.hstack(cols)
    return "\n".join([",".join(header)] + [",".join(repr(float(x)) for x in row) for row in rows]) + "\n"


def load_task(path: str | Path) -> TaskFile:
    """Read and validate a task file (YAML, or a joint path's CSV); raises :class:`TaskError`."""
    source = str(path)
    if source.lower().endswith(".csv"):
        text = read_task_text(source)
        return TaskFile(source, text, JointPathTask(kind="joint_path", file=Path(source).name), parse_csv(text, source))
    text, raw = inputs.read_document(KINDS["waypoints"], path)
    return _task(text, raw, source)


def parse_task(text: str, source: str) -> TaskFile:
    """A task given as text (a task message's): a joint path's CSV when it starts with ``t,``,
    else a task's YAML, which must be self-contained (a joint path's ``points``, not a ``file``)."""
    if text.startswith("t,"):
        return TaskFile(source, text, JointPathTask(kind="joint_path", file=source), parse_csv(text, source))
    raw = inputs.parse_document(KINDS["waypoints"], text, source)
    if raw.get("kind") == "joint_path" and raw.get("file") is not None:
        raise TaskError(source, None, "file", "a task sent as text names no file: give its `points`, or send the CSV")
    return _task(text, raw, source)


def _task(text: str, raw: dict, source: str) -> TaskFile:
    """The task of a YAML document ``raw`` (its ``text``)."""
    kind = raw.get("kind")
    if kind not in SCHEMAS:
        raise TaskError(source, None, "kind", f"must be one of {', '.join(SCHEMAS)} (got {short_repr(kind)})")
    spec = inputs.validate(KINDS[kind], raw, source)
    samples = None
    if isinstance(spec, JointPathTask):
        samples = _joint_samples(spec, source)
    _check_path(spec, source)
    return TaskFile(source, text, spec, samples)


def read_task_text(path, named_by: str | None = None) -> str:
    """The text of a task's file at ``path`` (at most :data:`MAX_CSV_BYTES`); :class:`TaskError`
    when it cannot be read, naming the task file ``named_by`` (its field ``file``) when the path
    is the CSV that file names."""
    try:
        return read_text(path, limit=MAX_CSV_BYTES)
    except InputProblem as p:
        if named_by is None:
            raise TaskError(str(path), None, None, p.problem) from None
        raise TaskError(named_by, None, "file", f"{path}: {p.problem}") from None


def _joint_samples(spec: JointPathTask, source: str) -> JointSamples:
    if (spec.file is None) == (spec.points is None):
        raise TaskError(source, None, "file", "a joint path needs exactly one of `file` (a CSV) or `points`")
    if spec.file is not None:
        csv_path = Path(source).parent / spec.file
        return parse_csv(read_task_text(csv_path, named_by=source), str(csv_path))
    t = np.array([p.t for p in spec.points])
    nq = len(spec.points[0].q)
    for i, p in enumerate(spec.points):
        if len(p.q) != nq or (p.v is not None and len(p.v) != nq):
            raise TaskError(source, f"point #{i + 1}", "q" if len(p.q) != nq else "v",
                            f"{len(p.q) if len(p.q) != nq else len(p.v)} numbers where point #1 has {nq}")
        if (p.v is None) != (spec.points[0].v is None):
            raise TaskError(source, f"point #{i + 1}", "v", "every point gives v, or none does")
    _check_times(t, source, lambda i: (f"point #{i + 1}", "t"))
    v = None if spec.points[0].v is None else np.array([p.v for p in spec.points])
    return JointSamples(t, np.array([p.q for p in spec.points]), v, None)


def parse_csv(text: str, source: str) -> JointSamples:
    """A joint path's CSV: a header ``t, q:<joint>..., [v:<joint>...]`` and one row per sample."""
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        raise TaskError(source, None, None, "empty: expected a header t,q:<joint>,... and rows")
    header = [h.strip() for h in rows[0]]
    if not header or header[0] != "t":
        raise TaskError(source, "header", None, f"the first column must be 't' (got {header[:1]})")
    qs = [h[2:] for h in header[1:] if h.startswith("q:")]
    vs = [h[2:] for h in header[1:] if h.startswith("v:")]
    other = [h for h in header[1:] if not h.startswith(("q:", "v:"))]
    if other or not qs or (vs and vs != qs) or len(set(qs)) != len(qs):
        why = (f"unknown column '{other[0]}' (columns are t, q:<joint>, v:<joint>)" if other else
               "no q:<joint> columns" if not qs else "a joint named twice" if len(set(qs)) != len(qs) else
               "the v:<joint> columns must name the q:<joint> joints, in their order")
        raise TaskError(source, "header", None, why)
    data = rows[1:]
    if len(data) < 2 or len(data) > MAX_PATH_POINTS:
        raise TaskError(source, None, None, f"{len(data)} rows: a joint path has 2 to {MAX_PATH_POINTS} samples")
    values = np.empty((len(data), len(header)))
    for i, row in enumerate(data):
        if len(row) != len(header):
            raise TaskError(source, f"row {i + 2}", None, f"{len(row)} columns where the header has {len(header)}")
        for j, cell in enumerate(row):
            try:
                x = float(cell)
            except ValueError:
                x = math.nan
            if not math.isfinite(x):
                raise TaskError(source, f"row {i + 2}", header[j], f"expected a finite number (got {cell!r})")
            values[i, j] = x
    t = values[:, 0]
    _check_times(t, source, lambda i: (f"row {i + 2}", "t"))
    nq = len(qs)
    return JointSamples(t, values[:, 1:1 + nq], values[:, 1 + nq:1 + 2 * nq] if vs else None, tuple(qs))


def _check_times(t: np.ndarray, source: str, where) -> None:
    if t[0] < 0 or t[-1] > LONGEST_RUN_S:
        i = 0 if t[0] < 0 else len(t) - 1
        raise TaskError(source, *where(i), f"times must lie in [0, {LONGEST_RUN_S:g}] s (got {t[i]:g})")
    bad = np.flatnonzero(np.diff(t) <= 0)
    if len(bad):
        i = int(bad[0]) + 1
        raise TaskError(source, *where(i), f"times must increase ({t[i]:g} s after {t[i - 1]:g} s)")


def _check_path(spec, source: str) -> None:
    """A tray path of some length, its nominal speed within :data:`MAX_SPEED` (a period in
    minutes meant as seconds, say) and its duration within the longest run."""
    if not isinstance(spec, EEPathTask):
        return
    path = spec.path
    if path_length(path) < 1e-3:
        raise TaskError(source, None, "path", "has no length (under 1 mm): give points or a `to` away from the start")
    v = nominal_speed(path)
    if v > MAX_SPEED:
        raise TaskError(source, None, "path.speed" if isinstance(path, Polyline) else "path.period",
                        f"gives a path speed of {v:.3g} m/s, above {MAX_SPEED:g} m/s")
    if nominal_duration(path) + spec.ramp > LONGEST_RUN_S:
        raise TaskError(source, None, "path", f"takes longer than the longest run ({LONGEST_RUN_S:g} s)")
