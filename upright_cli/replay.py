"""Replay a run log in Rerun (``upright replay``): the robot, tray and objects moving, and plots.

One MCAP run log (:mod:`upright_cli.log`) becomes one Rerun recording on the duration
timeline ``sim_time`` (simulated time [s]), every control step (100 Hz) of every topic.
Entity layout (world frame w, z up, metres):

- ``world/robot/<link>``: every URDF link with geometry to draw (the tray excepted), posed
  per step by a ``Transform3D`` = the link frame C_wl, r_lw_w from pinocchio forward
  kinematics of the logged q (``/robot/state``). The robot comes from the log alone: the URDF
  of its ``/robot_description``, whose visuals embed the collision meshes as binary glTF
  (static ``Asset3D``; boxes as ``Boxes3D``), so a log replays on a machine that has neither
  its robot file nor its URDF. Logs from before that topic fall back to the robot file
  attached to them (its URDF found on this machine) and its collision meshes. An element
  with a non-identity ``<origin>`` sits in a child ``world/robot/<link>/collision_<i>`` with
  that origin as a static transform.
- ``world/tray``: the ``TRAY_SIDE_LENGTHS`` box below the plane z = 0 of frame e, posed from
  ``/ee/pose`` (the simulator's measured tray pose, not FK).
- ``world/objects/<name>``: each object's shape about its reference point (bounding-box
  centre), posed from ``/objects/pose``; cuboid ``Boxes3D``, cylinder ``Cylinders3D`` (axis
  along the object's z), wedge ``Mesh3D`` of :func:`upright_cli.geometry.wedge`'s hull.
- ``world/ee_path``: ``LineStrips3D`` of the tray origin r_ew_w: at each step the segment
  from the previous step's point to this one (the first step: its point alone), shown by the
  blueprint from t = 0 up to the time cursor, so the path grows as time advances.
- ``world/goal``: ``Points3D`` at the metadata's ``goal_w`` (static).
- ``world/obstacles/<name>``: ``Ellipsoids3D`` spheres of the scenario's obstacles (static).
- ``plots/error/<name>``: object error ‖r(t) − r(0)‖ (``/objects/error``) [mm].
- ``plots/compute_ms``: wall time of each MPC update (``/mpc/stats`` total_ms) [ms].
- ``plots/slack``: the largest slack of each update (``/mpc/stats`` slack_max), unitless.
- ``events``: a ``TextLog`` line when an object is first reported dropped.

Names of objects, links and obstacles are escaped as single entity path parts
(``rr.escape_entity_path_part``): an object named ``a/b`` is the one entity
``world/objects/a\\/b``, not ``a`` with a child ``b``.

The log is read one message at a time (:mod:`upright_cli.replay_stream`) and sent column-wise
(``RecordingStream.send_columns``) in batches of at most :data:`BATCH_ROWS` rows per entity,
to a file sink that writes as it goes: memory stays bounded whatever the run's length, and
nothing is subsampled.
"""

from __future__ import annotations

import base64
import json
import os
import sys
import uuid
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import FileError, UprightError
from .palette import ARM_RGBA, BASE_RGBA, CYLINDER_RGBA, GOAL_RGBA, OBJECT_RGBA, OBSTACLE_RGBA, PATH_RGBA, TRAY_RGBA, rgba8

#: Rerun application id and the timeline all data is logged on (simulated time, duration [s]).
APPLICATION_ID = "upright"
TIMELINE = "sim_time"

#: Rows of one entity held before they are sent (one ``send_columns`` call, one chunk of the
#: recording): 10 s of a 100 Hz topic.
BATCH_ROWS = 1000

#: How every .rrd file starts (Rerun's file signature): a file that does is a recording,
#: which a replay may replace; anything else is not overwritten.
RRD_MAGIC = b"RRF2"

#: The topics replay draws.
TOPICS = ("/robot_description", "/robot/state", "/ee/pose", "/objects/pose", "/obstacles/pose", "/objects/error",
          "/mpc/stats")

_ROBOT_COLOUR = rgba8(ARM_RGBA)  # the palette every view of a run shares
_BASE_COLOUR = rgba8(BASE_RGBA)
_TRAY_COLOUR = rgba8(TRAY_RGBA)
_CYLINDER_COLOUR = rgba8(CYLINDER_RGBA)
_OBJECT_COLOUR = rgba8(OBJECT_RGBA)
_PATH_COLOUR = rgba8(PATH_RGBA)
_GOAL_COLOUR = rgba8(GOAL_RGBA)
_OBSTACLE_COLOUR = rgba8(OBSTACLE_RGBA)


