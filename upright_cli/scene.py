"""The 3-D content of a run log, for Foxglove's 3D panel (docs/design.md §Logs, reports, replay).

The simulator writes, besides its data topics (:mod:`upright_cli.log`):

- ``/robot_description`` (schema ``std_msgs/String``, JSON ``{"data": <URDF>}``), once at
  t = 0: the robot as :func:`foxglove_urdf` prepares it for viewing. Foxglove's URDF support
  reads exactly this topic name and schema. The exact URDF the simulator loaded is attached to
  the log as ``robot.urdf``.
- ``/robot/tf_static`` (``foxglove.FrameTransforms``), once at t = 0: every fixed joint of the
  URDF, parent link -> child link.
- ``/robot/tf`` (``foxglove.FrameTransforms``), every control step: every moving joint (base
  x, y, yaw and the six arm joints), parent link -> child link, from pinocchio forward
  kinematics of the q logged on ``/robot/state`` at the same step.
- ``/scene`` (``foxglove.SceneUpdate``), once at t = 0: the tray, the objects, the obstacles and
  thrown balls, and the goal.

Why the transforms follow the URDF's own tree (rather than world -> every link): Foxglove keeps
one parent per frame, and its URDF layer adds the URDF's joints (parent link -> child link) to
the transform tree itself; transforms of the same frames from another parent would re-parent
them back and forth. For the same reason the simulator's measured tray pose (``/ee/pose``) is
the frame ``tray_measured``, not the URDF link ``tray``.

Why the scene is sent once: every entity is ``frame_locked`` in a frame that a pose topic
moves (the tray link from ``/robot/tf``, each object from ``/objects/pose``, each obstacle and
ball from ``/obstacles/pose``), so the shapes ride their frames and need not be repeated. A
frame that does not exist yet (a sudden obstacle before it appears, a ball before its launch)
leaves its entity undrawn until it does.

Why the meshes are embedded: the URDF the simulator loads names example-robot-data's meshes by
absolute path on the machine that ran it, and ``package://`` URLs need the viewer to have the
package installed and found; a log must show the robot anywhere. So the UR10 links' collision
meshes (the geometry the simulator collides; 0.29 MB of STL, against 9 MB for the visual
Collada meshes) travel inside the URDF as ``data:`` URLs, converted to binary glTF: STL has no
up axis, and Foxglove, whose default mesh up axis is y, would lay an STL robot on its side.

Units: metres, radians; times [s] of simulated time.
"""

from __future__ import annotations

import base64
import json
import struct
import xml.etree.ElementTree as ET
from functools import lru_cache
from pathlib import Path

import numpy as np

from .errors import UprightError
from .palette import ARM_RGBA, BALL_RGBA, BASE_RGBA, CYLINDER_RGBA, GOAL_RGBA, OBJECT_RGBA, OBSTACLE_RGBA, TRAY_RGBA
from .urdf import stl_triangles

#: Media type of the embedded meshes (binary glTF 2.0).
MESH_MEDIA_TYPE = "model/gltf-binary"
#: Decimals written for the per-step link transforms: 0.1 µm and 1e-7 of a quaternion
#: component, far below what a viewer shows; ``/robot/tf`` is then about 1.9 kB a step.
TF_DIGITS = 7

GOAL_DIAMETER = 0.04  # [m]

_GLB_MAGIC, _GLB_JSON, _GLB_BIN = 0x46546C67, 0x4E4F534A, 0x004E4942  # "glTF", "JSON", "BIN\0"


# ---- meshes ---------------------------------------------------------------------------------


