"""The robot server and the controller as real processes on loopback (upright_cli.runtime).

These check behaviour — the watchdog fires and brakes inside the limits, bad messages never
move the robot, exit codes, complete logs — never timing numbers (those are measured by
`upright sim --realtime` and written up in analysis/README.md §Real time)."""

import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from upright_cli.log import read_run
from upright_cli.robot import shared_robot
from upright_cli.runtime import protocol as P
from upright_cli.runtime.transport import ControllerSocket, free_port, parse_address

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="process signals as on Linux")
UPRIGHT = [sys.executable, "-m", "upright_cli.cli"]


def _server(tmp_path, address, duration, *extra):
    return subprocess.Popen(UPRIGHT + ["robot-server", "--driver", "kinematic", "--address", address, "--duration",
                                       str(duration), "--out", str(tmp_path / "server"), "--json", "--wait", "60",
                                       *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _control(tmp_path, address, *extra):
    return subprocess.Popen(UPRIGHT + ["control", "--address", address, "--out", str(tmp_path / "control"), "--json",
                                       *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            stdin=subprocess.DEVNULL)


@pytest.fixture
def address():
    return f"127.0.0.1:{free_port()}"


def _joints(frame, name):
    """The (samples, nq) array of a joint-vector column the log reader spread into name_0, name_1, ..."""
    cols = sorted((c for c in frame.columns if c.startswith(name + "_") and c[len(name) + 1:].isdigit()),
                  key=lambda c: int(c.rsplit("_", 1)[1]))
    return frame[cols].to_numpy()


def _moving(server, seconds=1.5):
    """Until the server says a controller took over (its robot time 0), then ``seconds`` more:
    the robot is moving. (A fixed wait from the start is not enough on a loaded machine, where
    the controller's set-up alone can take it.)"""
    for line in server.stderr:
        if "took over" in line:
            break
    else:
        pytest.fail(f"the server ended before a controller took over (exit {server.wait()})")
    time.sleep(seconds)


def _summary(proc, timeout=90):
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, (json.loads(out) if out.strip() else None), err


def test_a_controller_drives_the_kinematic_robot_and_both_exit_0(tmp_path, address):
    server = _server(tmp_path, address, 4)
    control = _control(tmp_path, address)
    rc_s, s, err_s = _summary(server)
    rc_c, c, err_c = _summary(control, 30)
    assert rc_s == 0 and rc_c == 0, (err_s, err_c)
    assert c["end"] == "stopped" and c["updates"] > 50 and s["commands"] > 100
    assert s["dropped"] == {}  # (a watchdog stop may happen: this machine's hiccups reach 50 ms)
    log = read_run(s["log"])
    q = _joints(log.frame("/robot/state"), "q")
    assert log.complete and np.abs(q[-1] - q[0]).max() > 0.05  # the robot moved toward the goal
    # the kinematic robot's velocities are the commands it held, never beyond the limits
    v = _joints(log.frame("/robot/state"), "v")
    assert np.all(np.abs(v) <= shared_robot().limits.v_max + 1e-12)
    assert read_run(c["log"]).complete


def test_a_killed_controller_makes_the_watchdog_brake_the_robot_to_rest(tmp_path, address):
    lim = shared_robot().limits
    server = _server(tmp_path, address, 8)
    control = _control(tmp_path, address)
    _moving(server)
    control.send_signal(signal.SIGKILL)
    control.wait(10)
    rc, s, err = _summary(server)
    assert rc == 0, err
    assert s["watchdog_stops"] >= 1 and "watchdog" in err  # (hiccups of this machine may add one before)
    event = [e for e in s["events"] if e["why"] == "watchdog"][-1]
    # the kill's stop: 1.5 s of wall time after the take-over, 50 ms of watchdog; in robot time,
    # which may fall behind the wall clock on a loaded machine (1.49 s seen in CI), so > 1.0 s
    assert event["ended"] == "at rest" and event["t"] > 1.0
    log = read_run(s["log"])
    cmd = log.frame("/robot/command")
    t = cmd["t"].to_numpy()
    v = _joints(cmd, "v")
    braking = cmd["braking"].to_numpy()
    assert braking.any() and np.all(v[-1] == 0)  # at rest at the end
    # braking stays inside the acceleration limit (10 ms log samples of 1 ms steps)
    a = np.diff(v[braking], axis=0) / np.diff(t[braking])[:, None]
    assert np.all(np.abs(a) <= lim.a_max * (1 + 1e-6))


def test_a_killed_server_ends_the_controller_with_one_line_and_a_complete_log(tmp_path, address):
    server = _server(tmp_path, address, 30)
    control = _control(tmp_path, address)
    _moving(server)
    server.send_signal(signal.SIGKILL)
    server.wait(10)
    rc, c, err = _summary(control, 30)
    assert rc == 2
    lines = [ln for ln in err.splitlines() if ln.startswith("Error:")]
    assert len(lines) == 1 and "stopped sending state" in lines[0] and "Traceback" not in err
    logs = list((tmp_path / "control").glob("*.mcap"))
    assert len(logs) == 1 and read_run(logs[0]).complete, (err, list(tmp_path.rglob("*")))


def test_a_stalled_controller_is_stopped_by_the_watchdog_and_takes_over_again(tmp_path, address):
    server = _server(tmp_path, address, 9)
    control = _control(tmp_path, address)
    _moving(server)
    control.send_signal(signal.SIGSTOP)
    time.sleep(0.2)
    control.send_signal(signal.SIGCONT)
    rc, s, err = _summary(server)
    rc_c, c, err_c = _summary(control, 30)
    assert rc == 0 and rc_c == 0, (err, err_c)
    assert s["watchdog_stops"] >= 1
    assert any(e["ended"] in ("commands returned", "at rest") for e in s["events"])
    log = read_run(s["log"])
    ev = log.frame("/runtime/events")
    assert "braking_ended" in set(ev["event"])  # the controller's commands took over again


def test_duplicated_and_delayed_states_are_ignored_by_the_controller(tmp_path, address):
    server = _server(tmp_path, address, 4, "--echo-stale", "0.2")
    control = _control(tmp_path, address)
    rc, s, err = _summary(server)
    rc_c, c, err_c = _summary(control, 30)
    assert rc == 0 and rc_c == 0, (err, err_c)
    assert s["stale_injected"] > 100
    # every injected state reached it and none was taken (the rest of the queue may drop a few)
    assert 0.9 * s["stale_injected"] <= c["realtime"]["stale_states"] <= s["stale_injected"]


def test_bad_messages_and_a_second_controller_never_move_the_robot(tmp_path, address):
    """No controller drives: the kinematic robot must stay exactly where it is while a peer
    sends every kind of bad message, and the server counts each."""
    robot = shared_robot()
    server = _server(tmp_path, address, 3)
    sock = ControllerSocket(parse_address(address))
    digest, nq = P.robot_digest(robot.joint_names), robot.nq
    sock.send(P.encode(P.Kind.HELLO, 1, 0.0, flags=digest, nq=nq))
    t_end = time.monotonic() + 30
    while time.monotonic() < t_end and not sock.poll(100):
        sock.send(P.encode(P.Kind.HELLO, 1, 0.0, flags=digest, nq=nq))
    welcome = P.decode(sock.receive(), nq)
    assert welcome.kind == P.Kind.WELCOME
    fast = np.full(nq, 0.5)
    bad = [P.encode(P.Kind.COMMAND, 2, 0.0, np.zeros(6)),  # size
           b"UPRT\x09" + P.encode(P.Kind.COMMAND, 3, 0.0, fast)[5:],  # version
           P.encode(P.Kind.COMMAND, 4, 0.0, np.full(nq, np.nan)),  # non-finite
           P.encode(P.Kind.STATE, 5, 0.0, fast, fast)]  # a kind a server never takes
    for frame in bad:
        sock.send(frame)
    sock.send(P.encode(P.Kind.COMMAND, 10, 0.0, np.zeros(nq)))  # a good one: the robot holds still
    sock.send(P.encode(P.Kind.COMMAND, 9, 0.0, fast))  # out of order: older seq
    other = ControllerSocket(parse_address(address))
    other.send(P.encode(P.Kind.HELLO, 1, 0.0, flags=digest, nq=nq))
    other.send(P.encode(P.Kind.COMMAND, 2, 0.0, fast))  # from a peer that is not the active controller
    refused = None
    t_end = time.monotonic() + 5
    while time.monotonic() < t_end and refused is None:
        if other.poll(50):
            refused = P.decode(other.receive(), nq)
    assert refused is not None and refused.kind == P.Kind.REFUSED and refused.flags == P.Refusal.BUSY
    states = []
    t_end = time.monotonic() + 10
    while server.poll() is None and time.monotonic() < t_end:
        sock.send(P.encode(P.Kind.COMMAND, 11 + len(states), 0.0, np.zeros(nq)))
        if sock.poll(5):
            m = P.decode(sock.receive(), nq)
            if m.kind == P.Kind.STATE:
                states.append(m.arrays[0])
    rc, s, err = _summary(server)
    sock.close(), other.close()
    assert rc == 0, err
    assert {k: s["dropped"].get(k, 0) >= 1 for k in ("size", "version", "non_finite", "kind", "stale", "not_active",
                                                        "busy")} == dict.fromkeys(
        ("size", "version", "non_finite", "kind", "stale", "not_active", "busy"), True)
    assert states and np.array_equal(states[-1], welcome.arrays[0])  # never moved
    q = _joints(read_run(s["log"]).frame("/robot/state"), "q")
    assert np.array_equal(q.min(axis=0), q.max(axis=0))


def test_a_server_on_the_network_needs_keys_and_refuses_unknown_ones(tmp_path):
    r = subprocess.run(UPRIGHT + ["robot-server", "--driver", "kinematic", "--address", "0.0.0.0:5599", "--out",
                                  str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--keys" in r.stderr and "Traceback" not in r.stderr
    keys = tmp_path / "keys"
    assert subprocess.run(UPRIGHT + ["keys", str(keys)], capture_output=True, timeout=60).returncode == 0
    assert oct((keys / "server.key_secret").stat().st_mode & 0o777) == "0o600"
    port = free_port()
    address = f"127.0.0.1:{port}"
    server = _server(tmp_path, address, 2, "--keys", str(keys), "--wait", "8")
    # a peer without keys, and one with keys the server does not know, get nothing back
    from upright_cli.runtime.keys import ControllerKeys, controller_keys

    import zmq

    good = controller_keys(keys)
    pub, sec = zmq.curve_keypair()
    robot = shared_robot()
    hello = P.encode(P.Kind.HELLO, 1, 0.0, flags=P.robot_digest(robot.joint_names), nq=robot.nq)
    for k in (None, ControllerKeys(pub, sec, good.server_public)):
        s = ControllerSocket(parse_address(address), k)
        got = False
        for _ in range(10):
            s.send(hello)
            got = got or s.poll(100)
        s.close()
        assert not got
    control = _control(tmp_path, address, "--keys", str(keys))  # the authorized controller drives
    rc, summary, err = _summary(server)
    rc_c, c, err_c = _summary(control, 30)
    assert rc == 0 and rc_c == 0, (err, err_c)
    assert summary["controllers"] == 1 and summary["dropped"]["unauthenticated"] >= 1 and summary["commands"] > 10


def test_the_machine_s_load_is_the_share_of_all_cores_time():
    from upright_cli.runtime.realtime import cpu_times, machine_load

    # (busy, steal, total) clock ticks: 300 of 1000 busy, 150 stolen
    assert machine_load((100, 10, 1000), (400, 160, 2000)) == {"busy_pct": 30.0, "steal_pct": 15.0}
    assert machine_load(None, (1, 2, 3)) is None and machine_load((1, 1, 5), (1, 1, 5)) is None
    now = cpu_times()
    assert now is None or (0 <= now[0] <= now[2] and 0 <= now[1] <= now[2])


@pytest.mark.parametrize("physics", ["pybullet", "mujoco"])
def test_sim_realtime_writes_one_log_of_both_sides_and_the_report_keeps_it_apart(tmp_path, physics):
    from click.testing import CliRunner

    from upright_cli.cli import main
    from upright_cli.report import write_report

    if physics == "mujoco":
        pytest.importorskip("mujoco")
    r = CliRunner().invoke(main, ["sim", "--realtime", "--duration", "1.5", "--out", str(tmp_path / "runs"), "--json",
                                  "--physics", physics])
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)
    rt = s["realtime"]
    assert rt["updates"] > 20 and rt["server"]["ticks"] == 1500 and s["sim_s"] == pytest.approx(1.5)
    assert rt["command_s"] > s["wall_s"] >= 1.5
    log = read_run(s["log"])
    assert log.complete and not list(tmp_path.glob("runs/.*"))  # the two processes' own logs merged, then gone
    stats = log.frame("/mpc/stats")
    assert len(stats) == rt["updates"] and int(stats["deadline_missed"].sum()) == rt["deadline_misses"]
    assert len(log.frame("/robot/state")) > 100 and len(log.frame("/objects/error")) > 100  # the server's truth
    rep = write_report(tmp_path / "runs")
    row = rep.runs.iloc[0]
    assert row["config"] == "default real time" + ("" if physics == "pybullet" else f" in {physics}")
    assert row["physics"] == physics
    assert row["deadline_miss_pct"] == pytest.approx(100 * rt["deadline_misses"] / rt["updates"])


def test_a_goal_message_moves_the_running_controller_s_goal(tmp_path, address):
    robot = shared_robot()
    r = subprocess.run(UPRIGHT + ["goal", "1,0,0", "--address", address, "--timeout", "0.3"], capture_output=True,
                       text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "no robot server answered" in r.stderr
    r = subprocess.run(UPRIGHT + ["goal", "1,0,nan", "--address", address], capture_output=True, text=True)
    assert r.returncode == 2 and "DX,DY,DZ" in r.stderr and "Traceback" not in r.stderr
    server = _server(tmp_path, address, 8)
    control = _control(tmp_path, address, "--goal", "0,0,0")  # told to stay where it is
    for _ in range(300):  # refused until the controller is active
        r = subprocess.run(UPRIGHT + ["goal", "1,0,0", "--address", address], capture_output=True, text=True)
        if r.returncode == 0:
            break
        assert "no active controller" in r.stderr or "no robot server answered" in r.stderr, r.stderr
        time.sleep(0.1)
    assert r.returncode == 0, r.stderr
    rc_s, s, err_s = _summary(server)
    rc_c, c, err_c = _summary(control, 30)
    assert rc_s == 0 and rc_c == 0 and s["goals"] == 1, (err_s, err_c)
    ev = read_run(c["log"]).frame("/runtime/events")
    assert list(ev.loc[ev["event"] == "goal", "detail"]) == ["1,0,0 from message"]
    q = _joints(read_run(s["log"]).frame("/robot/state"), "q")
    start, end = robot.ee_pose(q[0])[0], robot.ee_pose(q[-1])[0]
    assert end[0] - start[0] > 0.5 and abs(end[1] - start[1]) < 0.1  # on its way to 1 m along x


def test_a_task_message_is_followed_from_where_the_robot_is(tmp_path, address):
    """`upright task`: a waypoint task given to a running controller (started with a goal of
    where it stands) is followed from the state it came at; a tray path, whose weight the
    controller's QP does not have, is refused by the controller with the reason, and the run
    goes on."""
    robot = shared_robot()
    hop = tmp_path / "hop.yaml"
    hop.write_text("kind: waypoints\nwaypoints:\n  - {position: [0.0, 0.4, 0.0], tolerance: 0.03, dwell: 0.2}\n")
    circle = tmp_path / "circle.yaml"
    circle.write_text("kind: ee_path\npath: {shape: circle, radius: 0.3, period: 4}\n")
    bad = tmp_path / "bad.yaml"
    bad.write_text("kind: waypoints\nwaypoints: [{position: [0, .nan, 0]}]\n")
    r = subprocess.run(UPRIGHT + ["task", str(bad), "--address", address], capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "bad.yaml: waypoint #1: field 'position.1'" in r.stderr
    server = _server(tmp_path, address, 9)
    control = _control(tmp_path, address, "--goal", "0,0,0")
    _moving(server, 1.0)
    r = subprocess.run(UPRIGHT + ["task", str(circle), "--address", address], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr  # passed on, and refused by the controller (below)
    r = subprocess.run(UPRIGHT + ["task", str(hop), "--address", address], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    rc_s, s, err_s = _summary(server)
    rc_c, c, err_c = _summary(control, 30)
    assert rc_s == 0 and rc_c == 0 and s["goals"] == 2, (err_s, err_c)
    assert "task from message ignored: a ee_path task needs other weights" in err_c
    t = c["task"]
    assert t["kind"] == "waypoints" and t["waypoints_reached"] == 1 and t["time_to_complete_s"] < 6, t
    ev = read_run(c["log"]).frame("/runtime/events")
    assert list(ev["event"]) == ["task ignored", "task"]
    q = _joints(read_run(s["log"]).frame("/robot/state"), "q")
    start, end = robot.ee_pose(q[0])[0], robot.ee_pose(q[-1])[0]
    np.testing.assert_allclose(end - start, [0.0, 0.4, 0.0], atol=0.03)  # the offset from where it stood


def test_sim_realtime_follows_a_task(tmp_path):
    from click.testing import CliRunner

    from upright_cli.cli import main

    task = tmp_path / "two.yaml"
    task.write_text("kind: waypoints\nwaypoints:\n  - {position: [0.4, 0, 0], dwell: 0.2}\n"
                    "  - {position: [0.4, 0.4, 0], dwell: 0.2}\n")
    r = CliRunner().invoke(main, ["sim", "--realtime", "--task", str(task), "--duration", "7", "--out",
                                  str(tmp_path / "runs"), "--json"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)
    assert s["task"]["waypoints_reached"] == 2 and not s["dropped"] and s["goal_distance_m"] < 0.03
    ref = read_run(s["log"]).frame("/task/reference")  # the controller's, merged into the run's log
    assert len(ref) > 100 and np.array(ref["r_d"].iloc[0]).shape == (21, 3)
