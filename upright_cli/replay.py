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
- ``world/ee_path``: ``LineStrips3D`` of the tray origin r_ew_w from t = 0 up to the current
  step (it grows as time advances).
- ``world/goal``: ``Points3D`` at the metadata's ``goal_w`` (static).
- ``world/obstacles/<name>``: ``Ellipsoids3D`` spheres of the scenario's obstacles (static).
- ``plots/error/<name>``: object error ‖r(t) − r(0)‖ (``/objects/error``) [mm].
- ``plots/compute_ms``: wall time of each MPC update (``/mpc/stats`` total_ms) [ms].
- ``plots/slack``: the largest slack of each update (``/mpc/stats`` slack_max), unitless.
- ``events``: a ``TextLog`` line when an object is first reported dropped.

Everything is sent column-wise (``RecordingStream.send_columns``), one call per entity, so a
6 s run replays in well under a second; nothing is subsampled.
"""

from __future__ import annotations

import base64
import os
import sys
import uuid
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import UprightError

#: Rerun application id and the timeline all data is logged on (simulated time, duration [s]).
APPLICATION_ID = "upright"
TIMELINE = "sim_time"

_ROBOT_COLOUR = (170, 175, 185, 255)
_BASE_COLOUR = (90, 95, 105, 255)
_TRAY_COLOUR = (60, 60, 70, 255)
_CYLINDER_COLOUR = (217, 89, 140, 255)  # the simulator's colours (sim.World._shapes)
_OBJECT_COLOUR = (191, 153, 89, 255)
_PATH_COLOUR = (40, 120, 230, 255)
_GOAL_COLOUR = (30, 200, 60, 255)
_OBSTACLE_COLOUR = (230, 60, 50, 110)


def has_display() -> bool:
    """Whether a viewer window can open: DISPLAY or WAYLAND_DISPLAY is set (always on macOS/Windows)."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def default_rrd_path(log_path: str | Path) -> Path:
    """Where a replay is saved when no viewer can be shown: the log's path with suffix ``.rrd``."""
    return Path(log_path).with_suffix(".rrd")


def replay(log_path, save: str | Path | None = None, spawn: bool | None = None) -> Path | None:
    """Show a run in Rerun: robot links, tray and objects as 3-D shapes moving over time, the EE path and goal,
    obstacles, and time series of object error, compute time and slack. save=FILE.rrd writes a recording without
    a viewer; spawn=None means: spawn a viewer only if a display is available (DISPLAY/WAYLAND_DISPLAY set),
    otherwise save next to the log as <log>.rrd. Returns the .rrd path when one was written.

    ``save`` and ``spawn=True`` together both write the file and show the viewer. Raises
    :class:`UprightError` if the file is not a readable run log, the .rrd cannot be written
    or the viewer cannot be started.
    """
    import rerun as rr

    from .log import read_run

    log_path = Path(log_path)
    run = read_run(log_path)  # UprightError for a missing or non-MCAP file
    state = run.frame("/robot/state")
    if state.empty or "q_0" not in state:
        raise UprightError(f"{log_path}: not an upright run log (no /robot/state messages)")

    if spawn is None:
        spawn = save is None and has_display()
    rrd = Path(save) if save is not None else (None if spawn else default_rrd_path(log_path))
    if rrd is not None and not rrd.parent.is_dir():
        raise UprightError(f"cannot write '{rrd}': directory '{rrd.parent}' does not exist")

    rec = rr.RecordingStream(APPLICATION_ID, recording_id=uuid.uuid4())
    blueprint = _blueprint()
    sinks = []
    if rrd is not None:
        sinks.append(rr.FileSink(str(rrd)))
    if spawn:
        try:
            rr.spawn(connect=False, recording=rec)  # blocks until the viewer accepts connections
        except Exception as exc:  # no viewer binary, port taken, ...
            raise UprightError(f"cannot start the Rerun viewer: {exc}") from None
        sinks.append(rr.GrpcSink())
    try:
        rec.set_sinks(*sinks, default_blueprint=blueprint)
    except Exception as exc:
        raise UprightError(f"cannot open Rerun output ({rrd or 'viewer'}): {exc}") from None
    try:
        rec.send_recording_name(log_path.stem)
        log_run(rec, run)
        rec.flush()
    except RuntimeError as exc:  # the SDK's sink errors (viewer unreachable, file not writable)
        hint = "; without a viewer, save a recording instead (save=FILE.rrd)" if spawn else ""
        raise UprightError(f"replay of '{log_path}' failed: {exc}{hint}") from None
    finally:
        rec.disconnect()
    return rrd


