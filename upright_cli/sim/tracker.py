"""A scenario's events inside a run, and how close things came (docs/design.md §Obstacles and
projectiles, §Simulation).

Positions are world-frame (3,) [m], velocities [m/s], times [s] of simulated time; clearances
are surface-to-surface distances [m] (negative: penetration). ``sim`` is a set-up
:class:`~upright_cli.sim.simulation.Simulation`; this module reads its scenario, throws,
world, robot, controller and options.
"""

from __future__ import annotations

import math

import numpy as np

from ..obstacles import FORGET_BELOW


def obstacle_meta(sim) -> list[dict]:
    """The scenario's obstacles and throws as the log's metadata and scene record them (empty
    without a scenario)."""
    out = []
    if sim.scenario is None:
        return out
    for o in sim.scenario.static:
        out.append({"name": o.name, "kind": "static", "position": o.r_ow_w.tolist(), "radius": o.radius})
    for o in sim.scenario.sudden:
        out.append({"name": o.name, "kind": "sudden", "radius": o.radius, "at": o.at, "moves_to": o.moves_to.tolist(),
                    "position": None if o.position_before is None else o.position_before.tolist()})
    for th in sim.throws:
        out.append({"name": th.spec.name, "kind": "projectile", "radius": th.spec.radius, "launch_time": th.spec.launch_time,
                    "r0": th.r0_w.tolist(), "v0": th.v0_w.tolist()})
    return out


