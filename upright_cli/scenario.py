"""Scenario files: what is around the robot (static spherical obstacles for now).

```yaml
description: A pillar between the start and the goal     # optional
obstacles:
  - name: pillar
    position: [0.5, 1.0, 1.0]    # centre in the world frame [m]
    radius: 0.3                  # [m]
```
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from .errors import UprightError, validation_problem
from .mpc.controller import Obstacle


class ScenarioError(UprightError):
    """A scenario file is malformed."""


class _ObstacleSpec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    name: str
    position: Annotated[list[float], Field(min_length=3, max_length=3)]
    radius: float = Field(gt=0)


class _ScenarioSpec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    description: str = ""
    obstacles: list[_ObstacleSpec] = []


def load_scenario(path: str | Path) -> tuple[Obstacle, ...]:
    """The static obstacles of a scenario file."""
    source = str(path)
    try:
        raw = yaml.safe_load(Path(path).read_text()) or {}
    except OSError as exc:
        raise ScenarioError(f"{source}: cannot read file ({exc.strerror})") from None
    except yaml.YAMLError:
        raise ScenarioError(f"{source}: not valid YAML") from None
    try:
        spec = _ScenarioSpec.model_validate(raw)
    except ValidationError as exc:
        e = exc.errors()[0]
        loc = list(e["loc"])
        item = ""
        if len(loc) >= 2 and loc[0] == "obstacles" and isinstance(loc[1], int):
            entry = raw["obstacles"][loc[1]] if isinstance(raw, dict) else None
            name = entry.get("name") if isinstance(entry, dict) else None
            item = f"obstacle '{name}': " if name else f"obstacle #{loc[1] + 1}: "
            loc = loc[2:]
        field = ".".join(str(p) for p in loc) or "(top level)"
        raise ScenarioError(f"{source}: {item}field '{field}': {validation_problem(e)}") from None
    return tuple(Obstacle(o.name, np.array(o.position, float), o.radius) for o in spec.obstacles)
