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
