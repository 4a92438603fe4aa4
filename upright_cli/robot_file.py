"""Robot files (``robots/*.yaml``, docs/design.md §Robot files): which arm, on which base, holding
the tray where, within which limits, wrapped in which collision spheres.

A file is parsed into a strict schema, checked once, and turned into a frozen
:class:`RobotDescription`; :mod:`upright_cli.urdf` assembles the URDF from it and
:mod:`upright_cli.robot` the kinematic model. Angles are numbers in radians or strings such as
``"90 deg"``; lengths are metres. Names refer to links and joints of the arm's URDF or of the
chains the file adds.

q is ``[base_x, base_y, base_yaw]`` (a planar base; none for a fixed one) followed by the arm's
movable joints from its root to its flange, in the order the file lists them.
"""

from __future__ import annotations

import importlib.metadata
import math
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal, Union

from pydantic import BeforeValidator, Field, model_validator

from . import inputs
from .errors import RobotFileError, shipped_hint
from .vocabulary import Strict

if TYPE_CHECKING:
    from .arrangement import Arrangement

#: Bounds of a robot file's numbers: anything outside them is a typo or a unit mistake.
MAX_LENGTH = 10.0  # |xyz component|, box side, sphere radius [m]
MAX_ANGLE = 100.0  # |angle| [rad] (joint positions may wind several turns; 100 rad is 16)
MAX_RATE = 1e4  # velocity, acceleration and jerk limits [m or rad per s, s², s³]
MAX_JOINTS = 30
MAX_PAYLOAD = 10_000.0  # [kg]
#: Links the assembled URDF owns (docs/design.md §Robot files): a file cannot reuse them.
WORLD_LINK, BASE_X_LINK, BASE_Y_LINK, BASE_LINK, EE_LINK = "world", "base_x_link", "base_y_link", "base_link_mobile", "tray"
BASE_JOINT_NAMES = ("base_x", "base_y", "base_yaw")
#: The collision sphere around the balanced objects: projectiles and self-collision use it.
OBJECTS_SPHERE = "objects"


def _angle(value: Any) -> Any:
    """A number [rad] as it is; a string ``"<number> deg"`` in radians."""
    if isinstance(value, str):
        m = re.fullmatch(r"\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*deg\s*", value)
        if m is None:
            raise ValueError(f"an angle is a number [rad] or a string such as '90 deg' (got {value!r})")
        return math.radians(float(m.group(1)))
    return value


Name = Annotated[str, Field(pattern=r"^[A-Za-z_][A-Za-z0-9_.\-]*$", max_length=64)]
Length = inputs.length(MAX_LENGTH)
Positive = inputs.length(MAX_LENGTH, 0.0, positive=True)
Vec3 = Annotated[list[Length], Field(min_length=3, max_length=3)]
Angle = Annotated[float, BeforeValidator(_angle), Field(ge=-MAX_ANGLE, le=MAX_ANGLE)]
Rpy = Annotated[list[Angle], Field(min_length=3, max_length=3)]
Rate = Annotated[float, Field(gt=0, le=MAX_RATE)]
Coordinate = Annotated[float, BeforeValidator(_angle), Field(ge=-MAX_ANGLE, le=MAX_ANGLE)]  # [m] or [rad]


class _Box(Strict):
    size: Annotated[list[Positive], Field(min_length=3, max_length=3)]
    centre: Vec3 = [0.0, 0.0, 0.0]


class _Placement(Strict):
    xyz: Vec3 = [0.0, 0.0, 0.0]
    rpy: Rpy = [0.0, 0.0, 0.0]


class _Link(_Placement):
    name: Name
    box: _Box | None = None