class ScenarioTracker:
    """Runs a scenario's events inside a simulation and measures how close things came.

    - Sudden obstacles jump at their time; static and sudden ones are markers (no contact).
    - Each throw becomes a real ball at its launch time. Every control step its position is
      measured with Gaussian noise; once a measurement is above ``visible_above`` the ball is
      tracked by a :class:`~upright_cli.estimation.BallEstimator`, whose estimate is handed to
      the MPC's :class:`~upright_cli.obstacles.Projectile` of the same name.
    - Clearance: the distance between the ball and the tray's collision sphere (the "objects"
      sphere, r 0.25 at 0.07 above the tray), every physics step, and the distance of every
      robot sphere to every static or sudden obstacle, every control step. "Initial" values are
      those of the robot standing still at home: the ballistic launch path against the tray
      sphere's initial position.
    """

    def __init__(self, sim):
        from ..estimation import BallEstimator
        from ..obstacles import Projectile, ballistic

        self.sim, self.world, self.robot = sim, sim.world, sim.robot
        self.scenario = sim.scenario
        self.throws = {th.spec.name: th for th in sim.throws}
        self.launched: set[str] = set()
        pc = sim.cfg.projectile
        self.estimators = {n: BallEstimator(sigma=pc.measurement_std or max(th.spec.measurement_noise, 1e-4),
                                            q=pc.process_noise, gravity_above=pc.gravity_above, nis_gate=pc.nis_gate,
                                            process_model=pc.process_model, measure_velocity=pc.measure_velocity)
                           for n, th in self.throws.items()}
        self.first_seen: dict[str, float] = {}
        self.forgotten: set[str] = set()  # balls that fell below FORGET_BELOW: never avoided again
        self.projectiles = {o.name: o for o in sim.mpc.obstacles if isinstance(o, Projectile)}
        idx = [i for i, sp in enumerate(self.robot.spheres) if sp.name == "objects"][0]
        self.tray_sphere = self.robot.spheres[idx]
        self.radii = np.array([sp.radius for sp in self.robot.spheres])
        self.min_ball = {n: math.inf for n in self.throws}
        self.hit = {n: False for n in self.throws}  # the ball touched the tray or an object
        self.hit_robot = {n: False for n in self.throws}  # ... or another part of the robot
        self.min_obstacle = {o.name: math.inf for o in (self.scenario.static + self.scenario.sudden)} if self.scenario else {}
        # the robot standing still: the tray sphere's centre at home, the ballistic path against it
        r_e0, C_e0 = self.world.tray_pose()
        c0 = r_e0 + C_e0 @ np.asarray(self.tray_sphere.offset, float)
        self.initial = {}
        tau = np.arange(0.0, 4.0, 1e-4)
        for n, th in self.throws.items():
            d = np.linalg.norm(ballistic(th.r0_w, th.v0_w, tau) - c0, axis=1) - th.spec.radius - self.tray_sphere.radius
            hit = np.nonzero(d < 0)[0]
            self.initial[n] = {"penetration_m": float(max(0.0, -d.min())),
                               "collision_after_launch_s": float(tau[hit[0]]) if len(hit) else None}
        self.rng = np.random.default_rng(sim.opt.seed + 7919)  # measurement noise, apart from launch noise

    def physics_step(self, t: float, r_ew_w: np.ndarray, C_we: np.ndarray) -> None:
        """After the physics step that ends at time t, with the tray at (r_ew_w, C_we) then:
        launches, jumps, ball clearance."""
        for o in (self.scenario.sudden if self.scenario else ()):
            if abs(t - o.at) < 0.5 * self.sim.opt.physics_dt:
                self.world.move_marker(o.name, o.position(t))
        for n, th in self.throws.items():
            if n not in self.launched and t >= th.spec.launch_time - 1e-12:
                self.world.launch_ball(n, th.spec.radius, th.spec.mass, th.r0_w, th.v0_w)
                self.launched.add(n)
            if n in self.launched:
                centre = r_ew_w + C_we @ np.asarray(self.tray_sphere.offset, float)
                d = np.linalg.norm(self.world.ball_position(n) - centre) - th.spec.radius \
                    - self.tray_sphere.radius
                self.min_ball[n] = min(self.min_ball[n], float(d))
                tray, robot = self.world.ball_touches(n)
                self.hit[n] |= tray
                self.hit_robot[n] |= robot

    def control_step(self, t: float, q: np.ndarray, log) -> None:
        """Before the MPC update at time t: measure and estimate balls; clearance to markers; log."""
        from ..log import frame_transform

        for n, th in self.throws.items():
            if n not in self.launched:
                continue
            r_true = self.world.ball_position(n)
            z = r_true + th.spec.measurement_noise * self.rng.standard_normal(3)
            est = self.estimators[n]
            if est.initialised or z[2] > th.spec.visible_above:
                if not est.initialised:
                    self.first_seen[n] = t
                est.update(t, z)
                if est.r[2] < FORGET_BELOW and est.v[2] < 0:  # the authors' switch-off, for good
                    self.forgotten.add(n)
                self.projectiles[n].estimate = None if n in self.forgotten else (t, est.r, est.v)
            log.write("/obstacles/pose", t, frame_transform(t, "world", n, r_true, [0, 0, 0, 1]))
            log.write("/ball/estimate", t, {"t": t, "name": n, "tracking": est.initialised, "measured": z,
                                            "r": est.r if est.initialised else None, "v": est.v if est.initialised else None})
        if self.min_obstacle:
            r_s, _ = self.robot.sphere_positions(q[None], jacobians=False)
            for o in self.scenario.static + self.scenario.sudden:
                p = o.position(t)
                if p is None:
                    continue
                d = np.linalg.norm(r_s[0] - p, axis=1) - self.radii - o.radius
                self.min_obstacle[o.name] = min(self.min_obstacle[o.name], float(d.min()))
                log.write("/obstacles/pose", t, frame_transform(t, "world", o.name, p, [0, 0, 0, 1]))

    def summary(self) -> dict:
        out = {"projectiles": {}, "obstacle_clearance_m": {n: (None if math.isinf(d) else d)
                                                           for n, d in self.min_obstacle.items()}}
        for n, th in self.throws.items():
            init = self.initial[n]
            seen = self.first_seen.get(n)
            hit_t = init["collision_after_launch_s"]
            out["projectiles"][n] = {
                "collision_after_launch_s": hit_t,
                "first_seen_s": seen,
                "reaction_time_s": None if (hit_t is None or seen is None) else th.spec.launch_time + hit_t - seen,
                "penetration_initial_m": init["penetration_m"],
                "penetration_actual_m": max(0.0, -self.min_ball[n]) if not math.isinf(self.min_ball[n]) else 0.0,
                "clearance_min_m": None if math.isinf(self.min_ball[n]) else self.min_ball[n],
                "hit_tray_or_objects": self.hit[n],
                "hit_rest_of_robot": self.hit_robot[n],
            }
        return out
