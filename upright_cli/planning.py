"""Offline planning from the home configuration (``upright plan``): the library behind the CLI."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .arrangement import load_arrangement, resolve_arrangement
from .mpc import MPC, load_config
from .mpc.model import split_state
from .robot import goal_from_offset, home_state, shared_robot


def plan_from_home(arrangement="bottle", mode=None, goal=(2.0, 0.0, -0.25), solver=None, config_path=None,
                   scenario=None, iterations=50, robot=None, task=None):
    """Run SQP to convergence from home; returns (summary dict, plan, mpc). robot: a robot
    file or shipped robot's name (None: the default); task: a task file whose reference at
    t = 0 is planned for instead of the goal (distances then to the reference's last node)."""
    robot = shared_robot(robot)
    arr = load_arrangement(resolve_arrangement(arrangement))
    cfg = load_config(config_path, mode=mode, solver=solver)
    obstacles = ()
    q_home = robot.home.copy()
    if scenario:
        from .scenario import load_scenario

        sc = load_scenario(scenario)
        obstacles = sc.controller_obstacles(cfg.projectile.constraint)
        q_home = sc.start(robot)
    r_d = goal_from_offset(robot, goal, q_home)
    run = None
    if task is not None:
        from .tasks import start_task

        run, cfg = start_task(task, robot, cfg, q_home)
    mpc = MPC(robot, arr, cfg, r_d, obstacles)
    if run is not None:
        mpc.set_reference(*run.reference(0.0))
        r_d = mpc.r_dw_w.copy()
    x0 = home_state(robot, q_home)
    plan, results = mpc.plan(x0, max_iterations=iterations)
    if plan is None:
        from .errors import UprightError

        raise UprightError(f"the first SQP iteration failed ({results[-1].status}); nothing was planned")
    ev = mpc.evaluate(plan, x0)
    ee = robot.ee_kinematics(*split_state(plan.X), derivatives=False)
    dist = np.linalg.norm(ee.r_ew_w - r_d, axis=1)
    tilt = np.degrees(np.arccos(np.clip(ee.C_we[:, 2, 2], -1, 1)))
    summary = {
        "robot": robot.name, "arrangement": arr.name, "constraints": cfg.mode, "solver": mpc.solver_name, "goal": list(goal),
        "task": run.task.source if run is not None else None,
        "converged": bool(mpc.converged(results)),
        "iterations": len(results), "costs": [r.cost for r in results],
        "initial_distance_m": float(dist[0]), "final_distance_m": float(dist[-1]),
        "peak_speed_mps": float(np.linalg.norm(ee.v_e, axis=1).max()),
        "peak_accel_mps2": float(np.linalg.norm(ee.a_e, axis=1).max()),
        "max_tilt_deg": float(tilt.max()),
        "balance_eq_max": ev.balance_eq_max,
        "friction_min": ev.friction_min if math.isfinite(ev.friction_min) else None,
        "violation": ev.violation,
        "slack_max": float(plan.S.max(initial=0.0)),
    }
    return summary, plan, mpc


#: Spacing of an exported plan's samples [s]: the plan's q is cubic per node interval, so the
#: joint path's cubic Hermite interpolation between these samples, with their exact v, is exact.
EXPORT_DT = 0.01


def export_plan(mpc: MPC, plan, path) -> Path:
    """Write ``plan``'s joint path to the CSV ``path`` (:func:`upright_cli.tasks.files.joint_path_csv`):
    q and v every :data:`EXPORT_DT` over the horizon, times from the plan's start; an existing
    file is replaced only if it is such a CSV (it starts with ``t,q:``)."""
    from .files import starts_with, write_atomic
    from .tasks.files import joint_path_csv

    n = int(round(len(plan.U) * plan.dt / EXPORT_DT))
    t = np.arange(n + 1) * EXPORT_DT
    X = np.array([plan.state(plan.t0 + tk) for tk in t])
    q, v, _ = split_state(X)
    return write_atomic(path, joint_path_csv(t, q, v, mpc.robot.joint_names), ours=starts_with(b"t,q:"))


def plot_plan(mpc: MPC, plan, path) -> dict:
    """EE position [m], tray tilt [deg] and contact normal forces [N] at the plan's nodes, as
    a PNG at ``path``.

    Forces: the plan's own force variables when it carries them ("planned"); otherwise
    (wrench-cone formulation, or a mode without forces) the forces that come closest to
    balancing each node's planned motion with the objects' real friction (mu - mu_margin,
    the ``full`` model): the least-squares QP min ||F xi - GI||^2 over xi in the friction
    pyramids ("recovered"). A node where that residual exceeds 1e-4 of the objects' weight
    cannot be balanced by any contact forces with the real friction (the objects would slip
    or tip): it is shaded (recovered forces there are the closest there are). One colour per
    contact pair, a line per contact point.

    Returns what was drawn: ``t`` (nodes, [s]), ``normal_N`` (nodes x points [N]), ``source``
    ("planned" or "recovered"), ``residual`` (per node, [N and N m mixed, as the rows]),
    ``unbalanced_s`` (times of the shaded nodes) and ``legend`` (the force panel's labels).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from .mpc.forces import plan_forces

    forces = plan_forces(mpc, plan)
    ee, source, residual, unbalanced = forces.ee, forces.source, forces.residual, forces.unbalanced
    t = plan.t0 + np.arange(len(plan.X)) * plan.dt
    normal = forces.normal_N

    fig, axes = plt.subplots(3, 1, figsize=(7.5, 8.5), sharex=True, layout="constrained")
    for i, lbl in enumerate("xyz"):
        axes[0].plot(t, ee.r_ew_w[:, i], ".-", ms=3, color=f"C{i}", label=f"EE {lbl}")
        axes[0].axhline(mpc.r_dw_w[i], ls="--", lw=0.8, color=f"C{i}")
    handles, _ = axes[0].get_legend_handles_labels()
    handles.append(Line2D([], [], ls="--", lw=0.8, color="k", label="goal"))
    axes[0].legend(handles=handles, loc="best", fontsize=8)
    axes[0].set_ylabel("EE position, world [m]")
    axes[1].plot(t, np.degrees(np.arccos(np.clip(ee.C_we[:, 2, 2], -1, 1))), ".-", ms=3)
    axes[1].set_ylabel("tray tilt [deg]")
    legend = []
    ax = axes[2]
    for ci, c in enumerate(forces.contacts):
        pts = np.flatnonzero(forces.layout.contact == ci)
        for p in pts:
            ax.plot(t, normal[:, p], ".-", ms=2, lw=0.8, color=f"C{ci % 10}")
        legend.append(Line2D([], [], color=f"C{ci % 10}", label=f"{c.first}–{c.second} ({len(pts)} points)"))
    dt = plan.dt
    for k in np.flatnonzero(unbalanced):
        ax.axvspan(t[k] - dt / 2, t[k] + dt / 2, color="0.85", zorder=0)
    if unbalanced.any():
        legend.append(Patch(color="0.85", label="no forces balance the node (the objects would slip or tip)"))
    ax.legend(handles=[h for h in legend], fontsize=7, loc="best")
    ax.set_ylabel("contact normal force [N]")
    ax.set_title("planned forces (the plan's variables)" if source == "planned" else
                 "forces recovered from the planned motion, real friction (mu - margin)", fontsize=9)
    ax.set_xlabel("time [s]")
    fig.suptitle(f"{mpc.arr.name} / {mpc.bc.mode}: plan from home, nodes every {dt:g} s")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return {"t": t, "normal_N": normal, "source": source, "residual": residual,
            "unbalanced_s": [float(x) for x in t[unbalanced]], "legend": [h.get_label() for h in legend]}