class _Limits(Strict):
    home: Coordinate
    position: Annotated[list[Coordinate], Field(min_length=2, max_length=2)] | None = None
    velocity: Rate | None = None
    acceleration: Rate
    jerk: Rate

    @model_validator(mode="after")
    def _ordered(self):
        if self.position is not None:
            lo, hi = self.position
            if not lo < hi:
                raise ValueError(f"position: the lower limit {lo:g} must be below the upper {hi:g}")
            if not lo <= self.home <= hi:
                raise ValueError(f"home {self.home:g} is outside the position limits [{lo:g}, {hi:g}]")
        return self


class _Joint(_Limits):
    name: Name


class _Urdf(Strict):
    example_robot_data: str | None = Field(None, max_length=200)
    path: str | None = Field(None, max_length=1000)

    @model_validator(mode="after")
    def _one(self):
        if (self.example_robot_data is None) == (self.path is None):
            raise ValueError("give exactly one of 'example_robot_data' (a path inside that package's robots/ folder) "
                             "and 'path' (a URDF file, relative to the robot file)")
        return self


class _Arm(Strict):
    urdf: _Urdf
    root: Name
    flange: Name
    placement: _Placement = _Placement()
    joints: Annotated[list[_Joint], Field(min_length=1, max_length=MAX_JOINTS)]


class _PlanarBase(Strict):
    type: Literal["planar"]
    x: _Limits
    y: _Limits
    yaw: _Limits
    box: _Box | None = None


class _FixedBase(Strict):
    type: Literal["fixed"]


class _Sphere(Strict):
    name: Name
    link: Name
    offset: Vec3 = [0.0, 0.0, 0.0]
    radius: Positive


class _RobotSpec(Strict):
    description: str = Field("", max_length=2000)
    payload: Annotated[float, Field(gt=0, le=MAX_PAYLOAD)] | None = None
    base: Annotated[Union[_PlanarBase, _FixedBase], Field(discriminator="type")]
    mount: Annotated[list[_Link], Field(max_length=20)] = []
    arm: _Arm
    tool: Annotated[list[_Link], Field(max_length=20)] = []
    tray: _Placement
    spheres: Annotated[list[_Sphere], Field(min_length=1, max_length=64)]
    self_collision: Annotated[list[Annotated[list[Name], Field(min_length=2, max_length=2)]], Field(max_length=500)] = []


# ---- the checked description ------------------------------------------------------------------

@dataclass(frozen=True)
class Box:
    """A box fixed to a link: side lengths size (3,) [m], centre (3,) [m] in the link's frame."""

    size: tuple[float, float, float]
    centre: tuple[float, float, float]


@dataclass(frozen=True)
class FixedLink:
    """A link the file adds, fixed to the previous one of its chain: xyz (3,) [m] and rpy (3,)
    [rad] (URDF's fixed-axis roll, pitch, yaw) of its frame in its parent's; box: its body or None."""

    name: str
    parent: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    box: Box | None = None


@dataclass(frozen=True)
class JointLimits:
    """One joint of q: home [m | rad]; position (lower, upper) [m | rad] or None (the URDF's);
    velocity [m/s | rad/s] or None (the URDF's); acceleration [/s²]; jerk [/s³]."""

    name: str
    home: float
    position: tuple[float, float] | None
    velocity: float | None
    acceleration: float
    jerk: float


@dataclass(frozen=True)
class CollisionSphere:
    """A sphere fixed to a link, for obstacle avoidance.

    name: identifier (also the pinocchio frame ``sphere_<name>``); frame: URDF link it is fixed to
    offset: centre in that link's coordinates, shape (3,) [m]; radius [m]
    """

    name: str
    frame: str
    offset: tuple[float, float, float]
    radius: float


