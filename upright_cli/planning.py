"""Offline planning from the home configuration (``upright plan``): the library behind the CLI."""

from __future__ import annotations

import math

import numpy as np

from .arrangement import load_arrangement, resolve_arrangement
from .mpc import MPC, load_config
from .mpc.model import NQ


def goal_from_offset(robot, offset, q_home=None) -> np.ndarray:
    """r_dw_w: the initial EE position (at ``q_home``, default the robot's home) plus ``offset``
    (3,) [m], world frame."""
    r_ew_w, _ = robot.ee_pose(robot.home if q_home is None else q_home)
    return r_ew_w + np.asarray(offset, float)


def home_state(robot, q_home=None) -> np.ndarray:
    """x = [q_home, 0, 0], shape (27,) (``q_home`` default: the robot's home)."""
    return np.r_[robot.home if q_home is None else q_home, np.zeros(2 * NQ)]


_ROBOT = None


def shared_robot():
    """One robot model per process (building it parses and writes the URDF)."""
    global _ROBOT
    if _ROBOT is None:
        from .robot import RobotModel

        _ROBOT = RobotModel()
    return _ROBOT


def plan_from_home(arrangement="bottle", mode=None, goal=(2.0, 0.0, -0.25), solver=None, config_path=None,
                   scenario=None, iterations=50):
    """Run SQP to convergence from home; returns (summary dict, plan, mpc)."""
    robot = shared_robot()
    arr = load_arrangement(resolve_arrangement(arrangement))
    cfg = load_config(config_path, mode=mode, solver=solver)
    obstacles = ()
    q_home = robot.home.copy()
    if scenario:
        from .scenario import load_scenario

        sc = load_scenario(scenario)
        obstacles = sc.controller_obstacles(cfg.projectile.constraint)
        q_home = sc.start(q_home)
    r_d = goal_from_offset(robot, goal, q_home)
    mpc = MPC(robot, arr, cfg, r_d, obstacles)
    x0 = home_state(robot, q_home)
    plan, results = mpc.plan(x0, max_iterations=iterations)
    if plan is None:
        from .errors import UprightError

        raise UprightError(f"the first SQP iteration failed ({results[-1].status}); nothing was planned")
    ev = mpc.evaluate(plan, x0)
    ee = robot.ee_kinematics(plan.X[:, :NQ], plan.X[:, NQ : 2 * NQ], plan.X[:, 2 * NQ :], derivatives=False)
    dist = np.linalg.norm(ee.r_ew_w - r_d, axis=1)
    tilt = np.degrees(np.arccos(np.clip(ee.C_we[:, 2, 2], -1, 1)))
    summary = {
        "arrangement": arr.name, "constraints": cfg.mode, "solver": mpc.solver_name, "goal": list(goal),
        "converged": bool(mpc.converged(results)),
        "iterations": len(results), "costs": [r.cost for r in results],
        "initial_distance_m": float(dist[0]), "final_distance_m": float(dist[-1]),
        "peak_speed_mps": float(np.linalg.norm(ee.v_e, axis=1).max()),
        "peak_accel_mps2": float(np.linalg.norm(ee.a_e, axis=1).max()),
        "max_tilt_deg": float(tilt.max()),
        "balance_eq_max": ev["balance_eq_max"],
        "friction_min": ev["friction_min"] if math.isfinite(ev["friction_min"]) else None,
        "violation": ev["violation"],
        "slack_max": float(plan.S.max(initial=0.0)),
    }
    return summary, plan, mpc


def _recovered_forces(mpc: MPC, ee) -> np.ndarray:
    """Least-norm admissible forces for each planned node (NaN where none exist): what the
    wrench-cone formulation implies but does not carry as variables."""
    from .balancing import KinematicState

    out = np.full((len(ee.C_we), mpc.bc.n_xi), np.nan)
    for k in range(len(ee.C_we)):
        kin = KinematicState(*(a[k : k + 1] for a in (ee.C_we, ee.omega_e, ee.alpha_e, ee.a_e)))
        xi = mpc.bc.static_forces(kin)
        if xi is not None:
            out[k] = xi[0]
    return out


def plot_plan(mpc: MPC, plan, path) -> None:
    """EE position, tray tilt and contact forces over the horizon, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    robot = mpc.robot
    ee = robot.ee_kinematics(plan.X[:, :NQ], plan.X[:, NQ : 2 * NQ], plan.X[:, 2 * NQ :], derivatives=False)
    t = plan.t0 + np.arange(len(plan.X)) * plan.dt
    fig, axes = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    for i, lbl in enumerate("xyz"):
        axes[0].plot(t, ee.r_ew_w[:, i], label=f"EE {lbl}")
        axes[0].axhline(mpc.r_dw_w[i], ls="--", lw=0.8, color=f"C{i}")
    axes[0].set_ylabel("position [m]")
    axes[0].legend(loc="best", fontsize=8)
    axes[1].plot(t, np.degrees(np.arccos(np.clip(ee.C_we[:, 2, 2], -1, 1))))
    axes[1].set_ylabel("tray tilt [deg]")
    if mpc.bc.mode in ("full", "robust"):
        XI = plan.XI if mpc.nf else _recovered_forces(mpc, ee)
        f = mpc.bc.layout.forces_e(XI)
        normal = np.einsum("npi,pi->np", f, mpc.bc.layout.basis[:, :, 0])
        for p in range(normal.shape[1]):
            axes[2].plot(t, normal[:, p], lw=0.8)
        axes[2].set_ylabel("normal force [N]" + ("" if mpc.nf else " (recovered)"))
    else:
        axes[2].text(0.5, 0.5, f"no force variables in '{mpc.bc.mode}' mode", ha="center", transform=axes[2].transAxes)
    axes[2].set_xlabel("time [s]")
    fig.suptitle(f"{mpc.arr.name} / {mpc.bc.mode}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
