"""Bad input at the command line: every file of the corpus in tests/corpus/ and every bad option
gives one line naming the file or option, exit status 2, no traceback, and writes nothing.

Each corpus file starts with ``# expect: TEXT``, a piece of the message it must produce."""

import errno
import json
import os
import threading
from pathlib import Path

import pytest
from click.testing import CliRunner

from upright_cli.cli import main

CORPUS = Path(__file__).parent / "corpus"


def within(seconds: float, call):
    """call() run in a daemon thread: its result, or a failure if it has not returned after
    ``seconds`` (a hang guard that a real hang cannot escape; no timing is asserted)."""
    out = {}

    def target():
        try:
            out["value"] = call()
        except BaseException as exc:  # noqa: BLE001  re-raised in the test's thread
            out["error"] = exc

    t = threading.Thread(target=target, daemon=True)
    t.start()
    t.join(seconds)
    assert not t.is_alive(), f"still running after {seconds} s: a hang"
    if "error" in out:
        raise out["error"]
    return out["value"]


def _commands(kind: str, f: str, out: str) -> list[list[str]]:
    return {
        "arrangements": [["inspect", f], ["inspect", "--json", f], ["min-friction", "--json", f]],
        "scenarios": [["sim", "--scenario", f, "-d", "0.01", "--out", out]],
        "configs": [["sim", "--config", f, "-d", "0.01", "--out", out]],
        "campaigns": [["campaign", f, "--dry-run", "--out", out]],
        "robots": [["robot", "--robot", f], ["sim", "--robot", f, "-d", "0.01", "--out", out]],
        "tasks": [["sim", "--task", f, "-d", "0.01", "--out", out], ["sim", "--task", f, "--out", out]],
    }[kind]


CASES = [(kind, p) for kind in ("arrangements", "robots", "scenarios", "configs", "campaigns", "tasks")
         for p in sorted((CORPUS / kind).glob("*.yaml"))]


def _expected(p: Path) -> str:
    first = p.read_bytes().split(b"\n", 1)[0].decode("ascii")
    assert first.startswith("# expect: "), p
    return first[len("# expect: "):]


def _one_line_exit_2(args, needle=None, env=None):
    r = within(60, lambda: CliRunner().invoke(main, args, env=env))
    lines = [ln for ln in r.output.strip().splitlines() if not ln.startswith("simulating")]  # the progress bar
    assert r.exit_code == 2, (args, r.output)
    assert len(lines) == 1 and lines[0].startswith("Error: "), (args, r.output)
    assert "Traceback" not in r.output
    if needle is not None:
        assert needle in lines[0], (args, lines[0])
    return lines[0]


def test_the_corpus_is_there():
    counts = {k: sum(c[0] == k for c in CASES) for k in ("arrangements", "robots", "scenarios", "configs", "campaigns",
                                                         "tasks")}
    assert all(n >= 10 for n in counts.values()), counts


@pytest.mark.parametrize("kind,path", CASES, ids=[f"{k}/{p.stem}" for k, p in CASES])
def test_every_bad_file_gives_one_line_and_exit_2(tmp_path, kind, path):
    out = tmp_path / "out"
    for args in _commands(kind, str(path), str(out)):
        line = _one_line_exit_2(args, _expected(path))
        assert path.name in line  # the message names the file
    assert not [p for p in tmp_path.rglob("*") if p.is_file()]  # nothing written


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs")
def test_special_files_are_refused_without_hanging(tmp_path):
    fifo = tmp_path / "x.yaml"
    os.mkfifo(fifo)
    for args in (["inspect", str(fifo)], ["sim", "--config", str(fifo), "--out", str(tmp_path / "o")],
                 ["sim", "--scenario", str(fifo), "--out", str(tmp_path / "o")], ["campaign", str(fifo)]):
        _one_line_exit_2(args, "not a regular file")
    log = tmp_path / "run.mcap"
    os.mkfifo(log)
    _one_line_exit_2(["replay", str(log), "--save", str(tmp_path / "r.rrd")], "not a regular file")
    if os.path.exists("/dev/zero"):
        _one_line_exit_2(["inspect", "/dev/zero"], "not a regular file")
        _one_line_exit_2(["replay", "/dev/zero"], "not a regular file")
    _one_line_exit_2(["min-friction", str(tmp_path)], None)


@pytest.mark.parametrize("args,needle", [
    (["sim", "--duration", "nan"], "finite"),
    (["sim", "--duration", "inf"], "--duration"),
    (["sim", "--duration", "0"], "--duration"),
    (["sim", "--seed", "-1"], "--seed"),
    (["sim", "--mu-noise", "nan"], "finite"),
    (["sim", "--goal", "nan,0,0"], "--goal"),
    (["sim", "--goal", "1e300,0,0", "-d", "0.01"], "within ±20 m"),
    (["plan", "--goal", "25,0,0"], "within ±20 m"),
    (["sim", "--solver", "foo"], "piqp-multistage"),
    (["sim", "--name", "../x", "-d", "0.01"], "option 'name'"),
    (["sim", "--name", "/abs/x", "-d", "0.01"], "option 'name'"),
    (["sim", "--name", "a" * 300, "-d", "0.01"], "option 'name'"),
    (["sim", "--out", "/dev/null", "-d", "0.01"], "cannot create output directory"),
    (["sim", "--out", "/dev/null/x", "-d", "0.01"], "cannot create output directory"),
    (["sim", "-a", "botle"], "did you mean 'bottle'"),
    (["inspect", "botle"], "did you mean 'bottle'"),
    (["bench", "--solver", "nope"], "--solver"),
    (["plan", "--plot", "no/such/dir/p.png"], "does not exist"),
])
def test_bad_options(tmp_path, monkeypatch, args, needle):
    monkeypatch.chdir(tmp_path)
    _one_line_exit_2(args, needle)
    assert not [p for p in tmp_path.rglob("*") if p.is_file()]


