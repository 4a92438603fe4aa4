"""The combined URDF of a robot file (docs/design.md §Robot files): the base chain, the mount
chain, the arm's links from its root to its flange, the tool chain and the tray.

Pinocchio (the controller) and PyBullet (the simulator) load the same file, written once per
content to ``$XDG_CACHE_HOME/upright/`` (default ``~/.cache/upright/``) under a name holding a
hash of it. Every check of the file's names against the arm's URDF happens here, and fails
with a one-line :class:`~upright_cli.errors.RobotFileError` naming the robot file's item.
"""

from __future__ import annotations

import hashlib
import os
import struct
import xml.etree.ElementTree as ET
from functools import lru_cache
from pathlib import Path

import numpy as np

from .arrangement import TRAY_SIDE_LENGTHS
from .errors import InputProblem, UprightError, did_you_mean
from .files import open_regular
from .robot_file import BASE_JOINT_NAMES, BASE_LINK, BASE_X_LINK, BASE_Y_LINK, EE_LINK, WORLD_LINK, Box, RobotDescription

#: Inertial given to massless links, so that every link has a valid one [kg], [kg m²].
TINY_MASS, TINY_INERTIA = 1e-3, 1e-6
_ERD_PREFIX = "package://example-robot-data/"
_MOVABLE = ("revolute", "prismatic", "continuous")


def _fmt(v) -> str:
    """Space-separated floats at full precision (repr round-trips exactly)."""
    return " ".join(repr(float(x)) for x in np.ravel(v))


def _inertial(parent: ET.Element) -> None:
    el = ET.SubElement(parent, "inertial")
    ET.SubElement(el, "mass", value=_fmt(TINY_MASS))
    ET.SubElement(el, "origin", xyz="0 0 0", rpy="0 0 0")
    i = _fmt(TINY_INERTIA)
    ET.SubElement(el, "inertia", ixx=i, ixy="0", ixz="0", iyy=i, iyz="0", izz=i)


def _link(robot: ET.Element, name: str, box=None) -> ET.Element:
    """A link with a tiny inertial and, optionally, a box visual and collision."""
    link = ET.SubElement(robot, "link", name=name)
    if box is not None:
        for tag in ("visual", "collision"):
            el = ET.SubElement(link, tag)
            ET.SubElement(el, "origin", xyz=_fmt(box.centre), rpy="0 0 0")
            ET.SubElement(ET.SubElement(el, "geometry"), "box", size=_fmt(box.size))
    _inertial(link)
    return link


def _joint(robot: ET.Element, name: str, kind: str, parent: str, child: str, xyz=(0, 0, 0), rpy=(0, 0, 0),
           axis=None, lower=None, upper=None, velocity=None) -> ET.Element:
    j = ET.SubElement(robot, "joint", name=name, type=kind)
    ET.SubElement(j, "parent", link=parent)
    ET.SubElement(j, "child", link=child)
    ET.SubElement(j, "origin", xyz=_fmt(xyz), rpy=_fmt(rpy))
    if axis is not None:
        ET.SubElement(j, "axis", xyz=_fmt(axis))
        ET.SubElement(j, "limit", lower=_fmt(lower), upper=_fmt(upper), velocity=_fmt(velocity), effort="1000.0")
    return j


def _copy(el: ET.Element) -> ET.Element:
    return ET.fromstring(ET.tostring(el))


def _mesh_path(filename: str, urdf: Path, share: Path | None) -> Path | None:
    """A mesh reference as a file path: ``package://example-robot-data/…`` in the package,
    ``package://PKG/…`` in the nearest folder PKG above the URDF, ``file://`` and relative
    paths from the URDF's folder."""
    if filename.startswith(_ERD_PREFIX) and share is not None:
        return share / filename[len(_ERD_PREFIX):]
    if filename.startswith("package://"):
        pkg, _, rest = filename[len("package://"):].partition("/")
        for parent in urdf.parents:
            if parent.name == pkg:
                return parent / rest
        return None
    if filename.startswith("file://"):
        filename = filename[len("file://"):]
    p = Path(filename)
    return p if p.is_absolute() else urdf.parent / p


