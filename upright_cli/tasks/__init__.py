"""Tasks beyond a goal point: waypoints, tray paths and joint-space paths (docs/design.md §Tasks)."""

from .files import TaskError, TaskFile, load_task
from .run import TaskRun

__all__ = ["TaskError", "TaskFile", "TaskRun", "load_task"]
