"""Campaigns on Ray (upright_cli.ray_engine): the same per-run summaries as the local engine, an
interrupted Ray campaign resumes with only its incomplete runs, and without Ray a one-line hint."""

import os
import signal
import subprocess
import sys
import time

import pytest
from click.testing import CliRunner

from upright_cli.campaign import load_campaign, log_is_complete, run_campaign
from upright_cli.cli import main
from upright_cli.log import read_run

try:
    import ray  # noqa: F401

    HAVE_RAY = True
except ImportError:
    HAVE_RAY = False

needs_ray = pytest.mark.skipif(not HAVE_RAY, reason="Ray is not installed (pip install -e '.[ray]')")

FOUR = "name: four\narrangements: [bottle]\nmodes: [full, robust]\ngoals: [[0.3, 0, 0]]\nrepeats: 2\nduration: 0.5\nmu_noise: 0.05\n"
#: what a run's result is: everything of its summary but the times it took and where it was written
RESULT = ("max_error_m", "dropped", "goal_distance_m", "updates", "failed_updates", "sim_s", "interrupted", "disturbances",
          "fallback_updates")


@needs_ray
def test_ray_and_local_engines_give_identical_summaries(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # Ray ships the working directory to its workers: keep it small
    (tmp_path / "four.yaml").write_text(FOUR)
    logs = {}
    for engine in ("local", "ray"):
        _, runs = load_campaign("four.yaml", out=engine)
        outcomes = run_campaign(runs, jobs=2, engine=engine)
        assert [o.status for o in outcomes] == ["done"] * 4, outcomes
        logs[engine] = {r.run_id: read_run(r.log, topics=()) for r in runs}
    assert len(logs["ray"]) == 4
    for run_id, local in logs["local"].items():
        remote = logs["ray"][run_id]
        assert remote.complete and not list((tmp_path / "ray" / "four").glob(".*.part"))
        for key in RESULT:
            assert remote.summary[key] == local.summary[key], (run_id, key)
        # the log records the run as a local run would: same options but for the output folder
        lo, ro = local.config["options"], remote.config["options"]
        assert {k for k in lo if lo[k] != ro[k]} == {"out", "log_file"}
        assert ro["log_file"] == f"ray/four/{run_id}.mcap" and remote.summary["log"] == ro["log_file"]


@needs_ray
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="signals to a process group")
def test_an_interrupted_ray_campaign_resumes_with_only_its_incomplete_runs(tmp_path):
    text = "name: q\narrangements: [bottle]\nmodes: [robust, full, none, upward]\ngoals: [[0, 0, 0]]\nduration: 8\n"
    (tmp_path / "q.yaml").write_text(text)  # one CPU: the runs one after another
    proc = subprocess.Popen([sys.executable, "-m", "upright_cli.cli", "campaign", "q.yaml", "--out", "runs", "-j", "1",
                             "--engine", "ray"], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    folder = tmp_path / "runs" / "q"
    deadline = time.time() + 120
    while time.time() < deadline and not list(folder.glob("*.mcap")):  # the first run is done
        time.sleep(0.2)
    first = sorted(folder.glob("*.mcap"))
    assert len(first) == 1, first
    stamp = first[0].stat().st_mtime_ns
    os.killpg(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err.decode()
    assert "Traceback" not in err.decode(), err.decode()
    assert sorted(folder.glob("*.mcap")) == first and log_is_complete(first[0])
    assert not list(folder.glob(".*.part"))
    # resumed with the same options (two of the unfinished cells left out, to be quick): the
    # complete log is kept, the other run runs (a changed option would rerun it: test_campaign)
    done_mode = first[0].stem.split("-")[1]
    left_out = [m for m in ("robust", "full", "none", "upward") if m != done_mode][:2]
    (tmp_path / "q.yaml").write_text(text + "exclude:\n" + "".join(f"  - {{mode: {m}}}\n" for m in left_out))
    _, runs = load_campaign(tmp_path / "q.yaml", out=tmp_path / "runs")
    outcomes = run_campaign(runs, jobs=2, engine="ray")
    status = {o.run_id: o.status for o in outcomes}
    assert status[first[0].stem] == "skipped" and sorted(status.values()) == ["done", "skipped"], status
    assert first[0].stat().st_mtime_ns == stamp


def test_without_ray_the_ray_engine_says_how_to_install_it(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    (tmp_path / "four.yaml").write_text(FOUR)
    r = CliRunner().invoke(main, ["campaign", str(tmp_path / "four.yaml"), "--out", str(tmp_path / "runs"),
                                  "--engine", "ray"])
    assert r.exit_code == 2 and "pip install 'upright-cli[ray]'" in r.output and "Traceback" not in r.output
    assert len(r.output.strip().splitlines()) == 1
    assert not (tmp_path / "runs").exists()  # nothing written


def test_address_needs_the_ray_engine(tmp_path):
    (tmp_path / "four.yaml").write_text(FOUR)
    r = CliRunner().invoke(main, ["campaign", str(tmp_path / "four.yaml"), "--out", str(tmp_path / "runs"),
                                  "--address", "auto"])
    assert r.exit_code == 2 and "--address" in r.output and "--engine ray" in r.output


@needs_ray
def test_a_run_whose_worker_dies_fails_alone_and_leaves_no_log(tmp_path, monkeypatch):
    """A worker process that dies mid-task (here: it exits at once for one run) fails that run
    only; the others are written, and the dead run has no log, so a resume runs it again."""
    import upright_cli.ray_engine as engine

    monkeypatch.chdir(tmp_path)
    (tmp_path / "four.yaml").write_text(FOUR)
    _, runs = load_campaign("four.yaml", out="runs")
    doomed = runs[1].options.log_file
    real = engine.simulate_remote

    def dies_on_one(options, driver):  # shipped to the worker by value
        if options.log_file == doomed:
            os._exit(1)
        return real(options, driver)

    monkeypatch.setattr(engine, "simulate_remote", dies_on_one)
    outcomes = {o.run_id: o for o in run_campaign(runs, jobs=2, engine="ray")}
    assert outcomes[runs[1].run_id].status == "failed" and "Worker" in outcomes[runs[1].run_id].detail
    assert [outcomes[r.run_id].status for r in runs if r is not runs[1]] == ["done"] * 3
    assert not runs[1].log.exists() and all(log_is_complete(r.log) for r in runs if r is not runs[1])


def _working_dir(tmp_path):
    """A working directory as users have them: inputs beside a virtualenv, build output and a big file."""
    root = tmp_path / "project"
    for d in (".venv/lib/python3.11/site-packages", "tools/pyenv311/lib", "build/lib", "dist", "pkg.egg-info",
              "scenarios", "robots/meshes", "out/fig5", "sub/.venv/bin"):
        (root / d).mkdir(parents=True)
    (root / ".venv/pyvenv.cfg").write_text("home = /usr/bin\n")
    (root / "tools/pyenv311/pyvenv.cfg").write_text("home = /usr/bin\n")  # a venv by its marker, not its name
    (root / ".venv/lib/python3.11/site-packages/big.so").write_bytes(b"\0" * 1000)
    (root / "campaign.yaml").write_text("name: fig5\n")
    (root / "scenarios/throw.yaml").write_text("projectiles: []\n")
    (root / "robots/meshes/arm.stl").write_bytes(b"\0" * 2_000_000)  # a mesh: shipped
    with open(root / "core.dump", "wb") as f:
        f.truncate(30 << 20)  # sparse: large without filling the disk
    (root / "out/fig5/run.mcap").write_bytes(b"\x89MCAP0\r\n")
    return root


def test_the_working_dir_ships_inputs_not_virtualenvs_builds_or_large_files(tmp_path):
    from upright_cli.ray_engine import MAX_SHIPPED_BYTES, _excludes

    root = _working_dir(tmp_path)
    ex = _excludes({root / "out" / "fig5"}, root)
    for entry in ("**/.venv", "tools/pyenv311", "build", "dist", "**/*.egg-info", "core.dump", "out/fig5", ".git"):
        assert entry in ex, entry
    assert (root / "core.dump").stat().st_size > MAX_SHIPPED_BYTES > (root / "robots/meshes/arm.stl").stat().st_size
    assert not any(e.startswith(("scenarios", "robots", "campaign")) for e in ex), ex


@needs_ray
def test_ray_ships_exactly_the_inputs(tmp_path):
    """Ray's own matcher (what it uploads as working_dir) with our exclusions."""
    from ray._private.runtime_env.packaging import _dir_travel, _get_excludes

    from upright_cli.ray_engine import _excludes

    root = _working_dir(tmp_path)
    shipped = []
    _dir_travel(root, [_get_excludes(root, _excludes({root / "out" / "fig5"}, root))],
                lambda p: shipped.append(p.relative_to(root).as_posix()) if p.is_file() else None,
                include_gitignore=False)
    assert sorted(shipped) == ["campaign.yaml", "robots/meshes/arm.stl", "scenarios/throw.yaml"]