def stl_triangles(data: bytes) -> np.ndarray:
    """The triangles of a binary STL file, shape (T, 3, 3) (triangle, corner, xyz) in the
    file's units (metres for robot meshes); :class:`UprightError` for anything else. ASCII STL
    is refused: PyBullet loads it as an empty shape (the link would collide with nothing)."""
    if len(data) < 84:
        raise UprightError(f"not a binary STL file ({len(data)} bytes, shorter than the 84-byte header)")
    (n,) = struct.unpack_from("<I", data, 80)
    if len(data) != 84 + 50 * n:
        if data.lstrip()[:5].lower() == b"solid" and b"facet" in data[:4096]:
            raise UprightError("an ASCII STL file, which PyBullet does not read (it would be an empty shape); "
                               "convert it to binary STL")
        raise UprightError(f"not a binary STL file ({len(data)} bytes do not hold the {n} triangles its header "
                           f"counts: {84 + 50 * n} expected; truncated?)")
    if n == 0:
        raise UprightError("an STL file without triangles")
    record = np.dtype([("normal", "<f4", 3), ("corners", "<f4", (3, 3)), ("attribute", "<u2")])
    corners = np.frombuffer(data, dtype=record, count=n, offset=84)["corners"].astype(np.float32)
    if not np.isfinite(corners).all():
        raise UprightError("an STL file with non-finite vertices")
    return corners


#: Mesh formats a robot's URDF may use: what PyBullet reads (binary STL, Wavefront OBJ, COLLADA).
MESH_FORMATS = (".stl", ".obj", ".dae")
#: Largest mesh file read [bytes].
MAX_MESH_BYTES = 256 << 20


def mesh_problem(path: Path) -> str | None:
    """Why the mesh file at ``path`` cannot be loaded (None: it can): it must be a regular file
    in one of MESH_FORMATS, and parse as one (an STL completely; an OBJ's vertex and face lines
    are present; a COLLADA file's root element is in its first 4 KiB). Checked once per file
    version (path, size, modification time)."""
    try:
        st = os.stat(path)
    except OSError as exc:
        return f"cannot read it ({exc.strerror})"
    return _mesh_problem(str(path), st.st_size, st.st_mtime_ns)


@lru_cache(maxsize=256)
def _mesh_problem(path: str, size: int, mtime_ns: int) -> str | None:
    suffix = Path(path).suffix.lower()
    try:
        with open_regular(path) as f:
            if suffix not in MESH_FORMATS:
                return (f"not a mesh format PyBullet reads ({', '.join(MESH_FORMATS)}; "
                        + (f"'{suffix}')" if suffix else "the file has no extension)"))
            if size > MAX_MESH_BYTES:
                return f"too large ({size} bytes; at most {MAX_MESH_BYTES})"
            data = f.read() if suffix != ".dae" else f.read(4096)
    except InputProblem as p:
        return p.problem
    except OSError as exc:
        return f"cannot read it ({exc.strerror})"
    if suffix == ".stl":
        try:
            stl_triangles(data)
        except UprightError as exc:
            return str(exc)
    elif suffix == ".obj":
        lines = [ln.split(None, 1)[0] for ln in data.decode("utf-8", "replace").splitlines() if ln.strip()]
        if lines.count("v") < 3 or "f" not in lines:
            return "not a Wavefront OBJ file (it needs at least 3 'v' vertex lines and an 'f' face line)"
    elif b"<COLLADA" not in data:
        return "not a COLLADA file (no <COLLADA> element at its start)"
    return None


