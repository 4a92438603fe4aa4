"""The run log's 3-D content for Foxglove (upright_cli.log, upright_cli.scene): real short runs
read back with the official ``mcap`` reader, checking schemas, counts and values, and the
layout file in docs/foxglove against the topics a run writes."""

from __future__ import annotations

import base64
import json
import struct
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from upright_cli.log import read_run
from upright_cli.scene import glb_from_triangles
from upright_cli.sim import SimOptions, run_simulation

ROOT = Path(__file__).resolve().parent.parent
LAYOUT = ROOT / "docs" / "foxglove" / "upright-layout.json"
#: The 3-D topics: schema name of each (all JSON with JSON Schemas).
SCHEMA_OF = {"/robot_description": "std_msgs/String", "/robot/tf_static": "foxglove.FrameTransforms",
             "/robot/tf": "foxglove.FrameTransforms", "/scene": "foxglove.SceneUpdate"}
MOVING = ("base_x", "base_y", "base_yaw", "shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
          "wrist_1_joint", "wrist_2_joint", "wrist_3_joint")
#: A scenario with one of each kind of obstacle: a sudden one appears at 0.1 s, inside the run.
SCENARIO = """\
obstacles:
  - {name: pillar, position: [1.5, 1.17, 0.9], radius: 0.2}
sudden:
  - {name: box, radius: 0.15, position: null, moves_to: [1.0, 2.2, 1.0], at: 0.1}
projectiles:
  - name: ball
    radius: 0.1
    mass: 0.27
    launch_time: 0.0
    position: [2.5, 0.0, 0.0]
    velocity: [-3.33, 0.0, 3.7]
    visible_above: 1.0
    measurement_noise: 0.005
"""


def _messages(path, topic):
    """(log time [s], decoded JSON) of every message on ``topic``, with the official reader."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return [(m.log_time * 1e-9, json.loads(m.data)) for _, _, m in make_reader(f).iter_messages(topics=[topic])]


def _stamp(msg) -> float:
    return msg["timestamp"]["sec"] + msg["timestamp"]["nsec"] * 1e-9


def _matrix(tf) -> np.ndarray:
    """Homogeneous 4x4 of a FrameTransform dict (child frame in the parent frame)."""
    M = np.eye(4)
    q = tf["rotation"]
    M[:3, :3] = Rotation.from_quat([q["x"], q["y"], q["z"], q["w"]]).as_matrix()
    M[:3, 3] = [tf["translation"][k] for k in "xyz"]
    return M


def _parse_glb(blob: bytes) -> np.ndarray:
    """Triangles (T, 3, 3) of a single-mesh binary glTF, read per the glTF 2.0 container layout,
    in glTF's y-up coordinates."""
    magic, version, length = struct.unpack_from("<III", blob, 0)
    assert (magic, version, length) == (0x46546C67, 2, len(blob))
    json_len, json_type = struct.unpack_from("<II", blob, 12)
    assert json_type == 0x4E4F534A and json_len % 4 == 0
    doc = json.loads(blob[20:20 + json_len])
    bin_len, bin_type = struct.unpack_from("<II", blob, 20 + json_len)
    assert bin_type == 0x004E4942 and bin_len % 4 == 0
    binary = blob[28 + json_len:28 + json_len + bin_len]
    prim = doc["meshes"][0]["primitives"][0]
    acc_p, acc_i = doc["accessors"][prim["attributes"]["POSITION"]], doc["accessors"][prim["indices"]]
    assert acc_p["componentType"] == 5126 and acc_p["type"] == "VEC3"
    view_p, view_i = doc["bufferViews"][acc_p["bufferView"]], doc["bufferViews"][acc_i["bufferView"]]
    pos = np.frombuffer(binary, "<f4", count=3 * acc_p["count"], offset=view_p["byteOffset"]).reshape(-1, 3)
    np.testing.assert_array_equal(pos.min(axis=0), acc_p["min"])
    np.testing.assert_array_equal(pos.max(axis=0), acc_p["max"])
    idx = np.frombuffer(binary, {5123: "<u2", 5125: "<u4"}[acc_i["componentType"]], count=acc_i["count"],
                        offset=view_i["byteOffset"])
    return pos[idx].reshape(-1, 3, 3)


