"""The stand-in robot: the world of ``upright sim`` (PyBullet, or MuJoCo with the ``mujoco``
driver) stepped on the wall clock (docs/design.md §Runtime, §Simulation, §Two physics engines).

The same world, friction, drawn bodies and servo references as the synchronous simulator
(:mod:`upright_cli.sim`): the robot, the arrangement's objects as free rigid bodies, the
``--mu-scale``/``--mass-error``/``--com-error``/``--pose-error``/``--mu-noise`` disturbances and
the ``--tracking-lag`` and ``--vibration`` of the servos. The held velocity command's integral
is the servos' position reference, as in the simulator. It records the truth: the tray's pose,
the objects' poses and errors, and when one dropped.
"""

from __future__ import annotations

import numpy as np

from ...disturbances import draw_body_errors, measured_vibration
from ...sim.bodies import placement_overlaps
from ...sim.metrics import ObjectMetrics
from ...sim.servo import ServoReferences
from ...sim.world import log_truth, make_world, simulated_friction
from .base import Driver, DriverSetup


class SimulatedDriver(Driver):
    """A simulated robot in the engine :attr:`physics` names."""

    simulated = True
    physics = "pybullet"

    def __init__(self, setup: DriverSetup):
        from ...arrangement import load_arrangement, resolve_arrangement

        super().__init__(setup)
        opt, robot = setup.options, setup.robot
        self.arr = load_arrangement(resolve_arrangement(opt.arrangement))
        rng = np.random.default_rng(opt.seed)
        self.mu, self.warnings = simulated_friction(self.arr, opt.mu_scale, opt.mu_noise, rng)
        self.body_errors = draw_body_errors(opt.disturbances(), [b.name for b in self.arr.bodies],
                                            {b.name: b.parent for b in self.arr.bodies}, opt.seed)
        self.warnings += placement_overlaps(self.arr, self.body_errors)
        self.world = make_world(self.physics, self.arr, robot.urdf_path, setup.q0, robot.joint_names, opt.gui,
                                setup.tick, self.mu, self.body_errors)
        self.servo = ServoReferences(opt.tracking_lag, opt.vibration, opt.seed, setup.tick, setup.q0, robot.planar)
        self.v_cmd = np.zeros(robot.nq)
        self.q_cmd = np.array(setup.q0, dtype=float)  # the held commands' integral: the servos' position reference
        self.step = 0
        self.metrics = ObjectMetrics([b.name for b in self.arr.bodies])
        self.v_tray: list[np.ndarray] = []
        self.t0 = 0.0
        self.r_ew_w, self.C_we = self.world.tray_pose()

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        return self.world.joint_state()

    def command(self, v: np.ndarray) -> None:
        self.v_cmd = np.array(v, dtype=float)

    def start(self, log, t: float) -> None:
        self.t0 = t
        self.r_ew_w, self.C_we = self.world.tray_pose()
        self.metrics.start(self.r_ew_w, self.C_we, self.world.com_positions())

    def advance(self) -> None:
        h, world = self.setup.tick, self.world
        t = self.t0 + self.step * h
        v_ref, q_ref = self.servo.references(self.step, t, self.v_cmd, self.q_cmd, lambda: world.joint_state()[0])
        world.command(v_ref, q_ref)
        world.step()
        self.q_cmd = self.q_cmd + h * self.v_cmd
        self.step += 1
        self.r_ew_w, self.C_we, v_tray = world.tray_state()
        self.v_tray.append(v_tray)
        self.servo.observe(v_tray)
        self.metrics.measure(t + h, self.r_ew_w, self.C_we, world.com_positions())

    def record(self, log, t: float) -> None:
        log_truth(log, t, self.world, self.r_ew_w, self.C_we, self.metrics.err, self.metrics.dropped)

    def tray_position(self) -> np.ndarray:
        """r_ew_w (3,) [m] of the tray now."""
        return self.r_ew_w.copy()

    def summary(self) -> dict:
        steps = min(len(self.v_tray), len(self.servo.base_speed))
        m = self.metrics
        return {"max_error_m": {n: float(e) for n, e in m.max_err.items()}, "dropped": sorted(m.dropped),
                "dropped_at": m.dropped, "tray_position_m": self.r_ew_w.tolist(), "friction_sim": self.mu,
                "disturbances": self.setup.options.disturbances().as_dict() | {
                    "drawn": self.body_errors.as_dict(),
                    "measured": measured_vibration(self.v_tray[:steps], self.servo.base_speed[:steps], self.setup.tick)}}

    def close(self) -> None:
        self.world.close()


class PyBulletDriver(SimulatedDriver):
    """The robot in PyBullet (``--driver pybullet``)."""

    physics = "pybullet"


class MujocoDriver(SimulatedDriver):
    """The robot in MuJoCo (``--driver mujoco``, the optional extra ``upright-cli[mujoco]``)."""

    physics = "mujoco"