def has_display() -> bool:
    """Whether a viewer window can open: DISPLAY or WAYLAND_DISPLAY is set (always on macOS/Windows)."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def default_rrd_path(log_path: str | Path) -> Path:
    """Where a replay is saved when no viewer can be shown: the log's path with suffix ``.rrd``."""
    return Path(log_path).with_suffix(".rrd")


def replay(log_path, save: str | Path | None = None, spawn: bool | None = None, *,
           batch: int | None = None) -> Path | None:
    """Show a run in Rerun: robot links, tray and objects as 3-D shapes moving over time, the EE path and goal,
    obstacles, and time series of object error, compute time and slack. save=FILE.rrd writes a recording without
    a viewer; spawn=None means: spawn a viewer only if a display is available (DISPLAY/WAYLAND_DISPLAY set),
    otherwise save next to the log as <log>.rrd. Returns the .rrd path when one was written.

    The log is streamed (:mod:`upright_cli.replay_stream`) and sent in batches of at most
    ``batch`` rows per entity (default :data:`BATCH_ROWS`), so memory does not grow with the
    run's length. The .rrd is written to a temporary file beside its name and renamed over it
    once complete (:func:`upright_cli.files.write_files`): an existing file of that name is
    replaced only if it is a Rerun recording (it starts with :data:`RRD_MAGIC`); a symbolic
    link, a directory or any other file there is refused, and a replay that fails leaves it
    as it was.

    ``save`` and ``spawn=True`` together both write the file and show the viewer. Raises
    :class:`UprightError` if the file is not a readable run log, the .rrd may not or cannot be
    written, or the viewer cannot be started.
    """
    from .files import starts_with, write_files
    from .log import read_run
    from .replay_stream import has_messages

    log_path = Path(log_path)
    batch = BATCH_ROWS if batch is None else int(batch)
    if batch < 1:
        raise UprightError(f"replay batch must be at least 1 row (got {batch})")
    # config and attachments (a complete log's through its index); UprightError for a missing,
    # special or non-MCAP file and for a newer log schema
    header = read_run(log_path, topics=())
    if not has_messages(log_path, "/robot/state"):
        raise UprightError(f"{log_path}: not an upright run log (no /robot/state messages)")

    if spawn is None:
        spawn = save is None and has_display()
    rrd = Path(save) if save is not None else (None if spawn else default_rrd_path(log_path))
    if rrd is None:
        _record(header, None, spawn, batch)
        return None
    if not rrd.parent.is_dir():
        raise UprightError(f"cannot write '{rrd}': directory '{rrd.parent}' does not exist")
    write_files(rrd.parent, [rrd.name], lambda tmp: _record(header, tmp, spawn, batch), ours=starts_with(RRD_MAGIC))
    return rrd


def _record(header, rrd: Path | None, spawn: bool, batch: int) -> None:
    """One recording of the run whose log ``header`` (:class:`~upright_cli.log.RunData`
    without messages) describes: streamed to the file ``rrd`` and/or a spawned viewer."""
    import rerun as rr

    rec = rr.RecordingStream(APPLICATION_ID, recording_id=uuid.uuid4())
    sinks = []
    if rrd is not None:
        sinks.append(rr.FileSink(str(rrd)))  # written as the data comes, not held in memory
    if spawn:
        try:
            rr.spawn(connect=False, recording=rec)  # blocks until the viewer accepts connections
        except Exception as exc:  # no viewer binary, port taken, ...
            raise UprightError(f"cannot start the Rerun viewer: {exc}") from None
        sinks.append(rr.GrpcSink())
    try:
        rec.set_sinks(*sinks, default_blueprint=_blueprint())
    except Exception as exc:
        raise UprightError(f"cannot open Rerun output ({rrd or 'viewer'}): {exc}") from None
    try:
        rec.send_recording_name(header.path.stem)
        log_stream(rec, header, batch)
        rec.flush()
    except RuntimeError as exc:  # the SDK's sink errors (viewer unreachable, file not writable)
        hint = "; without a viewer, save a recording instead (save=FILE.rrd)" if spawn else ""
        raise UprightError(f"replay of '{header.path}' failed: {exc}{hint}") from None
    finally:
        rec.disconnect()  # closes the file sink: the footer is written before the rename


