"""`replay`: a real 1 s run (static scenario, so an obstacle exists) written to .rrd and read back
with the Rerun SDK's chunk reader, checking entity paths, the time index and logged values."""

from __future__ import annotations

import shutil

from pathlib import Path

import numpy as np
import pytest

rr = pytest.importorskip("rerun")

from upright_cli.errors import UprightError  # noqa: E402
from upright_cli.log import read_run  # noqa: E402
from upright_cli.replay import TIMELINE, default_rrd_path, replay  # noqa: E402


@pytest.fixture(scope="module")
def run_log(tmp_path_factory):
    from upright_cli.sim import SimOptions, run_simulation

    out = tmp_path_factory.mktemp("replay_runs")
    summary = run_simulation(SimOptions(duration=1.0, out=str(out), scenario="scenarios/static.yaml", name="replay"))
    return summary.log


@pytest.fixture(scope="module")
def recording(run_log, tmp_path_factory):
    rrd = tmp_path_factory.mktemp("rrd") / "x.rrd"
    assert replay(run_log, save=rrd) == rrd
    assert rrd.is_file() and rrd.stat().st_size > 0
    chunks = list(rr.chunk.RrdReader(rrd).stream())
    return rrd, chunks, read_run(run_log)


def _temporal(chunks, entity: str, component: str):
    """(times [s], values) of one component on the sim_time timeline, sorted by time."""
    import pyarrow as pa

    ts, vals = [], []
    for c in chunks:
        if c.entity_path != entity or c.is_static:
            continue
        rb = c.to_record_batch()
        if component not in rb.schema.names:
            continue
        ts.append(rb.column(TIMELINE).cast(pa.int64()).to_numpy() * 1e-9)
        vals.extend(rb.column(component).to_pylist())
    assert ts, f"no temporal {component} on {entity}"
    t = np.concatenate(ts)
    order = np.argsort(t, kind="stable")
    return t[order], [vals[i] for i in order]


def _static(chunks, entity: str) -> dict:
    """Every static component logged on ``entity``: name -> first row's value."""
    out = {}
    for c in chunks:
        if c.entity_path == entity and c.is_static:
            rb = c.to_record_batch()
            out.update({n: rb.column(n)[0].as_py() for n in rb.schema.names if not n.startswith("rerun.")})
    return out


def test_entity_paths(recording):
    rrd, chunks, run = recording
    paths = set(rr.chunk.RrdReader(rrd).stream().collect().schema().entity_paths())
    for p in ("/world/tray", "/world/objects/bottle", "/world/goal", "/world/obstacles/ball", "/world/ee_path",
              "/plots/error/bottle", "/plots/compute_ms", "/plots/slack"):
        assert p in paths, p
    links = {p.split("/")[3] for p in paths if p.startswith("/world/robot/")}
    assert {"base_link_mobile", "shoulder_link", "upper_arm_link", "forearm_link", "wrist_3_link"} <= links
    # the UR10 links carry their collision mesh, from the log itself, as a static asset: the
    # binary glTF of the collision STL the simulator loaded
    from upright_cli.robot import shared_robot
    from upright_cli.replay import collision_geometry
    from upright_cli.scene import glb_from_triangles
    from upright_cli.urdf import stl_triangles

    asset = _static(chunks, "/world/robot/forearm_link")
    stl = Path(collision_geometry(shared_robot().urdf_path)["forearm_link"][0][2].get("filename"))
    assert asset["Asset3D:media_type"] == ["model/gltf-binary"]
    assert bytes(asset["Asset3D:blob"][0]) == glb_from_triangles(stl_triangles(stl.read_bytes()))
    assert "Cylinders3D:radii" in _static(chunks, "/world/objects/bottle")  # the bottle is a cylinder