def _from_gltf(tri: np.ndarray) -> np.ndarray:
    """glTF y-up (x, z, -y) back to the URDF's z-up (x, y, z)."""
    return np.stack([tri[..., 0], -tri[..., 2], tri[..., 1]], axis=-1)


def _stl(path) -> np.ndarray:
    data = Path(path).read_bytes()
    n = struct.unpack_from("<I", data, 80)[0]
    rec = np.frombuffer(data, np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]), count=n, offset=84)
    return rec["v"]


@pytest.fixture(scope="module")
def free_run(tmp_path_factory):
    """0.3 s of the default run (bottle, robust, free space): 30 control steps."""
    out = tmp_path_factory.mktemp("log_free")
    return run_simulation(SimOptions(duration=0.3, out=str(out)))


@pytest.fixture(scope="module")
def scenario_run(tmp_path_factory):
    """0.2 s of the wedge arrangement among a static obstacle, a sudden one and a thrown ball."""
    out = tmp_path_factory.mktemp("log_scenario")
    sc = out / "mixed.yaml"
    sc.write_text(SCENARIO)
    return run_simulation(SimOptions(arrangement="wedge", duration=0.2, scenario=str(sc), out=str(out)))


def test_3d_channels_are_json_with_foxglove_schemas(free_run):
    from mcap.reader import make_reader

    with open(free_run.log, "rb") as f:
        summary = make_reader(f).get_summary()
    channels = {c.topic: c for c in summary.channels.values()}
    for topic, name in SCHEMA_OF.items():
        ch = channels[topic]
        schema = summary.schemas[ch.schema_id]
        assert ch.message_encoding == "json" and schema.encoding == "jsonschema" and schema.name == name
        assert json.loads(schema.data)["title"] == name
    sc = json.loads(summary.schemas[channels["/scene"].schema_id].data)
    entity = sc["properties"]["entities"]["items"]["properties"]
    assert {"frame_id", "id", "frame_locked", "lifetime", "cubes", "spheres", "cylinders", "triangles"} <= set(entity)
    tf = json.loads(summary.schemas[channels["/robot/tf"].schema_id].data)
    assert tf["properties"]["transforms"]["items"]["title"] == "foxglove.FrameTransform"


def test_robot_description_is_the_simulated_urdf_with_its_meshes_inside(free_run):
    """The attachment is the file the simulator loaded; the topic's copy has the same links and
    joints, and each UR10 link shows its collision STL, embedded as glTF, corner for corner."""
    from mcap.reader import make_reader

    from upright_cli.robot import shared_robot

    with open(free_run.log, "rb") as f:
        attachments = {a.name: a for a in make_reader(f).iter_attachments()}
    robot = shared_robot()
    sim_urdf = attachments["robot.urdf"].data.decode()
    assert sim_urdf == robot.urdf_path.read_text() and attachments["robot.urdf"].media_type == "application/xml"
    (t, msg), = _messages(free_run.log, "/robot_description")
    assert t == 0.0
    shown, simulated = ET.fromstring(msg["data"]), ET.fromstring(sim_urdf)

    def joints(r):
        return [(j.get("name"), j.get("type"), j.find("parent").get("link"), j.find("child").get("link"),
                 j.find("origin").attrib) for j in r.findall("joint")]

    links = [link.get("name") for link in simulated.findall("link")]
    assert [link.get("name") for link in shown.findall("link")] == links
    assert {"world", "base_link_mobile", "shoulder_link", "wrist_3_link", "tray"} <= set(links)
    assert joints(shown) == joints(simulated)
    assert [j.get("name") for j in shown.findall("joint") if j.get("type") != "fixed"] == list(MOVING)

    stl_meshes = 0
    for link in simulated.findall("link"):
        paths = [m.get("filename") for m in link.findall("collision/geometry/mesh")]
        urls = [m.get("filename") for m in shown.find(f"link[@name='{link.get('name')}']").iter("mesh")]
        assert len(urls) == len(paths)
        for path, url in zip(paths, urls):
            prefix = "data:model/gltf-binary;base64,"
            assert url.startswith(prefix)
            tri = _from_gltf(_parse_glb(base64.b64decode(url[len(prefix):])))
            np.testing.assert_array_equal(tri, _stl(path))
            stl_meshes += 1
    assert stl_meshes == 7  # base, shoulder, upper arm, forearm, wrists 1-3
    assert all(m.get("filename").startswith("data:") for m in shown.iter("mesh"))  # no file of this machine