def log_stream(rec, header, batch: int = BATCH_ROWS) -> None:
    """Log the run of ``header`` to the recording stream ``rec``, reading its messages one at a
    time from the file (at most ``batch`` rows per entity held before they are sent)."""
    import rerun as rr

    from .replay_stream import iter_messages

    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    scene = _Replay(rec, header, batch)
    for msg in iter_messages(header.path, TOPICS):
        scene.add(msg)
    scene.finish()


# ---- batches --------------------------------------------------------------------------------


class _Series:
    """One entity's rows not yet sent: times t [s] and one value per row, at most ``limit``
    of them; ``columns(values)`` makes the component columns of a batch for ``send_columns``."""

    def __init__(self, rec, entity: str, columns, limit: int):
        self.rec, self.entity, self.columns, self.limit = rec, entity, columns, limit
        self.times: list[float] = []
        self.values: list = []

    def add(self, t: float, value) -> None:
        self.times.append(t)
        self.values.append(value)
        if len(self.times) >= self.limit:
            self.flush()

    def flush(self) -> None:
        import rerun as rr

        if self.times:
            self.rec.send_columns(self.entity, indexes=[rr.TimeColumn(TIMELINE, duration=np.asarray(self.times))],
                                  columns=self.columns(self.values))
            self.times, self.values = [], []


def _pose_columns(values):
    """Transform3D columns of (r (3,) [m], quaternion xyzw (4,)) rows."""
    import rerun as rr

    return rr.Transform3D.columns(translation=np.array([r for r, _ in values], float),
                                  quaternion=np.array([q for _, q in values], float))


def _frame_columns(values):
    """Transform3D columns of (r (3,) [m], rotation matrix C (3, 3)) rows."""
    import rerun as rr
    from scipy.spatial.transform import Rotation

    return rr.Transform3D.columns(translation=np.array([r for r, _ in values], float),
                                  quaternion=Rotation.from_matrix(np.array([C for _, C in values])).as_quat())


def _scalar_columns(values):
    import rerun as rr

    return rr.Scalars.columns(scalars=np.array(values, float))


def _strip_columns(values):
    import rerun as rr

    return rr.LineStrips3D.columns(strips=values)


def _blueprint():
    import rerun.blueprint as rrb

    # the EE path is one segment per step, shown from t = 0 up to the time cursor: the path
    # grows as time advances while the recording holds each point once (a strip of every
    # point so far at every step would grow as the square of the run's length)
    path_so_far = rrb.VisibleTimeRange(TIMELINE, start=rrb.TimeRangeBoundary.infinite(),
                                       end=rrb.TimeRangeBoundary.cursor_relative())
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="scene", origin="world", overrides={f"/{EE_PATH}": [path_so_far]}),
            rrb.Vertical(
                rrb.TimeSeriesView(name="object error [mm]", origin="plots/error"),
                rrb.TimeSeriesView(name="MPC compute time [ms]", origin="plots/compute_ms"),
                rrb.TimeSeriesView(name="MPC slack (max)", origin="plots/slack"),
            ),
            column_shares=[2, 1],
        ),
        collapse_panels=True,
    )


# ---- robot ----------------------------------------------------------------------------------


def _floats(text: str | None, default) -> np.ndarray:
    return np.array([float(x) for x in text.split()]) if text else np.array(default, float)


def collision_geometry(urdf: Path) -> dict[str, list[tuple[np.ndarray, np.ndarray, ET.Element]]]:
    """Collision elements per URDF link: (xyz (3,) [m], rpy (3,) [rad], geometry element)."""
    return {name: [(xyz, rpy, g) for xyz, rpy, g, _ in items]
            for name, items in _elements(ET.parse(urdf).getroot(), "collision").items()}


