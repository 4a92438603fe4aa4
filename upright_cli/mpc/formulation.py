"""Which constraint blocks a problem has (docs/design.md §Balancing, §Slack model): how the
balancing mode enters the QP — contact forces or wrench cones, which equality rows stay hard,
which are softened and which become a least-squares penalty — and the scene's clearance rows."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..balancing import (AlignedTray, BalancingConstraints, WrenchConeFacets, contact_wrench_cone, residual_scale,
                         split_equalities)
from ..errors import UprightError
from .config import ControllerConfig
from .constraints import (AlignedNormal, BalancingEquality, BalancingResidual, Block, ForceFreeBand, FrictionPyramid,
                          ObstacleClearance, SelfCollision, TrayAboveGround, WrenchCone)


class Formulation(NamedTuple):
    """blocks: in row order; nf: free variables per node — the contact forces, or with the
    forces eliminated the loop wrenches of the contact graph (none for a tree); cone: the
    wrench-cone facets (None: forces kept); T_c: the least-squares balancing rows (r, n_eq) of
    the objective; residual: the balancing residual the blocks share (``residual.forces``:
    whether the free variables are contact forces)."""

    blocks: list[Block]
    nf: int
    cone: WrenchConeFacets | None
    T_c: np.ndarray
    residual: BalancingResidual


def formulate(bc: BalancingConstraints, cfg: ControllerConfig, robot, obstacles=()) -> Formulation:
    """The blocks of a mode (``bc``), configuration and scene (robot spheres, obstacles)."""
    sl = cfg.slack
    force_mode = bc.has_forces
    cone = None
    if force_mode and cfg.balancing != "forces":
        try:
            cone = contact_wrench_cone(bc)
        except UprightError:
            if cfg.balancing == "cone":
                raise
    nf = cone.n_loop if cone is not None else bc.n_xi if force_mode else 0
    # balancing equalities: rows the forces can always meet stay hard; the purely kinematic,
    # possibly redundant rest is softened (see balancing.split_equalities)
    if force_mode:
        T_f, T_k, T_c = split_equalities(bc, scale=residual_scale(bc) if sl.contact_scaling else None)
        if cone is not None:  # no forces: only the force-free rows remain as equalities
            T_f = np.zeros((0, bc.n_eq))
        if sl.equalities == "soft":  # the authors' model: force-free rows are a least-squares penalty
            T_c, T_k = np.vstack([T_k, T_c]), np.zeros((0, bc.n_eq))
    else:  # upward / aligned: kinematic rows a measured (tilted) state may not meet at once
        T_f, T_k, T_c = np.zeros((0, bc.n_eq)), np.eye(bc.n_eq), np.zeros((0, bc.n_eq))
    residual = BalancingResidual(bc, forces=force_mode and cone is None, cone=cone is not None)
    names = [sp.name for sp in robot.spheres]
    radii = robot.sphere_radii
    candidates = [
        BalancingEquality(residual, T_f),
        FrictionPyramid(bc.D) if residual.forces else None,
        ForceFreeBand(residual, T_k),
        AlignedNormal(bc) if isinstance(bc, AlignedTray) else WrenchCone(residual, cone) if cone is not None else None,
        ObstacleClearance(obstacles, radii, names) if obstacles else None,
        TrayAboveGround(cfg.min_tray_height) if cfg.min_tray_height is not None else None,
        SelfCollision.of(robot) if cfg.self_collision else None,
    ]
    return Formulation([b for b in candidates if b is not None and b.rows > 0], nf, cone, T_c, residual)