def test_glb_holds_the_triangles_it_was_given():
    """A tetrahedron (4 corners, 4 faces) in and out: corners stored once, faces in order."""
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 2, 0], [0, 0, 3]], np.float32)
    tri = v[[[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]]
    blob = glb_from_triangles(tri)
    assert len(blob) % 4 == 0
    np.testing.assert_array_equal(_from_gltf(_parse_glb(blob)), tri)
    doc = json.loads(blob[20:20 + struct.unpack_from("<I", blob, 12)[0]])
    assert doc["accessors"][0]["count"] == 4 and doc["accessors"][1]["count"] == 12
    np.testing.assert_array_equal(doc["accessors"][0]["max"], [1, 3, 0])  # glTF (x, z, -y)


def test_link_transforms_at_every_control_step(free_run):
    state = _messages(free_run.log, "/robot/state")
    tf = _messages(free_run.log, "/robot/tf")
    assert len(state) == len(tf) == 30 and [t for t, _ in tf] == [t for t, _ in state]
    joints = {j.get("name"): (j.find("parent").get("link"), j.find("child").get("link"))
              for j in ET.fromstring(_messages(free_run.log, "/robot_description")[0][1]["data"]).findall("joint")}
    for t, msg in tf:
        pairs = [(x["parent_frame_id"], x["child_frame_id"]) for x in msg["transforms"]]
        assert pairs == [joints[n] for n in MOVING]
        assert all(_stamp(x) == pytest.approx(t, abs=1e-9) for x in msg["transforms"])
    (t0, static), = _messages(free_run.log, "/robot/tf_static")
    fixed = [joints[n] for n in joints if n not in MOVING]
    assert t0 == 0.0 and [(x["parent_frame_id"], x["child_frame_id"]) for x in static["transforms"]] == fixed
    # a revolute joint turns about its axis: base_yaw stays a pure rotation about z
    for _, msg in tf:
        yaw = msg["transforms"][2]["rotation"]
        assert yaw["x"] == 0.0 and yaw["y"] == 0.0


def test_tray_from_the_link_transforms_is_where_the_simulator_measures_it(free_run):
    """Composing world -> ... -> tray from /robot/tf (pinocchio on the logged q) and
    /robot/tf_static lands on /ee/pose (PyBullet's own link state) at every step."""
    static = {x["child_frame_id"]: x for x in _messages(free_run.log, "/robot/tf_static")[0][1]["transforms"]}
    ee = {round(t, 6): msg for t, msg in _messages(free_run.log, "/ee/pose")}
    steps = _messages(free_run.log, "/robot/tf")
    for t, msg in steps:
        by_child = static | {x["child_frame_id"]: x for x in msg["transforms"]}
        M, frame = np.eye(4), "tray"
        while frame != "world":
            M = _matrix(by_child[frame]) @ M
            frame = by_child[frame]["parent_frame_id"]
        measured = ee[round(t, 6)]
        assert measured["parent_frame_id"] == "world" and measured["child_frame_id"] == "tray_measured"
        E = _matrix(measured)
        assert np.linalg.norm(M[:3, 3] - E[:3, 3]) < 1e-5
        assert Rotation.from_matrix(M[:3, :3].T @ E[:3, :3]).magnitude() < 1e-5
    # the tray moved during the run, so the comparison was not of one pose only
    first, last = (_matrix(ee[round(steps[k][0], 6)])[:3, 3] for k in (0, -1))
    assert np.linalg.norm(last - first) > 1e-3


def test_scene_has_tray_object_and_goal_on_moving_frames(free_run):
    (t, scene), = _messages(free_run.log, "/scene")
    entities = {e["id"]: e for e in scene["entities"]}
    assert t == 0.0 and set(entities) == {"tray", "object/bottle", "goal"} and scene["deletions"] == []
    tray = entities["tray"]
    assert tray["frame_id"] == "tray" and tray["frame_locked"]
    assert tray["cubes"][0]["size"] == {"x": 0.285, "y": 0.285, "z": 0.02}
    assert tray["cubes"][0]["pose"]["position"]["z"] == pytest.approx(-0.01)
    bottle = entities["object/bottle"]
    assert bottle["frame_id"] == "bottle" and bottle["frame_locked"] and not bottle["cubes"]
    assert bottle["cylinders"][0]["size"] == pytest.approx({"x": 0.07, "y": 0.07, "z": 0.255})
    goal = entities["goal"]["spheres"][0]["pose"]["position"]
    assert [goal[k] for k in "xyz"] == pytest.approx(read_run(free_run.log).config["goal_w"])
    # every frame an entity rides is moved by a logged transform
    posed = {m["child_frame_id"] for _, m in _messages(free_run.log, "/objects/pose")}
    posed |= {x["child_frame_id"] for _, m in _messages(free_run.log, "/robot/tf_static") for x in m["transforms"]}
    assert {"tray", "bottle"} <= posed


def test_scene_with_obstacles_and_a_thrown_ball(scenario_run):
    (_, scene), = _messages(scenario_run.log, "/scene")
    entities = {e["id"]: e for e in scene["entities"]}
    run = read_run(scenario_run.log)
    obstacles = run.config["obstacles"]
    objects = [b for b in run.frame("/objects/pose")["frame"].unique()]
    assert sorted(objects) == ["block", "wedge"]
    assert len(entities) == 1 + len(objects) + len(obstacles) + 1  # tray, objects, obstacles, goal
    kinds = {o["name"]: (o["kind"], o["radius"]) for o in obstacles}
    assert kinds == {"pillar": ("static", 0.2), "box": ("sudden", 0.15), "ball": ("projectile", 0.1)}
    for name, (kind, radius) in kinds.items():
        e = entities[f"obstacle/{name}"]
        assert e["frame_id"] == name and e["frame_locked"] and e["metadata"] == [{"key": "kind", "value": kind}]
        assert e["spheres"][0]["size"] == pytest.approx({k: 2 * radius for k in "xyz"})
    assert entities["object/block"]["cubes"][0]["size"] == pytest.approx({"x": 0.103, "y": 0.09, "z": 0.038})
    # the wedge: a closed prism of 8 triangles, each wound counter-clockwise seen from outside
    points = entities["object/wedge"]["triangles"][0]["points"]
    tri = np.array([[p[k] for k in "xyz"] for p in points]).reshape(-1, 3, 3)
    assert tri.shape == (8, 3, 3)
    np.testing.assert_allclose(tri.reshape(-1, 3).max(axis=0), [0.075, 0.075, 0.0401924 / 2], atol=1e-9)
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    assert (np.einsum("ij,ij->i", normal, tri.mean(axis=1) - tri.reshape(-1, 3).mean(axis=0)) > 0).all()
    # the obstacles' frames: the pillar and the ball from the start, the box once it appears
    poses = run.frame("/obstacles/pose")
    first = poses.groupby("frame")["t"].min()
    assert first["pillar"] == 0.0 and first["ball"] == 0.0 and first["box"] == pytest.approx(0.1)


def test_layout_shows_the_logged_topics(free_run):
    """The layout parses, every panel of the arrangement is configured, the 3D panel shows the
    robot description and scene in the world frame, and every plotted path is a field of a
    message of the log."""
    layout = json.loads(LAYOUT.read_text())
    config = layout["configById"]

    def panels(node):
        return [node] if isinstance(node, str) else panels(node["first"]) + panels(node["second"])

    ids = panels(layout["layout"])
    assert sorted(ids) == sorted(config) and {i.split("!")[0] for i in ids} == {"3D", "Plot"}
    three_d = config["3D!upright"]
    assert three_d["followTf"] == "world" and three_d["fixedFrame"] == "world"
    assert three_d["scene"]["meshUpAxis"] == "z_up"
    assert all(three_d["topics"][t]["visible"] for t in ("/robot_description", "/scene"))
    from mcap.reader import make_reader

    with open(free_run.log, "rb") as f:
        logged = {c.topic for c in make_reader(f).get_summary().channels.values()}
    assert set(three_d["topics"]) <= logged
    paths = [p["value"] for i in ids if i.startswith("Plot!") for p in config[i]["paths"]]
    assert len(paths) == 3
    for path in paths:
        topic = next(t for t in sorted(logged, key=len, reverse=True) if path.startswith(t + "."))
        value = _messages(free_run.log, topic)[-1][1]
        for key in path[len(topic) + 1:].split("."):
            value = value[key]
        assert isinstance(value, float)


def test_every_log_records_its_schema_and_a_newer_one_is_refused(tmp_path):
    from upright_cli.errors import UprightError
    from upright_cli.log import LOG_SCHEMA, RunLogWriter, read_run

    with RunLogWriter(tmp_path / "now.mcap") as w:
        w.write("/run/summary", 0.0, {"sim_s": 0.0})
    assert read_run(tmp_path / "now.mcap").log_schema == LOG_SCHEMA == 2
    for value, problem in ((LOG_SCHEMA + 1, "newer than this upright reads"), ("x", "expected a version number")):
        with RunLogWriter(tmp_path / f"{value}.mcap") as w:
            w.metadata("upright", {"log_schema": value})  # the later record is the one read
        with pytest.raises(UprightError, match=problem):
            read_run(tmp_path / f"{value}.mcap")


def test_a_summary_read_of_a_complete_log_uses_its_index_and_equals_the_full_read(free_run, monkeypatch):
    """read_run(topics=()) of a complete log comes from the metadata index (no message is
    decoded) and gives what reading every record gives."""
    import upright_cli.log as log

    path = free_run.log
    full = read_run(path, topics=None)
    calls = []
    indexed = log._read_indexed
    monkeypatch.setattr(log, "_read_indexed", lambda *a: calls.append(indexed(*a)) or calls[-1])
    fast = read_run(path, topics=())
    assert len(calls) == 1 and calls[0] is fast  # the index answered
    assert fast.summary == full.summary and fast.config == full.config
    assert fast.attachments == full.attachments and fast.complete and fast.log_schema == full.log_schema


def test_a_cut_off_log_or_one_without_the_summary_copy_is_read_through(free_run, tmp_path):
    data = Path(free_run.log).read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])  # no footer, no index: the stream read's answer
    run = read_run(cut, topics=())
    assert not run.complete and run.summary is None and run.config == read_run(free_run.log, topics=()).config
    # a log of a version that did not copy the summary into the metadata: the message's
    from mcap.reader import make_reader
    from mcap.writer import Writer

    old = tmp_path / "old.mcap"
    with open(free_run.log, "rb") as f, open(old, "wb") as g:
        reader = make_reader(f)
        w = Writer(g, use_chunking=False)
        w.start(profile="", library="upright")
        for m in reader.iter_metadata():
            if m.name != "summary":
                w.add_metadata(m.name, m.metadata)
        channels = {}
        for schema, channel, message in reader.iter_messages(topics=["/run/summary"]):
            if channel.id not in channels:
                sid = w.register_schema(schema.name, schema.encoding, schema.data)
                channels[channel.id] = w.register_channel(channel.topic, channel.message_encoding, sid)
            w.add_message(channels[channel.id], message.log_time, message.data, message.publish_time)
        w.finish()
    run = read_run(old, topics=())
    assert run.complete and run.summary == read_run(free_run.log, topics=()).summary


