"""Closed-loop simulations (short), the log they write, and the command line."""

import dataclasses
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from upright_cli.arrangement import load_arrangement
from upright_cli.cli import main
from upright_cli.errors import UprightError
from upright_cli.log import read_run
from upright_cli.sim import SimOptions, friction_assignment, is_dropped, run_simulation

ROOT = Path(__file__).resolve().parent.parent
ARR = ROOT / "arrangements"
TOPICS = {"/robot/state", "/robot/command", "/ee/pose", "/objects/pose", "/objects/error", "/mpc/stats", "/run/summary",
          "/mpc/forces",
          "/obstacles/pose", "/ball/estimate",
          "/robot_description", "/robot/tf_static", "/robot/tf", "/scene",  # the 3-D content, see test_log.py
          "/controller/command", "/runtime/events",  # a real-time run's (declared in every log)
          "/task/reference"}  # a task's (declared in every log)
#: topics that carry messages in a synchronous run without a scenario
FREE_SPACE_TOPICS = TOPICS - {"/obstacles/pose", "/ball/estimate", "/controller/command", "/runtime/events",
                              "/task/reference"}


@pytest.fixture(scope="module")
def robust_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    return run_simulation(SimOptions(arrangement="bottle", mode="robust", duration=2.0, out=str(out)))


def test_robust_bottle_stays_on_the_tray(robust_run):
    s = robust_run
    assert s.dropped == [] and s.failed_updates == 0 and not s.interrupted
    assert s.max_error_m["bottle"] < 0.005  # a few mm at most while the tray accelerates hard
    assert s.updates == 200 and s.sim_s == pytest.approx(2.0)


def test_none_mode_spills_the_bottle(robust_run, tmp_path):
    s = run_simulation(SimOptions(arrangement="bottle", mode="none", duration=2.0, out=str(tmp_path)))
    assert s.max_error_m["bottle"] > 20 * robust_run.max_error_m["bottle"]
    assert s.max_error_m["bottle"] > 0.02


@pytest.mark.parametrize("name", ["cups", "arch", "dice", "wedge"])
def test_error_is_settling_noise_when_the_robot_holds_still(name):
    """Zero velocity commands for 1 s: objects placed exactly touching stay put to within
    PyBullet's contact settling (well under a millimetre), stacked and sloped ones included."""
    from upright_cli.robot import shared_robot
    from upright_cli.sim import ObjectMetrics, World

    robot = shared_robot()
    arr = load_arrangement(ARR / f"{name}.yaml")
    mu, _ = friction_assignment(arr)
    world = World(arr, robot.urdf_path, robot.home, robot.joint_names, mu=mu)
    try:
        m = ObjectMetrics([b.name for b in arr.bodies])
        r_ew_w, C_we = world.tray_pose()
        m.start(r_ew_w, C_we, world.com_positions())
        r0 = {n: C_we.T @ (r - r_ew_w) for n, r in world.com_positions().items()}
        q0, _ = world.joint_state()
        for k in range(1000):
            world.command(np.zeros(9), q0)
            world.step()
            m.measure(k * 1e-3, *world.tray_pose(), world.com_positions())
        r_ew_w, C_we = world.tray_pose()  # the last step's errors, composed here from the metric's definition
        last = {n: np.linalg.norm(C_we.T @ (r - r_ew_w) - r0[n]) for n, r in world.com_positions().items()}
    finally:
        world.close()
    assert max(m.max_err.values()) < 1e-4 and not m.dropped
    assert m.err == pytest.approx(last, abs=1e-12)


