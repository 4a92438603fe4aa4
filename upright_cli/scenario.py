"""Scenario files (``scenarios/*.yaml``): what is around the robot.

```yaml
description: A ball thrown at the tray head-on          # optional
base_home: [-2.0, 1.0, 0.0]      # optional: the base's start (x [m], y [m], yaw [rad]); arm at home
obstacles:                       # static spheres, world frame
  - {name: pillar, position: [0.5, 1.0, 1.0], radius: 0.3}
sudden:                          # spheres that jump at time `at`; the controller learns it then
  - {name: box, radius: 0.2, position: null, moves_to: [0.2, -0.5, 0.5], at: 1.0}
projectiles:                     # balls thrown at the robot (real PyBullet bodies)
  - name: ball
    radius: 0.1                  # [m]
    mass: 0.27                   # [kg] (a volleyball)
    launch_time: 0.0             # [s]
    position: [3.0, 0.0, 0.55]   # launch point relative to the EE's initial position, world [m]
    velocity: [-3.3, 0.0, 2.6]   # launch velocity, world [m/s]
    visible_above: 1.0           # the controller gets the ball's state once it is this high [m]
    measurement_noise: 0.005     # std of the position measurements [m]
    perturbation: {position: 0.05, velocity: 0.15}   # std of seeded launch perturbations
```

Positions of static and sudden obstacles are absolute (world frame); a projectile's launch
point is relative to the EE's initial position, so a throw stays aimed at the tray whatever
the robot's home pose. ``position: null`` for a sudden obstacle means it is absent until it
appears.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import numpy as np
from pydantic import Field

from . import inputs
from .errors import FileError
from .obstacles import Obstacle, Projectile, SuddenObstacle
from .vocabulary import LONGEST_RUN_S, Strict

#: Bounds of a scenario's numbers (docs/design.md §Input files): the robot works within metres
#: of its start, so anything larger is a typo or a unit mistake.
MAX_DISTANCE = 100.0  # |position component| [m]
MAX_RADIUS = 10.0  # [m]
MAX_SPEED = 100.0  # |velocity component| [m/s]
MAX_TIME = LONGEST_RUN_S  # [s]: no event after the longest run
MAX_OBSTACLES = 50  # per list
BASE_POSITION_LIMIT = 10.0  # |base_home| [m, rad]: the default robot's base limits (robots/thing.yaml)

Coord = inputs.length(MAX_DISTANCE)
Vec3 = Annotated[list[Coord], Field(min_length=3, max_length=3)]
Radius = inputs.length(MAX_RADIUS, 0.0, positive=True)
Time = Annotated[float, Field(ge=0, le=MAX_TIME)]


class ScenarioError(FileError):
    """A scenario file is malformed, or does not fit the robot."""


class _ObstacleSpec(Strict):
    name: str = Field(min_length=1, max_length=64)
    position: Vec3
    radius: Radius


class _SuddenSpec(Strict):
    name: str = Field(min_length=1, max_length=64)
    radius: Radius
    position: Vec3 | None = None
    moves_to: Vec3
    at: Time


class _Perturbation(Strict):
    position: float = Field(0.0, ge=0, le=MAX_RADIUS)
    velocity: float = Field(0.0, ge=0, le=MAX_SPEED)


class ProjectileSpec(Strict):
    """A throw as written in the file (see the module docstring)."""

    name: str = Field(min_length=1, max_length=64)
    radius: Radius = 0.1
    mass: float = Field(0.27, gt=0, le=1000)
    launch_time: Time = 0.0
    position: Vec3
    velocity: Annotated[list[Annotated[float, Field(ge=-MAX_SPEED, le=MAX_SPEED)]], Field(min_length=3, max_length=3)]
    visible_above: Coord = 1.0
    measurement_noise: float = Field(0.005, ge=0, le=1.0)
    perturbation: _Perturbation = _Perturbation()


class _ScenarioSpec(Strict):
    description: str = ""
    base_home: Annotated[list[Annotated[float, Field(ge=-BASE_POSITION_LIMIT, le=BASE_POSITION_LIMIT)]],
                         Field(min_length=3, max_length=3)] | None = None  # within the base joints' limits
    obstacles: Annotated[list[_ObstacleSpec], Field(max_length=MAX_OBSTACLES)] = []
    sudden: Annotated[list[_SuddenSpec], Field(max_length=MAX_OBSTACLES)] = []
    projectiles: Annotated[list[ProjectileSpec], Field(max_length=MAX_OBSTACLES)] = []


@dataclass(frozen=True)
class Throw:
    """One projectile of a run: its spec and the (perturbed) launch state in the world frame."""

    spec: ProjectileSpec
    r0_w: np.ndarray  # launch position [m]
    v0_w: np.ndarray  # launch velocity [m/s]


@dataclass(frozen=True)
class Scenario:
    """A loaded scenario: static obstacles, sudden obstacles and projectile specs."""

    source: str
    description: str
    base_home: np.ndarray | None  # (x, y, yaw) of the base at the start, or None: the robot's home
    static: tuple[Obstacle, ...]
    sudden: tuple[SuddenObstacle, ...]
    projectiles: tuple[ProjectileSpec, ...]

    def throws(self, r_ew_w0: np.ndarray, rng: np.random.Generator) -> tuple[Throw, ...]:
        """The launch state of every projectile for a robot whose EE starts at r_ew_w0,
        perturbed by the spec's noise drawn from ``rng``."""
        out = []
        for p in self.projectiles:
            r0 = r_ew_w0 + np.asarray(p.position) + p.perturbation.position * rng.standard_normal(3)
            v0 = np.asarray(p.velocity) + p.perturbation.velocity * rng.standard_normal(3)
            out.append(Throw(p, r0, v0))
        return tuple(out)

    def start(self, robot) -> np.ndarray:
        """The initial configuration (nq,) of ``robot`` (a :class:`~upright_cli.robot.RobotModel`):
        its home with the base (q[:3]) at ``base_home`` if the scenario sets one (the arm stays
        at home); a fixed-base robot cannot move there, nor a base past its joints' limits."""
        q = np.array(robot.home, float)
        if self.base_home is not None:
            if not robot.planar:
                raise ScenarioError(self.source, None, "base_home", f"robot '{robot.name}' has a fixed base; remove "
                                    "base_home or use a robot with a planar base")
            lo, hi = robot.limits.q_min[:3], robot.limits.q_max[:3]
            if np.any(self.base_home < lo) or np.any(self.base_home > hi):
                raise ScenarioError(self.source, None, "base_home", f"{self.base_home.tolist()} is outside robot "
                                    f"'{robot.name}''s base limits {lo.tolist()} to {hi.tolist()}")
            q[:3] = self.base_home
        return q

    def controller_obstacles(self, projectile_mode: str = "nodes") -> tuple:
        """What the MPC avoids: static and sudden obstacles and one (yet unseen) Projectile per
        throw (avoided per ``projectile_mode``, see :class:`~upright_cli.obstacles.Projectile`),
        in a fixed order (the QP's structure depends on it)."""
        return self.static + self.sudden + tuple(Projectile(p.name, p.radius, mode=projectile_mode)
                                                 for p in self.projectiles)


#: A scenario file as the input loader sees it (upright_cli/inputs.py); an empty file has no obstacles.
KIND = inputs.Kind(_ScenarioSpec, ScenarioError,
                   {"obstacles": inputs.Entries("obstacle"), "sudden": inputs.Entries("sudden obstacle"),
                    "projectiles": inputs.Entries("projectile")},
                   "with obstacles, sudden or projectiles", empty_ok=True)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file."""
    source = str(path)
    spec = inputs.load(KIND, path).spec
    names = [o.name for o in spec.obstacles] + [o.name for o in spec.sudden] + [p.name for p in spec.projectiles]
    for n in names:
        if names.count(n) > 1:
            raise ScenarioError(source, f"obstacle '{n}'", "name", "used twice")
    static = tuple(Obstacle(o.name, np.array(o.position, float), o.radius) for o in spec.obstacles)
    sudden = tuple(SuddenObstacle(o.name, o.radius, None if o.position is None else np.array(o.position, float),
                                  np.array(o.moves_to, float), o.at) for o in spec.sudden)
    base_home = None if spec.base_home is None else np.array(spec.base_home, float)
    return Scenario(source, spec.description, base_home, static, sudden, tuple(spec.projectiles))
