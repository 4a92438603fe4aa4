"""The colours every view of a run draws with: the PyBullet window, the Foxglove scene in the
log and the Rerun replay, so an object looks the same wherever it is watched.

Each colour is (r, g, b, a), components in [0, 1].
"""

from __future__ import annotations

ARM_RGBA = (0.67, 0.69, 0.73, 1.0)
BASE_RGBA = (0.35, 0.37, 0.41, 1.0)  # the base and the mount chain
TRAY_RGBA = (0.24, 0.24, 0.27, 1.0)
OBJECT_RGBA = (0.75, 0.6, 0.35, 1.0)  # boxes and meshes
CYLINDER_RGBA = (0.85, 0.35, 0.55, 1.0)
OBSTACLE_RGBA = (0.9, 0.2, 0.2, 0.5)
BALL_RGBA = (0.95, 0.85, 0.2, 1.0)
GOAL_RGBA = (0.12, 0.78, 0.24, 0.8)
PATH_RGBA = (0.16, 0.47, 0.9, 1.0)  # the EE's path


def rgba8(rgba) -> tuple[int, int, int, int]:
    """A colour as four bytes (0-255), the form Rerun takes."""
    return tuple(int(round(255 * c)) for c in rgba)