def glb_from_triangles(triangles) -> bytes:
    """A binary glTF 2.0 file holding one indexed triangle mesh.

    triangles: shape (T, 3, 3) [m], in a z-up frame (ROS's convention, the URDF's). glTF is
    y-up, so a corner (x, y, z) is stored as (x, z, -y); a viewer that turns glTF to z-up
    (Foxglove rotates +90° about x) puts it back at (x, y, z). Corners shared by triangles are
    stored once. No normals are stored: glTF viewers then shade each face flat, as a
    collision mesh should look.
    """
    tri = np.asarray(triangles, np.float32)
    if tri.ndim != 3 or tri.shape[1:] != (3, 3) or len(tri) == 0:
        raise UprightError(f"glTF: expected triangles of shape (T, 3, 3), got {tri.shape}")
    corners = tri.reshape(-1, 3)
    vertices, index = np.unique(corners, axis=0, return_inverse=True)
    index = index.reshape(-1)
    gl = np.ascontiguousarray(np.stack([vertices[:, 0], vertices[:, 2], -vertices[:, 1]], axis=1), "<f4")
    small = len(gl) <= 0xFFFF
    positions = gl.tobytes()
    indices = index.astype("<u2" if small else "<u4").tobytes()
    binary = positions + indices + b"\0" * (-len(indices) % 4)  # chunks are 4-byte aligned
    doc = {
        "asset": {"version": "2.0", "generator": "upright"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1, "mode": 4}]}],
        "buffers": [{"byteLength": len(binary)}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": len(positions), "target": 34962},
            {"buffer": 0, "byteOffset": len(positions), "byteLength": len(indices), "target": 34963},
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": len(gl), "type": "VEC3",
             "min": [float(v) for v in gl.min(axis=0)], "max": [float(v) for v in gl.max(axis=0)]},
            {"bufferView": 1, "componentType": 5123 if small else 5125, "count": len(index), "type": "SCALAR"},
        ],
    }
    text = json.dumps(doc, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)
    chunks = struct.pack("<II", len(text), _GLB_JSON) + text + struct.pack("<II", len(binary), _GLB_BIN) + binary
    return struct.pack("<III", _GLB_MAGIC, 2, 12 + len(chunks)) + chunks


def _data_url(path: str) -> str:
    try:
        stl = Path(path).read_bytes()
    except OSError as exc:
        raise UprightError(f"robot mesh '{path}': cannot read ({exc.strerror})") from None
    glb = glb_from_triangles(stl_triangles(stl))
    return f"data:{MESH_MEDIA_TYPE};base64," + base64.b64encode(glb).decode("ascii")


# ---- the URDF for viewing -------------------------------------------------------------------


def _rgba(c) -> str:
    return " ".join(f"{v:g}" for v in c)


#: The materials :func:`foxglove_urdf` gives the base and mount links, and the arm's
#: (``replay`` colours the robot by them).
BASE_MATERIAL, ARM_MATERIAL = "upright_base", "upright_arm"


@lru_cache(maxsize=2)
def foxglove_urdf(urdf: str, body_links: tuple[str, ...] = ()) -> str:
    """The URDF text ``urdf`` (the simulator's, meshes by file path) made self-contained for a
    viewer: in every link, mesh visuals (the Collada files) and mesh collisions give way to one
    visual per collision mesh, its STL embedded as a binary-glTF ``data:`` URL; box collisions
    are kept. The tray's visual is dropped (the scene draws the tray, see :func:`scene_update`).
    Visuals get the colours ``BASE_RGBA`` (``body_links``: the base and mount chain) and
    ``ARM_RGBA`` (the rest).
    Joints, links and frames are unchanged."""
    from .robot_file import EE_LINK

    try:
        robot = ET.fromstring(urdf)
    except ET.ParseError as exc:
        raise UprightError(f"robot URDF: not XML ({exc})") from None
    for name, rgba in ((ARM_MATERIAL, ARM_RGBA), (BASE_MATERIAL, BASE_RGBA)):
        ET.SubElement(ET.SubElement(robot, "material", name=name), "color", rgba=_rgba(rgba))
    urls: dict[str, str] = {}
    for link in robot.findall("link"):
        name = link.get("name")
        material = BASE_MATERIAL if name in body_links else ARM_MATERIAL
        for visual in link.findall("visual"):
            if visual.find("geometry/mesh") is not None or name == EE_LINK:
                link.remove(visual)
            else:
                for old in visual.findall("material"):
                    visual.remove(old)
                ET.SubElement(visual, "material", name=material)
        for collision in link.findall("collision"):
            mesh = collision.find("geometry/mesh")
            if mesh is None:
                continue
            link.remove(collision)
            path = mesh.get("filename", "")
            if path not in urls:
                urls[path] = _data_url(path)
            visual = ET.SubElement(link, "visual")
            origin = collision.find("origin")
            if origin is not None:
                visual.append(origin)
            attrs = {"filename": urls[path]}
            if mesh.get("scale"):
                attrs["scale"] = mesh.get("scale")
            ET.SubElement(ET.SubElement(visual, "geometry"), "mesh", attrs)
            ET.SubElement(visual, "material", name=material)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