def log_run(rec, run) -> None:
    """Log everything of a :class:`~upright_cli.log.RunData` to the recording stream ``rec``."""
    import rerun as rr

    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    _log_robot(rec, run.frame("/robot/state"), viewed_robot(run))
    _log_tray(rec, run.frame("/ee/pose"))
    _log_objects(rec, run)
    _log_goal_and_obstacles(rec, run.config, run.frame("/obstacles/pose"))
    _log_plots(rec, run)


# ---- helpers --------------------------------------------------------------------------------


def _times(df):
    import rerun as rr

    return [rr.TimeColumn(TIMELINE, duration=df["t"].to_numpy(float))]


def _send_poses(rec, entity: str, df) -> None:
    """Transform3D per row of a pose frame (columns t, r_x..r_z, q_x..q_w: parent -> entity)."""
    import rerun as rr

    if df.empty:
        return
    r = df[["r_x", "r_y", "r_z"]].to_numpy(float)
    quat = df[["q_x", "q_y", "q_z", "q_w"]].to_numpy(float)
    rec.send_columns(entity, indexes=_times(df), columns=rr.Transform3D.columns(translation=r, quaternion=quat))


def _blueprint():
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="scene", origin="world"),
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
    """The robot of a run as the log itself describes it (its ``/robot_description`` URDF, meshes
    embedded), or for older logs through :func:`run_robot` (the robot file, its URDF on this
    machine)."""
    import pinocchio as pin

    name = str(run.config.get("robot") or "robot")
    description = run.frame("/robot_description")
    if not description.empty and isinstance(description["data"].iloc[0], str):
        text = description["data"].iloc[0]
        try:
            model = pin.buildModelFromXML(text)
            root = ET.fromstring(text)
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


def _log_robot(rec, state, robot: ViewedRobot) -> None:
    """Static link shapes and per-step link poses oMf from FK of q (N, nq) at every step."""
    import pinocchio as pin
    import rerun as rr
    from scipy.spatial.transform import Rotation

    from .robot_file import EE_LINK

    model = robot.model
    data = model.createData()
    geometry = robot.shapes
    links = [(f.name, i) for i, f in enumerate(model.frames)
             if f.type == pin.FrameType.BODY and f.name in geometry and f.name != EE_LINK]

    for name, _ in links:
        entity = f"world/robot/{name}"
        items = geometry[name]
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

    columns = [f"q_{i}" for i in range(model.nq)]
    if not set(columns) <= set(state.columns) or f"q_{model.nq}" in state.columns:
        raise UprightError(f"/robot/state: q does not have the {model.nq} joints of robot '{robot.name}'")
    q = state[columns].to_numpy(float)
    N = len(q)
    r = np.empty((len(links), N, 3))
    C = np.empty((len(links), N, 3, 3))
    for k in range(N):
        pin.framesForwardKinematics(model, data, q[k])
        for j, (_, fid) in enumerate(links):
            M = data.oMf[fid]
            r[j, k], C[j, k] = M.translation, M.rotation
    times = _times(state)
    for j, (name, _) in enumerate(links):
        quat = Rotation.from_matrix(C[j]).as_quat()
        rec.send_columns(f"world/robot/{name}", indexes=times,
                         columns=rr.Transform3D.columns(translation=r[j], quaternion=quat))


# ---- tray, objects, scene -------------------------------------------------------------------


def _log_tray(rec, ee) -> None:
    import rerun as rr

    from .arrangement import TRAY_SIDE_LENGTHS

    tl = np.asarray(TRAY_SIDE_LENGTHS, float)
    rec.log("world/tray", rr.Boxes3D(half_sizes=[tl / 2], centers=[(0.0, 0.0, -tl[2] / 2)], colors=[_TRAY_COLOUR],
                                     fill_mode="solid"), static=True)
    ee = ee.sort_values("t") if not ee.empty else ee
    _send_poses(rec, "world/tray", ee)
    if ee.empty:
        return
    # growing path of the tray origin: the strip at step k holds points 0..k
    p = ee[["r_x", "r_y", "r_z"]].to_numpy(np.float32)
    strips = [p[: k + 1] for k in range(len(p))]
    rec.log("world/ee_path", rr.LineStrips3D.from_fields(colors=[_PATH_COLOUR], radii=[0.004]), static=True)
    rec.send_columns("world/ee_path", indexes=_times(ee), columns=rr.LineStrips3D.columns(strips=strips))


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



