"""Robot drivers for the robot server (docs/design.md §Runtime): the protocol
(:class:`~.base.Driver`), the shipped ``kinematic``, ``pybullet`` and ``mujoco`` drivers, and a user's own
given as ``MODULE:CLASS``."""

from __future__ import annotations

import importlib

from ...errors import UprightError
from .base import Driver, DriverSetup

#: The shipped drivers: name -> "module:class" (imported when chosen: pybullet is heavy).
SHIPPED = {"kinematic": "upright_cli.runtime.drivers.kinematic:KinematicDriver",
           "pybullet": "upright_cli.runtime.drivers.simulated:PyBulletDriver",
           "mujoco": "upright_cli.runtime.drivers.simulated:MujocoDriver"}


def driver_class(name: str) -> type[Driver]:
    """The driver class ``name`` names: a shipped driver or ``MODULE:CLASS`` (a subclass of
    :class:`Driver`, importable from the current directory or the Python path)."""
    target = SHIPPED.get(name, name)
    module_name, sep, class_name = target.partition(":")
    if not sep or not module_name or not class_name:
        raise UprightError(f"option 'driver': {name!r} is neither a shipped driver ({', '.join(SHIPPED)}) nor "
                           "MODULE:CLASS")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise UprightError(f"option 'driver': cannot import module {module_name!r}: {exc}") from None
    cls = getattr(module, class_name, None)
    if not (isinstance(cls, type) and issubclass(cls, Driver)):
        raise UprightError(f"option 'driver': {target!r} is not a subclass of upright_cli.runtime.drivers.Driver")
    return cls


__all__ = ["SHIPPED", "Driver", "DriverSetup", "driver_class"]
