"""Robot files: the shipped ones load, every field is checked once with a one-line error naming
the file, the item and the field, and the CLI turns a bad file into exit status 2."""

import pickle
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from upright_cli.cli import main
from upright_cli.errors import RobotFileError
from upright_cli.robot import shared_robot
from upright_cli.robot_file import load_robot_file, parse_robot, shipped_robot_names

ROOT = Path(__file__).resolve().parent.parent
UR10 = (ROOT / "robots" / "ur10.yaml").read_text()


def test_the_shipped_robots():
    assert {"thing", "ur10", "panda"} <= set(shipped_robot_names())
    for name, nq, planar in (("thing", 9, True), ("ur10", 6, False), ("panda", 7, False)):
        d = load_robot_file(name)
        assert (len(d.joints), d.planar, d.name) == (nq, planar, name)
        assert any(s.name == "objects" and s.frame == "tray" for s in d.spheres)
    assert load_robot_file(None) == load_robot_file("thing")  # the default


def test_angles_in_degrees_are_radians():
    d = load_robot_file("ur10")
    assert d.joints[0].home == pytest.approx(1.5707963267948966, abs=1e-15)
    assert d.arm_rpy[2] == pytest.approx(-1.5707963267948966, abs=1e-15)
    assert d.joints[0].position == pytest.approx((-6.283185307179586, 6.283185307179586), abs=1e-14)


def _mutated(change) -> str:
    raw = yaml.safe_load(UR10)
    change(raw)
    return yaml.safe_dump(raw, sort_keys=False)


def _set(path, value):
    def change(raw):
        node = raw
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value
    return change


def _drop(path):
    def change(raw):
        node = raw
        for key in path[:-1]:
            node = node[key]
        del node[path[-1]]
    return change


BAD = [  # (change to robots/ur10.yaml, expected message after 'FILE: ')
    (_drop(["base"]), "field 'base': required but missing"),
    (_set(["base"], {"type": "wheeled"}), "base: field 'type'"),
    (_set(["base"], {"type": "planar"}), "base: field 'x': required but missing"),
    (_set(["arm", "joints", 1, "jerk"], float("nan")), "joint 'shoulder_lift_joint': field 'jerk': must be a finite number"),
    (_set(["arm", "joints", 1, "home"], "90 degrees"), "joint 'shoulder_lift_joint': field 'home': "),
    (_set(["arm", "joints", 2, "bogus"], 1), "joint 'elbow_joint': field 'bogus': unknown key"),
    (_set(["arm", "joints", 2, "home"], "400 deg"), "joint 'elbow_joint': home 6.98132 is outside the position limits [-6.28319, 6.28319]"),
    (_set(["arm", "joints", 0, "velocity"], -1), "joint 'shoulder_pan_joint': field 'velocity': input should be greater than 0"),
    (lambda raw: raw["arm"]["joints"].pop(), "arm: field 'joints': the URDF's moving joints from 'base_link' to 'tool0' are"),
    (lambda raw: raw["arm"]["joints"].reverse(), "arm: field 'joints': the URDF's moving joints"),
    (_set(["arm", "root"], "base_lnk"), "arm: field 'root': no link 'base_lnk' in 'ur10_robot.urdf'"),
    (_set(["arm", "flange"], "world"), "arm: field 'flange': link 'world' does not hang below the root 'base_link'"),
    (_set(["arm", "urdf"], {"path": "nowhere.urdf"}), "arm: field 'urdf.path': no such URDF file"),
    (_set(["arm", "urdf"], {"example_robot_data": "../../etc/passwd"}), "arm: field 'urdf.example_robot_data': must be a path inside"),
    (_set(["arm", "urdf"], {"example_robot_data": "nope/robot.urdf"}), "arm: field 'urdf.example_robot_data': no file 'robots/nope/robot.urdf'"),
    (_set(["arm", "urdf"], {}), "arm: field 'urdf': give exactly one of"),
    (_set(["spheres", 2, "link"], "wrist_9_link"), "sphere 'wrist1': field 'link': no link 'wrist_9_link' in the robot (did you mean 'wrist_3_link'? its links: base, base_link"),
    (_set(["spheres", 2, "radius"], 0), "sphere 'wrist1': field 'radius': must be positive (got 0 m)"),
    (lambda raw: raw["spheres"].pop(0), "spheres: a sphere named 'objects'"),
    (lambda raw: raw["self_collision"].append(["objects", "elbow"]), "pair ['objects', 'elbow']: no sphere named 'elbow'"),
    (_set(["mount", 0, "name"], "tray"), "mount link 'tray': field 'name': 'tray' is a link the tool adds itself"),
    (_set(["mount", 0, "name"], "shoulder_link"), "link 'shoulder_link': field 'name': the arm's URDF has a link 'shoulder_link' too"),
    (_set(["mount", 0, "xyz"], [0, 0, 1e6]), "mount link 'pedestal': field 'xyz.2': must be within ±10 m (got 1e+06); lengths are in metres"),
    (_set(["tool", 0, "rpy"], [0, "90 deg", 0]), "home: the tray is tilted 90.0 deg at home"),
    (_set(["arm", "placement", "xyz"], [0, 0, -2]), "m high at home, not above the ground"),
]


