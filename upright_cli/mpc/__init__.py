"""Whole-body model predictive control with balancing constraints (docs/design.md §Model predictive controller)."""

from .config import ControllerConfig, load_config
from ..obstacles import Obstacle
from .controller import MPC, Plan, UpdateResult

__all__ = ["MPC", "ControllerConfig", "Obstacle", "Plan", "UpdateResult", "load_config"]