@dataclass(frozen=True)
class RobotDescription:
    """A robot file, checked (names against the URDF are checked when it is assembled).

    name: the file's stem; source: its path; text: its YAML (logged with every run)
    arm_urdf: the arm's URDF file; arm_root, arm_flange: its links where the mount chain ends
    and the tool chain starts; arm_xyz, arm_rpy: the root's frame in its parent
    planar: a planar base (joints base_x, base_y, base_yaw) or a fixed one
    base_box: the base's body, on ``BASE_LINK``; mount, tool: the added chains, in order
    tray_parent, tray_xyz, tray_rpy: the tray frame e (link ``tray``) in its parent
    joints: every joint of q, in q order; spheres; self_collision: pairs of sphere names
    """

    name: str
    source: str
    text: str
    description: str
    arm_urdf: Path
    arm_share: Path | None
    arm_root: str
    arm_flange: str
    arm_parent: str
    arm_xyz: tuple[float, float, float]
    arm_rpy: tuple[float, float, float]
    planar: bool
    base_box: Box | None
    mount: tuple[FixedLink, ...]
    tool: tuple[FixedLink, ...]
    tray_parent: str
    tray_xyz: tuple[float, float, float]
    tray_rpy: tuple[float, float, float]
    joints: tuple[JointLimits, ...]
    spheres: tuple[CollisionSphere, ...]
    self_collision: tuple[tuple[str, str], ...]
    payload: float | None = None  # the arm's rated payload [kg]; None: not known

    @property
    def base_link(self) -> str:
        """The link the mount chain starts from: the base's, or the ground's for a fixed base."""
        return BASE_LINK if self.planar else WORLD_LINK

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def body_links(self) -> tuple[str, ...]:
        """The base and the mount chain's links (drawn in the base's colour)."""
        return ((BASE_LINK,) if self.planar else ()) + tuple(m.name for m in self.mount)

    def error(self, item: str | None, field: str | None, problem: str) -> RobotFileError:
        return RobotFileError(self.source, item, field, problem)


# ---- finding and reading --------------------------------------------------------------------

def _share_dirs() -> list[Path]:
    """Candidate ``share/example-robot-data`` folders of the installed distribution."""
    out: list[Path] = []
    try:
        import pinocchio as pin

        for parent in Path(pin.__file__).resolve().parents:
            if parent.name == "cmeel.prefix":
                out.append(parent / "share" / "example-robot-data")
                break
    except ImportError:  # pragma: no cover - pinocchio is a dependency
        pass
    try:
        dist = importlib.metadata.distribution("example-robot-data")
        for f in dist.files or ():
            s = str(f).replace("\\", "/")
            if s.endswith("share/example-robot-data/package.xml"):
                out.append(Path(dist.locate_file(f)).parent)
    except importlib.metadata.PackageNotFoundError:
        pass
    out += [Path(sp) / "cmeel.prefix" / "share" / "example-robot-data" for sp in sys.path]
    return out


def example_robot_data_file(rel: str, fail) -> tuple[Path, Path]:
    """The file ``robots/<rel>`` of example-robot-data and the package's share folder;
    ``fail(problem)`` builds the error raised when it is not there."""
    if Path(rel).is_absolute() or ".." in Path(rel).parts:
        raise fail("must be a path inside example-robot-data's robots/ folder, such as 'ur_description/urdf/ur10_robot.urdf'")
    shares = [s for s in _share_dirs() if (s / "robots").is_dir()]
    if not shares:
        raise fail("example-robot-data is not installed; install it with 'pip install example-robot-data'")
    for share in shares:
        f = share / "robots" / rel
        if f.is_file():
            return f.resolve(), share.resolve()
    found = sorted(p.name for p in (shares[0] / "robots").iterdir() if p.is_dir())
    raise fail(f"no file 'robots/{rel}' in example-robot-data (its models: {', '.join(found[:12])}, ...)")



def shipped_robots_dir() -> Path:
    return Path(__file__).parent / "data" / "robots"


def shipped_robot_names() -> list[str]:
    """Names of the robots shipped with the package (``thing``, ``ur10``, ``panda``)."""
    return sorted(p.stem for p in shipped_robots_dir().glob("*.yaml"))


#: The paper's robot, used when no ``--robot`` is given.
DEFAULT_ROBOT = "thing"


