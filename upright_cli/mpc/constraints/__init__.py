"""Constraint blocks of the MPC's QP: one class per kind of rows (see :mod:`.base`), and the
layout that places the rows of any list of them (:mod:`.layout`)."""

from .balancing import (AlignedNormal, BalancingEquality, BalancingResidual, ForceFreeBand, FrictionPyramid,
                        WrenchCone, chain)
from .base import Block, Point
from .collision import ObstacleClearance, SelfCollision, TrayAboveGround
from .layout import Layout, build_layout

__all__ = ["AlignedNormal", "BalancingEquality", "BalancingResidual", "Block", "ForceFreeBand", "FrictionPyramid",
           "Layout", "ObstacleClearance", "Point", "SelfCollision", "TrayAboveGround", "WrenchCone", "build_layout",
           "chain"]
