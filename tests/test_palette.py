"""One palette: an object is drawn in the same colour in the PyBullet window and in the log's
Foxglove scene (the Rerun replay takes the same constants, as bytes through rgba8)."""

from pathlib import Path

import numpy as np
import pytest

from upright_cli.arrangement import load_arrangement
from upright_cli.palette import CYLINDER_RGBA, OBJECT_RGBA, rgba8
from upright_cli.scene import object_entity

ARR = Path(__file__).resolve().parent.parent / "arrangements"


def _scene_rgba(entity: dict) -> tuple:
    (kind, prims), = ((k, v) for k, v in entity.items() if k in ("cubes", "cylinders", "triangles") and v)
    c = prims[0]["color"]
    return kind, (c["r"], c["g"], c["b"], c["a"])


@pytest.mark.parametrize("name", ["cups", "wedge"])
def test_the_simulator_and_the_scene_draw_an_object_alike(name):
    from upright_cli.robot import shared_robot
    from upright_cli.sim import World

    robot = shared_robot()
    arr = load_arrangement(ARR / f"{name}.yaml")
    world = World(arr, robot.urdf_path, robot.home, robot.joint_names)
    try:
        for body in arr.bodies:
            if body.fixture:
                continue
            (shape,) = world.p.getVisualShapeData(world.bodies[body.name], **world.pc)
            kind, scene = _scene_rgba(object_entity(0.0, body))
            expected = CYLINDER_RGBA if kind == "cylinders" else OBJECT_RGBA
            np.testing.assert_allclose(shape[7], expected, atol=1e-6)
            np.testing.assert_allclose(scene, expected, atol=1e-6)
    finally:
        world.close()


def test_rgba8_is_the_byte_form():
    assert rgba8((1.0, 0.0, 0.5, 1.0)) == (255, 0, 128, 255)