@pytest.mark.parametrize("change, expected", BAD, ids=[e.split(":")[0] + f"-{i}" for i, (_, e) in enumerate(BAD)])
def test_bad_robot_files_are_one_line_errors(tmp_path, change, expected):
    path = tmp_path / "bad.yaml"
    path.write_text(_mutated(change))
    with pytest.raises(RobotFileError) as exc:
        shared_robot(str(path))  # the file, then its URDF and model
    msg = str(exc.value)
    assert msg.startswith(f"{path}: ") and "\n" not in msg, msg
    assert expected in msg, msg
    again = pickle.loads(pickle.dumps(exc.value))  # campaign workers send errors back pickled
    assert type(again) is RobotFileError and str(again) == msg


@pytest.mark.parametrize("text, expected", [
    ("", "expected a mapping"), ("- a\n- b\n", "expected a mapping"), ("base: [\n", "not valid YAML"),
])
def test_malformed_yaml(text, expected):
    with pytest.raises(RobotFileError, match=expected):
        parse_robot(text, source="x.yaml")


def test_cli_bad_robot_is_exit_2_with_one_line(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(_mutated(_set(["arm", "root"], "base_lnk")))
    for args in (["robot", "--robot", str(path)], ["sim", "--robot", str(path), "-d", "0.05", "--out", str(tmp_path / "runs")],
                 ["plan", "--robot", str(path)], ["bench", "--robot", str(path), "--updates", "10"],
                 ["robot", "--robot", "pand"]):
        r = CliRunner().invoke(main, args)
        lines = r.output.strip().splitlines()
        assert r.exit_code == 2 and len(lines) == 1 and lines[0].startswith("Error: "), (args, r.output)
    assert "did you mean 'panda'" in lines[0]
    assert not (tmp_path / "runs").exists()  # bad input writes nothing


def test_a_relative_urdf_path_is_taken_from_the_robot_file(tmp_path):
    """A user's own URDF: relative to the robot file, meshes found from package:// and relative paths."""
    from upright_cli.robot_file import example_robot_data_file

    src, _ = example_robot_data_file("ur_description/urdf/ur10_robot.urdf", RobotFileError)
    pkg = tmp_path / "my_arm"
    (pkg / "urdf").mkdir(parents=True)
    text = src.read_text().replace("package://example-robot-data/robots/ur_description/", "package://my_arm/")
    (pkg / "urdf" / "arm.urdf").write_text(text)
    (pkg / "meshes").symlink_to(src.parents[1] / "meshes")
    raw = yaml.safe_load(UR10)
    raw["arm"]["urdf"] = {"path": "my_arm/urdf/arm.urdf"}
    (tmp_path / "mine.yaml").write_text(yaml.safe_dump(raw))
    mine = shared_robot(str(tmp_path / "mine.yaml"))
    ref = shared_robot("ur10")
    assert mine.nq == 6
    r1, C1 = mine.ee_pose(ref.home)
    r2, C2 = ref.ee_pose(ref.home)
    assert abs(r1 - r2).max() == 0 and abs(C1 - C2).max() == 0
