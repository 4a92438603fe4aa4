"""The one input-file loader (upright_cli/inputs.py): every kind of file goes through it, and a
problem is one FileError naming the file, the entry and the key, an unknown key first with the
closest known key suggested."""

import ast
from pathlib import Path

import pytest

from upright_cli import inputs
from upright_cli.arrangement import parse_arrangement
from upright_cli.campaign import CampaignError, load_campaign
from upright_cli.errors import ArrangementError, FileError, RobotFileError
from upright_cli.mpc.config import ConfigError, load_config
from upright_cli.robot_file import load_robot_file, shipped_robots_dir
from upright_cli.scenario import ScenarioError, load_scenario

PACKAGE = Path(inputs.__file__).parent
BOX = "{name: x, shape: cuboid, side_lengths: [0.1, 0.1, 0.1], mass: 1, %s: tray}"


def test_a_misspelt_key_is_named_with_a_suggestion_before_the_missing_one():
    text = f"objects:\n  - {BOX % 'parrent'}\ncontacts:\n  - {{between: [tray, x], mu: 0.5}}\n"
    with pytest.raises(ArrangementError) as info:
        parse_arrangement(text, source="a.yaml")
    assert str(info.value) == "a.yaml: object 'x': field 'parrent': unknown key (did you mean 'parent'?)"


def test_no_suggestion_when_nothing_is_close():
    text = f"objects:\n  - {BOX % 'parent'}\ncontacts:\n  - {{between: [tray, x], mu: 0.5, colour: red}}\n"
    with pytest.raises(ArrangementError) as info:
        parse_arrangement(text, source="a.yaml")
    assert str(info.value) == "a.yaml: contact [tray, x]: field 'colour': unknown key"


def test_suggestions_come_from_the_model_at_that_place(tmp_path):
    """In a nested model (the config's weights, a robot's joint) the suggestion is one of its
    keys, not of the file's top level."""
    cfg = tmp_path / "c.yaml"
    cfg.write_text("weights: {jerkk: 0.1}\n")
    with pytest.raises(ConfigError) as info:
        load_config(cfg)
    assert str(info.value) == f"{cfg}: field 'weights.jerkk': unknown key (did you mean 'jerk'?)"
    robot = tmp_path / "r.yaml"
    robot.write_text((shipped_robots_dir() / "ur10.yaml").read_text().replace("acceleration:", "acceleraton:", 1))
    with pytest.raises(RobotFileError) as info:
        load_robot_file(robot)
    e = info.value
    assert (e.field, e.problem) == ("acceleraton", "unknown key (did you mean 'acceleration'?)")
    assert e.item.startswith("joint '") or e.item == "base"