def test_a_seven_joint_robots_messages_fit_their_channels_schemas(tmp_path):
    """Joint vectors have as many entries as the robot has joints: a Panda log's state and
    command messages (7 joints) must not break the sizes their JSON schemas declare."""
    from mcap.reader import make_reader

    s = run_simulation(SimOptions(robot="panda", goal=(0.1, 0.0, 0.0), duration=0.2, out=str(tmp_path)))
    with open(s.log, "rb") as f:
        checked = 0
        for schema, channel, message in make_reader(f).iter_messages(topics=["/robot/state", "/robot/command"]):
            props = json.loads(schema.data)["properties"]
            data = json.loads(message.data)
            for key, spec in props.items():
                if spec.get("type") == "array" and key in data:
                    assert len(data[key]) == 7, (channel.topic, key)
                    assert spec.get("minItems", 0) <= 7 <= spec.get("maxItems", 7), (channel.topic, key, spec)
                    checked += 1
    assert checked == 20 * 3 + 20 * 3  # q, v, a and v, a, u of 20 control steps


# ------------------------------------------------------------------------------------------------
# CRCs: the log's chunks, data section and summary section are checked when it is read
# ------------------------------------------------------------------------------------------------


def _chunks(path):
    """The chunk indexes of a finished log (offset and length of each chunk record)."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return make_reader(f).get_summary().chunk_indexes


def _flipped(src, dst, offset, mask=0xFF):
    data = bytearray(Path(src).read_bytes())
    data[offset] ^= mask
    Path(dst).write_bytes(bytes(data))
    return dst


def test_a_run_log_is_chunked_with_crcs(free_run):
    """One chunk per control step (the writer flushes each), every one with its CRC, and the
    data and summary CRCs in the file."""
    from mcap.stream_reader import StreamReader
    from mcap.records import Chunk, DataEnd, Footer

    with open(free_run.log, "rb") as f:
        recs = list(StreamReader(f, emit_chunks=True).records)
    chunks = [r for r in recs if isinstance(r, Chunk)]
    assert len(chunks) >= 30 and all(c.uncompressed_crc != 0 for c in chunks)
    assert next(r for r in recs if isinstance(r, DataEnd)).data_section_crc != 0
    assert next(r for r in recs if isinstance(r, Footer)).summary_crc != 0


@pytest.mark.parametrize("topics", [None, ()], ids=["read through", "through the index"])
def test_a_flipped_byte_in_a_chunk_is_corrupt_both_ways(free_run, tmp_path, topics):
    """A byte flipped in the middle of a step's messages: both ways of reading the log say
    where (the fast metadata path used to call it complete: it read no chunk)."""
    from upright_cli.log import CorruptLog

    chunk = _chunks(free_run.log)[len(_chunks(free_run.log)) // 2]
    bad = _flipped(free_run.log, tmp_path / "flip.mcap", chunk.chunk_start_offset + chunk.chunk_length // 2)
    with pytest.raises(CorruptLog, match=f"corrupt: CRC mismatch in chunk at offset {chunk.chunk_start_offset}$"):
        read_run(bad, topics=topics)


def test_damage_outside_the_chunks_is_found_by_the_data_and_summary_crcs(free_run, tmp_path):
    from upright_cli.log import CorruptLog, _tail

    with open(free_run.log, "rb") as f:
        tail = _tail(f)
    first = _chunks(free_run.log)[0].chunk_start_offset
    meta = Path(free_run.log).read_bytes().index(b"log_schema")  # the 'upright' metadata, before any chunk
    assert meta < first
    bad = _flipped(free_run.log, tmp_path / "meta.mcap", meta, 0x20)  # still a readable record: "Log_schema"
    for topics in (None, ()):
        with pytest.raises(CorruptLog, match="CRC mismatch in the data section"):
            read_run(bad, topics=topics)
    bad = _flipped(free_run.log, tmp_path / "meta2.mcap", meta + 1)  # not UTF-8 any more: no record
    for topics in (None, ()):
        with pytest.raises(CorruptLog, match="corrupt: unreadable record at offset [1-9]"):
            read_run(bad, topics=topics)
    bad = _flipped(free_run.log, tmp_path / "summary.mcap", (tail.summary_start + tail.footer) // 2)
    for topics in (None, ()):
        with pytest.raises(CorruptLog, match="CRC mismatch in the summary section"):
            read_run(bad, topics=topics)


def test_a_log_cut_inside_its_last_chunk_is_cut_off_not_corrupt(free_run, tmp_path):
    """What a killed run leaves: the chunk it was writing is partly on disk; every step before
    it is read, and the log is incomplete, not damaged."""
    chunks = _chunks(free_run.log)
    last = chunks[20]
    data = Path(free_run.log).read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: last.chunk_start_offset + last.chunk_length // 2])
    run = read_run(cut)
    assert not run.complete and run.summary is None
    full = read_run(free_run.log)
    n = len(run.frame("/robot/state"))
    assert 15 <= n < len(full.frame("/robot/state"))
    assert run.frame("/robot/state")["t"].tolist() == full.frame("/robot/state")["t"].tolist()[:n]


def test_logs_without_crcs_stay_readable(free_run, tmp_path):
    """Chunked logs written without CRCs (chunk CRC 0, no data or summary CRC) read as before."""
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer

    old = tmp_path / "nocrc.mcap"
    with open(free_run.log, "rb") as f, open(old, "wb") as g:
        reader = make_reader(f)
        w = Writer(g, enable_crcs=False, compression=CompressionType.NONE)
        w.start(profile="", library="upright")
        for m in reader.iter_metadata():
            w.add_metadata(m.name, m.metadata)
        channels = {}
        for schema, channel, message in reader.iter_messages():
            if channel.id not in channels:
                sid = w.register_schema(schema.name, schema.encoding, schema.data)
                channels[channel.id] = w.register_channel(channel.topic, channel.message_encoding, sid)
            w.add_message(channels[channel.id], message.log_time, message.data, message.publish_time)
        w.finish()
    full = read_run(free_run.log, topics=None)
    for topics in (None, ()):
        run = read_run(old, topics=topics)
        assert run.complete and run.summary == full.summary and run.config == full.config
    assert len(read_run(old).frame("/robot/state")) == len(full.frame("/robot/state"))


def test_the_index_read_does_not_parse_the_chunk_index(free_run, monkeypatch):
    """The fast read finds the metadata through the summary offsets: the chunk index, a record
    per control step (1000 in a 10 s run, ~90 % of that read's time when mcap's summary read
    parsed it), is never parsed."""
    import mcap.records
    import upright_cli.log as log

    full = read_run(free_run.log)
    parsed = []
    real = mcap.records.ChunkIndex.read
    monkeypatch.setattr(mcap.records.ChunkIndex, "read", staticmethod(lambda *a: parsed.append(1) or real(*a)))
    with open(free_run.log, "rb") as f:
        fast = log._read_indexed(f, Path(free_run.log))
    assert fast is not None and fast.complete and fast.summary == full.summary
    assert parsed == []
    assert len(_chunks(free_run.log)) >= 30 and parsed  # the chunk index is there: the mcap reader parses it