def _elements(root: ET.Element, kind: str) -> dict[str, list[tuple[np.ndarray, np.ndarray, ET.Element, str]]]:
    """``kind`` ("collision" or "visual") elements per URDF link: (xyz (3,) [m], rpy (3,) [rad],
    geometry element, material name or "")."""
    out: dict[str, list] = {}
    for link in root.iter("link"):
        for el in link.findall(kind):
            geom = el.find("geometry")
            if geom is None or len(geom) == 0:
                continue
            origin = el.find("origin")
            xyz = _floats(origin.get("xyz") if origin is not None else None, (0, 0, 0))
            rpy = _floats(origin.get("rpy") if origin is not None else None, (0, 0, 0))
            material = el.find("material")
            out.setdefault(link.get("name"), []).append(
                (xyz, rpy, geom[0], material.get("name", "") if material is not None else ""))
    return out


@dataclass(frozen=True)
class ViewedRobot:
    """What replay draws of a robot.

    name: the robot's name; model: its pinocchio model (kinematics only, q as logged);
    shapes: per link, (xyz (3,) [m], rpy (3,) [rad], URDF geometry element, RGBA colour) of
    each element to draw in the link frame.
    """

    name: str
    model: object
    shapes: dict


def viewed_robot(run) -> ViewedRobot:
    """The robot of a run (:class:`~upright_cli.log.RunData`) as the log itself describes it
    (its ``/robot_description`` URDF, meshes embedded), or for older logs through
    :func:`run_robot` (the robot file, its URDF on this machine)."""
    description = run.frame("/robot_description")
    text = description["data"].iloc[0] if not description.empty else None
    return described_robot(run, text if isinstance(text, str) else None)


def described_robot(run, description: str | None) -> ViewedRobot:
    """The robot drawn from the URDF text ``description`` (a log's ``/robot_description``), or
    when it is None from the run's robot file (:func:`run_robot`); ``run`` gives the log's
    path, config and attachments."""
    import pinocchio as pin

    name = str(run.config.get("robot") or "robot")
    if description is not None:
        try:
            model = pin.buildModelFromXML(description)
            root = ET.fromstring(description)
        except (RuntimeError, ValueError, ET.ParseError) as exc:
            raise UprightError(f"{run.path}: /robot_description is not a URDF pinocchio reads: "
                               f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}") from None
        from .scene import BASE_MATERIAL

        colours = {BASE_MATERIAL: _BASE_COLOUR}  # scene.foxglove_urdf's materials: base and mount, arm
        # a link's visuals (its collision meshes, embedded), else its collision boxes (a link
        # with no visual, such as a UR arm's ee_link)
        elements = {**_elements(root, "collision"), **_elements(root, "visual")}
        shapes = {link: [(xyz, rpy, g, colours.get(m, _ROBOT_COLOUR)) for xyz, rpy, g, m in items]
                  for link, items in elements.items()}
        return ViewedRobot(name, model, shapes)
    robot = run_robot(run)
    shapes = {link: [(xyz, rpy, g, _BASE_COLOUR if link in robot.description.body_links else _ROBOT_COLOUR)
                     for xyz, rpy, g in items] for link, items in collision_geometry(robot.urdf_path).items()}
    return ViewedRobot(robot.name, robot.model, shapes)


def _shape_of(geom: ET.Element, colour):
    """A Rerun archetype for one URDF geometry element (mesh, box, cylinder, sphere), or None."""
    import rerun as rr

    if geom.tag == "mesh":
        url = geom.get("filename", "")
        if url.startswith("data:"):  # data:<media type>;base64,<bytes> (the log's own meshes)
            header, _, payload = url.partition(",")
            if not header.endswith(";base64"):
                return None
            try:
                contents = base64.b64decode(payload, validate=True)
            except ValueError:
                return None
            return rr.Asset3D(contents=contents, media_type=header[5:].split(";")[0], albedo_factor=colour)
        path = Path(url)
        if not path.is_file() or path.suffix.lower() not in (".stl", ".obj", ".glb", ".gltf"):
            return None
        scale = _floats(geom.get("scale"), (1, 1, 1))
        if not np.allclose(scale, 1.0):
            return None  # Asset3D has no scale; none of the robot's meshes is scaled
        return rr.Asset3D(path=path, albedo_factor=colour)
    if geom.tag == "box":
        return rr.Boxes3D(half_sizes=[_floats(geom.get("size"), (0, 0, 0)) / 2], colors=[colour], fill_mode="solid")
    if geom.tag == "cylinder":
        return rr.Cylinders3D(lengths=[float(geom.get("length"))], radii=[float(geom.get("radius"))], colors=[colour],
                              fill_mode="solid")
    if geom.tag == "sphere":
        return rr.Ellipsoids3D(radii=[float(geom.get("radius"))], colors=[colour], fill_mode="solid")
    return None


