"""The words every module shares (docs/design.md §Conventions): the balancing modes, gravity,
the skew-symmetric matrix, and the strict base of every input file's schema."""

from __future__ import annotations

from typing import Literal, get_args

import numpy as np
from pydantic import BaseModel, ConfigDict

#: Balancing constraint modes (docs/design.md §Balancing), in the order reports list them.
Mode = Literal["none", "upward", "full", "robust", "aligned"]
MODES: tuple[str, ...] = get_args(Mode)

#: Gravity in the world frame [m/s²].
GRAVITY_W = np.array([0.0, 0.0, -9.81])


def skew(v: np.ndarray) -> np.ndarray:
    """[v]×, shape (..., 3, 3), for vectors v of shape (..., 3): ``skew(a) @ b = a × b``."""
    v = np.asarray(v)
    S = np.zeros(v.shape[:-1] + (3, 3))
    S[..., 0, 1], S[..., 0, 2] = -v[..., 2], v[..., 1]
    S[..., 1, 0], S[..., 1, 2] = v[..., 2], -v[..., 0]
    S[..., 2, 0], S[..., 2, 1] = -v[..., 1], v[..., 0]
    return S


class Strict(BaseModel):
    """Base of every schema parsed from a user's file: unknown keys are errors, the result is
    immutable, and non-finite numbers are bad input."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
