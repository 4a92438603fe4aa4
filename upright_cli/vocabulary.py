"""The words every module shares (docs/design.md §Conventions): the balancing modes, the default
solver, the paper's goals, gravity, the skew-symmetric matrix, and the strict base of every input file's schema."""

from __future__ import annotations

from typing import Literal, get_args

import numpy as np
from pydantic import BaseModel, ConfigDict

#: Balancing constraint modes (docs/design.md §Balancing), in the order reports list them.
Mode = Literal["none", "upward", "full", "robust", "aligned"]
MODES: tuple[str, ...] = get_args(Mode)
#: The physics engines a run can simulate in (docs/design.md §Two physics engines); the first is the default.
PHYSICS: tuple[str, ...] = ("pybullet", "mujoco")

#: The QP solver a configuration gets without a ``solver`` key: daqp on the condensed QP when the
#: problem has no contact-force variables, piqp on the sparse QP when it has (docs/design.md
#: §Condensed QP and the active-set solver).
DEFAULT_SOLVER = "auto"

#: The longest run [s]: a run's duration, and any time a scenario names, is at most this.
LONGEST_RUN_S = 3600.0

#: The farthest the tray is sent from its start [m, per world axis]: a goal offset's and every
#: offset of a task's path.
LONGEST_OFFSET_M = 20.0

#: The paper's three goals, offsets of the tray from its start (``x,y,z`` [m]), in its order.
GOAL_ORDER = ["-2,1,0", "2,0,-0.25", "0,-2,0.25"]


def goal_label(goal: str, numbered: bool = False, sep: str = " ") -> str:
    """A goal offset (``x,y,z``) as a reader sees it, ``(x, y, z)``; ``numbered``: led by its
    number among the paper's three goals (``goal 2 (2, 0, -0.25)``; just the offset for any other)."""
    g = f"({goal.replace(',', ', ')})"
    return f"goal {GOAL_ORDER.index(goal) + 1}{sep}{g}" if numbered and goal in GOAL_ORDER else g


#: Gravity in the world frame [m/s²].
GRAVITY_W = np.array([0.0, 0.0, -9.81])


#: ``[v]× = (v @ _SKEW).reshape(3, 3)``: the entries of the cross-product matrix, ±1 picks of v
_SKEW = np.zeros((3, 9))
for _row, _col, _of, _sign in ((0, 1, 2, -1), (0, 2, 1, 1), (1, 0, 2, 1), (1, 2, 0, -1), (2, 0, 1, -1), (2, 1, 0, 1)):
    _SKEW[_of, 3 * _row + _col] = _sign


def skew(v: np.ndarray) -> np.ndarray:
    """[v]×, shape (..., 3, 3), for vectors v of shape (..., 3): ``skew(a) @ b = a × b``.

    One product with a constant of ±1 and 0 (exact for finite v; an infinite entry gives NaN
    beside its ±inf), a third of the time of writing the six entries on these small arrays."""
    v = np.asarray(v, float)
    return (v.reshape(-1, 3) @ _SKEW).reshape(v.shape[:-1] + (3, 3))


class Strict(BaseModel):
    """Base of every schema parsed from a user's file: unknown keys are errors, the result is
    immutable, and non-finite numbers are bad input."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