def urdf_joints(urdf: str) -> list[tuple[str, str, str, str]]:
    """(name, type, parent link, child link) of every joint of a URDF text, in file order."""
    robot = ET.fromstring(urdf)
    return [(j.get("name"), j.get("type"), j.find("parent").get("link"), j.find("child").get("link"))
            for j in robot.findall("joint")]


# ---- messages -------------------------------------------------------------------------------


def _stamp(t: float) -> dict:
    sec = int(np.floor(t))
    nsec = int(round((t - sec) * 1e9))
    if nsec >= 1_000_000_000:
        sec, nsec = sec + 1, nsec - 1_000_000_000
    return {"sec": sec, "nsec": nsec}


def _xyz(v) -> dict:
    return dict(zip("xyz", (float(x) for x in v)))


def _pose(r=(0.0, 0.0, 0.0), quat_xyzw=(0.0, 0.0, 0.0, 1.0)) -> dict:
    return {"position": _xyz(r), "orientation": dict(zip("xyzw", (float(x) for x in quat_xyzw)))}


def _colour(rgba) -> dict:
    return dict(zip("rgba", (float(c) for c in rgba)))


def _entity(t: float, frame: str, entity_id: str, kind: str, frame_locked: bool = True, **primitives) -> dict:
    """A foxglove.SceneEntity: every primitive list present (empty unless given), lifetime 0
    (until replaced)."""
    e = {"timestamp": _stamp(t), "frame_id": frame, "id": entity_id, "lifetime": {"sec": 0, "nsec": 0},
         "frame_locked": frame_locked, "metadata": [{"key": "kind", "value": kind}]}
    for k in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models"):
        e[k] = primitives.pop(k, [])
    if primitives:
        raise TypeError(f"unknown primitives {sorted(primitives)}")
    return e


def object_entity(t: float, body) -> dict:
    """The scene entity of a placed arrangement body (:class:`~upright_cli.arrangement.Body`)
    in its own frame (named as the body, posed by ``/objects/pose``), about its reference point
    (bounding-box centre): a cube (cuboid), a cylinder along z, or a wedge as a triangle list."""
    from .shapes import SHAPES, Box, Cylinder

    shape = SHAPES[body.shape].primitive(body.dims)
    if isinstance(shape, Box):
        prim = {"cubes": [{"pose": _pose(), "size": _xyz(shape.size), "color": _colour(OBJECT_RGBA)}]}
    elif isinstance(shape, Cylinder):
        d = 2 * shape.radius
        prim = {"cylinders": [{"pose": _pose(), "size": _xyz((d, d, shape.height)), "bottom_scale": 1.0,
                               "top_scale": 1.0, "color": _colour(CYLINDER_RGBA)}]}
    else:
        tri = shape.vertices[shape.triangles]
        prim = {"triangles": [{"pose": _pose(), "points": [_xyz(p) for p in tri.reshape(-1, 3)],
                               "color": _colour(OBJECT_RGBA), "colors": [], "indices": []}]}
    return _entity(t, body.name, f"object/{body.name}", body.shape, **prim)


