"""Tasks (upright_cli.tasks): the timing law and shapes of tray paths against their analytic
values, joint-path interpolation against a known cubic, waypoint progress, the CSV layout, bad
joint-path files, and closed-loop runs of each kind (a plan exported and replayed among them)."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from upright_cli.cli import main
from upright_cli.log import read_run
from upright_cli.robot import goal_from_offset, shared_robot
from upright_cli.sim import SimOptions, run_simulation
from upright_cli.sim.summary import SimSummary
from upright_cli.tasks import TaskError, TaskRun, load_task
from upright_cli.tasks.files import Circle, Line, Polyline, joint_path_csv, parse_csv
from upright_cli.tasks.paths import JointTrajectory, nominal_duration, offsets, progress

ROOT = Path(__file__).resolve().parent.parent
TASKS = ROOT / "tasks"


@pytest.fixture(scope="module")
def robot():
    return shared_robot(None)


def _write(tmp_path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


# ---- paths ----------------------------------------------------------------------------------

@pytest.mark.parametrize("T_n, ramp", [(8.0, 1.0), (8.0, 0.0), (0.5, 1.0)])
def test_timing_law_starts_and_ends_at_rest_and_cruises_at_the_nominal_rate(T_n, ramp):
    tau = min(ramp, T_n)
    t = np.linspace(-1, T_n + tau + 1, 20001)
    p = progress(t, T_n, ramp)
    assert p[0] == 0 and p[-1] == 1 and np.all(np.diff(p) >= -1e-15)
    rate = np.gradient(p, t) * T_n  # σ(t): 1 when cruising
    if tau > 0:
        assert abs(rate[np.searchsorted(t, 0.0)]) < 1e-3  # from rest
        assert abs(rate[np.searchsorted(t, T_n + tau) - 1]) < 1e-3  # to rest
        assert np.abs(np.diff(rate)).max() < 1e-2  # no step in speed anywhere
    if T_n > 2 * tau:
        mid = (t > tau + 0.1) & (t < T_n - 0.1)
        np.testing.assert_allclose(rate[mid], 1.0, atol=1e-6)
    assert progress(np.array([tau]), T_n, ramp)[0] == pytest.approx(tau / 2 / T_n)  # ∫ smoothstep = 1/2


@pytest.mark.parametrize("heading, direction", [(90.0, "ccw"), (-30.0, "cw")])
def test_circle_passes_through_the_start_at_its_radius_and_speed(heading, direction):
    c = Circle(shape="circle", radius=0.75, period=8.0, heading_deg=heading, direction=direction)
    h = math.radians(heading)
    centre = 0.75 * np.array([math.cos(h), math.sin(h), 0.0])
    p = np.linspace(0, 1, 1001)
    r = offsets(c, p)
    np.testing.assert_allclose(r[0], 0.0, atol=1e-15)
    np.testing.assert_allclose(r[-1], 0.0, atol=1e-12)  # one lap, back at the start
    np.testing.assert_allclose(np.linalg.norm(r - centre, axis=1), 0.75, rtol=1e-12)
    assert np.all(r[:, 2] == 0)
    # arc length per fraction: the circumference; ccw turns left of the heading from the start
    assert np.linalg.norm(np.diff(r, axis=0), axis=1).sum() == pytest.approx(2 * math.pi * 0.75, rel=1e-5)
    cross = np.cross(-centre, r[10] - centre)[2]
    assert (cross > 0) == (direction == "ccw")


def test_line_and_polyline_go_where_they_say():
    line = Line(shape="line", to=[1.0, -0.5, 0.2], period=6.0, laps=2)
    np.testing.assert_allclose(offsets(line, np.array([0.25, 0.5, 0.75])), [[1.0, -0.5, 0.2], [0, 0, 0], [1.0, -0.5, 0.2]],
                               atol=1e-12)
    assert nominal_duration(line) == 12.0
    poly = Polyline(shape="polyline", points=[[1.0, 0, 0], [1.0, 2.0, 0]], speed=0.5)
    assert nominal_duration(poly) == pytest.approx(6.0)  # 3 m at 0.5 m/s
    np.testing.assert_allclose(offsets(poly, np.array([0.0, 1 / 3, 2 / 3, 1.0])),
                               [[0, 0, 0], [1, 0, 0], [1, 1, 0], [1, 2, 0]], atol=1e-12)


def test_hermite_joint_path_reproduces_a_cubic_exactly():
    """Samples of q(t) = c0 + c1 t + c2 t² + c3 t³ with their exact v at uneven times: the
    interpolation gives q, v and a of the cubic itself anywhere between them."""
    rng = np.random.default_rng(3)
    c = rng.standard_normal((4, 5))
    t = np.cumsum(rng.uniform(0.05, 0.3, 12))
    q = c[0] + np.outer(t, c[1]) + np.outer(t**2, c[2]) + np.outer(t**3, c[3])
    v = c[1] + np.outer(2 * t, c[2]) + np.outer(3 * t**2, c[3])
    tt = rng.uniform(t[0], t[-1], 200)
    qd, vd, ad = JointTrajectory(t, q, v)(tt)
    np.testing.assert_allclose(qd, c[0] + np.outer(tt, c[1]) + np.outer(tt**2, c[2]) + np.outer(tt**3, c[3]), atol=1e-11)
    np.testing.assert_allclose(vd, c[1] + np.outer(2 * tt, c[2]) + np.outer(3 * tt**2, c[3]), atol=1e-10)
    np.testing.assert_allclose(ad, 2 * c[2] + np.outer(6 * tt, c[3]), atol=1e-9)
    # past the ends: the end points at rest
    qe, ve, ae = JointTrajectory(t, q, v)(np.array([t[0] - 1, t[-1] + 1]))
    np.testing.assert_allclose(qe, q[[0, -1]]) and np.testing.assert_array_equal(ve, 0) and np.testing.assert_array_equal(ae, 0)


def test_linear_joint_path_without_velocities():
    t = np.array([0.0, 1.0, 3.0])
    q = np.array([[0.0], [1.0], [0.0]])
    qd, vd, ad = JointTrajectory(t, q, None)(np.array([0.5, 2.0]))
    np.testing.assert_allclose(qd[:, 0], [0.5, 0.5]) and np.testing.assert_allclose(vd[:, 0], [1.0, -0.5])
    assert not ad.any()


# ---- files ----------------------------------------------------------------------------------

def test_joint_path_csv_round_trips_to_the_bit():
    rng = np.random.default_rng(0)
    t, q, v = np.arange(5) * 0.01, rng.standard_normal((5, 3)), rng.standard_normal((5, 3))
    s = parse_csv(joint_path_csv(t, q, v, ["a", "b", "c"]), "x.csv")
    assert s.joints == ("a", "b", "c")
    np.testing.assert_array_equal(s.t, t) and np.testing.assert_array_equal(s.q, q) and np.testing.assert_array_equal(s.v, v)


@pytest.mark.parametrize("text, where", [
    ("q:base_x\n0\n1\n", "header: the first column must be 't'"),
    ("t,q:base_x,w:base_x\n0,0,0\n1,0,0\n", "header: unknown column 'w:base_x'"),
    ("t,q:base_x\n0,0\n", "1 rows: a joint path has 2"),
    ("t,q:base_x\n0,0\n1,nan\n", "row 3: field 'q:base_x': expected a finite number (got 'nan')"),
    ("t,q:base_x\n0,0\n1,\n", "row 3: field 'q:base_x': expected a finite number (got '')"),
    ("t,q:base_x\n0,0\n0,1\n", "row 3: field 't': times must increase (0 s after 0 s)"),
    ("t,q:base_x\n0,0\n1,0,3\n", "row 3: 3 columns where the header has 2"),
])
def test_bad_joint_path_csv_is_named_by_row_and_column(tmp_path, text, where):
    p = _write(tmp_path, "path.csv", text)
    with pytest.raises(TaskError) as e:
        load_task(p)
    assert str(e.value) == f"{p}: {where}" or str(e.value).startswith(f"{p}: {where}")


def test_joint_path_must_fit_the_robot(tmp_path, robot):
    names = robot.joint_names
    t = np.array([0.0, 1.0])
    q = np.tile(robot.home, (2, 1))
    bad = _write(tmp_path, "short.csv", joint_path_csv(t, q[:, 1:], None, names[1:]))
    with pytest.raises(TaskError, match=r"header: no column q:base_x: robot 'thing' has 9 joints"):
        TaskRun(load_task(bad), robot, robot.home, np.zeros(3), np.zeros(1))
    q[1, 5] = 7.0
    far = _write(tmp_path, "far.csv", joint_path_csv(t, q, None, names))
    with pytest.raises(TaskError, match=r"t = 1 s: field 'q:elbow_joint': 7 is outside the joint's limits"):
        TaskRun(load_task(far), robot, robot.home, np.zeros(3), np.zeros(1))
    # a column order other than the robot's is read by name
    perm = list(reversed(range(robot.nq)))
    q = np.tile(robot.home, (2, 1))
    q[1, 0] += 0.5
    swapped = _write(tmp_path, "swapped.csv", joint_path_csv(t, q[:, perm], None, [names[i] for i in perm]))
    run = TaskRun(load_task(swapped), robot, robot.home, np.zeros(3), np.zeros(1))
    np.testing.assert_allclose(run.trajectory(np.array([1.0]))[0][0], q[1])


# ---- progress -------------------------------------------------------------------------------

def test_waypoints_advance_after_their_dwell_and_measure_the_distance_from_the_segment(tmp_path, robot):
    task = load_task(_write(tmp_path, "w.yaml", "kind: waypoints\nwaypoints:\n"
                            "  - {position: [1, 0, 0], tolerance: 0.05, dwell: 0.5}\n"
                            "  - {position: [1, 1, 0], tolerance: 0.05, dwell: 0.0}\n"))
    r0 = np.array([0.0, 0.0, 1.0])
    run = TaskRun(task, robot, robot.home, r0, np.arange(3) * 0.1)
    np.testing.assert_array_equal(run.reference(0.0)[0], np.tile(r0 + [1, 0, 0], (3, 1)))
    run.observe(0.0, r0 + [0.5, 0.1, 0.0], robot.home)  # 0.1 m off the first segment
    assert run.errors_m[-1] == pytest.approx(0.1)
    for t in (1.0, 1.2):  # inside the tolerance for 0.2 s, then out: not reached
        run.observe(t, r0 + [0.98, 0, 0], robot.home)
    run.observe(1.3, r0 + [0.9, 0, 0], robot.home)
    assert run.active == 0 and not run.reached
    for t in (2.0, 2.3, 2.5):
        run.observe(t, r0 + [1.0, 0.02, 0], robot.home)
    assert run.reached == [2.5] and run.active == 1
    np.testing.assert_array_equal(run.reference(2.5)[0][0], r0 + [1, 1, 0])
    run.observe(2.6, r0 + [1.2, 0.5, 0], robot.home)  # 0.2 m beside the second segment
    assert run.errors_m[-1] == pytest.approx(0.2)
    run.observe(3.0, r0 + [1.0, 0.99, 0], robot.home)  # no dwell: reached at once, and done
    s = run.summary()
    assert (s["waypoints_reached"], s["waypoints"], s["time_to_complete_s"]) == (2, 2, 3.0)
    assert s["tracking_error_m"]["max"] == pytest.approx(0.2)


def test_summary_reads_back_with_its_task_block(tmp_path, robot):
    task = load_task(TASKS / "circle_8.yaml")
    run = TaskRun(task, robot, robot.home, goal_from_offset(robot, (0, 0, 0)), np.arange(21) * 0.1)
    run.observe(0.0, run.r0, robot.home)
    s = SimSummary(log="x.mcap", max_error_m={"bottle": 0.0}, dropped=[], goal_distance_m=0.0,
                   compute_ms={"mean": 1.0, "p95": 1.0, "max": 1.0, "min": 1.0}, sim_s=1.0, wall_s=1.0, task=run.summary())
    back = SimSummary.from_dict(json.loads(json.dumps(s.as_dict())))
    assert back.task["kind"] == "ee_path" and back.task["path_speed_mps"] == pytest.approx(2 * math.pi * 0.75 / 8)
    assert back.task["tracking_error_m"] == pytest.approx({"mean": 0.0, "p95": 0.0, "max": 0.0}, abs=1e-15)
    bad = s.as_dict()
    bad["task"]["tracking_error_m"]["p95"] = -1
    with pytest.raises(Exception, match="summary field 'task.tracking_error_m.p95'"):
        SimSummary.from_dict(bad)


# ---- closed loop ------------------------------------------------------------------------------

def test_waypoints_in_closed_loop(tmp_path):
    task = _write(tmp_path, "two.yaml", "kind: waypoints\nwaypoints:\n  - {position: [0.5, 0, 0], dwell: 0.3}\n"
                  "  - {position: [0.5, 0.5, 0], dwell: 0.3}\n")
    s = run_simulation(SimOptions(task=str(task), duration=7.0, out=str(tmp_path)))
    assert not s.dropped and s.task["waypoints_reached"] == 2 and s.task["time_to_complete_s"] < 7.0
    assert s.goal_distance_m < 0.03  # the last waypoint is the goal
    run = read_run(s.log, topics=("/task/reference", "/ee/pose"))
    ref = run.frame("/task/reference")
    r_d = np.array(ref["r_d"].iloc[0])
    assert r_d.shape == (21, 3)  # per node
    pose = run.frame("/ee/pose")
    start = pose[["r_x", "r_y", "r_z"]].to_numpy()[0]
    np.testing.assert_allclose(r_d[0] - start, [0.5, 0, 0], atol=1e-6)
    assert list(ref["active"].iloc[[0, -1]]) == [0, 1]


def test_a_plan_exported_and_replayed_keeps_the_planned_tray_path_within_1_cm(tmp_path, robot):
    """`upright plan --export` then `upright sim --task` (with nodes of 0.05 s: the plan's jerk
    changes every 0.1 s, so with the default 0.1 s nodes a replay is off by up to 2 cm;
    docs/design.md §Tasks). Checked against the plan itself: the logged tray positions against
    pinocchio's forward kinematics of the exported joint path at the same times."""
    plan_cfg = _write(tmp_path, "plan.yaml", "horizon: 5.0\n")
    fine = _write(tmp_path, "fine.yaml", "horizon: 1.0\ndt: 0.05\n")
    csv = tmp_path / "plan.csv"
    r = CliRunner().invoke(main, ["plan", "--config", str(plan_cfg), "--export", str(csv), "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.output)["converged"]
    out = tmp_path / "runs"
    out.mkdir()
    r = CliRunner().invoke(main, ["sim", "--task", str(csv), "--config", str(fine), "--out", str(out), "--json"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.output[r.output.index("{"):])
    assert s["sim_s"] == pytest.approx(8.0)  # the path's 5 s and 3 to settle: the task's duration
    assert not s["dropped"] and s["task"]["kind"] == "joint_path" and s["task"]["tracking_error_m"]["max"] < 0.01
    samples = parse_csv(csv.read_text(), str(csv))
    pose = read_run(s["log"], topics=("/ee/pose",)).frame("/ee/pose")
    t = pose["t"].to_numpy()
    on_path = t <= samples.t[-1]
    traj = JointTrajectory(samples.t, samples.q, samples.v)
    q_plan = traj(t[on_path])[0]
    r_plan = np.array([robot.ee_pose(q)[0] for q in q_plan])
    err = np.linalg.norm(pose[["r_x", "r_y", "r_z"]].to_numpy()[on_path] - r_plan, axis=1)
    assert err.max() < 0.01, err.max()
    assert err.max() > 1e-5  # a real closed loop, not the plan copied


def test_a_circle_is_tracked_and_logged(tmp_path):
    task = _write(tmp_path, "c.yaml", "kind: ee_path\npath: {shape: circle, radius: 0.3, period: 4.0}\nramp: 1.0\n")
    s = run_simulation(SimOptions(task=str(task), duration=6.0, out=str(tmp_path)))
    assert not s.dropped and s.task["time_to_complete_s"] is not None
    assert 1e-4 < s.task["tracking_error_m"]["p95"] < 0.05
    run = read_run(s.log, topics=("/task/reference",))
    r_d = np.stack(run.frame("/task/reference")["r_d"].map(np.array).to_numpy())
    # each update's reference spans its horizon: node 20 is 2 s ahead on the circle, not node 0's point
    assert np.linalg.norm(r_d[100, -1] - r_d[100, 0]) > 0.1


@pytest.mark.slow
def test_square_of_waypoints(tmp_path):
    """The issue's done-when: the bottle, robust, the shipped square: 4 of 4 waypoints."""
    r = CliRunner().invoke(main, ["sim", "--task", str(TASKS / "square.yaml"), "--arrangement", "bottle",
                                  "--constraints", "robust", "--out", str(tmp_path), "--json"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.output[r.output.index("{"):])
    assert s["task"]["waypoints_reached"] == 4 and not s["dropped"]


def test_report_draws_path_runs_against_their_speed(tmp_path):
    from upright_cli.report import write_report

    out = tmp_path / "runs"
    out.mkdir()
    for period in (4.0, 2.0):
        task = _write(tmp_path, f"line{period:g}.yaml", f"kind: ee_path\npath: {{shape: line, to: [0.3, 0, 0], period: {period}}}\n")
        run_simulation(SimOptions(task=str(task), duration=2.0, out=str(out)))
    rep = write_report(out)
    rows = rep.runs.set_index("task")
    assert set(rows.index) == {"line4", "line2"} and set(rows["goal"]) == {"task:line4", "task:line2"}
    np.testing.assert_allclose(rows.loc["line2", "path_speed_mps"], math.pi * 0.3 / 2.0)
    assert (rows["tracking_p95_mm"] > 0).all()
    assert "fig5" not in rep.files  # task runs are not goal runs
    (line,) = rep.figures["paths.png"]["lines"].values()
    assert [p["speed_mps"] for p in line] == pytest.approx([math.pi * 0.3 / 4.0, math.pi * 0.3 / 2.0])
    assert rep.files["paths"].read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("path", sorted(TASKS.glob("*.yaml")), ids=lambda p: p.stem)
def test_every_shipped_task_loads_and_binds(path, robot):
    task = load_task(path)
    run = TaskRun(task, robot, robot.home, goal_from_offset(robot, (0, 0, 0)), np.arange(21) * 0.1)
    r_d = run.reference(0.0)[0]
    assert r_d.shape == (21, 3) and np.all(np.isfinite(r_d))
    np.testing.assert_allclose(r_d[0], run.r0 if task.kind != "waypoints" else run.targets[0], atol=1e-12)