def resolve_robot(name_or_path: str | Path | None) -> Path:
    """A path as given if it exists; else ``robots/NAME.yaml`` in the working directory; else the
    robot of that name shipped with the package. None: the default robot."""
    p = Path(DEFAULT_ROBOT if name_or_path is None else name_or_path)
    if p.exists():
        return p
    stem = p.stem if p.suffix in (".yaml", ".yml") else p.name
    for candidate in (Path("robots") / f"{stem}.yaml", shipped_robots_dir() / f"{stem}.yaml"):
        if candidate.exists():
            return candidate
    return p


def load_robot_file(name_or_path: str | Path | None = None) -> RobotDescription:
    """Read and check a robot file (or shipped robot, by name; None: the default)."""
    given = str(DEFAULT_ROBOT if name_or_path is None else name_or_path)
    path = resolve_robot(name_or_path)
    if not path.exists() and "/" not in given:
        raise RobotFileError(str(path), None, None,
                             f"no such file or shipped robot{shipped_hint(given, shipped_robot_names())}")
    loaded = inputs.load(KIND, path)
    return _describe(loaded.spec, str(path), path.stem, loaded.text, path.parent)


#: A robot file as the input loader sees it (upright_cli/inputs.py); a problem outside a named
#: list entry is reported by its section (``arm: field 'root'``).
KIND = inputs.Kind(_RobotSpec, RobotFileError,
                   {"mount": inputs.Entries("mount link"), "tool": inputs.Entries("tool link"),
                    "spheres": inputs.Entries("sphere"), "joints": inputs.Entries("joint"),
                    "self_collision": inputs.Entries("pair", inputs.pair())},
                   "with 'base', 'arm', 'tray' and 'spheres'", sections=True)


def parse_robot(text: str, source: str = "<string>", name: str = "robot", directory: Path | None = None) -> RobotDescription:
    """Validate a robot file given as YAML text; relative URDF paths are taken from ``directory``."""
    spec = inputs.parse(KIND, text, source).spec
    return _describe(spec, source, name, text, directory or Path("."))


def _vec(v) -> tuple[float, float, float]:
    return tuple(float(x) for x in v)  # type: ignore[return-value]


def _box(b: _Box | None) -> Box | None:
    return None if b is None else Box(_vec(b.size), _vec(b.centre))


def _chain(links: list[_Link], parent: str) -> tuple[FixedLink, ...]:
    out = []
    for link in links:
        out.append(FixedLink(link.name, parent, _vec(link.xyz), _vec(link.rpy), _box(link.box)))
        parent = link.name
    return tuple(out)


def _limits(name: str, s: _Limits) -> JointLimits:
    return JointLimits(name, float(s.home), None if s.position is None else (float(s.position[0]), float(s.position[1])),
                       s.velocity, float(s.acceleration), float(s.jerk))


