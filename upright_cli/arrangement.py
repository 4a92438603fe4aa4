"""Arrangement files: the objects on the tray and the contacts between them (docs/design.md §Arrangements and contacts).

An arrangement YAML is validated against a schema (unknown keys, types, ranges), then each
object is placed — at its parent's reference point plus ``offset`` in the parent's frame, with
its ``orientation`` relative to the parent, then lowered along the parent's z axis until it
just touches the parent — and every listed contact is located by
:func:`upright_cli.geometry.contact_patch`. Every problem raises :class:`ArrangementError`
naming the file, the object or contact, and the field.

Choices the design leaves open (kept here so users can find them):

- ``offset`` and poses refer to an object's reference point, the centre of its bounding box
  (for the wedge this is not its centroid).
- ``support_inset`` moves each contact point toward the centroid of *its own contact patch*.
  For an object on a single patch this is the object's centroid projected on the contact
  plane; for an object bridging several supports (the arch's top block) it keeps every inset
  point on the supporting face instead of pushing it off the edge of a narrow support.
  An inset that reaches a patch's centroid is an error (there would be no support left).
- Every object except fixtures needs a contact listed with its parent.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

import functools
import math

import numpy as np
from pydantic import Field, field_validator

from . import geometry
from . import inputs
from .errors import ArrangementError, shipped_hint
from .shapes import SHAPE_FIELDS, SHAPE_NAMES, SHAPES
from .vocabulary import Strict

TRAY = "tray"
#: The tray: a cuboid whose top face is the plane z = 0 of frame e [m].
TRAY_SIDE_LENGTHS = (0.285, 0.285, 0.02)

#: Bounds of the numbers in an arrangement file (docs/design.md §Input files): they refuse
#: nonsense (huge values overflow the geometry), not the unusual-but-physical such as a 4 m
#: plate; an object over LARGE_FACTOR times the tray's side is loaded with a warning instead.
MAX_LENGTH = 100.0  # side length, radius, height, |offset| and |com_offset| [m]
MIN_LENGTH = 1e-4  # [m]
MAX_MASS = 1000.0  # [kg]
MIN_MASS = 1e-6  # [kg]
MAX_INERTIA = 1e4  # |entry| [kg m²]
MAX_MU = 100.0
LARGE_FACTOR = 10.0  # an object larger than this many tray sides gets a "lengths are in metres" warning

Length = inputs.length(MAX_LENGTH)
Size = inputs.length(MAX_LENGTH, MIN_LENGTH)
Vec3 = Annotated[list[Length], Field(min_length=3, max_length=3)]
Friction = Annotated[float, Field(ge=0, le=MAX_MU)]
InertiaEntry = Annotated[float, Field(ge=-MAX_INERTIA, le=MAX_INERTIA)]


class ObjectSpec(Strict):
    """One object as written in the file."""

    name: str = Field(max_length=64)
    shape: Literal[SHAPE_NAMES]
    radius: Size | None = None
    height: Size | None = None
    side_lengths: Annotated[list[Size], Field(min_length=3, max_length=3)] | None = None
    mass: Annotated[float, Field(ge=MIN_MASS, le=MAX_MASS)]
    com_offset: Vec3 = [0.0, 0.0, 0.0]
    inertia: (Annotated[list[InertiaEntry], Field(min_length=3, max_length=3)]
              | Annotated[list[Annotated[list[InertiaEntry], Field(min_length=3, max_length=3)]],
                          Field(min_length=3, max_length=3)]
              | None) = None
    parent: str
    offset: Annotated[list[Length], Field(min_length=2, max_length=2)] = [0.0, 0.0]
    orientation: list[float] = [0.0, 0.0, 0.0, 1.0]
    fixture: bool = False
    com_box: Annotated[list[inputs.length(MAX_LENGTH, 0.0)], Field(min_length=3, max_length=3)] | None = None

    @field_validator("orientation")
    @classmethod
    def _unit_quaternion(cls, q: list[float]) -> list[float]:
        """A unit quaternion [x, y, z, w] (scalar last), within QUATERNION_TOL of norm 1."""
        norm = math.sqrt(sum(x * x for x in q))
        if len(q) == 4 and abs(norm - 1) <= QUATERNION_TOL:
            return q
        given = "[" + ", ".join(f"{x:g}" for x in q[:8]) + (", ...]" if len(q) > 8 else "]")
        problem = f"must be a unit quaternion [x, y, z, w], scalar last (got {given}, " + (
            f"norm {norm:.4g})" if len(q) == 4 else f"{len(q)} numbers)")
        if len(q) == 3:
            problem += (f"; if these are roll, pitch, yaw in degrees, write {_quaternion_text(q)}")
        elif any(abs(x) > DEGREES_HINT for x in q):
            big = next(x for x in q if abs(x) > DEGREES_HINT)
            problem += f"; {big:g} looks like an angle in degrees, and a quaternion's entries are at most 1"
        raise ValueError(problem)

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        if not v.strip():
            raise ValueError("must not be empty")
        if v == TRAY:
            raise ValueError(f"'{TRAY}' is reserved for the end effector")
        return v


#: Largest |norm - 1| of an orientation quaternion accepted (it is normalised when placed).
QUATERNION_TOL = 1e-3
#: An orientation entry this large is said to look like degrees (a turn in radians is 6.28).
DEGREES_HINT = 6.3


def _quaternion_text(rpy_deg: list[float]) -> str:
    """The quaternion [x, y, z, w] of fixed-axis roll, pitch, yaw [deg], as a suggestion."""
    from scipy.spatial.transform import Rotation

    return "[" + ", ".join(f"{x:.4g}" for x in Rotation.from_euler("xyz", rpy_deg, degrees=True).as_quat()) + "]"


class ContactSpec(Strict):
    """One contact pair as written in the file."""

    between: Annotated[list[str], Field(min_length=2, max_length=2)]
    mu: Friction
    mu_margin: Friction = 0.0
    support_inset: inputs.length(MAX_LENGTH, 0.0) = 0.0


class ArrangementSpec(Strict):
    description: str = ""
    objects: Annotated[list[ObjectSpec], Field(min_length=1)]
    contacts: list[ContactSpec] = []


#: An arrangement file as the input loader sees it (upright_cli/inputs.py).
KIND = inputs.Kind(ArrangementSpec, ArrangementError,
                   {"objects": inputs.Entries("object"), "contacts": inputs.Entries("contact", inputs.pair("between"))},
                   "with 'objects' and 'contacts'")


@dataclass(frozen=True)
class Body:
    """A placed object. Everything is expressed in the tray frame e.

    C_eo: object orientation, shape (3, 3)
    r_oe_e: reference point (bounding-box centre) position, shape (3,) [m]
    com_e: centre of mass, shape (3,) [m]
    inertia_e: inertia about the CoM, shape (3, 3) [kg m²]
    poly: contact polyhedron in e
    com_box: half-widths of the box, in the object's frame and centred on the CoM, that balancing
        must allow the CoM to be anywhere in, shape (3,) [m] (None: the CoM is known;
        :func:`upright_cli.balancing.com_corners`)
    """

    name: str
    shape: str
    dims: tuple[float, ...]  # (lx, ly, lz) or (radius, height)
    mass: float
    parent: str
    fixture: bool
    C_eo: np.ndarray
    r_oe_e: np.ndarray
    com_e: np.ndarray
    inertia_e: np.ndarray
    poly: geometry.Polyhedron
    com_box: np.ndarray | None = None


@dataclass(frozen=True)
class Contact:
    """A contact pair and its patch, in e. The force at each point acts on ``second``.

    points: overlap-polygon vertices, shape (k, 3) [m]
    points_inset: the same moved ``inset`` toward the patch centroid, shape (k, 3) [m]
    normal: unit normal from ``first`` into ``second``, shape (3,)
    t1, t2: tangent basis (t1 × t2 = normal), each shape (3,)
    """

    first: str
    second: str
    mu: float
    mu_margin: float
    inset: float
    points: np.ndarray
    points_inset: np.ndarray
    normal: np.ndarray
    t1: np.ndarray
    t2: np.ndarray

    @property
    def pair(self) -> tuple[str, str]:
        return (self.first, self.second)

    @property
    def label(self) -> str:
        return f"{self.first}-{self.second}"


@dataclass(frozen=True)
class Arrangement:
    """A validated arrangement: bodies in placement order (parents first) and contacts."""

    name: str
    source: str
    text: str
    description: str
    bodies: tuple[Body, ...]
    contacts: tuple[Contact, ...]
    #: what is valid but unusual enough to say, one line each (an object many times the tray's size)
    warnings: tuple[str, ...] = ()

    @property
    def mass(self) -> float:
        """Total mass of the objects on the tray, fixtures included [kg]."""
        return float(sum(b.mass for b in self.bodies))

    def body(self, name: str) -> Body:
        return self._by_name[name]

    @functools.cached_property
    def _by_name(self) -> dict[str, Body]:
        # one look-up table instead of a search per call (callers ask once per contact point)
        return {b.name: b for b in self.bodies}

    @property
    def balanced_bodies(self) -> tuple[Body, ...]:
        """The bodies the balancing constraints apply to (everything but fixtures)."""
        return tuple(b for b in self.bodies if not b.fixture)


def tray_polyhedron() -> geometry.Polyhedron:
    """The tray in e: top face at z = 0."""
    return geometry.cuboid(TRAY_SIDE_LENGTHS).transformed(np.eye(3), np.array([0, 0, -TRAY_SIDE_LENGTHS[2] / 2]))


def _quat_to_matrix(q: list[float]) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(q).as_matrix()  # scalar-last [x, y, z, w]


def load_arrangement(path: str | Path) -> Arrangement:
    """Read, validate and place an arrangement file (or shipped arrangement, by name)."""
    given = str(path)
    path = resolve_arrangement(path)
    source = str(path)
    if not path.exists() and "/" not in given:
        raise ArrangementError(source, None, None,
                               f"no such file or shipped arrangement{shipped_hint(given, shipped_arrangement_names())}")
    loaded = inputs.load(KIND, path, source)
    return _arrangement(loaded, source, path.stem)


def parse_arrangement(text: str, source: str = "<string>", name: str = "arrangement") -> Arrangement:
    """Validate and place an arrangement given as YAML text."""
    return _arrangement(inputs.parse(KIND, text, source), source, name)


def _arrangement(loaded: inputs.Loaded, source: str, name: str) -> Arrangement:
    spec, text = loaded.spec, loaded.text
    bodies = _place_bodies(source, spec)
    contacts = _find_contacts(source, spec, bodies)
    return Arrangement(name, source, text, spec.description, tuple(bodies.values()), tuple(contacts),
                       tuple(_size_warnings(source, spec)))


def _size_warnings(source: str, spec: ArrangementSpec) -> list[str]:
    """A warning for each object with a length over LARGE_FACTOR times the tray's side: valid
    (a 4 m plate is physical), but the usual sign of millimetres written for metres."""
    large = LARGE_FACTOR * max(TRAY_SIDE_LENGTHS)
    out = []
    for o in spec.objects:
        for key in SHAPE_FIELDS:
            value = getattr(o, key)
            biggest = max(value) if isinstance(value, list) else value
            if biggest is not None and biggest > large:
                out.append(f"{source}: object '{o.name}': field '{key}': {biggest:g} m is more than {LARGE_FACTOR:g} "
                           f"times the tray's {max(TRAY_SIDE_LENGTHS):g} m side; lengths are in metres "
                           f"(if this is millimetres, write {biggest / 1000:g})")
                break
    return out


def _shape_dims(source: str, o: ObjectSpec) -> tuple[float, ...]:
    item, shape = f"object '{o.name}'", SHAPES[o.shape]
    for key in SHAPE_FIELDS:
        value = getattr(o, key)
        if key in shape.fields and value is None:
            raise ArrangementError(source, item, key, f"required for shape '{o.shape}'")
        if key not in shape.fields and value is not None:
            raise ArrangementError(source, item, key, f"not used by shape '{o.shape}'")
    return shape.dims(o)


def _local_geometry(o: ObjectSpec, dims) -> tuple[geometry.Polyhedron, geometry.MassProperties]:
    shape = SHAPES[o.shape]
    return shape.polyhedron(dims), shape.mass_properties(dims)


def _inertia(source: str, o: ObjectSpec, default: np.ndarray) -> np.ndarray:
    if o.inertia is None:
        return o.mass * default
    item = f"object '{o.name}'"
    I = np.diag(o.inertia) if len(o.inertia) == 3 and not isinstance(o.inertia[0], list) else np.array(o.inertia)
    if I.shape != (3, 3):
        raise ArrangementError(source, item, "inertia", "expected 3 values (diagonal) or a 3x3 matrix")
    if not np.allclose(I, I.T, atol=1e-12) or np.linalg.eigvalsh(I).min() <= 0:
        raise ArrangementError(source, item, "inertia", "must be symmetric positive definite")
    return I


def _placement_order(source: str, spec: ArrangementSpec) -> list[ObjectSpec]:
    by_name: dict[str, ObjectSpec] = {}
    for o in spec.objects:
        if o.name in by_name:
            raise ArrangementError(source, f"object '{o.name}'", "name", "duplicate name")
        by_name[o.name] = o
    for o in spec.objects:
        if o.parent != TRAY and o.parent not in by_name:
            raise ArrangementError(source, f"object '{o.name}'", "parent", f"unknown object '{o.parent}'")
    # parents first, walking up each object's chain of parents iteratively (a tower of
    # thousands of objects would exceed Python's recursion limit), each object once
    order: list[ObjectSpec] = []
    placed: set[str] = set()
    for o in spec.objects:
        path: list[str] = []
        on_path: set[str] = set()
        name = o.name
        while name != TRAY and name not in placed:
            if name in on_path:
                cycle = " -> ".join(path[path.index(name):] + [name])
                raise ArrangementError(source, f"object '{name}'", "parent", f"parent cycle {cycle}")
            path.append(name)
            on_path.add(name)
            name = by_name[name].parent
        for name in reversed(path):
            order.append(by_name[name])
            placed.add(name)
    return order


def _cell_size(spec: ArrangementSpec) -> float:
    """The grid cell of the penetration check's broad phase [m]: the median of the objects'
    largest dimensions (a cylinder's diameter), so a typical object covers a few cells."""
    sizes = [max([2 * o.radius if o.radius else 0.0, o.height or 0.0, *(o.side_lengths or [])]) for o in spec.objects]
    return max(float(np.median(sizes)), MIN_LENGTH)


def _place_bodies(source: str, spec: ArrangementSpec) -> dict[str, Body]:
    tray = tray_polyhedron()
    frames: dict[str, tuple[np.ndarray, np.ndarray, geometry.Polyhedron]] = {
        TRAY: (np.eye(3), np.array([0.0, 0.0, -TRAY_SIDE_LENGTHS[2] / 2]), tray)
    }
    bodies: dict[str, Body] = {}
    overlaps = _Overlaps(_cell_size(spec))
    overlaps.add(TRAY, tray)
    for o in _placement_order(source, spec):
        item = f"object '{o.name}'"
        dims = _shape_dims(source, o)
        q = np.asarray(o.orientation)
        poly_o, mp = _local_geometry(o, dims)
        C_ep, r_pe_e, parent_poly = frames[o.parent]
        C_eo = C_ep @ _quat_to_matrix(list(q / np.linalg.norm(q)))
        up = C_ep[:, 2]
        r0 = r_pe_e + C_ep @ np.array([o.offset[0], o.offset[1], 0.0])
        h = geometry.rest_height(parent_poly, poly_o.transformed(C_eo, r0), up)
        if h is None:
            raise ArrangementError(source, item, "offset", f"object is not above its parent '{o.parent}' at this offset")
        r_oe_e = r0 + h * up
        poly = poly_o.transformed(C_eo, r_oe_e)
        com_e = r_oe_e + C_eo @ (mp.centroid + np.asarray(o.com_offset))
        I_o = _inertia(source, o, mp.inertia_unit)
        box = _com_box(source, o, spec, poly_o, mp.centroid + np.asarray(o.com_offset))
        body = Body(o.name, o.shape, dims, o.mass, o.parent, o.fixture, C_eo, r_oe_e, com_e, C_eo @ I_o @ C_eo.T, poly,
                    box)
        for other_name in overlaps.near(poly):
            sep, _ = geometry.separation(frames[other_name][2], poly)
            if sep < -geometry.TOUCH_TOL:
                raise ArrangementError(source, item, "offset", f"penetrates '{other_name}' by {-sep * 1e3:.3g} mm")
        frames[o.name] = (C_eo, r_oe_e, poly)
        overlaps.add(o.name, poly)
        bodies[o.name] = body
    return bodies


def _com_box(source: str, o: ObjectSpec, spec: ArrangementSpec, poly_o: geometry.Polyhedron,
             com_o: np.ndarray) -> np.ndarray | None:
    """An object's CoM uncertainty box (half-widths, object frame), checked: every corner inside
    the object's bounding box, and the object resting on the tray alone with nothing on it — the
    corners are copies of the object (balancing.com_corners), which a support would carry eight
    times over."""
    if o.com_box is None:
        return None
    item = f"object '{o.name}'"
    h = np.asarray(o.com_box, float)
    if o.fixture:
        raise ArrangementError(source, item, "com_box", "a fixture is welded to the tray: its CoM needs no box")
    if o.parent != TRAY or any(other.parent == o.name for other in spec.objects):
        raise ArrangementError(source, item, "com_box", "only for an object that rests on the tray with nothing "
                               "resting on it (its corners are copies of the whole object)")
    lo, hi = poly_o.vertices.min(axis=0), poly_o.vertices.max(axis=0)
    if np.any(com_o - h < lo - 1e-12) or np.any(com_o + h > hi + 1e-12):
        raise ArrangementError(source, item, "com_box", f"corners outside the object: the CoM ± {list(o.com_box)} m "
                               f"leaves its bounding box [{', '.join(f'{a:g}..{b:g}' for a, b in zip(lo, hi))}] m")
    return h


class _Overlaps:
    """The broad phase of the penetration check: which placed bodies can penetrate a new one.

    Two convex bodies are apart by at least the gap between their axis-aligned bounding boxes
    along any axis (their separation is the largest gap over all directions), so only a body
    whose box overlaps the new one's by more than TOUCH_TOL along x, y and z can penetrate it.
    Boxes are hashed into a uniform grid of cubes of side ``cell`` [m]; a body covering more
    than MAX_CELLS cells (the tray under small objects, a plate) is kept on a short list that
    every query examines instead. A query costs the bodies in the cells it covers plus that
    list, so placing n similar objects is linear in n instead of examining every placed pair.

    examined: bodies whose boxes were compared, over all queries (the work done; tests count it).
    """

    MAX_CELLS = 64

    def __init__(self, cell: float):
        self.cell = cell
        self.grid: dict[tuple[int, int, int], list[str]] = {}
        self.large: list[str] = []
        self.boxes: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self.order: dict[str, int] = {}
        self.examined = 0

    def _cells(self, lo: np.ndarray, hi: np.ndarray) -> list[tuple[int, int, int]] | None:
        a, b = np.floor(lo / self.cell).astype(int), np.floor(hi / self.cell).astype(int)
        if np.prod(b - a + 1) > self.MAX_CELLS:
            return None
        return [(i, j, k) for i in range(a[0], b[0] + 1) for j in range(a[1], b[1] + 1) for k in range(a[2], b[2] + 1)]

    def add(self, name: str, poly: geometry.Polyhedron) -> None:
        lo, hi = poly.vertices.min(axis=0), poly.vertices.max(axis=0)
        self.boxes[name], self.order[name] = (lo, hi), len(self.order)
        cells = self._cells(lo, hi)
        if cells is None:
            self.large.append(name)
        else:
            for c in cells:
                self.grid.setdefault(c, []).append(name)

    def near(self, poly: geometry.Polyhedron) -> list[str]:
        """The placed bodies whose boxes overlap ``poly``'s by more than TOUCH_TOL on every
        axis, in the order they were placed (so the first penetration reported is the first)."""
        lo, hi = poly.vertices.min(axis=0), poly.vertices.max(axis=0)
        cells = self._cells(lo - geometry.TOUCH_TOL, hi + geometry.TOUCH_TOL)
        if cells is None:  # a large body: every placed one
            names = set(self.boxes)
        else:
            names = set(self.large).union(*(self.grid.get(c, ()) for c in cells))
        self.examined += len(names)
        out = [n for n in names if np.all(np.minimum(hi, self.boxes[n][1]) - np.maximum(lo, self.boxes[n][0])
                                          > geometry.TOUCH_TOL)]
        return sorted(out, key=self.order.__getitem__)


def _find_contacts(source: str, spec: ArrangementSpec, bodies: dict[str, Body]) -> list[Contact]:
    polys = {TRAY: tray_polyhedron(), **{n: b.poly for n, b in bodies.items()}}
    contacts: list[Contact] = []
    seen: set[frozenset[str]] = set()
    for c in spec.contacts:
        item = f"contact [{c.between[0]}, {c.between[1]}]"
        first, second = c.between
        for n in c.between:
            if n not in polys:
                raise ArrangementError(source, item, "between", f"unknown object '{n}'")
        if first == second:
            raise ArrangementError(source, item, "between", "an object cannot touch itself")
        if frozenset(c.between) in seen:
            raise ArrangementError(source, item, "between", "pair listed twice")
        seen.add(frozenset(c.between))
        if c.mu_margin > c.mu:
            raise ArrangementError(source, item, "mu_margin", f"larger than mu ({c.mu_margin} > {c.mu})")
        sep, patch = geometry.contact_patch(polys[first], polys[second])
        if patch is None:
            why = f"gap of {sep * 1e3:.3g} mm" if sep > 0 else "no supporting face"
            raise ArrangementError(source, item, "between", f"these objects do not touch ({why})")
        centre = geometry.polygon_centroid(patch.points, patch.t1, patch.t2)
        to_centre = centre - patch.points
        dist = np.linalg.norm(to_centre, axis=1)
        if c.support_inset > 0 and dist.min() <= c.support_inset:
            raise ArrangementError(
                source, item, "support_inset", f"{c.support_inset} m is larger than the support (patch radius {dist.min():.4g} m)"
            )
        safe = np.where(dist > 0, dist, 1.0)
        points_inset = patch.points + c.support_inset * to_centre / safe[:, None]
        contacts.append(Contact(first, second, c.mu, c.mu_margin, c.support_inset, patch.points, points_inset,
                                patch.normal, patch.t1, patch.t2))
    for b in bodies.values():
        if not b.fixture and frozenset((b.parent, b.name)) not in seen:
            raise ArrangementError(source, f"object '{b.name}'", "parent",
                                   f"no contact lists [{b.parent}, {b.name}]; add one with its mu")
    return contacts


def resolve_arrangement(name_or_path: str | Path) -> Path:
    """A path as given if it exists; else ``arrangements/NAME.yaml`` in the working directory;
    else the arrangement of that name shipped with the package (``bottle``, ``cups``, …)."""
    p = Path(name_or_path)
    if p.exists():
        return p
    stem = p.stem if p.suffix in (".yaml", ".yml") else p.name
    for candidate in (Path("arrangements") / f"{stem}.yaml", shipped_arrangements_dir() / f"{stem}.yaml"):
        if candidate.exists():
            return candidate
    return p  # loading reports it as unreadable, naming what the user typed


def shipped_arrangement_names() -> list[str]:
    """Names of the arrangements shipped with the package (``bottle``, ``cups``, …)."""
    return sorted(p.stem for p in shipped_arrangements_dir().glob("*.yaml"))


def shipped_arrangements_dir() -> Path:
    from importlib import resources

    return Path(str(resources.files("upright_cli").joinpath("data/arrangements")))