def _arm_elements(desc: RobotDescription) -> list[ET.Element]:
    """The arm's links and joints from its root to its flange (what hangs below the flange,
    such as a gripper, is left out), limits as the robot file sets them, meshes by absolute path."""
    fail = desc.error
    try:
        arm = ET.parse(desc.arm_urdf).getroot()
    except (ET.ParseError, OSError) as exc:
        raise fail("arm", "urdf", f"cannot read the URDF '{desc.arm_urdf}' ({exc})") from None
    links = {el.get("name"): el for el in arm.findall("link")}
    joints = arm.findall("joint")
    parent_joint = {}
    children: dict[str, list[ET.Element]] = {}
    for j in joints:
        p, c = j.find("parent"), j.find("child")
        if p is None or c is None:
            raise fail("arm", "urdf", f"joint '{j.get('name')}' of '{desc.arm_urdf}' lacks a parent or child")
        parent_joint[c.get("link")] = j
        children.setdefault(p.get("link"), []).append(j)
    for key, link in (("root", desc.arm_root), ("flange", desc.arm_flange)):
        if link not in links:
            close = sorted(links)[:20]
            raise fail("arm", key, f"no link '{link}' in '{desc.arm_urdf.name}' (its links: {', '.join(close)})")
    chain, link = [], desc.arm_flange
    while link != desc.arm_root:
        j = parent_joint.get(link)
        if j is None:
            raise fail("arm", "flange", f"link '{desc.arm_flange}' does not hang below the root '{desc.arm_root}'")
        chain.append(j)
        link = j.find("parent").get("link")
    chain.reverse()
    moving = [j.get("name") for j in chain if j.get("type") != "fixed"]
    listed = list(desc.joint_names[len(BASE_JOINT_NAMES):] if desc.planar else desc.joint_names)
    if moving != listed:
        raise fail("arm", "joints", f"the URDF's moving joints from '{desc.arm_root}' to '{desc.arm_flange}' are "
                   f"{moving}; the file lists {listed} (list each once, in that order)")
    keep, stack = [], [desc.arm_root]
    while stack:  # the root's subtree, stopping at the flange
        link = stack.pop()
        keep.append(link)
        if link != desc.arm_flange:
            stack += [j.find("child").get("link") for j in children.get(link, ())]
    keep_set, on_chain = set(keep), {j.get("name") for j in chain}
    limits = {j.name: j for j in desc.joints}
    out = []
    for el in arm:
        if el.tag == "link" and el.get("name") in keep_set:
            el = _copy(el)
            for tag in ("collision", "visual"):
                for mesh in el.findall(f"{tag}/geometry/mesh"):
                    name = mesh.get("filename", "")
                    path = _mesh_path(name, desc.arm_urdf, desc.arm_share)
                    what = f"{tag} mesh '{name}' of link '{el.get('name')}'"
                    if path is None:
                        raise fail("arm", "urdf", f"{what}: no folder '{name[len('package://'):].partition('/')[0]}' "
                                   f"above the URDF '{desc.arm_urdf}'")
                    problem = mesh_problem(path)
                    if problem:
                        raise fail("arm", "urdf", f"{what} ({path}): {problem}")
                    mesh.set("filename", str(path.resolve()))
            mass = el.find("inertial/mass")
            if mass is None or float(mass.get("value", "0")) <= 0.0:
                for old in el.findall("inertial"):
                    el.remove(old)
                _inertial(el)
            out.append(el)
        elif el.tag == "joint" and el.find("child").get("link") in keep_set and el.find("child").get("link") != desc.arm_root:
            name, kind = el.get("name"), el.get("type")
            if kind != "fixed" and name not in on_chain:
                raise fail("arm", "root", f"joint '{name}' of the URDF moves but is off the chain from '{desc.arm_root}' "
                           f"to '{desc.arm_flange}'; choose a flange that leaves it out")
            el = _copy(el)
            if kind != "fixed":
                out.append(_with_limits(desc, el, limits[name]))
            else:
                out.append(el)
    return out


def _with_limits(desc: RobotDescription, el: ET.Element, lim) -> ET.Element:
    """A moving joint of the arm with the file's position and velocity limits (continuous
    joints become revolute, with the file's limits)."""
    kind = el.get("type")
    if kind not in _MOVABLE:
        raise desc.error(f"joint '{lim.name}'", None, f"type '{kind}' is not supported (revolute, prismatic or continuous)")
    limit = el.find("limit")
    if kind == "continuous":
        if lim.position is None:
            raise desc.error(f"joint '{lim.name}'", "position", "required: the URDF's joint is continuous (no limits)")
        el.set("type", "revolute")
    if limit is None:
        limit = ET.SubElement(el, "limit", effort="1000.0")
    for key, value in (("lower", None if lim.position is None else lim.position[0]),
                       ("upper", None if lim.position is None else lim.position[1]), ("velocity", lim.velocity)):
        if value is not None:
            limit.set(key, _fmt(value))
        elif limit.get(key) is None:
            raise desc.error(f"joint '{lim.name}'", "position" if key != "velocity" else "velocity",
                             f"required: the URDF gives no {key} limit")
    lo, hi = float(limit.get("lower")), float(limit.get("upper"))
    if not lo <= lim.home <= hi:
        raise desc.error(f"joint '{lim.name}'", "home", f"{lim.home:g} is outside the URDF's limits [{lo:g}, {hi:g}]")
    return el