def _describe(spec: _RobotSpec, source: str, name: str, text: str, directory: Path) -> RobotDescription:
    def fail(item, field, problem):
        return RobotFileError(source, item, field, problem)

    planar = isinstance(spec.base, _PlanarBase)
    joints: list[JointLimits] = []
    if planar:
        for axis, jname in zip(("x", "y", "yaw"), BASE_JOINT_NAMES):
            lim = getattr(spec.base, axis)
            for key in ("position", "velocity"):
                if getattr(lim, key) is None:
                    raise fail("base", f"{axis}.{key}", "required for a planar base (it has no URDF to take it from)")
            joints.append(_limits(jname, lim))
    joints += [_limits(j.name, j) for j in spec.arm.joints]
    seen: set[str] = set()
    for j in joints:
        if j.name in seen:
            raise fail(f"joint '{j.name}'", "name", "listed twice")
        seen.add(j.name)

    base = BASE_LINK if planar else WORLD_LINK
    mount = _chain(spec.mount, base)
    arm_parent = mount[-1].name if mount else base
    tool = _chain(spec.tool, spec.arm.flange)
    reserved = {WORLD_LINK, BASE_X_LINK, BASE_Y_LINK, BASE_LINK, EE_LINK}
    names: set[str] = set()
    for section, chain in (("mount", mount), ("tool", tool)):
        for link in chain:
            if link.name in reserved:
                raise fail(f"{section} link '{link.name}'", "name", f"'{link.name}' is a link the tool adds itself; "
                           "choose another name")
            if link.name in names:
                raise fail(f"{section} link '{link.name}'", "name", "used twice")
            names.add(link.name)

    if spec.arm.urdf.example_robot_data is not None:
        rel = spec.arm.urdf.example_robot_data
        arm_urdf, share = example_robot_data_file(rel, lambda problem: fail("arm", "urdf.example_robot_data", problem))
    else:
        arm_urdf = Path(spec.arm.urdf.path)
        if not arm_urdf.is_absolute():
            arm_urdf = directory / arm_urdf
        share = None
        if not arm_urdf.is_file():
            raise fail("arm", "urdf.path", f"no such URDF file '{arm_urdf}'")
        arm_urdf = arm_urdf.resolve()

    sphere_names: set[str] = set()
    spheres = []
    for s in spec.spheres:
        if s.name in sphere_names:
            raise fail(f"sphere '{s.name}'", "name", "used twice")
        sphere_names.add(s.name)
        spheres.append(CollisionSphere(s.name, s.link, _vec(s.offset), float(s.radius)))
    if OBJECTS_SPHERE not in sphere_names:
        raise fail("spheres", None, f"a sphere named '{OBJECTS_SPHERE}' around the balanced objects (on link "
                   f"'{EE_LINK}') is required: projectiles and self-collision keep it clear")
    pairs = []
    for a, b in spec.self_collision:
        for n in (a, b):
            if n not in sphere_names:
                raise fail(f"pair {[a, b]}", None, f"no sphere named '{n}' (spheres: {', '.join(sorted(sphere_names))})")
        if a == b:
            raise fail(f"pair {[a, b]}", None, "a sphere cannot collide with itself")
        pairs.append((a, b))

    return RobotDescription(
        name=name, source=source, text=text, description=spec.description.strip(), arm_urdf=arm_urdf, arm_share=share,
        arm_root=spec.arm.root, arm_flange=spec.arm.flange, arm_parent=arm_parent,
        arm_xyz=_vec(spec.arm.placement.xyz), arm_rpy=_vec(spec.arm.placement.rpy), planar=planar,
        base_box=_box(spec.base.box) if planar else None, mount=mount, tool=tool,
        tray_parent=tool[-1].name if tool else spec.arm.flange, tray_xyz=_vec(spec.tray.xyz), tray_rpy=_vec(spec.tray.rpy),
        joints=tuple(joints), spheres=tuple(spheres), self_collision=tuple(pairs), payload=spec.payload)


def payload_warning(desc: RobotDescription, arrangement: Arrangement) -> str | None:
    """A warning when the arrangement's objects weigh more than the robot's rated payload [kg]
    (None when they do not, or the robot file gives none): the simulated arm carries anything,
    a real one would not."""
    if desc.payload is None or arrangement.mass <= desc.payload:
        return None
    return (f"arrangement '{arrangement.name}' weighs {arrangement.mass:g} kg, more than robot '{desc.name}''s rated "
            f"payload of {desc.payload:g} kg ({desc.source}: field 'payload'): a real arm would not carry it")


def input_warnings(desc: RobotDescription, arrangement: Arrangement) -> list[str]:
    """Everything valid but suspicious about a run's robot and arrangement, one line each:
    the arrangement's own warnings (an object many times the tray's size) and the payload."""
    payload = payload_warning(desc, arrangement)
    return list(arrangement.warnings) + ([payload] if payload else [])