@pytest.mark.parametrize("balancing", ["auto", "forces"])
def test_logged_contact_forces_carry_the_weights_when_the_tray_holds_still(tmp_path, balancing):
    """The arch told to stay where it is (goal offset 0): every /mpc/forces message (10 Hz) has
    the tray's eight points carry the three blocks' weight, 3 × 0.18 kg × g, and the top block's
    eight carry its own, 0.18 kg × g, within 2 %, with next to no tangential force — fitted to the
    plan (recovered) without force variables, the plan's own with them (planned)."""
    cfg = tmp_path / "c.yaml"
    cfg.write_text(f"balancing: {balancing}\n")
    s = run_simulation(SimOptions(arrangement="arch", mode="full", goal=(0.0, 0.0, 0.0), duration=0.35,
                                  out=str(tmp_path), config_path=str(cfg)))
    msgs = read_run(s.log, topics=("/mpc/forces",)).frame("/mpc/forces")
    assert list(msgs["t"]) == pytest.approx([0.0, 0.1, 0.2, 0.3])
    g = 9.81
    for _, m in msgs.iterrows():
        assert m["source"] == ("recovered" if balancing == "auto" else "planned") and not m["unbalanced"]
        by = {tuple(c["between"]): c for c in m["contacts"]}
        on_tray = sum(sum(by[("tray", b)]["normal_N"]) for b in ("block1", "block2"))
        on_top = sum(sum(by[(b, "top")]["normal_N"]) for b in ("block1", "block2"))
        assert on_tray == pytest.approx(3 * 0.18 * g, rel=0.02) and on_top == pytest.approx(0.18 * g, rel=0.02)
        net_t = np.sum([np.sum(c["tangential_N"], axis=0) for c in m["contacts"][:2]], axis=0)
        assert np.linalg.norm(net_t) < 0.02 * 3 * 0.18 * g


