"""The meshes of a robot's URDF are checked when the robot is built (``upright robot``, and
``sim`` before anything is written): each must be a regular file PyBullet reads and parse, or
the robot file is refused in one line naming it, the link and the mesh."""

import struct
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from upright_cli.cli import main
from upright_cli.errors import UprightError
from upright_cli.robot_file import load_robot_file
from upright_cli.urdf import _mesh_path, mesh_problem, stl_triangles

ROOT = Path(__file__).resolve().parent.parent


def _robot_with_mesh(tmp_path: Path, link: str, mesh: str) -> Path:
    """robots/ur10.yaml on a copy of its URDF whose meshes are absolute paths, the collision
    mesh of ``link`` replaced by ``mesh``."""
    desc = load_robot_file("ur10")
    text = desc.arm_urdf.read_text()
    import xml.etree.ElementTree as ET

    root = ET.fromstring(text)
    for el in root.iter("link"):
        for m in el.iter("mesh"):
            m.set("filename", str(_mesh_path(m.get("filename"), desc.arm_urdf, desc.arm_share)))
        if el.get("name") == link:
            el.find("collision/geometry/mesh").set("filename", mesh)
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(ET.tostring(root, encoding="unicode"))
    raw = yaml.safe_load((ROOT / "robots" / "ur10.yaml").read_text())
    raw["arm"]["urdf"] = {"path": "arm.urdf"}
    robot = tmp_path / "mine.yaml"
    robot.write_text(yaml.safe_dump(raw, sort_keys=False))
    return robot


def _truncated_stl(tmp_path: Path) -> Path:
    desc = load_robot_file("ur10")
    good = _mesh_path("package://example-robot-data/robots/ur_description/meshes/ur10/collision/forearm.stl",
                      desc.arm_urdf, desc.arm_share)
    data = good.read_bytes()
    bad = tmp_path / "forearm.stl"
    bad.write_bytes(data[: len(data) // 2])
    return bad


@pytest.mark.parametrize("which", ["passwd", "truncated"])
def test_a_bad_mesh_is_one_line_exit_2_and_nothing_is_written(tmp_path, which):
    if which == "passwd":  # a text file with no extension, as /etc/passwd is
        (tmp_path / "passwd").write_text("root:x:0:0:root:/root:/bin/bash\n", encoding="utf-8")
        mesh = str(tmp_path / "passwd")
    else:
        mesh = str(_truncated_stl(tmp_path))
    robot = _robot_with_mesh(tmp_path, "forearm_link", mesh)
    out = tmp_path / "out"
    expected = (f"Error: {robot}: arm: field 'urdf': collision mesh '{mesh}' of link 'forearm_link' ({mesh}): "
                + ("not a mesh format PyBullet reads (.stl, .obj, .dae; the file has no extension)" if which == "passwd"
                   else f"not a binary STL file ({Path(mesh).stat().st_size} bytes do not hold the "))
    for args in (["robot", "--robot", str(robot)], ["sim", "--robot", str(robot), "-a", "box", "-d", "0.01", "--out", str(out)]):
        r = CliRunner().invoke(main, args)
        lines = r.output.strip().splitlines()
        assert r.exit_code == 2, r.output
        assert len(lines) == 1 and lines[0].startswith(expected), r.output
    assert not out.exists()  # no log, no output directory


def test_the_shipped_meshes_pass_and_their_triangles_are_read():
    desc = load_robot_file("ur10")
    forearm = _mesh_path("package://example-robot-data/robots/ur_description/meshes/ur10/collision/forearm.stl",
                         desc.arm_urdf, desc.arm_share)
    assert mesh_problem(forearm) is None
    tri = stl_triangles(forearm.read_bytes())
    assert tri.shape == (1074, 3, 3)
    # the UR10's forearm (0.572 m between its joints) with its joint housings, along z
    assert np.ptp(tri.reshape(-1, 3), axis=0) == pytest.approx([0.1202, 0.1363, 0.6782], abs=1e-4)


def test_meshes_that_are_not_what_they_claim(tmp_path):
    ascii_stl = tmp_path / "a.stl"
    ascii_stl.write_text("solid t\nfacet normal 0 0 1\n outer loop\n  vertex 0 0 0\n  vertex 1 0 0\n  vertex 0 1 0\n"
                         " endloop\nendfacet\nendsolid t\n")
    assert mesh_problem(ascii_stl) == ("an ASCII STL file, which PyBullet does not read (it would be an empty shape); "
                                       "convert it to binary STL")
    empty = tmp_path / "e.stl"
    empty.write_bytes(b"\0" * 84)
    assert mesh_problem(empty) == "an STL file without triangles"
    nan = tmp_path / "n.stl"
    nan.write_bytes(b"\0" * 80 + struct.pack("<I", 1) + struct.pack("<12f", *[float("nan")] * 12) + b"\0\0")
    assert mesh_problem(nan) == "an STL file with non-finite vertices"
    obj = tmp_path / "m.obj"
    obj.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    assert mesh_problem(obj) is None
    obj.write_text("hello\n")
    assert mesh_problem(obj).startswith("not a Wavefront OBJ file")
    dae = tmp_path / "m.dae"
    dae.write_text("<?xml version='1.0'?><html/>")
    assert mesh_problem(dae) == "not a COLLADA file (no <COLLADA> element at its start)"
    assert mesh_problem(tmp_path / "absent.stl") == "cannot read it (No such file or directory)"
    assert mesh_problem(tmp_path).startswith("is a directory")
    with pytest.raises(UprightError, match="shorter than the 84-byte header"):
        stl_triangles(b"solid")