def test_scenario_errors_are_file_errors_with_the_item(tmp_path):
    f = tmp_path / "s.yaml"
    f.write_text("projectiles:\n  - {name: ball, position: [1, 0, 0], velocity: [1, 0, 0], radus: 0.1}\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(f)
    assert isinstance(info.value, FileError)
    assert str(info.value) == f"{f}: projectile 'ball': field 'radus': unknown key (did you mean 'radius'?)"


def test_campaign_errors_name_the_run(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text("name: x\nruns:\n  - {arrangement: box, mode: full, goal: [2, 0, -0.25], repeat: 1, overide: {}}\n")
    with pytest.raises(CampaignError) as info:
        load_campaign(f, tmp_path)
    assert str(info.value) == (f"{f}: run 'box-full-g2_0_-0.25-r1': field 'overide': unknown key "
                               "(did you mean 'overrides'?)")
    f.write_text("name: x\nruns:\n  - {arrangement: box, mode: full, goal: [2, 0, 0], overrides: {mu_nosie: 0.1}}\n")
    with pytest.raises(CampaignError) as info:
        load_campaign(f, tmp_path)
    assert str(info.value) == (f"{f}: run 'box-full-g2_0_0-r0': field 'overrides.mu_nosie': unknown run option "
                               "(did you mean 'mu_noise'?)")
    f.write_text("name: x\nruns:\n  - {arrangement: box, mode: sideways, goal: [2, 0, 0]}\n")
    with pytest.raises(CampaignError) as info:
        load_campaign(f, tmp_path)
    assert f"{f}: run 'box-sideways-g2_0_0-r0': field 'mode': input should be" in str(info.value)


def test_every_kind_is_validated_by_the_one_loader_only():
    """No module but inputs.py validates a document against a model or catches pydantic's
    errors: the per-kind pipelines are gone, and a new kind cannot bring one back unnoticed."""
    offenders = []
    for path in PACKAGE.rglob("*.py"):
        if path.name == "inputs.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            name = node.attr if isinstance(node, ast.Attribute) else node.id if isinstance(node, ast.Name) else None
            if name in ("model_validate", "ValidationError", "read_yaml"):
                offenders.append(f"{path.relative_to(PACKAGE)}:{node.lineno} {name}")
    assert offenders == []
    import upright_cli.arrangement as arrangement
    import upright_cli.campaign as campaign
    import upright_cli.mpc.config as config
    import upright_cli.robot_file as robot_file
    import upright_cli.scenario as scenario

    kinds = [m.KIND.model.__name__ for m in (arrangement, robot_file, scenario, config)] + [campaign._KIND.model.__name__]
    assert kinds == ["ArrangementSpec", "_RobotSpec", "_ScenarioSpec", "ControllerConfig", "CampaignSpec"]


# ---- messages a new user understands -----------------------------------------------------------

def _one(fields: str, shape="cuboid", dims="side_lengths: [0.1, 0.1, 0.1]") -> str:
    return (f"objects:\n  - {{name: x, shape: {shape}, {dims}, mass: 1, parent: tray{', ' + fields if fields else ''}}}\n"
            "contacts:\n  - {between: [tray, x], mu: 0.5}\n")


def _problem(text: str) -> str:
    with pytest.raises(ArrangementError) as info:
        parse_arrangement(text, source="a.yaml")
    return str(info.value)


def test_an_orientation_in_degrees_is_explained():
    assert _problem(_one("orientation: [0, 0, 45]")) == (
        "a.yaml: object 'x': field 'orientation': must be a unit quaternion [x, y, z, w], scalar last (got [0, 0, 45], "
        "3 numbers); if these are roll, pitch, yaw in degrees, write [0, 0, 0.3827, 0.9239]")
    assert _problem(_one("orientation: [0, 0, 90, 1]")).endswith(
        "(got [0, 0, 90, 1], norm 90.01); 90 looks like an angle in degrees, and a quaternion's entries are at most 1")
    assert _problem(_one("orientation: [0, 0, 0, 0.9]")).endswith("(got [0, 0, 0, 0.9], norm 0.9)")
    # the suggestion is right: the quaternion it gives is the yaw of 45 degrees
    arr = parse_arrangement(_one("orientation: [0, 0, 0.3827, 0.9239]"))
    assert arr.bodies[0].C_eo[0, 0] == pytest.approx(2 ** -0.5, abs=1e-4)


def test_lengths_in_millimetres_are_explained_and_large_objects_are_physical():
    assert _problem(_one("", "cylinder", "radius: 350, height: 0.1")) == (
        "a.yaml: object 'x': field 'radius': must be at most 100 m (got 350); lengths are in metres")
    assert _problem(_one("offset: [0, 120]")) == (
        "a.yaml: object 'x': field 'offset.1': must be within ±100 m (got 120); lengths are in metres")
    plate = parse_arrangement(_one("", dims="side_lengths: [4, 4, 0.02]"), source="a.yaml")  # the authors' 4 m plate
    assert plate.bodies[0].dims == (4.0, 4.0, 0.02)
    assert plate.warnings == ("a.yaml: object 'x': field 'side_lengths': 4 m is more than 10 times the tray's 0.285 m "
                              "side; lengths are in metres (if this is millimetres, write 0.004)",)
    assert parse_arrangement(_one("", dims="side_lengths: [2.8, 0.1, 0.1]")).warnings == ()


def test_a_wrong_sphere_link_lists_the_links(tmp_path):
    from upright_cli.urdf import robot_tree

    text = (shipped_robots_dir() / "ur10.yaml").read_text().replace("link: wrist_1_link", "link: wrist1_link")
    f = tmp_path / "r.yaml"
    f.write_text(text)
    with pytest.raises(RobotFileError) as info:
        robot_tree(load_robot_file(f))
    e = info.value
    assert (e.item, e.field) == ("sphere 'wrist1'", "link")
    assert e.problem.startswith("no link 'wrist1_link' in the robot (did you mean 'wrist_1_link'? its links: ")
    for link in ("base_link", "forearm_link", "pedestal", "tray", "tool0", "wrist_3_link"):
        assert link in e.problem.split("its links: ")[1].rstrip(")").split(", ")


def test_the_payload_is_the_manufacturers_and_a_heavier_arrangement_is_warned_about(tmp_path):
    from upright_cli.robot_file import payload_warning

    assert {n: load_robot_file(n).payload for n in ("thing", "ur10", "panda")} == {"thing": 10.0, "ur10": 10.0,
                                                                                   "panda": 3.0}
    heavy = parse_arrangement(_one("").replace("mass: 1", "mass: 500"), source="heavy.yaml", name="heavy")
    ur10 = load_robot_file("ur10")
    assert payload_warning(ur10, heavy) == (
        f"arrangement 'heavy' weighs 500 kg, more than robot 'ur10''s rated payload of 10 kg ({ur10.source}: field "
        "'payload'): a real arm would not carry it")
    assert payload_warning(ur10, parse_arrangement(_one(""))) is None
    f = tmp_path / "r.yaml"
    f.write_text((shipped_robots_dir() / "ur10.yaml").read_text().replace("payload: 10", "payload: -1"))
    with pytest.raises(RobotFileError, match="field 'payload': input should be greater than 0"):
        load_robot_file(f)
    f.write_text("\n".join(ln for ln in (shipped_robots_dir() / "ur10.yaml").read_text().splitlines()
                           if not ln.startswith("payload:")))
    assert payload_warning(load_robot_file(f), heavy) is None  # no rating given: nothing to compare


def test_the_simulation_reports_the_payload_warning(tmp_path):
    from upright_cli.sim import SimOptions
    from upright_cli.sim.simulation import Simulation

    f = tmp_path / "heavy.yaml"
    f.write_text(_one("").replace("mass: 1", "mass: 20"))
    sim = Simulation(SimOptions(arrangement=str(f), robot="ur10", duration=0.01, out=str(tmp_path / "o")))
    try:
        assert [w for w in sim.warnings if "payload" in w] == [
            f"arrangement 'heavy' weighs 20 kg, more than robot 'ur10''s rated payload of 10 kg "
            f"({sim.robot.description.source}: field 'payload'): a real arm would not carry it"]
    finally:
        sim.world.close()


def test_scenario_lengths_say_metres_too(tmp_path):
    f = tmp_path / "s.yaml"
    f.write_text("obstacles:\n  - {name: pillar, position: [500, 0, 1000], radius: 0.3}\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(f)
    assert str(info.value) == f"{f}: obstacle 'pillar': field 'position.0': must be within ±100 m (got 500); lengths are in metres"
    f.write_text("obstacles:\n  - {name: pillar, position: [1, 0, 1], radius: 0}\n")
    with pytest.raises(ScenarioError, match=r"field 'radius': must be positive \(got 0 m\)"):
        load_scenario(f)


def test_the_simulation_warns_of_an_arrangement_that_cannot_rest_level(tmp_path):
    """A box whose CoM hangs past the tray's edge (x = 0.16 m, edge at 0.1425 m) tips whatever
    the friction: the run says so before it starts."""
    from upright_cli.sim import SimOptions
    from upright_cli.sim.simulation import Simulation

    f = tmp_path / "over.yaml"
    f.write_text("objects:\n  - {name: box, shape: cuboid, side_lengths: [0.06, 0.06, 0.2], mass: 0.5, parent: tray, "
                 "offset: [0.16, 0]}\ncontacts:\n  - {between: [tray, box], mu: 0.5}\n")
    sim = Simulation(SimOptions(arrangement=str(f), duration=0.01, out=str(tmp_path / "o")))
    try:
        (w,) = [w for w in sim.warnings if "level tray" in w]
        assert w.startswith("arrangement 'over' cannot rest on a level tray at any mu: ") and "'box'" in w
    finally:
        sim.world.close()
    ok = Simulation(SimOptions(arrangement="bottle", duration=0.01, out=str(tmp_path / "o")))
    try:
        assert not [w for w in ok.warnings if "level tray" in w]
    finally:
        ok.world.close()
