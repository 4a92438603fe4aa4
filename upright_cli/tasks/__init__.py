"""Tasks beyond a goal point: waypoints, tray paths and joint-space paths (docs/design.md §Tasks)."""

from .files import TaskError, TaskFile, load_task
from .run import TaskRun, start_task

__all__ = ["TaskError", "TaskFile", "TaskRun", "load_task", "start_task"]