def robot_tree(desc: RobotDescription) -> ET.Element:
    """The combined robot as an element tree (see the module docstring)."""
    robot = ET.Element("robot", name=f"upright_{desc.name}")
    _link(robot, WORLD_LINK)
    if desc.planar:
        lim = {j.name: j for j in desc.joints}
        _link(robot, BASE_X_LINK)
        _link(robot, BASE_Y_LINK)
        _link(robot, BASE_LINK, desc.base_box)
        for name, kind, parent, child, axis in (("base_x", "prismatic", WORLD_LINK, BASE_X_LINK, (1, 0, 0)),
                                                ("base_y", "prismatic", BASE_X_LINK, BASE_Y_LINK, (0, 1, 0)),
                                                ("base_yaw", "revolute", BASE_Y_LINK, BASE_LINK, (0, 0, 1))):
            j = lim[name]
            _joint(robot, name, kind, parent, child, axis=axis, lower=j.position[0], upper=j.position[1], velocity=j.velocity)
    for m in desc.mount:
        _link(robot, m.name, m.box)
    arm = _arm_elements(desc)
    arm_links = {el.get("name") for el in arm if el.tag == "link"}
    for m in desc.mount + desc.tool:
        if m.name in arm_links:
            raise desc.error(f"link '{m.name}'", "name", f"the arm's URDF has a link '{m.name}' too; choose another name")
    robot.extend(arm)
    for m in desc.mount:
        _joint(robot, f"{m.name}_joint", "fixed", m.parent, m.name, xyz=m.xyz, rpy=m.rpy)
    _joint(robot, "arm_mount_joint", "fixed", desc.arm_parent, desc.arm_root, xyz=desc.arm_xyz, rpy=desc.arm_rpy)
    for m in desc.tool:
        _link(robot, m.name, m.box)
        _joint(robot, f"{m.name}_joint", "fixed", m.parent, m.name, xyz=m.xyz, rpy=m.rpy)
    _link(robot, EE_LINK, Box(tuple(TRAY_SIDE_LENGTHS), (0.0, 0.0, -TRAY_SIDE_LENGTHS[2] / 2)))
    _joint(robot, "tray_joint", "fixed", desc.tray_parent, EE_LINK, xyz=desc.tray_xyz, rpy=desc.tray_rpy)
    names = sorted(el.get("name") for el in robot.findall("link"))
    for s in desc.spheres:
        if s.frame not in names:
            hint = did_you_mean(s.frame, names)
            hint = f"{hint} " if hint else ""
            raise desc.error(f"sphere '{s.name}'", "link", f"no link '{s.frame}' in the robot ({hint}its links: "
                             f"{', '.join(names)})")
    return robot


@lru_cache(maxsize=8)
def _text(desc: RobotDescription) -> str:
    robot = robot_tree(desc)
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


def urdf_text(desc: RobotDescription) -> str:
    """The combined URDF as XML text."""
    return _text(desc)


def _cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "upright"


def urdf_path(desc: RobotDescription) -> Path:
    """Write :func:`urdf_text` to the cache under a name holding a hash of its content,
    atomically, and return the path."""
    text = urdf_text(desc)
    digest = hashlib.sha256(text.encode()).hexdigest()[:12]
    d = _cache_dir()
    path = d / f"{desc.name}_{digest}.urdf"
    if path.is_file() and path.read_text() == text:
        return path
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UprightError(f"cannot write the robot URDF to '{path}': {e}") from e
    from .files import write_atomic

    # the name holds the content's digest: a file there is an older copy of ours
    return write_atomic(path, text, ours=True)
