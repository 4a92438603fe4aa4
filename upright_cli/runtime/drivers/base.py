"""What the robot server needs of a robot: the driver protocol (docs/design.md §Runtime; the
README's "On your own robot").

The server (:mod:`upright_cli.runtime.server`) owns everything every robot needs — the
interface, the watchdog, limit clipping, logging — and calls its driver from one thread, once
per server tick (1 ms by default):

1. :meth:`Driver.command` with the joint velocities to hold from now on (nq,) [rad/s or m/s],
   already clipped to the robot's limits (the watchdog's braking included);
2. :meth:`Driver.advance`: one tick of wall time has passed (a simulator steps its physics;
   a hardware driver may do nothing, or wait for the robot's next cycle);
3. every state period (2 ms by default) :meth:`Driver.read`: the joints' q, v (nq,) now.

A driver for real hardware writes those three (and :meth:`Driver.close`); the rest is optional.
The server constructs it as ``Driver(setup)`` with a :class:`DriverSetup`, so a user's driver
class, given as ``--driver MODULE:CLASS``, is built exactly like the shipped ones.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np


#: How far a simulated robot's server lowers its priority (``nice``; any process may lower its own).
SIMULATED_NICENESS = 5


@dataclass(frozen=True)
class DriverSetup:
    """What a driver is built from.

    robot: the :class:`~upright_cli.robot.RobotModel` the server serves (nq, joint names,
        limits, home q); options: the run's :class:`~upright_cli.sim.options.SimOptions` (the
        arrangement on the tray and the simulator-only disturbances, for simulated robots);
    tick: the server's period [s]; q0: where the robot starts (nq,) (a simulator puts it there;
        hardware is wherever it is).
    """

    robot: object
    options: object
    tick: float
    q0: np.ndarray


class Driver(ABC):
    """One robot, as the server sees it.

    ``simulated``: a simulator rather than hardware. A simulated robot may fall behind the wall
    clock without harm — the controller follows the robot's clock, and the server holds each
    command from the robot time it was sent for — so its server gives up CPU to the controller
    (it lowers its own scheduling priority, :data:`SIMULATED_NICENESS`) instead of competing
    with the MPC for the machine's cores. Hardware keeps its priority."""

    simulated: bool = False

    def __init__(self, setup: DriverSetup):
        self.setup = setup

    @abstractmethod
    def read(self) -> tuple[np.ndarray, np.ndarray]:
        """The joints' measured positions q and velocities v now, each (nq,)."""

    @abstractmethod
    def command(self, v: np.ndarray) -> None:
        """Hold the joint velocities v (nq,) from now until the next command."""

    def advance(self) -> None:
        """One server tick (``setup.tick`` [s]) of wall time has passed."""

    def start(self, log, t: float) -> None:
        """The run begins at robot time t [s] (a controller has taken over); ``log``: the
        server's :class:`~upright_cli.log.RunLogWriter`, for what the driver records once."""

    def record(self, log, t: float) -> None:
        """Log what the driver knows beyond q, v at robot time t [s] (every 10 ms)."""

    def summary(self) -> dict:
        """What the driver measured over the run, for the server's summary (JSON values)."""
        return {}

    def close(self) -> None:
        """Release the robot."""