def test_time_index_covers_run(recording):
    _, chunks, run = recording
    stats = run.frame("/mpc/stats")
    t, _ = _temporal(chunks, "/plots/compute_ms", "Scalars:scalars")
    assert len(t) == len(stats) and 95 <= len(t) <= 101
    assert t[0] == pytest.approx(0.0, abs=1e-9) and t[-1] == pytest.approx(0.99, abs=0.011)
    tl, _ = _temporal(chunks, "/world/robot/wrist_3_link", "Transform3D:translation")
    np.testing.assert_allclose(tl, run.frame("/robot/state")["t"].to_numpy(), atol=1e-9)  # every step, none dropped


def test_values_match_log(recording):
    _, chunks, run = recording
    stats = run.frame("/mpc/stats").sort_values("t")
    k = 37
    t, v = _temporal(chunks, "/plots/compute_ms", "Scalars:scalars")
    assert t[k] == pytest.approx(stats["t"].iloc[k])
    assert v[k][0] == pytest.approx(stats["total_ms"].iloc[k], rel=1e-12)

    err = run.frame("/objects/error").sort_values("t")
    _, e = _temporal(chunks, "/plots/error/bottle", "Scalars:scalars")
    assert e[-1][0] == pytest.approx(err["error_m.bottle"].iloc[-1] * 1e3, rel=1e-12)  # in mm

    ee = run.frame("/ee/pose").sort_values("t")
    _, tr = _temporal(chunks, "/world/tray", "Transform3D:translation")
    np.testing.assert_allclose(tr[k][0], ee[["r_x", "r_y", "r_z"]].iloc[k].to_numpy(float), atol=1e-6)  # float32

    # robot links are posed by forward kinematics of the logged q: the tray frame from FK
    # sits on the logged (simulated) tray pose, and wrist_3_link matches pinocchio directly
    import pinocchio as pin

    from upright_cli.robot import shared_robot

    robot = shared_robot()
    q = run.frame("/robot/state")[[f"q_{i}" for i in range(9)]].to_numpy(float)[k]
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    _, w3 = _temporal(chunks, "/world/robot/wrist_3_link", "Transform3D:translation")
    np.testing.assert_allclose(w3[k][0], data.oMf[robot.model.getFrameId("wrist_3_link")].translation, atol=1e-6)
    np.testing.assert_allclose(data.oMf[robot.ee_frame_id].translation, tr[k][0], atol=1e-4)

    goal = _static(chunks, "/world/goal")["Points3D:positions"][0]
    np.testing.assert_allclose(goal, run.config["goal_w"], atol=1e-6)
    ball = _static(chunks, "/world/obstacles/ball")
    np.testing.assert_allclose(ball["Ellipsoids3D:centers"][0], [1.5, 1.17, 0.9], atol=1e-6)
    np.testing.assert_allclose(ball["Ellipsoids3D:half_sizes"][0], [0.2] * 3, atol=1e-6)

    # the EE path grows by one segment a step, from the point before to this step's point
    # (the view shows the segments up to the time cursor: test_ee_path_is_shown_up_to_the_cursor),
    # so the recording holds each point at most twice, not every point so far at every step
    _, strips = _temporal(chunks, "/world/ee_path", "LineStrips3D:strips")
    p = ee[["r_x", "r_y", "r_z"]].to_numpy(float)
    assert len(strips) == len(ee) and len(strips[0][0]) == 1
    np.testing.assert_allclose(strips[k][0], p[k - 1:k + 1], atol=1e-6)
    assert sum(len(s[0]) for s in strips) == 2 * len(ee) - 1