def run_robot(run):
    """The robot a run was made with: its logged robot file (``robot.yaml``, its URDF found on
    this machine), or the default robot for logs from before robot files."""
    from .robot import shared_robot
    from .robot_file import parse_robot

    text = run.attachments.get("robot.yaml")
    if text is None:
        return shared_robot()
    try:
        text = text.decode()
    except UnicodeDecodeError:
        raise UprightError(f"{run.path}: attachment 'robot.yaml' is not UTF-8 text") from None
    source = str(run.config.get("robot_file") or "")
    desc = parse_robot(text, source=f"{run.path}:robot.yaml", name=str(run.config.get("robot") or "robot"),
                       directory=Path(source).parent if source else None)
    return shared_robot(desc)


class _RobotPoser:
    """The robot's links: static shapes once, then per /robot/state message the link frames
    C_wl, r_lw_w from pinocchio forward kinematics of the logged q (nq,)."""

    def __init__(self, rec, robot: ViewedRobot, batch: int):
        import pinocchio as pin

        from .robot_file import EE_LINK

        self.robot, self.data = robot, robot.model.createData()
        self.links = [(f.name, i) for i, f in enumerate(robot.model.frames)
                      if f.type == pin.FrameType.BODY and f.name in robot.shapes and f.name != EE_LINK]
        self.series = []
        for name, _ in self.links:
            entity = f"world/robot/{entity_part(name)}"
            _log_link_shapes(rec, entity, robot.shapes[name])
            self.series.append(_Series(rec, entity, _frame_columns, batch))

    def add(self, source: str, t: float, q) -> None:
        import pinocchio as pin

        from .replay_stream import message_item

        nq = self.robot.model.nq
        bad = next((i for i, x in enumerate(q) if not _is_finite(x)), None) if isinstance(q, list) else None
        if not isinstance(q, list) or len(q) != nq or bad is not None:
            got = (type(q).__name__ if not isinstance(q, list) else f"{len(q)} entries" if len(q) != nq
                   else f"entry {bad} is {json.dumps(q[bad])}")
            raise FileError(source, message_item("/robot/state", t), "q",
                            f"expected the {nq} finite joint positions of robot '{self.robot.name}' (got {got})")
        pin.framesForwardKinematics(self.robot.model, self.data, np.asarray(q, float))
        for series, (_, fid) in zip(self.series, self.links):
            M = self.data.oMf[fid]
            series.add(t, (M.translation.copy(), M.rotation.copy()))


def _log_link_shapes(rec, entity: str, items) -> None:
    """A link's shapes, static: on the link's entity, or (an element with a non-identity
    ``<origin>``, or one of several) on a child ``collision_<i>`` with the origin as its transform."""
    import rerun as rr
    from scipy.spatial.transform import Rotation

    for k, (xyz, rpy, geom, colour) in enumerate(items):
        shape = _shape_of(geom, colour)
        if shape is None:
            continue
        identity = np.allclose(xyz, 0) and np.allclose(rpy, 0)
        if identity and len(items) == 1:
            rec.log(entity, shape, static=True)
        else:
            child = f"{entity}/collision_{k}"
            quat = Rotation.from_euler("xyz", rpy).as_quat()  # URDF rpy: fixed-axis roll, pitch, yaw
            rec.log(child, rr.Transform3D(translation=xyz, quaternion=rr.Quaternion(xyzw=quat)), static=True)
            rec.log(child, shape, static=True)


def entity_part(name: str) -> str:
    """``name`` as one part of a Rerun entity path: a ``/`` (or space, dot, ...) in an object's
    or link's name is escaped, so ``a/b`` is the single entity ``a\\/b``, not ``a`` with a child ``b``."""
    import rerun as rr

    return rr.escape_entity_path_part(name)