def test_out_under_a_file(tmp_path):
    (tmp_path / "f").write_text("")
    _one_line_exit_2(["sim", "--out", str(tmp_path / "f" / "runs"), "-d", "0.01"], "cannot create output directory")


def test_gui_without_a_display(tmp_path):
    line = _one_line_exit_2(["sim", "--gui", "-d", "0.01", "--out", str(tmp_path)], "needs a display",
                            env={"DISPLAY": "", "WAYLAND_DISPLAY": ""})
    assert "replay" in line


def test_full_disk_is_an_error_not_a_traceback(tmp_path, monkeypatch):
    # fault injection at the file boundary: the log's writes fail as on a full disk
    from upright_cli import log

    def full(self):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(log.RunLogWriter, "flush", full)
    _one_line_exit_2(["sim", "-d", "0.05", "--out", str(tmp_path)], "No space left on device")


def test_a_fixture_only_arrangement_needs_no_friction(tmp_path):
    f = tmp_path / "fixture.yaml"
    f.write_text("objects:\n  - {name: base, shape: cuboid, side_lengths: [0.1, 0.1, 0.1], mass: 1, parent: tray, "
                 "fixture: true}\n")
    r = CliRunner().invoke(main, ["min-friction", "--json", str(f)])
    assert r.exit_code == 0, r.output
    assert json.loads(r.output)["mu_min"] == 0.0


def _strict_json(text: str):
    def refuse(name):
        raise ValueError(f"not JSON: {name}")

    return json.loads(text, parse_constant=refuse)


@pytest.mark.parametrize("name", ["bottle", "arch", "cups", "dice", "box", "wedge", "stack3"])
def test_inspect_json_is_strict_json_for_shipped_names(name):
    r = CliRunner().invoke(main, ["inspect", "--json", name])
    assert r.exit_code == 0, r.output
    assert _strict_json(r.output)["arrangement"] == name
    r = CliRunner().invoke(main, ["min-friction", "--json", name])
    assert r.exit_code == 0 and _strict_json(r.output)["arrangement"] == name


def test_base_home_is_bounded_by_the_base_joints():
    from upright_cli import scenario
    from upright_cli.robot import shared_robot

    lim = shared_robot().limits  # the schema's bound is the default robot's base limits
    assert [scenario.BASE_POSITION_LIMIT] * 3 == lim.q_max[:3].tolist() == (-lim.q_min[:3]).tolist()


def test_bad_input_creates_no_output_directory(tmp_path):
    _one_line_exit_2(["sim", "-a", "botle", "--out", str(tmp_path / "new" / "runs")], "did you mean")
    assert not (tmp_path / "new").exists()


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs procfs")
def test_an_output_directory_the_filesystem_refuses(tmp_path):
    # procfs takes no new directories: mkdir fails there as on a read-only filesystem
    line = _one_line_exit_2(["sim", "-d", "0.05", "--out", "/proc/upright-runs"], "cannot create output directory")
    assert "/proc/upright-runs" in line


# ---- characters YAML does not allow -------------------------------------------------------------

_REPO = Path(__file__).parent.parent
_VALID = {  # a valid file of each kind, and the command that loads it
    "arrangement": (_REPO / "upright_cli/data/arrangements/bottle.yaml", lambda f, out: ["inspect", f]),
    "robot": (_REPO / "upright_cli/data/robots/ur10.yaml", lambda f, out: ["robot", "--robot", f]),
    "scenario": (_REPO / "scenarios/static.yaml", lambda f, out: ["sim", "--scenario", f, "-d", "0.01", "--out", out]),
    "config": (None, lambda f, out: ["sim", "--config", f, "-d", "0.01", "--out", out]),
    "campaign": (None, lambda f, out: ["campaign", f, "--dry-run", "--out", out]),
}
_TEXT = {"config": "mode: full\nhorizon: 2.0\n", "campaign": "name: x\narrangements: [bottle]\nmodes: [full]\ngoals: [[0, 0, 0]]\n"}


@pytest.mark.parametrize("where", ["value", "comment"])
@pytest.mark.parametrize("kind", sorted(_VALID))
def test_a_control_byte_names_the_file_and_line(tmp_path, kind, where):
    """pyyaml's reader refuses C0 control bytes anywhere, comments included, with a ReaderError
    that used to escape as "internal error" (exit 1, no file name)."""
    source, command = _VALID[kind]
    lines = (source.read_text() if source else _TEXT[kind]).splitlines()
    byte, at = ("\x01", 1) if where == "value" else ("\x07", len(lines))
    if where == "value":
        key, _, value = lines[at].partition(":")
        lines[at] = f"{key}: \x01{value.strip()}" if value.strip() else f"{key}:\x01"
    else:
        lines.append("# a comment with a bell \x07 in it")
    f = tmp_path / f"bad_{kind}.yaml"
    f.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    line = _one_line_exit_2(command(str(f), str(out)))
    code = f"U+{ord(byte):04X}"
    assert line == f"Error: {f}: line {at + 1}: contains control character {code}, which YAML does not allow"
    assert not out.exists()