def test_default_saves_next_to_log_without_display(run_log, tmp_path, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("upright_cli.replay.has_display", lambda: False)
    log = tmp_path / "copy.mcap"
    shutil.copy(run_log, log)
    out = replay(log)
    assert out == default_rrd_path(log) == tmp_path / "copy.rrd" and out.is_file()
    first = rr.chunk.RrdReader(out).recordings()[0].recording_id
    assert replay(log) == out  # the LOG.rrd an earlier replay wrote is replaced
    assert rr.chunk.RrdReader(out).recordings()[0].recording_id != first
    # a second replay in the same process is a distinct recording
    ids = {rr.chunk.RrdReader(p).recordings()[0].recording_id for p in (out, replay(log, save=tmp_path / "b.rrd"))}
    assert len(ids) == 2


def test_not_a_run_log(tmp_path):
    bad = tmp_path / "notes.mcap"
    bad.write_text("not an mcap file\n")
    with pytest.raises(UprightError, match="not a readable MCAP"):
        replay(bad, save=tmp_path / "x.rrd")
    with pytest.raises(UprightError, match="cannot read"):
        replay(tmp_path / "missing.mcap", save=tmp_path / "x.rrd")


def test_mcap_without_robot_state(tmp_path):
    from mcap.writer import Writer

    other = tmp_path / "other.mcap"
    with open(other, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("x", "jsonschema", b"{}")
        cid = w.register_channel("/something", "json", sid)
        w.add_message(cid, 0, b"{}", 0)
        w.finish()
    with pytest.raises(UprightError, match="not an upright run log"):
        replay(other, save=tmp_path / "x.rrd")


def test_save_into_missing_directory(run_log, tmp_path):
    with pytest.raises(UprightError, match="does not exist"):
        replay(run_log, save=tmp_path / "no" / "x.rrd")


def test_thrown_ball_moves_in_the_recording(tmp_path):
    """A projectile run: the ball entity is posed over time from the logged true positions."""
    from upright_cli.sim import SimOptions, run_simulation

    log = run_simulation(SimOptions(duration=0.5, goal=(0.0, 0.0, 0.0), out=str(tmp_path),
                                    scenario="scenarios/throw_front.yaml")).log
    rrd = replay(log, save=tmp_path / "ball.rrd")
    chunks = list(rr.chunk.RrdReader(rrd).stream())
    t, tr = _temporal(chunks, "/world/obstacles/ball", "Transform3D:translation")
    poses = read_run(log).frame("/obstacles/pose")
    ball = poses[poses["frame"] == "ball"].sort_values("t")
    assert len(t) == len(ball) >= 40
    np.testing.assert_allclose(tr[-1][0], ball[["r_x", "r_y", "r_z"]].iloc[-1].to_numpy(), atol=1e-9)
    assert tr[0][0][0] - tr[-1][0][0] > 1.0  # flew over a metre toward the tray (-x)


def test_a_panda_run_replays_with_its_own_robot(tmp_path):
    """The log carries its robot file: replay rebuilds the 7-joint Panda, not the default robot."""
    from upright_cli.replay import run_robot
    from upright_cli.sim import SimOptions, run_simulation

    summary = run_simulation(SimOptions(robot="panda", goal=(0.2, 0.0, 0.0), duration=0.3, out=str(tmp_path)))
    run = read_run(summary.log)
    robot = run_robot(run)
    assert (robot.name, robot.nq) == ("panda", 7)
    rrd = replay(summary.log, save=tmp_path / "p.rrd")
    entities = {c.entity_path for c in rr.chunk.RrdReader(rrd).stream()}
    assert "/world/robot/panda_link7" in entities and not any("shoulder_link" in e for e in entities)
    # the link pose replayed at the last step is pinocchio's FK of the logged q
    t, vals = _temporal(list(rr.chunk.RrdReader(rrd).stream()), "/world/robot/panda_link7", "Transform3D:translation")
    q = run.frame("/robot/state")[[f"q_{i}" for i in range(7)]].to_numpy(float)
    import pinocchio as pin

    pin.framesForwardKinematics(robot.model, robot.data, q[-1])
    np.testing.assert_allclose(np.ravel(vals[-1]), robot.data.oMf[robot.model.getFrameId("panda_link7")].translation, atol=1e-6)


def test_a_log_replays_without_its_robot_file_or_urdf(tmp_path):
    """A user's own arm, URDF by path: once the robot file, the URDF and its meshes are gone,
    the log still replays with the robot drawn and posed, from its own /robot_description."""
    import pinocchio as pin
    import yaml

    from upright_cli.robot import shared_robot
    from upright_cli.replay import run_robot
    from upright_cli.robot_file import RobotFileError, example_robot_data_file
    from upright_cli.sim import SimOptions, run_simulation

    src, _ = example_robot_data_file("panda_description/urdf/panda.urdf", RobotFileError)
    mine = tmp_path / "mine"
    shutil.copytree(src.parents[1], mine / "panda_description")  # its meshes come along
    text = src.read_text().replace("package://example-robot-data/robots/panda_description/",
                                   "package://panda_description/")
    (mine / "panda_description" / "urdf" / "panda.urdf").write_text(text)
    raw = yaml.safe_load((Path(shared_robot("panda").description.source)).read_text())
    raw["arm"]["urdf"] = {"path": "panda_description/urdf/panda.urdf"}
    (mine / "arm.yaml").write_text(yaml.safe_dump(raw))
    robot = shared_robot(str(mine / "arm.yaml"))
    summary = run_simulation(SimOptions(robot=str(mine / "arm.yaml"), goal=(0.2, 0.0, 0.0), duration=0.3,
                                        out=str(tmp_path / "runs")))
    shutil.rmtree(mine)
    run = read_run(summary.log)
    with pytest.raises(UprightError):  # the robot file's way needs the URDF on this machine
        run_robot(run)
    rrd = replay(summary.log, save=tmp_path / "p.rrd")
    chunks = list(rr.chunk.RrdReader(rrd).stream())
    asset = _static(chunks, "/world/robot/panda_link7")
    assert asset["Asset3D:media_type"] == ["model/gltf-binary"] and len(asset["Asset3D:blob"][0]) > 1000
    _, vals = _temporal(chunks, "/world/robot/panda_link7", "Transform3D:translation")
    q = run.frame("/robot/state")[[f"q_{i}" for i in range(7)]].to_numpy(float)
    pin.framesForwardKinematics(robot.model, robot.data, q[-1])  # the model built while the URDF was there
    np.testing.assert_allclose(np.ravel(vals[-1]), robot.data.oMf[robot.model.getFrameId("panda_link7")].translation,
                               atol=1e-9)


def test_older_logs_draw_the_robot_from_its_file_and_both_ways_agree(run_log):
    """A log without /robot_description (older than the 3-D logs) falls back to its robot file;
    the two descriptions give the same links and the same link poses."""
    import pinocchio as pin

    from upright_cli.replay import viewed_robot

    from_log = viewed_robot(read_run(run_log))
    from_file = viewed_robot(read_run(run_log, topics=["/robot/state"]))
    assert set(from_log.shapes) == set(from_file.shapes) and from_log.model.nq == from_file.model.nq == 9
    assert any(g.get("filename", "").startswith("data:") for items in from_log.shapes.values() for _, _, g, _ in items)
    q = pin.randomConfiguration(from_file.model, -np.ones(9), np.ones(9))
    poses = []
    for robot in (from_log, from_file):
        data = robot.model.createData()
        pin.framesForwardKinematics(robot.model, data, q)
        poses.append(data.oMf[robot.model.getFrameId("wrist_3_link")].homogeneous)
    np.testing.assert_allclose(poses[0], poses[1], atol=1e-12)


def _copy_without(log, topic: str, out: Path) -> Path:
    """A copy of the MCAP ``log`` with every message on ``topic`` left out (as an older log)."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    with open(log, "rb") as f, open(out, "wb") as g:
        reader, writer = make_reader(f), Writer(g, use_chunking=False)
        writer.start()
        for m in reader.iter_metadata():
            writer.add_metadata(m.name, m.metadata)
        for a in reader.iter_attachments():
            writer.add_attachment(a.create_time, a.log_time, a.name, a.media_type, a.data)
        ids: dict[int, int] = {}
        for schema, channel, msg in reader.iter_messages(log_time_order=False):
            if channel.topic == topic:
                continue
            if channel.id not in ids:
                sid = writer.register_schema(schema.name, schema.encoding, schema.data)
                ids[channel.id] = writer.register_channel(channel.topic, channel.message_encoding, sid)
            writer.add_message(ids[channel.id], msg.log_time, msg.data, msg.publish_time)
        writer.finish()
    return out


def test_a_log_without_robot_description_replays_from_its_robot_file(recording, tmp_path):
    """Streamed, a log without /robot_description draws the robot from its robot file: the
    same links, posed as from the log's own description."""
    rrd, chunks, run = recording
    older = replay(_copy_without(run.path, "/robot_description", tmp_path / "older.mcap"), save=tmp_path / "o.rrd")
    links = {e for e in _chunk_rows(rrd) if e.startswith("/world/robot/")}
    assert links == {e for e in _chunk_rows(older) if e.startswith("/world/robot/")} and len(links) == 10
    _, want = _temporal(chunks, "/world/robot/wrist_3_link", "Transform3D:translation")
    t, got = _temporal(list(rr.chunk.RrdReader(older).stream()), "/world/robot/wrist_3_link", "Transform3D:translation")
    assert len(t) == 100
    np.testing.assert_allclose(np.ravel(got), np.ravel(want), atol=1e-9)


def test_a_cut_off_log_replays_up_to_its_last_complete_record(recording, tmp_path):
    """A killed run's log (cut off mid-record, no summary) replays the steps it holds."""
    rrd, _, run = recording
    data = Path(run.path).read_bytes()
    cut = tmp_path / "killed.mcap"
    cut.write_bytes(data[: len(data) * 6 // 10 + 7])  # some way into a record
    rows = {e: sum(n) for e, n in _chunk_rows(replay(cut, save=tmp_path / "k.rrd")).items()}
    steps = len(read_run(cut).frame("/robot/state"))
    assert 30 < steps < 100 and rows["/world/robot/wrist_3_link"] == steps
    assert set(rows) == set(_chunk_rows(rrd))


# ---- the .rrd written: never through a link, never over someone else's file, whole or not at all ----


def _files(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def test_save_refuses_a_link_and_a_file_it_did_not_write(run_log, tmp_path):
    victim = tmp_path / "notes.txt"
    victim.write_text("mine\n")
    link = tmp_path / "r.rrd"
    link.symlink_to(victim)
    with pytest.raises(UprightError, match=r"r\.rrd: is a symbolic link; refusing to write through or replace it"):
        replay(run_log, save=link)
    assert link.is_symlink() and victim.read_text() == "mine\n"
    other = tmp_path / "other.rrd"
    other.write_bytes(b"RRF not a recording")
    with pytest.raises(UprightError, match=r"other\.rrd: exists and was not written by upright; refusing to overwrite"):
        replay(run_log, save=other)
    assert other.read_bytes() == b"RRF not a recording"
    assert _files(tmp_path) == ["notes.txt", "other.rrd", "r.rrd"]  # no temporary file left


def test_cli_refuses_an_existing_file_in_one_line(run_log, tmp_path):
    from click.testing import CliRunner

    from upright_cli.cli import main

    mine = tmp_path / "run.rrd"
    mine.write_text("my notes\n")
    r = CliRunner().invoke(main, ["replay", str(run_log), "--save", str(mine), "--no-spawn"])
    assert r.exit_code == 2, r.output
    assert r.output.strip().splitlines() == [f"Error: {mine}: exists and was not written by upright; refusing to "
                                             "overwrite it (remove it or choose another name)"]
    assert mine.read_text() == "my notes\n"


def test_a_recording_is_replaced_whole_or_not_at_all(run_log, tmp_path):
    """A recording replay wrote is replaced; a replay that fails half-way (a corrupt message at
    t = 0.5 s) leaves the old one as it was, and no temporary file."""
    import re

    from upright_cli.log import CorruptLog
    from upright_cli.replay import RRD_MAGIC

    out = tmp_path / "r.rrd"
    replay(run_log, save=out)
    assert out.read_bytes()[:4] == RRD_MAGIC
    replay(run_log, save=out)
    before = out.read_bytes()
    data = bytearray(Path(run_log).read_bytes())
    i = data.index(b'{"t":0.5,"q":[')  # /robot/state half-way (the same length, so the MCAP stays valid)
    data[i + len(b'{"t":0.5,"q":')] = ord("{")
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(CorruptLog) as e:  # the chunk's CRC no longer matches its bytes
        replay(bad, save=out)
    assert re.fullmatch(rf"{re.escape(str(bad))}: corrupt: CRC mismatch in chunk at offset \d+", str(e.value))
    assert out.read_bytes() == before and _files(tmp_path) == ["bad.mcap", "r.rrd"]


def _without_crcs(data: bytes) -> bytes:
    """The log with its chunk and data-section CRCs zeroed (MCAP's "none recorded", as in older
    logs), so that a test can change a message's content and still have a well-formed log."""
    import struct

    out = bytearray(data)
    i = 8  # after the magic
    while i < len(out):
        op, length = out[i], struct.unpack_from("<Q", out, i + 1)[0]
        if op == 0x06:  # Chunk: start, end, uncompressed size (8 each), then the CRC
            out[i + 9 + 24:i + 9 + 28] = bytes(4)
        elif op == 0x0F:  # DataEnd: the data section's CRC
            out[i + 9:i + 13] = bytes(4)
            break
        i += 9 + length
    return bytes(out)


def test_non_finite_joint_positions_are_bad_input(run_log, tmp_path):
    """A null (a NaN the log could not hold) among q is reported, not drawn."""
    import re

    from upright_cli.errors import FileError

    data = Path(run_log).read_bytes()
    m = re.search(rb'\{"t":0\.3,"q":\[(-?[0-9.e+-]+),', data)
    number = m.group(1)
    bad = tmp_path / "null.mcap"
    bad.write_bytes(_without_crcs(data[:m.start(1)] + b"null".ljust(len(number)) + data[m.end(1):]))
    with pytest.raises(FileError, match=r"null\.mcap: message on '/robot/state' at t = 0\.300 s: field 'q': expected "
                                        r"the 9 finite joint positions of robot 'thing' \(got entry 0 is null\)$"):
        replay(bad, save=tmp_path / "x.rrd")
    assert not (tmp_path / "x.rrd").exists()


# ---- names: one object, one entity -------------------------------------------------------------


def test_an_object_named_with_a_slash_is_one_entity(tmp_path):
    """Object names may hold '/' (the arrangement schema allows any non-empty name): escaped,
    'a/b' is the single entity world/objects/a\\/b, posed every step, not 'a' with a child 'b'."""
    from upright_cli.sim import SimOptions, run_simulation

    text = Path("arrangements/bottle.yaml").read_text().replace("name: bottle", "name: a/b")
    arrangement = tmp_path / "slash.yaml"
    arrangement.write_text(text.replace("[tray, bottle]", "[tray, a/b]"))
    log = run_simulation(SimOptions(duration=0.3, arrangement=str(arrangement), out=str(tmp_path))).log
    rrd = replay(log, save=tmp_path / "slash.rrd")
    rows = {e: sum(n) for e, n in _chunk_rows(rrd).items()}
    entities = {c.entity_path for c in rr.chunk.RrdReader(rrd).stream()}
    poses = read_run(log).frame("/objects/pose")
    assert rows["/world/objects/a\\/b"] == (poses["frame"] == "a/b").sum() == 30
    assert "/plots/error/a\\/b" in rows
    assert not any(e.startswith(("/world/objects/a/", "/plots/error/a/")) for e in entities)
    assert "Cylinders3D:radii" in _static(list(rr.chunk.RrdReader(rrd).stream()), "/world/objects/a\\/b")


# ---- memory: the log is streamed, not held ---------------------------------------------------


@pytest.fixture(scope="module")
def longer_log(tmp_path_factory):
    """A run twice as long as ``run_log``, otherwise the same."""
    from upright_cli.sim import SimOptions, run_simulation

    out = tmp_path_factory.mktemp("replay_longer")
    return run_simulation(SimOptions(duration=2.0, out=str(out), scenario="scenarios/static.yaml", name="longer")).log


def _python_peak(f) -> int:
    """The largest Python heap (numpy arrays and pandas frames included) while ``f()`` runs [bytes]."""
    import tracemalloc

    tracemalloc.start()
    try:
        f()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_memory_does_not_grow_with_the_run(run_log, longer_log, tmp_path, monkeypatch):
    """With batches of 50 rows, replaying a 2 s run needs no more memory than a 1 s run: what is
    held is one batch per entity, not the log (reading the log whole held ~2 MB per simulated
    second in pandas frames, and the EE path's strips grew as the square of the run)."""
    monkeypatch.setattr("upright_cli.replay.BATCH_ROWS", 50, raising=False)
    replay(run_log, save=tmp_path / "warm.rrd")  # the lazy imports' allocations, outside the measurement
    short = _python_peak(lambda: replay(run_log, save=tmp_path / "1.rrd"))
    long = _python_peak(lambda: replay(longer_log, save=tmp_path / "2.rrd"))
    assert long - short < 0.3e6, (short, long)


def _chunk_rows(rrd) -> dict[str, list[int]]:
    """Rows of each temporal chunk of the recording, per entity."""
    out: dict[str, list[int]] = {}
    for c in rr.chunk.RrdReader(rrd).stream():
        if not c.is_static:
            out.setdefault(c.entity_path, []).append(c.to_record_batch().num_rows)
    return out


def test_rows_are_sent_in_bounded_batches(recording, tmp_path):
    """Each entity's rows go out in batches (one chunk each) of at most ``batch``; the recording
    holds the same rows as one sent whole."""
    rrd, _, _ = recording
    whole, batched = _chunk_rows(rrd), _chunk_rows(replay(recording[2].path, save=tmp_path / "b.rrd", batch=30))
    assert set(whole) == set(batched) and len(whole) > 15
    assert {e: sum(n) for e, n in whole.items()} == {e: sum(n) for e, n in batched.items()}
    assert max(max(n) for n in batched.values()) == 30
    assert batched["/world/robot/wrist_3_link"] == [30, 30, 30, 10]  # the 1 s run's 100 steps


def test_ee_path_is_shown_up_to_the_cursor(recording):
    """The blueprint shows the EE path's segments from t = 0 (unbounded start) up to the time
    cursor (cursor-relative 0), so the path drawn grows as time advances."""
    rrd = recording[0]
    reader = rr.chunk.RrdReader(rrd)
    ranges = []
    for c in reader.stream(store=reader.blueprints()[0]):
        if c.entity_path.endswith("/overrides/world/ee_path/visualizers"):
            rb = c.to_record_batch()
            ranges += rb.column("VisibleTimeRanges:ranges").to_pylist()
    assert ranges == [[{"timeline": TIMELINE, "range": {"start": None, "end": 0}}]]


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/status").is_file(), reason="reads the peak RSS from /proc")
def test_peak_rss_of_a_replay_does_not_grow_with_the_run(tmp_path):
    """Peak resident memory of ``upright replay --save`` in a fresh process, a 1 s and a 12 s
    run: the difference (Rerun's own buffers included) stays within 25 MB. Reading the log
    whole needed ~41 MB more for 10 s than for 1 s, and ~1 GB more for 60 s."""
    import subprocess
    import sys

    from upright_cli.sim import SimOptions, run_simulation

    # VmHWM: the peak RSS of the process's own memory since exec (getrusage's ru_maxrss would
    # count the forked copy of this test process too)
    code = ("import sys; from upright_cli.cli import main\n"
            "try:\n    main(sys.argv[1:])\nexcept SystemExit:\n    pass\n"
            "print(next(ln for ln in open('/proc/self/status') if ln.startswith('VmHWM')).split()[1])")
    rss = []
    for duration in (1.0, 12.0):
        log = Path(run_simulation(SimOptions(duration=duration, out=str(tmp_path), name=f"d{duration:g}")).log)
        out = subprocess.run([sys.executable, "-c", code, "replay", str(log), "--save", str(log.with_suffix(".rrd")),
                              "--no-spawn"], capture_output=True, text=True, check=True)
        rss.append(int(out.stdout.split()[-1]) * 1024)  # [bytes] (the file says kB)
    assert rss[1] - rss[0] < 25e6, rss