def _is_finite(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and np.isfinite(x)


def _number(x) -> float:
    """A logged number as a float; null (a NaN or infinity the log could not hold) as NaN."""
    return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else np.nan


def _pose(source: str, msg) -> tuple[np.ndarray, np.ndarray]:
    """(r (3,) [m], quaternion xyzw (4,)) of a ``foxglove.FrameTransform`` message; a null
    coordinate is NaN, a missing translation or rotation is bad input."""
    from .replay_stream import message_item

    out = []
    for key, axes in (("translation", "xyz"), ("rotation", "xyzw")):
        v = msg.data.get(key)
        if not isinstance(v, dict) or not set(axes) <= set(v):
            raise FileError(source, message_item(msg.topic, msg.t), key, f"expected an object with {', '.join(axes)}")
        out.append(np.array([_number(v[a]) for a in axes]))
    return out[0], out[1]


# ---- the run, message by message --------------------------------------------------------------


#: The entity of the EE path (segments shown from t = 0 up to the time cursor, see _blueprint).
EE_PATH = "world/ee_path"


class _Replay:
    """Everything of one run sent to ``rec`` as its messages come (:meth:`add`), at most
    ``batch`` rows per entity held; :meth:`finish` sends the rest and the static obstacles."""

    def __init__(self, rec, header, batch: int):
        import rerun as rr

        from .arrangement import TRAY_SIDE_LENGTHS

        self.rec, self.header, self.batch, self.source = rec, header, batch, str(header.path)
        self.robot: ViewedRobot | None = None
        self.poser: _RobotPoser | None = None
        self.series: dict[str, _Series] = {}
        self.path_end: np.ndarray | None = None  # the EE path's last point
        self.dropped: set[str] = set()
        tl = np.asarray(TRAY_SIDE_LENGTHS, float)
        rec.log("world/tray", rr.Boxes3D(half_sizes=[tl / 2], centers=[(0.0, 0.0, -tl[2] / 2)],
                                         colors=[_TRAY_COLOUR], fill_mode="solid"), static=True)
        rec.log(EE_PATH, rr.LineStrips3D.from_fields(colors=[_PATH_COLOUR], radii=[0.004]), static=True)
        arr = _arrangement(header)
        self.bodies = {b.name: b for b in arr.bodies} if arr is not None else {}
        for name, body in self.bodies.items():
            rec.log(self._object(name), object_shape(body), static=True)
        self.obstacles = {str(ob.get("name") or f"obstacle_{k}"): ob
                          for k, ob in enumerate(header.config.get("obstacles") or [])}
        goal = header.config.get("goal_w")
        if goal is not None and len(goal) == 3:
            rec.log("world/goal", rr.Points3D([goal], radii=[0.02], colors=[_GOAL_COLOUR], labels=["goal"]),
                    static=True)

    def _series(self, entity: str, columns) -> _Series:
        if entity not in self.series:
            self.series[entity] = _Series(self.rec, entity, columns, self.batch)
        return self.series[entity]

    @staticmethod
    def _object(name: str) -> str:
        return f"world/objects/{entity_part(name)}"

    def add(self, msg) -> None:
        """One message of the log (:class:`~upright_cli.replay_stream.LogMessage`)."""
        import rerun as rr

        topic, t, data = msg.topic, msg.t, msg.data
        if topic == "/robot_description":
            if self.robot is None and isinstance(data.get("data"), str):
                self.robot = described_robot(self.header, data["data"])
        elif topic == "/robot/state":
            if self.poser is None:  # a log without /robot_description: its robot file
                self.poser = _RobotPoser(self.rec, self.robot or described_robot(self.header, None), self.batch)
            self.poser.add(self.source, t, data.get("q"))
        elif topic == "/ee/pose":
            r, quat = _pose(self.source, msg)
            self._series("world/tray", _pose_columns).add(t, (r, quat))
            p = r.astype(np.float32)
            self._series(EE_PATH, _strip_columns).add(t, [p] if self.path_end is None else [self.path_end, p])
            self.path_end = p
        elif topic == "/objects/pose":
            name = str(data.get("child_frame_id"))
            entity = self._object(name)
            if name not in self.bodies and entity not in self.series:  # no arrangement to say what it looks like
                self.rec.log(entity, rr.Points3D([(0.0, 0.0, 0.0)], radii=[0.02], colors=[_OBJECT_COLOUR]), static=True)
            self._series(entity, _pose_columns).add(t, _pose(self.source, msg))
        elif topic == "/obstacles/pose":
            name = str(data.get("child_frame_id"))
            if self.obstacles.get(name, {}).get("kind") in _MOVING:
                self._series(_obstacle(name), _pose_columns).add(t, _pose(self.source, msg))
        elif topic == "/objects/error":
            self._errors(t, data)
        elif topic == "/mpc/stats":
            for key, entity, label in (("total_ms", "plots/compute_ms", "compute time [ms]"),
                                       ("slack_max", "plots/slack", "slack (max)")):
                if key in data:
                    if entity not in self.series:
                        self.rec.log(entity, rr.SeriesLines(names=[label]), static=True)
                    self._series(entity, _scalar_columns).add(t, _number(data[key]))

    def _errors(self, t: float, data: dict) -> None:
        """Object errors ‖r(t) − r(0)‖ [m] plotted in mm; a TextLog line when an object is first dropped."""
        import rerun as rr

        errors = data.get("error_m")
        for name, value in (errors.items() if isinstance(errors, dict) else ()):
            entity = f"plots/error/{entity_part(name)}"
            if entity not in self.series:
                self.rec.log(entity, rr.SeriesLines(names=[name]), static=True)
            self._series(entity, _scalar_columns).add(t, _number(value) * 1e3)
        dropped = data.get("dropped")
        for name in dropped if isinstance(dropped, list) else ():
            if isinstance(name, str) and name not in self.dropped:
                self.dropped.add(name)
                self.rec.set_time(TIMELINE, duration=t)
                self.rec.log("events", rr.TextLog(f"object '{name}' dropped", level="WARN"))

    def finish(self) -> None:
        """Send what is held; the obstacles' spheres (static: moving ones about their pose
        track, the others at their metadata position)."""
        import rerun as rr

        if self.poser is None:
            raise UprightError(f"{self.source}: not an upright run log (no /robot/state messages)")
        for series in [*self.poser.series, *self.series.values()]:
            series.flush()
        for name, ob in self.obstacles.items():
            moving = ob.get("kind") in _MOVING and _obstacle(name) in self.series
            centre = [0.0, 0.0, 0.0] if moving else ob.get("position")
            if centre is None:
                continue
            self.rec.log(_obstacle(name), rr.Ellipsoids3D(centers=[centre], half_sizes=[[float(ob["radius"])] * 3],
                                                          colors=[_OBSTACLE_COLOUR], fill_mode="solid",
                                                          labels=[name]), static=True)


#: Obstacle kinds that move (thrown balls, sudden obstacles): posed over time from ``/obstacles/pose``.
_MOVING = ("sudden", "projectile")


def _obstacle(name: str) -> str:
    return f"world/obstacles/{entity_part(name)}"


# ---- what the run's objects look like ----------------------------------------------------------


def _arrangement(run):
    """The run's arrangement: the attached file, else the one named in the config, else None."""
    from .arrangement import load_arrangement, parse_arrangement, resolve_arrangement

    text = run.attachments.get("arrangement.yaml")
    try:
        if text is not None:
            return parse_arrangement(text.decode(), source=f"{run.path}:arrangement.yaml")
        name = run.config.get("arrangement_file") or run.config.get("arrangement")
        if name:
            return load_arrangement(resolve_arrangement(name))
    except (UprightError, UnicodeDecodeError):
        pass
    return None


def object_shape(body):
    """The Rerun archetype of a placed :class:`~upright_cli.arrangement.Body` in its own frame o
    (origin at its reference point)."""
    import rerun as rr

    from .shapes import SHAPES, Box, Cylinder

    prim = SHAPES[body.shape].primitive(body.dims)
    if isinstance(prim, Box):
        return rr.Boxes3D(half_sizes=[np.asarray(prim.size) / 2], colors=[_OBJECT_COLOUR], fill_mode="solid")
    if isinstance(prim, Cylinder):
        return rr.Cylinders3D(lengths=[prim.height], radii=[prim.radius], colors=[_CYLINDER_COLOUR], fill_mode="solid")
    # one vertex per corner of every face, so each face is flat-shaded
    pos = prim.vertices[prim.triangles.reshape(-1)]
    normals = np.repeat(prim.face_normals(), 3, axis=0)
    return rr.Mesh3D(vertex_positions=pos, triangle_indices=np.arange(len(pos)).reshape(-1, 3),
                     vertex_normals=normals, albedo_factor=_OBJECT_COLOUR)