def _log_objects(rec, run) -> None:
    import rerun as rr

    poses = run.frame("/objects/pose")
    arr = _arrangement(run)
    bodies = {b.name: b for b in arr.bodies} if arr is not None else {}
    names = list(bodies) + sorted(set(poses["frame"]) - set(bodies) if not poses.empty else [])
    for name in names:
        entity = f"world/objects/{name}"
        if name in bodies:
            rec.log(entity, object_shape(bodies[name]), static=True)
        else:  # no arrangement to say what it looks like
            rec.log(entity, rr.Points3D([(0.0, 0.0, 0.0)], radii=[0.02], colors=[_OBJECT_COLOUR]), static=True)
        if not poses.empty:
            _send_poses(rec, entity, poses[poses["frame"] == name].sort_values("t"))


def _log_goal_and_obstacles(rec, config: dict, poses) -> None:
    """Goal point; obstacles as spheres — moving ones (thrown balls, sudden obstacles) posed over
    time from ``/obstacles/pose``, static ones at their metadata position."""
    import rerun as rr

    goal = config.get("goal_w")
    if goal is not None and len(goal) == 3:
        rec.log("world/goal", rr.Points3D([goal], radii=[0.02], colors=[_GOAL_COLOUR], labels=["goal"]), static=True)
    for k, ob in enumerate(config.get("obstacles") or []):
        name = str(ob.get("name") or f"obstacle_{k}")
        entity = f"world/obstacles/{rr.escape_entity_path_part(name)}"
        track = poses[poses["frame"] == name].sort_values("t") if not poses.empty else poses
        moving = ob.get("kind") in ("sudden", "projectile") and not track.empty
        centre = [0.0, 0.0, 0.0] if moving else ob.get("position")
        if centre is None:
            continue
        rec.log(entity, rr.Ellipsoids3D(centers=[centre], half_sizes=[[float(ob["radius"])] * 3],
                                        colors=[_OBSTACLE_COLOUR], fill_mode="solid", labels=[name]), static=True)
        if moving:
            _send_poses(rec, entity, track)


# ---- plots ----------------------------------------------------------------------------------


def _numeric(series) -> np.ndarray:
    """A column as float64 with missing values (null in the JSON) as NaN."""
    import pandas as pd

    return pd.to_numeric(series, errors="coerce").to_numpy(float)


def _log_plots(rec, run) -> None:
    import rerun as rr

    err = run.frame("/objects/error")
    if not err.empty:
        err = err.sort_values("t")
        for col in [c for c in err.columns if c.startswith("error_m.")]:
            name = col[len("error_m."):]
            entity = f"plots/error/{rr.escape_entity_path_part(name)}"
            rec.log(entity, rr.SeriesLines(names=[name]), static=True)
            rec.send_columns(entity, indexes=_times(err), columns=rr.Scalars.columns(scalars=_numeric(err[col]) * 1e3))
        if "dropped" in err:
            seen: set[str] = set()
            for t, dropped in zip(err["t"], err["dropped"]):
                for name in dropped if isinstance(dropped, list) else []:
                    if name not in seen:
                        seen.add(name)
                        rec.set_time(TIMELINE, duration=float(t))
                        rec.log("events", rr.TextLog(f"object '{name}' dropped", level="WARN"))
    stats = run.frame("/mpc/stats")
    if not stats.empty:
        stats = stats.sort_values("t")
        for col, entity, label in (("total_ms", "plots/compute_ms", "compute time [ms]"),
                                   ("slack_max", "plots/slack", "slack (max)")):
            if col in stats:
                rec.log(entity, rr.SeriesLines(names=[label]), static=True)
                rec.send_columns(entity, indexes=_times(stats), columns=rr.Scalars.columns(scalars=_numeric(stats[col])))
