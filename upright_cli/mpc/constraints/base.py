"""What every constraint block is: a kind of QP rows over the horizon's nodes
(docs/design.md §Model predictive controller).

A block states, once, everything the controller needs to place and fill its rows:

- ``kind``: ``equality`` (``g(z) = 0``, hard), ``inequality`` (``g(z) + s ≥ 0``), or ``band``
  (``|g(z)| ≤ s``, two rows per value: ``g + s ≥ 0`` and ``−g + s ≥ 0``);
- ``first_node``: the first node it applies to (0 for rows on free variables, 1 for rows on the
  state, since node 0's state is the measurement);
- ``slack``: the slack group that relaxes it (``balancing``, ``collision`` or None);
- ``rows``: values per node; ``state``: ``x`` (its rows depend on all of x = [q, v, a]), ``q``
  (on q only) or None, so :meth:`Block.state_columns` is 3 nq, nq or 0 for nq joints;
- :meth:`Block.value` (N+1, rows) and :meth:`Block.state_jacobian` (N+1, rows, state_columns)
  at a :class:`Point`, for every node at once; ``force_jacobian`` (rows, n_xi), constant, or
  None when the block does not involve the contact forces.

The controller never asks what a block is; the layout (:mod:`.layout`) places the rows of
whatever blocks it is given, and the generic finite-difference test checks each one.
"""

from __future__ import annotations

from functools import cached_property
from typing import ClassVar, Literal

import numpy as np

from ...balancing import KinematicState

Kind = Literal["equality", "inequality", "band"]
SlackGroup = Literal["balancing", "collision"]


class Point:
    """A linearisation point: every node's decision variables and the kinematics they imply.

    X: states (N+1, 3 nq); U: jerks (N, nq); XI: forces (N+1, n_xi); S: slacks (N+1, n_s)
    ee: :class:`upright_cli.robot.EEKinematics` of every node (with derivatives when the point
        is for a QP, without for a merit or a cost)
    t: time of the update [s]; tau: node times relative to t, shape (N+1,) [s]
    """

    def __init__(self, X, U, XI, S, ee, robot, t: float, tau: np.ndarray):
        self.X, self.U, self.XI, self.S, self.ee = X, U, XI, S, ee
        self.robot, self.t, self.tau = robot, t, tau
        self.cache: dict = {}  # values shared between blocks (the balancing residual), by owner

    @cached_property
    def kin(self) -> KinematicState:
        ee = self.ee
        return KinematicState(ee.C_we, ee.omega_e, ee.alpha_e, ee.a_e)

    @property
    def derivatives(self) -> bool:
        return self.ee.derivatives is not None

    @cached_property
    def spheres(self) -> tuple[np.ndarray, np.ndarray | None]:
        """Collision-sphere centres (N+1, S, 3) [m] and, at a QP point, their q-Jacobians
        (N+1, S, 3, nq)."""
        if self.ee.spheres is not None:
            return self.ee.spheres
        return self.robot.sphere_positions(self.X[:, : self.robot.nq], jacobians=self.derivatives)


class Block:
    """One kind of QP rows (see the module docstring). Subclasses set the class attributes
    (or the instance's, where they depend on the data) and implement :meth:`value` and, if
    ``state``, :meth:`state_jacobian`."""

    name: ClassVar[str] = "block"
    kind: Kind = "inequality"
    first_node: int = 1
    slack: SlackGroup | None = None
    rows: int = 0
    state: ClassVar[str | None] = None
    force_jacobian: np.ndarray | None = None
    needs_spheres: ClassVar[bool] = False

    def state_columns(self, nq: int) -> int:
        """Columns of :meth:`state_jacobian` for a robot of nq joints: 3 nq, nq or 0."""
        return {"x": 3 * nq, "q": nq, None: 0}[self.state]

    def value(self, p: Point) -> np.ndarray:
        """g at every node, shape (N+1, rows)."""
        raise NotImplementedError

    def state_jacobian(self, p: Point) -> np.ndarray:
        """dg/dx (or dg/dq), shape (N+1, rows, state_columns)."""
        raise NotImplementedError

    def shortfall(self, g: np.ndarray, s: np.ndarray | float = 0.0) -> np.ndarray:
        """How far values g (n, rows) with slacks s miss the block's condition (0 where met)."""
        if self.kind == "equality":
            return np.abs(g)
        if self.kind == "band":
            return np.maximum(np.abs(g) - s, 0.0)
        return np.maximum(-(g + s), 0.0)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(rows={self.rows}, kind={self.kind}, slack={self.slack})"
