"""Whole-body model predictive control with balancing constraints (SPEC §6)."""

from .config import ControllerConfig, load_config
from ..obstacles import Obstacle
from .controller import MPC, Plan, UpdateResult

__all__ = ["MPC", "ControllerConfig", "Obstacle", "Plan", "UpdateResult", "load_config"]