def scene_update(t: float, bodies, obstacles, goal_w) -> dict:
    """The run's foxglove.SceneUpdate at time t [s]: one entity per

    - tray: the ``TRAY_SIDE_LENGTHS`` box below the plane z = 0 of the URDF link ``tray``;
    - object (:func:`object_entity`);
    - obstacle, sudden obstacle and thrown ball: a sphere in the frame of its name (posed by
      ``/obstacles/pose``); obstacles are drawn as the simulator's translucent red markers,
      balls yellow;
    - goal: a small sphere at ``goal_w`` (3,) [m] in ``world``.

    obstacles: dicts with ``name``, ``kind`` (static, sudden, projectile) and ``radius`` [m],
    as the run's configuration metadata lists them.
    """
    from .arrangement import TRAY_SIDE_LENGTHS

    tl = TRAY_SIDE_LENGTHS
    entities = [_entity(t, "tray", "tray", "tray", cubes=[
        {"pose": _pose((0.0, 0.0, -tl[2] / 2)), "size": _xyz(tl), "color": _colour(TRAY_RGBA)}])]
    entities += [object_entity(t, b) for b in bodies]
    for o in obstacles:
        d = 2 * float(o["radius"])
        rgba = BALL_RGBA if o["kind"] == "projectile" else OBSTACLE_RGBA
        entities.append(_entity(t, o["name"], f"obstacle/{o['name']}", o["kind"], spheres=[
            {"pose": _pose(), "size": _xyz((d, d, d)), "color": _colour(rgba)}]))
    entities.append(_entity(t, "world", "goal", "goal", frame_locked=False, spheres=[
        {"pose": _pose(goal_w), "size": _xyz((GOAL_DIAMETER,) * 3), "color": _colour(GOAL_RGBA)}]))
    return {"deletions": [], "entities": entities}


class LinkTransforms:
    """The robot's link frames as Foxglove transforms, parent link -> child link for every URDF
    joint, from pinocchio forward kinematics on the simulator's model (its own pinocchio data,
    so the controller's is left alone)."""

    def __init__(self, robot, urdf: str):
        import pinocchio as pin

        self.model = robot.model
        self.data = self.model.createData()
        joints = urdf_joints(urdf)
        fid = {}
        for name in {link for _, _, p, c in joints for link in (p, c)}:
            if not self.model.existFrame(name, pin.FrameType.BODY):
                raise UprightError(f"robot model: no link frame '{name}' for the URDF's joints")
            fid[name] = self.model.getFrameId(name, pin.FrameType.BODY)
        self.fixed = [(p, c, fid[p], fid[c]) for _, kind, p, c in joints if kind == "fixed"]
        self.moving = [(p, c, fid[p], fid[c]) for _, kind, p, c in joints if kind != "fixed"]

    def transforms(self, t: float, q, fixed: bool = False) -> list[dict]:
        """foxglove.FrameTransform dicts at time t [s] for configuration q (nq,): of the fixed
        joints (``fixed``; the same at every q) or of the moving ones. Rounded to TF_DIGITS."""
        import pinocchio as pin

        from .log import frame_transform

        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, float))
        out = []
        for parent, child, i, j in (self.fixed if fixed else self.moving):
            M = self.data.oMf[i].actInv(self.data.oMf[j])
            out.append(frame_transform(t, parent, child, M.translation, pin.Quaternion(M.rotation).coeffs(),
                                       digits=TF_DIGITS))
        return out


class FoxgloveScene:
    """Writes a run's 3-D content (the topics above) to a :class:`~upright_cli.log.RunLogWriter`.

    robot: the simulator's :class:`~upright_cli.robot.RobotModel`; bodies: the arrangement's
    bodies; obstacles: as for :func:`scene_update`; goal_w: the EE goal, world frame (3,) [m].
    """

    def __init__(self, robot, bodies, obstacles, goal_w):
        self.urdf = Path(robot.urdf_path).read_text()
        self.links = LinkTransforms(robot, self.urdf)
        self.bodies, self.obstacles, self.goal_w = tuple(bodies), list(obstacles), np.asarray(goal_w, float)
        self.q_any = robot.home
        self.body_links = robot.description.body_links

    def start(self, log, t: float = 0.0) -> None:
        """The once-per-run content: URDF attachment and topic, fixed-joint transforms, scene."""
        log.attach("robot.urdf", "application/xml", self.urdf.encode())
        log.write("/robot_description", t, {"data": foxglove_urdf(self.urdf, self.body_links)})
        log.write("/robot/tf_static", t, {"transforms": self.links.transforms(t, self.q_any, fixed=True)})
        log.write("/scene", t, scene_update(t, self.bodies, self.obstacles, self.goal_w))

    def control_step(self, log, t: float, q) -> None:
        """The moving joints' transforms at time t [s] for the measured q (nq,)."""
        log.write("/robot/tf", t, {"transforms": self.links.transforms(t, q)})