def test_official_mcap_reader_opens_the_log(robust_run):
    from mcap.reader import make_reader

    with open(robust_run.log, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert {c.topic for c in summary.channels.values()} == TOPICS
        counts = summary.statistics.channel_message_counts
        topic_of = {c.id: c.topic for c in summary.channels.values()}
        by_topic = {topic_of[i]: n for i, n in counts.items()}
        assert by_topic["/robot/state"] == 200 and by_topic["/objects/pose"] == 200 and by_topic["/run/summary"] == 1
        assert by_topic["/mpc/forces"] == 20  # every tenth update
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        cfg = {k: json.loads(v) for k, v in meta["config"].items()}
        assert cfg["mode"] == "robust" and cfg["arrangement"] == "bottle" and cfg["seed"] == 0
        assert cfg["controller"]["horizon"] == 2.0 and cfg["version"]
        atts = {a.name: a.data for a in reader.iter_attachments()}
        assert atts["arrangement.yaml"] == (ARR / "bottle.yaml").read_bytes()
        schemas = {s.name for s in summary.schemas.values()}
        assert "foxglove.FrameTransform" in schemas


def test_reader_returns_what_was_written(robust_run):
    run = read_run(robust_run.log)
    assert run.complete and set(run.frames) == FREE_SPACE_TOPICS - {"/run/summary"}
    assert run.summary["max_error_m"]["bottle"] == pytest.approx(robust_run.max_error_m["bottle"])
    err = run.frame("/objects/error")
    assert len(err) == 200 and err["t"].iloc[1] == pytest.approx(0.01)
    assert err["error_m.bottle"].max() <= robust_run.max_error_m["bottle"] + 1e-12  # logged at 100 Hz, max at 1 kHz
    state = run.frame("/robot/state")
    assert [f"q_{i}" for i in range(9)] == [c for c in state.columns if c.startswith("q_")]
    np.testing.assert_allclose(state[[f"q_{i}" for i in range(9)]].iloc[0], run.config["options"] and
                               np.array([-1, 1, 0, np.pi / 2, -np.pi / 4, np.pi / 2, -np.pi / 4, np.pi / 2, 0.417 * np.pi]),
                               atol=1e-6)
    stats = run.frame("/mpc/stats")
    assert stats["success"].all() and (stats["total_ms"] > 0).all()
    assert run.config["arrangement"] == "bottle" and "arrangement.yaml" in run.attachments


def test_log_writer_round_trip(tmp_path):
    from upright_cli.log import RunLogWriter, frame_transform

    path = tmp_path / "x.mcap"
    with RunLogWriter(path) as log:
        log.metadata("config", {"mode": "full", "goal": [1.0, 2.0, 3.0]})
        for k in range(5):
            t = 0.01 * k
            log.write("/objects/error", t, {"t": t, "error_m": {"a": k * 1e-3}, "dropped": []})
            log.write("/ee/pose", t, frame_transform(t, "world", "tray", [k, 0, 1], [0, 0, 0, 1]))
            log.write("/mpc/stats", t, {"t": t, "success": False, "cost": float("nan")})
    run = read_run(path)
    assert run.config == {"mode": "full", "goal": [1.0, 2.0, 3.0]}
    assert run.frame("/objects/error")["error_m.a"].tolist() == pytest.approx([0, 1e-3, 2e-3, 3e-3, 4e-3])
    assert run.frame("/ee/pose")["r_x"].tolist() == [0, 1, 2, 3, 4]
    assert run.frame("/mpc/stats")["cost"].isna().all()  # NaN is written as null, read back as missing
    with pytest.raises(UprightError, match=f"cannot create log '{re.escape(str(path))}': File exists"):
        RunLogWriter(path)  # never overwrites


def _start_sim(tmp_path, duration="30"):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen([sys.executable, "-m", "upright_cli.cli", "sim", "-d", duration, "--out", str(tmp_path)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)


def _wait_for_log(tmp_path, min_bytes=200_000, timeout=60):
    t0 = time.time()
    while time.time() - t0 < timeout:
        logs = list(tmp_path.glob("*.mcap"))
        if logs and logs[0].stat().st_size > min_bytes:
            return logs[0]
        time.sleep(0.2)
    raise AssertionError("the simulation wrote no log")


def test_killed_run_leaves_a_readable_log(tmp_path):
    proc = _start_sim(tmp_path)
    try:
        path = _wait_for_log(tmp_path)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        proc.kill()
    run = read_run(path)
    assert not run.complete and run.summary is None
    n = len(run.frame("/robot/state"))
    assert n > 10 and len(run.frame("/mpc/stats")) >= n - 1
    assert run.config["mode"] == "robust"


def test_terminated_run_finishes_its_log(tmp_path):
    proc = _start_sim(tmp_path)
    try:
        path = _wait_for_log(tmp_path)
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130
    run = read_run(path)
    assert run.complete and run.summary["interrupted"] is True
    assert 0 < run.summary["sim_s"] < 30


def test_friction_assignment_matches_every_pair():
    """Arch: tray-block 0.30 and block-top 0.42 give blocks 0.30 and the top 1.4 (0.3 x 1.4 = 0.42)."""
    mu, warnings = friction_assignment(load_arrangement(ARR / "arch.yaml"))
    assert warnings == []
    assert mu["block1"] == pytest.approx(0.30) and mu["top"] == pytest.approx(1.4)


def test_is_dropped():
    assert not is_dropped(np.array([0.1, -0.1, 0.05]))
    assert is_dropped(np.array([0.0, 0.0, -0.01])) and is_dropped(np.array([0.15, 0.0, 0.05]))


@pytest.mark.parametrize("args,needle", [
    (["sim", "--latency", "sometimes"], "--latency"),
    (["sim", "--duration", "-1"], "--duration"),
    (["sim", "--goal", "1,2,x"], "--goal"),
    (["sim", "--arrangement", "ghost"], "ghost"),
    (["sim", "--mu-noise", "3"], "--mu-noise"),
])
def test_bad_sim_options_exit_2(args, needle):
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 2, r.output
    lines = r.output.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0]


def test_sim_cli_json(tmp_path):
    r = CliRunner().invoke(main, ["sim", "-d", "0.5", "--out", str(tmp_path), "--name", "t", "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.output[r.output.index("{"):])
    # every field of the one summary model, warnings included, and what the log recorded
    from upright_cli.log import read_run
    from upright_cli.sim import SimSummary

    assert list(out) == [f.name for f in dataclasses.fields(SimSummary)]
    logged = json.loads(json.dumps(read_run(out["log"], topics=()).summary))
    assert {k: logged[k] for k in out} == out and set(logged) - set(out) == {"dropped_at"}
    assert Path(out["log"]).name.startswith("t-") and out["sim_s"] == pytest.approx(0.5)
    assert out["compute_ms"]["mean"] <= out["compute_ms"]["max"]


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["none", "upward", "full", "robust"])
def test_full_length_runs(tmp_path, mode):
    """Goal 1, where the unconstrained modes always drop the bottle (on goal 2, the slower
    reach along the arm, upward sometimes keeps it, as in the paper)."""
    s = run_simulation(SimOptions(arrangement="bottle", mode=mode, goal=(-2.0, 1.0, 0.0), duration=10.0, out=str(tmp_path)))
    if mode in ("full", "robust"):
        assert s.dropped == [] and s.max_error_m["bottle"] < 0.01
    else:
        assert s.dropped == ["bottle"]


def test_measured_latency_delays_each_plan(tmp_path):
    s = run_simulation(SimOptions(arrangement="bottle", mode="robust", duration=0.5, out=str(tmp_path), latency="measured"))
    stats = read_run(s.log).frame("/mpc/stats")
    delay = stats["applied_at"] - stats["t"]
    np.testing.assert_allclose(delay, stats["total_ms"] / 1e3, rtol=1e-9)
    assert (delay > 0).all() and s.dropped == []


def test_fixture_is_welded_to_the_tray(tmp_path):
    f = tmp_path / "fence.yaml"
    f.write_text("""
objects:
  - {name: fence, shape: cuboid, side_lengths: [0.02, 0.2, 0.05], mass: 0.3, parent: tray, offset: [0.1, 0], fixture: true}
  - {name: box, shape: cuboid, side_lengths: [0.05, 0.05, 0.05], mass: 0.2, parent: tray, offset: [-0.05, 0]}
contacts:
  - {between: [tray, box], mu: 0.5}
""")
    s = run_simulation(SimOptions(arrangement=str(f), mode="robust", duration=1.0, out=str(tmp_path)))
    assert s.max_error_m["fence"] < 1e-4  # moves with the tray although the tray accelerates and tilts
    assert s.dropped == []


def test_thrown_ball_would_hit_a_still_robot_but_not_a_controlled_one(tmp_path):
    """Head-on throw: standing still, the ball would go 0.33 m deep into the tray's collision
    sphere about 0.7 s after launch; with the MPC running it never touches tray or bottle."""
    s = run_simulation(SimOptions(arrangement="bottle", mode="robust", goal=(0.0, 0.0, 0.0), duration=1.5, seed=0,
                                  scenario=str(Path(__file__).resolve().parent.parent / "scenarios" / "throw_front.yaml"),
                                  out=str(tmp_path)))
    ball = s.scenario["projectiles"]["ball"]
    assert ball["penetration_initial_m"] > 0.25 and 0.5 < ball["collision_after_launch_s"] < 0.8
    assert ball["first_seen_s"] is not None and ball["reaction_time_s"] < 0.75  # the paper's budget
    assert not ball["hit_tray_or_objects"]
    assert ball["penetration_actual_m"] < 0.2 * ball["penetration_initial_m"]
    assert s.dropped == []
    est = read_run(s.log).frame("/ball/estimate")
    assert est["tracking"].any() and not est["tracking"].iloc[0]  # unknown until above 1 m


def test_static_obstacle_is_avoided_in_closed_loop(tmp_path):
    s = run_simulation(SimOptions(arrangement="bottle", mode="robust", goal=(2.0, 0.0, -0.25), duration=3.0,
                                  scenario=str(Path(__file__).resolve().parent.parent / "scenarios" / "static.yaml"),
                                  out=str(tmp_path)))
    assert s.scenario["obstacle_clearance_m"]["ball"] > -0.01 and s.dropped == []


def test_compute_time_is_summarised_over_the_first_window(tmp_path, monkeypatch):
    """compute_ms covers the updates before COMPUTE_WINDOW_S (the paper's first 6 s), and
    compute_ms_all every update; both agree with the per-update log."""
    from upright_cli.sim import summary as sim_summary  # the window's home, where the run reads it

    monkeypatch.setattr(sim_summary, "COMPUTE_WINDOW_S", 0.25)
    s = run_simulation(SimOptions(arrangement="bottle", mode="robust", duration=0.5, out=str(tmp_path)))
    stats = read_run(s.log).frame("/mpc/stats")
    early = stats[stats["t"] < 0.25]["total_ms"]
    assert len(early) == 25 and len(stats) == 50
    assert s.compute_ms["mean"] == pytest.approx(early.mean(), rel=1e-9)
    assert s.compute_ms["max"] == pytest.approx(early.max(), rel=1e-9)
    assert s.compute_ms_all["mean"] == pytest.approx(stats["total_ms"].mean(), rel=1e-9)


def test_scenario_base_home_sets_the_start(tmp_path):
    """The authors' side-on home: base at (-1.5, 2.5, -π/2), so the tray starts 1.508 m along
    the base's x (world -y) and 0.174 m along its y (world +x) from the base."""
    sc = tmp_path / "side.yaml"
    sc.write_text("base_home: [-1.5, 2.5, -1.5707963267948966]\n")
    s = run_simulation(SimOptions(arrangement="bottle", mode="robust", goal=(0.0, 0.0, 0.0), duration=0.1,
                                  scenario=str(sc), out=str(tmp_path)))
    run = read_run(s.log)
    q0 = run.frame("/robot/state")[[f"q_{i}" for i in range(3)]].to_numpy(float)[0]
    np.testing.assert_allclose(q0, [-1.5, 2.5, -np.pi / 2], atol=2e-3)
    pose = run.frame("/ee/pose")
    r0 = pose[["r_x", "r_y", "r_z"]].to_numpy(float)[0]
    np.testing.assert_allclose(r0, [-1.5 + 0.174, 2.5 - 1.508, 0.729], atol=5e-3)
    np.testing.assert_allclose(run.config["goal_w"], [-1.5 + 0.1743, 2.5 - 1.5082, 0.7294], atol=1e-3)


@pytest.mark.parametrize("goal", [(-2.0, 1.0, 0.0), (2.0, 0.0, -0.25), (0.0, -2.0, 0.25)])
def test_robust_mode_moves_a_three_block_tower(tmp_path, goal):
    """Robust constraints (frictionless between the blocks) carry a three-block stack to every
    Fig. 5 goal: within 2 cm after 10 s, nothing dropped, and no object error above 5 mm."""
    s = run_simulation(SimOptions(arrangement=str(ARR / "stack3.yaml"), mode="robust", goal=goal, duration=10.0,
                                  out=str(tmp_path)))
    assert s.dropped == [] and s.failed_updates == 0
    assert s.goal_distance_m < 0.02
    assert max(s.max_error_m.values()) < 0.005


@pytest.mark.slow
@pytest.mark.parametrize("goal", [(-2.0, 1.0, 0.0), (2.0, 0.0, -0.25), (0.0, -2.0, 0.25)])
def test_robust_mode_moves_the_arch(tmp_path, goal):
    s = run_simulation(SimOptions(arrangement="arch", mode="robust", goal=goal, duration=10.0, out=str(tmp_path)))
    assert s.dropped == [] and s.goal_distance_m < 0.02


def test_progress_reaches_the_end(tmp_path):
    seen = []
    s = run_simulation(SimOptions(duration=0.2, out=str(tmp_path)), on_progress=seen.append)
    assert seen[-1] == pytest.approx(0.2) and s.sim_s == pytest.approx(0.2)


def test_two_quick_ctrl_c_still_give_130_and_the_whole_summary(tmp_path):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "upright_cli.cli", "sim", "-d", "30", "--out", str(tmp_path)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        path = _wait_for_log(tmp_path)
        proc.send_signal(signal.SIGINT)
        time.sleep(0.01)
        proc.send_signal(signal.SIGINT)  # impatient user
        out, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130, err.decode()
    assert b"Traceback" not in err
    assert b"(interrupted)" in out  # the last line of the summary reached stdout
    run = read_run(path)
    assert run.complete and run.summary["interrupted"] is True


@pytest.mark.parametrize("robot", ["ur10", "panda"])
def test_fixed_base_arms_balance_the_bottle_in_robust_mode(tmp_path, robot):
    """The issue's runs: `sim --robot R --goal 0.3,0.2,0 --arrangement bottle` (robust, 10 s)."""
    r = CliRunner().invoke(main, ["sim", "--robot", robot, "--goal", "0.3,0.2,0", "--arrangement", "bottle",
                                  "--out", str(tmp_path), "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output[r.output.index("{"):])
    assert d["dropped"] == [] and d["failed_updates"] == 0
    assert d["goal_distance_m"] < 0.02 and d["max_error_m"]["bottle"] < 0.005
    run = read_run(d["log"])
    nq = {"ur10": 6, "panda": 7}[robot]
    assert run.config["robot"] == robot and len(run.config["joint_names"]) == nq
    assert run.attachments["robot.yaml"].decode() == (ROOT / "robots" / f"{robot}.yaml").read_text()
    q = run.frame("/robot/state")
    assert f"q_{nq - 1}" in q.columns and f"q_{nq}" not in q.columns
    assert Path(d["log"]).name.startswith(f"{robot}-bottle-robust-")


def test_a_fixed_base_cannot_vibrate_or_start_elsewhere(tmp_path):
    r = CliRunner().invoke(main, ["sim", "--robot", "ur10", "--vibration", "2", "-d", "0.1", "--out", str(tmp_path)])
    assert r.exit_code == 2 and "robot 'ur10' has a fixed base" in r.output and "vibration" in r.output
    r = CliRunner().invoke(main, ["sim", "--robot", "panda", "--scenario", str(ROOT / "scenarios" / "throw_front.yaml"),
                                  "-d", "0.1", "--out", str(tmp_path)])
    assert r.exit_code == 2 and "field 'base_home': robot 'panda' has a fixed base" in r.output
    assert not list(tmp_path.iterdir())


def test_ctrl_c_while_the_scene_is_written_still_ends_the_log(tmp_path, monkeypatch):
    """The 3-D scene takes a moment to write (meshes embedded); a Ctrl-C then still leaves a
    complete log whose summary says the run was interrupted (the campaign's Ctrl-C test saw
    this race on a slow machine)."""
    from upright_cli.scene import FoxgloveScene
    from upright_cli.sim import Simulation

    def interrupted(self, log, t=0.0):
        raise KeyboardInterrupt

    monkeypatch.setattr(FoxgloveScene, "start", interrupted)
    summary = Simulation(SimOptions(duration=1.0, out=str(tmp_path), name="s")).run()
    assert summary.interrupted and summary.updates == 0
    run = read_run(summary.log, topics=())
    assert run.complete and run.summary["interrupted"] and run.config["arrangement"] == "bottle"


@pytest.mark.skipif(not hasattr(signal, "pthread_sigmask"), reason="POSIX signal masks")
def test_two_signals_while_the_scene_is_built_still_end_the_log(tmp_path, monkeypatch):
    """A campaign worker can get SIGINT and SIGTERM together (the terminal's group signal, the
    campaign's stop, its parent dying) while the scene is built, before the loop starts: the
    first ends the run, the second must not escape the handler that writes the summary
    (CI saw a log with no summary once)."""
    from upright_cli.scene import FoxgloveScene
    from upright_cli.sim import Simulation

    init = FoxgloveScene.__init__

    def signalled(self, *args, **kwargs):
        # directed at this (the main) thread, which blocks them: both stay pending until the
        # unblock delivers them together (a process-directed signal could go to a BLAS thread)
        before = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
        signal.pthread_kill(threading.get_ident(), signal.SIGTERM)
        signal.pthread_kill(threading.get_ident(), signal.SIGINT)
        signal.pthread_sigmask(signal.SIG_SETMASK, before)
        init(self, *args, **kwargs)

    monkeypatch.setattr(FoxgloveScene, "__init__", signalled)
    previous = signal.getsignal(signal.SIGTERM)
    summary = Simulation(SimOptions(duration=1.0, out=str(tmp_path), name="s")).run()
    assert signal.getsignal(signal.SIGTERM) is previous  # the caller's handlers are back
    assert summary.interrupted and summary.updates == 0
    run = read_run(summary.log, topics=())
    assert run.complete and run.summary["interrupted"]


@pytest.mark.skipif(not hasattr(signal, "pthread_sigmask"), reason="POSIX signal masks")
def test_a_signal_while_the_log_is_created_waits_for_its_header(tmp_path, monkeypatch):
    """SIGTERM landing as the log file is created is held back until the config and both
    attachments are in it, then ends the run with a complete log (CI once had another thread
    take the signal a signal mask held back in the main thread)."""
    from upright_cli.log import RunLogWriter
    from upright_cli.sim import Simulation

    attach = RunLogWriter.attach

    def signalled(self, name, media_type, data):
        if name == "arrangement.yaml":
            os.kill(os.getpid(), signal.SIGTERM)
        attach(self, name, media_type, data)

    monkeypatch.setattr(RunLogWriter, "attach", signalled)
    summary = Simulation(SimOptions(duration=1.0, out=str(tmp_path), name="s")).run()
    assert summary.interrupted and summary.updates == 0
    run = read_run(summary.log, topics=())
    assert run.complete and run.summary["interrupted"] and run.config["arrangement"] == "bottle"
    assert set(run.attachments) >= {"arrangement.yaml", "robot.yaml"}


def test_ctrl_c_between_a_command_and_its_physics_step_still_summarises(tmp_path, monkeypatch):
    """A Ctrl-C landing inside a physics step leaves one commanded base speed without its
    measured tray velocity; the measured-vibration summary must still be computed (CI once
    failed here with an index error and exit 1 instead of 130)."""
    from upright_cli.sim import Simulation, World

    calls = {"n": 0}
    step = World.step

    def interrupted_step(self):
        calls["n"] += 1
        if calls["n"] == 900:  # the base moving by then (the summary measures per unit base speed)
            raise KeyboardInterrupt
        step(self)

    monkeypatch.setattr(World, "step", interrupted_step)
    summary = Simulation(SimOptions(duration=1.0, out=str(tmp_path), name="s")).run()
    assert summary.interrupted and summary.updates == 90
    assert summary.disturbances["measured"]["ee_hp_accel_rms_per_base_speed"] >= 0.0  # the base was moving
    run = read_run(summary.log, topics=())
    assert run.complete and run.summary["interrupted"]


def test_a_late_plan_never_drives_the_robot_past_its_limits(tmp_path):
    """Plans applied 100 ms after their update are integrated onto commands they were not made
    from; unguarded, the arm's commanded velocities passed twice their limits within 2 s (and
    89 rad/s by 10 s). Every command logged stays inside the robot's limits, the guard says it
    acted, and the measured velocities follow within 5 %."""
    from upright_cli.robot import shared_robot

    s = run_simulation(SimOptions(arrangement="bottle", mode="robust", goal=(-2.0, 1.0, 0.0), duration=2.5,
                                  out=str(tmp_path), latency=0.1))
    lim = shared_robot().limits
    run = read_run(s.log)
    cmd, state = run.frame("/robot/command"), run.frame("/robot/state")
    n = len(lim.v_max)
    V = cmd[[f"v_{j}" for j in range(n)]].to_numpy()
    A = cmd[[f"a_{j}" for j in range(n)]].to_numpy()
    assert np.all(np.abs(V) <= lim.v_max) and np.all(np.abs(A) <= lim.a_max)
    assert s.commands_limited_s > 0 and cmd["limited"].any()
    # the log flags the physics steps that start a control period; the summary counts them all
    assert 0 < cmd["limited"].sum() <= round(s.commands_limited_s / 1e-3) <= 10 * len(cmd)
    V_measured = state[[f"v_{j}" for j in range(n)]].to_numpy()
    assert np.all(np.abs(V_measured) <= 1.05 * lim.v_max)


def test_latency_compensation_plans_from_the_state_its_plan_will_meet(tmp_path, monkeypatch):
    """With a fixed 100 ms latency the uncompensated bottle drops within 0.9 s. Compensated,
    every update plans for t + 100 ms from the commanded acceleration the robot will have then
    (to rounding: the commands are the controller's own), no update fails and the bottle stays."""
    from upright_cli.sim import Simulation

    sim = Simulation(SimOptions(arrangement="bottle", mode="robust", goal=(-2.0, 1.0, 0.0), duration=2.5,
                                out=str(tmp_path), latency=0.1, compensate_latency=True))
    seen, real = [], sim.mpc.update

    def recorded(t, x_hat, **kw):  # the real update, its arguments kept
        seen.append((t, np.array(x_hat)))
        return real(t, x_hat, **kw)

    monkeypatch.setattr(sim.mpc, "update", recorded)
    s = sim.run()
    assert s.dropped == [] and s.failed_updates == 0 and max(s.max_error_m.values()) < 1e-3
    run = read_run(s.log)
    stats, state = run.frame("/mpc/stats"), run.frame("/robot/state")
    np.testing.assert_allclose(stats["planned_for"] - stats["t"], 0.1, atol=1e-9)
    nq = sim.robot.nq
    a_logged = state[[f"a_{j}" for j in range(nq)]].to_numpy()
    by_time = {round(t, 6): i for i, t in enumerate(state["t"])}
    checked = 0
    for t_plan, x_hat in seen:
        i = by_time.get(round(t_plan, 6))
        if i is not None:  # the control step at t + 100 ms logs the commanded a the update predicted
            np.testing.assert_allclose(x_hat[2 * nq:], a_logged[i], rtol=1e-12, atol=1e-12)
            checked += 1
    assert checked == len(seen) - 10  # all but the last 100 ms of updates
    assert np.abs(a_logged).max() > 0.5  # the robot did accelerate


def test_the_latency_prediction_follows_a_plan_kept_through_failed_updates(tmp_path, monkeypatch):
    """Updates that fail (here a measurement dropout: NaN velocities in the updates from 0.5 to
    2.7 s, which the MPC rejects) leave a plan in force that grows older than its node spacing
    and, 2 s after it took effect, runs out; the prediction must still meet the commands the
    robot will have, node boundaries and braking included."""
    from upright_cli.sim import Simulation

    sim = Simulation(SimOptions(arrangement="bottle", mode="robust", goal=(-2.0, 1.0, 0.0), duration=3.0,
                                out=str(tmp_path), latency=0.1, compensate_latency=True))
    nq, seen, real = sim.robot.nq, [], sim.mpc.update

    def dropout(t, x_hat, **kw):
        seen.append((t, np.array(x_hat)))
        if 0.6 - 1e-9 <= t < 2.8 - 1e-9:  # planned for the update's time + 0.1 s
            x_hat = np.array(x_hat)
            x_hat[nq:2 * nq] = np.nan
        return real(t, x_hat, **kw)

    monkeypatch.setattr(sim.mpc, "update", dropout)
    s = sim.run()
    # the plan planned for 0.59 s is in force until 2.59 s, then the commands brake until the
    # first good plan after the dropout takes effect at 2.8 s
    assert s.failed_updates == 220 and s.braking_s == pytest.approx(0.21, abs=2e-3)
    state = read_run(s.log).frame("/robot/state")
    a_logged = state[[f"a_{j}" for j in range(nq)]].to_numpy()
    by_time = {round(t, 6): i for i, t in enumerate(state["t"])}
    worst = max(np.abs(x[2 * nq:] - a_logged[by_time[round(t, 6)]]).max() for t, x in seen if round(t, 6) in by_time)
    assert worst < 1e-9
