"""Offline planning from the home configuration (``upright plan``): the library behind the CLI."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .arrangement import load_arrangement, resolve_arrangement
from .mpc import MPC, load_config
from .mpc.model import split_state
from .robot import goal_from_offset, home_state, shared_robot
from .vocabulary import goal_label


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


@dataclass(frozen=True)
class PlanDrawing:
    """What a plan plot shows (:func:`plan_drawing`, :func:`draw_plan`), N nodes, P contact points.

    arrangement, mode, solver: the plan's; goal: its goal offset, ``x,y,z`` [m] ("" for a task)
    t: node times, shape (N,) [s]
    r_ew_w: EE position at the nodes, world frame, shape (N, 3) [m]; r_dw_w: the goal, shape (3,) [m]
    tilt_deg: the tray's tilt from level, shape (N,) [deg]
    normal_N: each point's normal force, shape (N, P) [N]
    point_contact: the contact each point belongs to, indexes ``contacts``, shape (P,)
    contacts: the contacts' names, ``first–second``
    source: ``planned`` (the plan's force variables) or ``recovered`` (fitted to its motion)
    residual: the force fit's residual per node, shape (N,) [N and N m mixed, as the rows]
    unbalanced: nodes no contact forces with the real friction balance, shape (N,) (bool)
    """

    arrangement: str
    mode: str
    solver: str
    goal: str
    t: np.ndarray
    r_ew_w: np.ndarray
    r_dw_w: np.ndarray
    tilt_deg: np.ndarray
    normal_N: np.ndarray
    point_contact: np.ndarray
    contacts: tuple[str, ...]
    source: str
    residual: np.ndarray
    unbalanced: np.ndarray

    @property
    def dt(self) -> float:
        """The nodes' spacing [s] (a plan has at least two nodes)."""
        return float(self.t[1] - self.t[0])

    @property
    def unbalanced_s(self) -> list[float]:
        """Times of the nodes no forces balance [s]."""
        return [float(x) for x in self.t[self.unbalanced]]

    @property
    def title(self) -> str:
        """Arrangement, mode and goal (numbered among the paper's), solver and node spacing."""
        goal = goal_label(self.goal, numbered=True) if self.goal else "a task's reference"
        return f"{self.arrangement}, {self.mode}, {goal}: plan from home (solver {self.solver}, nodes every {self.dt:g} s)"

    def to_frame(self):
        """One row per node: the plan's values, the node's (``t_s``, ``ee_x_m``…, ``tilt_deg``,
        ``residual``, ``unbalanced``), each point's normal force ``normal_N_<point>`` and the
        points' contacts (``point_contacts``, ``;``-separated): the table :meth:`from_frame`
        reads back. Tables of several plans concatenate (a plan with fewer points has NaN)."""
        import pandas as pd

        n = len(self.t)
        return pd.DataFrame({
            "arrangement": self.arrangement, "mode": self.mode, "solver": self.solver, "goal": self.goal,
            "source": self.source, "node": np.arange(n), "t_s": self.t,
            **{f"ee_{a}_m": self.r_ew_w[:, i] for i, a in enumerate("xyz")},
            **{f"goal_{a}_m": self.r_dw_w[i] for i, a in enumerate("xyz")},
            "tilt_deg": self.tilt_deg, "residual": self.residual, "unbalanced": self.unbalanced,
            "point_contacts": ";".join(self.contacts[c] for c in self.point_contact),
            **{f"normal_N_{p}": self.normal_N[:, p] for p in range(self.normal_N.shape[1])}})

    @classmethod
    def from_frame(cls, df) -> "PlanDrawing":
        """The drawing :meth:`to_frame` wrote (one plan's rows, in any order)."""
        df = df.sort_values("node")
        first = df.iloc[0]
        names = str(first["point_contacts"]).split(";")
        contacts = tuple(dict.fromkeys(names))
        return cls(str(first["arrangement"]), str(first["mode"]), str(first["solver"]), str(first["goal"]),
                   df["t_s"].to_numpy(float), df[[f"ee_{a}_m" for a in "xyz"]].to_numpy(float),
                   first[[f"goal_{a}_m" for a in "xyz"]].to_numpy(float), df["tilt_deg"].to_numpy(float),
                   df[[f"normal_N_{p}" for p in range(len(names))]].to_numpy(float),
                   np.array([contacts.index(c) for c in names]), contacts, str(first["source"]),
                   df["residual"].to_numpy(float), df["unbalanced"].to_numpy(bool))


def plan_drawing(mpc: MPC, plan, goal=None) -> PlanDrawing:
    """The plot of ``plan`` (``goal``: its goal offset (x, y, z) [m], for the title; None for a
    task's).

    Forces: the plan's own force variables when it carries them ("planned"); otherwise
    (wrench-cone formulation, or a mode without forces) the forces that come closest to
    balancing each node's planned motion with the objects' real friction (mu - mu_margin,
    the ``full`` model): the least-squares QP min ||F xi - GI||^2 over xi in the friction
    pyramids ("recovered"). A node where that residual exceeds 1e-4 of the objects' weight
    cannot be balanced by any contact forces with the real friction (the objects would slip
    or tip)."""
    from .mpc.forces import plan_forces
    from .sim.options import OPTIONS

    forces = plan_forces(mpc, plan)
    ee = forces.ee
    return PlanDrawing(
        mpc.arr.name, mpc.bc.mode, mpc.solver_name, "" if goal is None else OPTIONS["goal"].text(goal),
        plan.t0 + np.arange(len(plan.X)) * plan.dt, np.asarray(ee.r_ew_w), np.asarray(mpc.r_dw_w, float).copy(),
        np.degrees(np.arccos(np.clip(ee.C_we[:, 2, 2], -1, 1))), forces.normal_N, np.asarray(forces.layout.contact),
        tuple(f"{c.first}–{c.second}" for c in forces.contacts), forces.source, np.asarray(forces.residual),
        np.asarray(forces.unbalanced, bool))


def draw_plan(d: PlanDrawing, path) -> list[str]:
    """EE position [m], tray tilt [deg] and contact normal forces [N] at the plan's nodes, as a
    PNG at ``path``: one colour per contact, a line per contact point, the nodes no forces
    balance shaded. Returns the force panel's legend labels."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    t = d.t
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 8.5), sharex=True, layout="constrained")
    for i, lbl in enumerate("xyz"):
        axes[0].plot(t, d.r_ew_w[:, i], ".-", ms=3, color=f"C{i}", label=f"EE {lbl}")
        axes[0].axhline(d.r_dw_w[i], ls="--", lw=0.8, color=f"C{i}")
    handles, _ = axes[0].get_legend_handles_labels()
    handles.append(Line2D([], [], ls="--", lw=0.8, color="k", label="goal"))
    axes[0].legend(handles=handles, loc="best", fontsize=8)
    axes[0].set_ylabel("EE position, world [m]")
    axes[1].plot(t, d.tilt_deg, ".-", ms=3)
    axes[1].set_ylabel("tray tilt [deg]")
    legend = []
    ax = axes[2]
    for ci, c in enumerate(d.contacts):
        pts = np.flatnonzero(d.point_contact == ci)
        for p in pts:
            ax.plot(t, d.normal_N[:, p], ".-", ms=2, lw=0.8, color=f"C{ci % 10}")
        legend.append(Line2D([], [], color=f"C{ci % 10}", label=f"{c} ({len(pts)} points)"))
    dt = d.dt
    for k in np.flatnonzero(d.unbalanced):
        ax.axvspan(t[k] - dt / 2, t[k] + dt / 2, color="0.85", zorder=0)
    if d.unbalanced.any():
        legend.append(Patch(color="0.85", label="no forces balance the node (the objects would slip or tip)"))
    ax.legend(handles=legend, fontsize=7, loc="best")
    ax.set_ylabel("contact normal force [N]")
    ax.set_title("planned forces (the plan's variables)" if d.source == "planned" else
                 "forces recovered from the planned motion, real friction (mu - margin)", fontsize=9)
    ax.set_xlabel("time [s]")
    fig.suptitle(d.title, fontsize=11)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [h.get_label() for h in legend]
