"""Campaign files validated at load, bad runs reported while the others run, and a campaign
that stops cleanly on Ctrl-C and dies with its parent (real worker processes and runs)."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from upright_cli.campaign import CampaignError, batches, load_campaign, log_is_complete, run_campaign
from upright_cli.cli import main
from upright_cli.errors import UprightError
from upright_cli.log import read_run

from test_bad_input import within

GRID = "name: {name}\narrangements: [bottle]\nmodes: [robust]\ngoals: [[0, 0, 0]]\nduration: 0.1\n"


def _write(tmp_path, text, name="c.yaml") -> Path:
    f = tmp_path / name
    f.write_text(text)
    return f


def test_one_bad_arrangement_fails_alone(tmp_path):
    f = _write(tmp_path, "name: mixed\narrangements: [botle, bottle]\nmodes: [robust]\ngoals: [[0, 0, 0]]\n"
                         "duration: 0.1\n")
    _, runs = load_campaign(f, tmp_path / "runs")
    bad = {r.run_id: r.invalid for r in runs}
    assert "did you mean 'bottle'" in bad["botle-robust-g0_0_0-r0"] and bad["bottle-robust-g0_0_0-r0"] == ""
    r = CliRunner().invoke(main, ["campaign", str(f), "--out", str(tmp_path / "runs"), "--dry-run"])
    assert r.exit_code == 2 and "invalid" in r.output and "1 of 2 runs are invalid" in r.output
    outcomes = {o.run_id: o for o in run_campaign(runs, jobs=2)}
    assert outcomes["bottle-robust-g0_0_0-r0"].status == "done"
    assert outcomes["botle-robust-g0_0_0-r0"].status == "failed"
    assert read_run(tmp_path / "runs" / "mixed" / "bottle-robust-g0_0_0-r0.mcap", topics=()).complete
    assert not (tmp_path / "runs" / "mixed" / "botle-robust-g0_0_0-r0.mcap").exists()


def test_an_error_raised_in_a_worker_reaches_the_parent_intact(tmp_path):
    # vibration shakes a mobile base, and the panda has none: the simulation refuses it when it is
    # built, so the UprightError is raised in the worker process and pickled back
    f = _write(tmp_path, GRID.format(name="w") + "runs:\n  - {arrangement: bottle, mode: full, goal: [0, 0, 0], "
               "overrides: {robot: panda, vibration: 0.1}}\n")
    _, runs = load_campaign(f, tmp_path / "runs")
    outcomes = {o.run_id: o for o in run_campaign(runs, jobs=2)}
    assert outcomes["bottle-robust-g0_0_0-r0"].status == "done"
    (bad,) = [o for o in outcomes.values() if o.status != "done"]
    assert bad.status == "failed" and "UprightError: " in bad.detail and "has a fixed base" in bad.detail


@pytest.mark.parametrize("override,needle", [
    ("mu_noise: abc", "run 'bottle-robust-g0_0_0-r0': field 'mu_noise'"),
    ("mu_noise: .nan", "run 'bottle-robust-g0_0_0-r0': field 'mu_noise'"),
    ("physics_dt: 0", "run 'bottle-robust-g0_0_0-r0': field 'physics_dt'"),
    ("physics_dt: -0.001", "run 'bottle-robust-g0_0_0-r0': field 'physics_dt'"),
    ("control_period: 0.0155", "run 'bottle-robust-g0_0_0-r0': field 'control_period'"),
    ("latency: bogus", "run 'bottle-robust-g0_0_0-r0': field 'latency'"),
    ("compensate_latency: 1", "run 'bottle-robust-g0_0_0-r0': field 'compensate_latency'"),
    ("solver: no-such-solver", "run 'bottle-robust-g0_0_0-r0': field 'solver'"),
    ("scenario: 5", "run 'bottle-robust-g0_0_0-r0': field 'scenario'"),
    ("warp: 9", "overrides.warp"),
])
def test_overrides_are_validated_at_load(tmp_path, override, needle):
    f = _write(tmp_path, GRID.format(name="o") + f"overrides: {{{override}}}\n")
    with pytest.raises(UprightError, match=needle):
        load_campaign(f, tmp_path)
    r = CliRunner().invoke(main, ["campaign", str(f), "--out", str(tmp_path), "--dry-run"])
    assert r.exit_code == 2 and len(r.output.strip().splitlines()) == 1 and needle in r.output
    assert not any(tmp_path.rglob("*.mcap"))


@pytest.mark.parametrize("text,needle", [
    (GRID.format(name="..") , "field 'name'"),
    (GRID.format(name=".hidden"), "field 'name'"),
    (GRID.format(name="a/b"), "field 'name'"),
    (GRID.format(name="x") + "seed: -1\n", "field 'seed'"),
    (GRID.format(name="x") + "repeats: 10000000\n", "field 'repeats'"),
    ("name: x\narrangements: [bottle, arch, cups]\nmodes: [none, upward, full, robust, aligned]\ngoals: [[0, 0, 0]]\n"
     "repeats: 1000\n", "15000 runs"),
    (GRID.format(name="x") + "duration: .inf\n", "field 'duration'"),
    ("name: x\narrangements: [bottle]\nmodes: [robust]\ngoals: [[.nan, 0, 0]]\n", "field 'goals.0': must be 3 finite"),
    ("- a\n- b\n", "expected a mapping"),
])
def test_bad_campaign_files_are_one_line_errors(tmp_path, text, needle):
    f = _write(tmp_path, text)
    with pytest.raises(CampaignError, match=needle):
        load_campaign(f, tmp_path)
    r = within(60, lambda: CliRunner().invoke(main, ["campaign", str(f), "--out", str(tmp_path), "--dry-run"]))
    assert r.exit_code == 2 and len(r.output.strip().splitlines()) == 1, r.output


# ---- processes ---------------------------------------------------------------------------------

LONG = "name: q\narrangements: [bottle]\nmodes: [none, upward, full, robust]\ngoals: [[0, 0, 0]]\nduration: 60\n"


def _children(pid: int) -> list[int]:
    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout
    return [int(p) for p in out.split()]


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def _wait_gone(pids: list[int], seconds: float = 30) -> list[int]:
    deadline = time.time() + seconds
    while time.time() < deadline and any(_alive(p) for p in pids):
        time.sleep(0.2)
    return [p for p in pids if _alive(p)]


def _cpu_ticks(pid: int) -> int:
    """User + system CPU time of a process [clock ticks] (/proc/PID/stat fields 14 and 15)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().split(")")[-1].split()
    return int(fields[11]) + int(fields[12])


def _wait_idle(pids: list[int], seconds: float = 90, still: float = 2.0) -> int | None:
    """The first of ``pids`` to use no CPU for ``still`` seconds (within ``seconds``), or None."""
    deadline = time.time() + seconds
    last = {p: (_cpu_ticks(p), time.time()) for p in pids}
    while time.time() < deadline:
        time.sleep(0.25)
        for p in pids:
            ticks = _cpu_ticks(p)
            if ticks != last[p][0]:
                last[p] = (ticks, time.time())
            elif time.time() - last[p][1] >= still:
                return p
    return None


def _start(tmp_path, text=LONG, logs=2):
    f = _write(tmp_path, text)
    proc = subprocess.Popen([sys.executable, "-m", "upright_cli.cli", "campaign", str(f), "--out", str(tmp_path / "runs"),
                             "-j", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    folder = tmp_path / "runs" / "q"
    deadline = time.time() + 120
    while time.time() < deadline and len(list(folder.glob("*.mcap"))) < logs:  # the workers are simulating
        time.sleep(0.2)
    assert len(list(folder.glob("*.mcap"))) == logs
    time.sleep(0.5)
    return proc, folder


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="process checks read /proc")
def test_ctrl_c_stops_the_campaign_with_130_and_starts_no_queued_run(tmp_path):
    proc, folder = _start(tmp_path)
    workers = _children(proc.pid)
    os.killpg(proc.pid, signal.SIGINT)  # what the terminal sends to the whole foreground group
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err.decode()
    assert "interrupted" in err.decode() and "Traceback" not in err.decode()
    logs = sorted(folder.glob("*.mcap"))
    assert len(logs) == 2  # the two queued runs never started
    for log in logs:  # each stopped run left a complete, readable log of an interrupted run
        run = read_run(log, topics=())
        assert run.complete and run.summary["interrupted"]
    assert _wait_gone(workers) == []


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="process checks read /proc")
def test_ctrl_c_with_an_idle_worker_is_quiet(tmp_path):
    # the panda run fails as its simulation is built (vibration shakes a mobile base; the panda has
    # none), so its worker sits idle while the bottle runs: the interruption must not print its traceback
    text = ("name: q\narrangements: [bottle]\nmodes: [robust]\ngoals: [[0, 0, 0]]\nduration: 60\n"
            "runs:\n  - {arrangement: bottle, mode: full, goal: [0, 0, 0], overrides: {robot: panda, vibration: 0.1}}\n")
    proc, folder = _start(tmp_path, text, logs=1)
    workers = [p for p in _children(proc.pid) if "spawn_main" in Path(f"/proc/{p}/cmdline").read_text()]
    assert len(workers) == 2
    idle = _wait_idle(workers)  # the arch run failed and its worker waits for work (none is queued)
    assert idle is not None, "no worker went idle: the panda run did not fail"
    assert len(list(folder.glob("*.mcap"))) == 1  # the failed run left no log; the bottle runs on
    workers = _children(proc.pid)
    os.killpg(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err.decode()
    assert "Traceback" not in err.decode(), err.decode()
    assert _wait_gone(workers) == []


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="process checks read /proc")
def test_sigterm_stops_the_campaign_like_ctrl_c(tmp_path):
    proc, folder = _start(tmp_path)
    workers = _children(proc.pid)
    proc.send_signal(signal.SIGTERM)  # to the parent only, as a job scheduler would
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "Traceback" not in err.decode(), err.decode()
    assert all(read_run(log, topics=()).summary["interrupted"] for log in folder.glob("*.mcap"))
    assert _wait_gone(workers) == []


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_workers_die_with_a_killed_parent(tmp_path):
    proc, folder = _start(tmp_path)
    workers = _children(proc.pid)
    assert len(workers) >= 2
    proc.kill()
    proc.communicate(timeout=30)
    assert _wait_gone(workers) == []
    assert len(list(folder.glob("*.mcap"))) == 2  # and none of them took a queued run


# ---- a small real campaign (tests/conftest.py) -------------------------------------------------


def test_campaign_runs_the_grid(campaign):
    root, f, spec, runs, outcomes = campaign
    assert sorted(o.run_id for o in outcomes) == sorted(
        f"bottle-{m}-g2_0_-0.25-r{r}" for m in ("robust", "none") for r in (0, 1))
    assert all(o.status == "done" for o in outcomes), outcomes
    assert all(log_is_complete(r.log) for r in runs)
    # repeats differ in something real: the seeded friction perturbation
    cfgs = {r.run_id: read_run(r.log, topics=()).config for r in runs}
    assert cfgs["bottle-robust-g2_0_-0.25-r0"]["seed"] == 0 and cfgs["bottle-robust-g2_0_-0.25-r1"]["seed"] == 1
    assert cfgs["bottle-robust-g2_0_-0.25-r0"]["friction_sim"] != cfgs["bottle-robust-g2_0_-0.25-r1"]["friction_sim"]


def test_interrupted_campaign_runs_only_what_is_missing(campaign):
    root, f, spec, runs, _ = campaign
    runs[0].log.unlink()  # never ran
    data = runs[1].log.read_bytes()
    runs[1].log.write_bytes(data[: len(data) // 3])  # killed mid-run
    outcomes = {o.run_id: o.status for o in run_campaign(runs, jobs=2)}
    assert outcomes[runs[0].run_id] == "done" and outcomes[runs[1].run_id] == "done"
    assert [outcomes[r.run_id] for r in runs[2:]] == ["skipped", "skipped"]
    assert all(log_is_complete(r.log) for r in runs)


@pytest.mark.parametrize("text,needle", [
    ("name: x\nmodes: [sideways]\narrangements: [bottle]\ngoals: [[0, 0, 0]]\n", "field 'modes.0'"),
    ("name: x\narrangements: [bottle]\nmodes: [none]\ngoals: [[0, 0]]\n", "field 'goals.0'"),
    ("name: x\narrangements: [bottle]\nmodes: [none]\ngoals: [[0, 0, 0]]\noverrides: {warp: 9}\n", "overrides.warp"),
    ("name: x\n", "no runs"),
    ("name: bad/name\narrangements: [bottle]\nmodes: [none]\ngoals: [[0, 0, 0]]\n", "field 'name'"),
])
def test_bad_campaign_files(tmp_path, text, needle):
    f = tmp_path / "c.yaml"
    f.write_text(text)
    with pytest.raises(CampaignError, match=needle):
        load_campaign(f, tmp_path)
    r = CliRunner().invoke(main, ["campaign", str(f), "--out", str(tmp_path)])
    assert r.exit_code == 2 and len(r.output.strip().splitlines()) == 1


def test_a_failing_run_does_not_stop_the_campaign(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text("""
name: oops
arrangements: [bottle]
modes: [robust]
goals: [[0, 0, 0]]
duration: 0.1
runs:
  - {arrangement: bottle, mode: none, goal: [0, 0, 0], overrides: {config_path: no-such-config.yaml}}
""")
    # option values are checked when the campaign loads, and so is every file a run names: a run
    # whose file does not load is reported as failed and the others run
    _, runs = load_campaign(f, tmp_path / "runs")
    outcomes = {o.run_id: o for o in run_campaign(runs, jobs=2)}
    assert outcomes["bottle-robust-g0_0_0-r0"].status == "done"
    bad = outcomes["bottle-none-g0_0_0-r0"]
    assert bad.status == "failed" and "no-such-config.yaml" in bad.detail


def test_sweeps_vary_one_option_at_a_time(tmp_path):
    f = _write(tmp_path, GRID.format(name="s") + "sweeps:\n  mu_scale: [1.0, 0.5]\n  vibration: [0, 2]\n"
                                                 "  tracking_lag: [0.05]\n")
    _, runs = load_campaign(f, tmp_path)
    ids = {r.run_id: r.options for r in runs}
    assert sorted(ids) == sorted(f"bottle-robust-g0_0_0-{t}-r0" for t in
                                 ("nominal", "mu_scale0.5", "vibration2", "tracking_lag0.05"))
    o = ids["bottle-robust-g0_0_0-mu_scale0.5-r0"]
    assert (o.mu_scale, o.vibration, o.tracking_lag) == (0.5, 0.0, None)
    assert ids["bottle-robust-g0_0_0-tracking_lag0.05-r0"].tracking_lag == 0.05
    bad = _write(tmp_path, GRID.format(name="s") + "sweeps:\n  seed: [1, 2]\n", "bad.yaml")
    with pytest.raises(CampaignError, match="field 'sweeps.seed': cannot be swept"):
        load_campaign(bad, tmp_path)
    worse = _write(tmp_path, GRID.format(name="s") + "sweeps:\n  mu_scale: [0.0]\n", "worse.yaml")
    with pytest.raises(UprightError, match="run 'bottle-robust-g0_0_0-mu_scale0-r0': field 'mu_scale'"):
        load_campaign(worse, tmp_path)


def test_real_time_runs_are_swept_and_run_last_one_at_a_time(tmp_path):
    f = _write(tmp_path, GRID.format(name="rt") + "sweeps:\n  realtime: [true]\n")
    _, runs = load_campaign(f, tmp_path)
    ids = {r.run_id: r.options.realtime for r in runs}
    assert ids == {"bottle-robust-g0_0_0-nominal-r0": False, "bottle-robust-g0_0_0-realtime-r0": True}
    (sync, n_sync), (rt, n_rt) = batches(runs + runs, 4)
    assert [r.options.realtime for r in sync] == [False, False] and n_sync == 4
    assert [r.options.realtime for r in rt] == [True, True] and n_rt == 1
    with pytest.raises(UprightError, match="option 'engine': real-time runs need the machine to themselves"):
        run_campaign(runs, engine="ray")
    with pytest.raises(UprightError, match="field 'realtime': must be true or false"):
        load_campaign(_write(tmp_path, GRID.format(name="rt") + "sweeps:\n  realtime: [1]\n", "n.yaml"), tmp_path)


def test_tasks_replace_the_goals_and_last_their_own_duration(tmp_path):
    (tmp_path / "t").mkdir()
    _write(tmp_path / "t", "kind: waypoints\nduration: 12\nwaypoints: [{position: [0.5, 0, 0]}]\n", "hop.yaml")
    _write(tmp_path / "t", "kind: ee_path\npath: {shape: line, to: [0.5, 0, 0], period: 4}\n", "line.yaml")
    f = _write(tmp_path, "name: tk\narrangements: [bottle]\nmodes: [robust, full]\ngoals: [[1, 0, 0]]\n"
                         "tasks: [null, t/hop.yaml, t/line.yaml, t/missing.yaml]\nexclude:\n  - {mode: full}\n"
                         "  - {goal: [1, 0, 0], mode: robust, arrangement: bottle}\n")
    _, runs = load_campaign(f, tmp_path)
    by_id = {r.run_id: r for r in runs}
    # the goal's cell excluded, the tasks' not (they carry the first goal, unused)
    assert sorted(by_id) == ["bottle-robust-thop-r0", "bottle-robust-tline-r0", "bottle-robust-tmissing-r0"]
    assert by_id["bottle-robust-thop-r0"].options.task == str(tmp_path / "t" / "hop.yaml")  # relative to the file
    assert by_id["bottle-robust-thop-r0"].options.duration == 12  # the task's own
    assert by_id["bottle-robust-tline-r0"].options.duration == pytest.approx(4 + 1 + 3)  # path, ramp, settling
    assert "missing.yaml" in by_id["bottle-robust-tmissing-r0"].invalid and not by_id["bottle-robust-thop-r0"].invalid
    (goal_run,) = load_campaign(_write(tmp_path, "name: tk3\narrangements: [bottle]\nmodes: [robust]\ngoals: [[1, 0, 0]]\n"
                                               "tasks: [null]\n", "goal.yaml"), tmp_path)[1]
    assert goal_run.run_id == "bottle-robust-g1_0_0-r0" and goal_run.options.task is None
    assert goal_run.options.duration == 10
    fixed = _write(tmp_path, "name: tk2\narrangements: [bottle]\nmodes: [robust]\ntasks: [t/hop.yaml]\nduration: 3\n",
                   "fixed.yaml")
    (run,) = load_campaign(fixed, tmp_path)[1]  # no goals needed; a given duration wins
    assert run.run_id == "bottle-robust-thop-r0" and run.options.duration == 3


def test_exclude_leaves_grid_cells_out(tmp_path):
    f = _write(tmp_path, "name: x\narrangements: [bottle, arch]\nmodes: [full, aligned]\ngoals: [[0, 0, 0], [1, 0, 0]]\n"
                         "exclude:\n  - {arrangement: arch, mode: aligned}\n  - {goal: [1, 0, 0], mode: full}\n")
    _, runs = load_campaign(f, tmp_path)
    assert sorted(r.run_id for r in runs) == sorted([
        "bottle-full-g0_0_0-r0", "bottle-aligned-g0_0_0-r0", "bottle-aligned-g1_0_0-r0",
        "arch-full-g0_0_0-r0"])
    for text, problem in (("  - {}\n", "field 'exclude.0': give at least one"),
                          ("  - {mode: robust}\n", "field 'exclude.0.mode': 'robust' is not one of"),
                          ("  - {arrangement: cups}\n", "field 'exclude.0.arrangement': 'cups' is not one of"),
                          ("  - {mode: full, colour: red}\n", "field 'exclude.0.colour'")):
        bad = _write(tmp_path, "name: x\narrangements: [bottle]\nmodes: [full]\ngoals: [[0, 0, 0]]\nexclude:\n" + text,
                     "bad.yaml")
        with pytest.raises(CampaignError, match=problem):
            load_campaign(bad, tmp_path)
    everything = _write(tmp_path, GRID.format(name="s") + "exclude:\n  - {mode: robust}\n", "all.yaml")
    with pytest.raises(CampaignError, match="no runs"):
        load_campaign(everything, tmp_path)


# ---- runs that must not be lost or kept wrongly ------------------------------------------------


def test_exactly_max_runs_listed_runs_are_accepted(tmp_path):
    from upright_cli.campaign import MAX_RUNS

    extra = "".join(f"  - {{arrangement: bottle, mode: robust, goal: [{i // 1000}, 0, 0], repeat: {i % 1000}}}\n"
                    for i in range(MAX_RUNS))
    f = _write(tmp_path, "name: many\nduration: 0.1\nruns:\n" + extra)
    raw = f.read_text()
    _, runs = within(120, lambda: load_campaign(f, tmp_path))
    assert len(runs) == MAX_RUNS
    # one more is refused, counted right
    g = _write(tmp_path, raw + "  - {arrangement: bottle, mode: none, goal: [0, 0, 0]}\n", "more.yaml")
    with pytest.raises(CampaignError, match=f"{MAX_RUNS + 1} runs; at most {MAX_RUNS}"):
        load_campaign(g, tmp_path)


def test_a_control_byte_in_one_arrangement_fails_only_its_run(tmp_path):
    text = (Path(__file__).resolve().parent.parent / "arrangements" / "bottle.yaml").read_text()
    bad = tmp_path / "ctl.yaml"
    bad.write_text(text.replace("description:", "# \x01\ndescription:", 1))
    f = _write(tmp_path, f"name: c0\narrangements: [{bad}, bottle]\nmodes: [robust]\ngoals: [[0, 0, 0]]\nduration: 0.1\n")
    _, runs = load_campaign(f, tmp_path / "runs")
    invalid = {r.run_id: r.invalid for r in runs}
    assert "ctl.yaml" in invalid["ctl-robust-g0_0_0-r0"] and invalid["bottle-robust-g0_0_0-r0"] == ""
    outcomes = {o.run_id: o.status for o in run_campaign(runs, jobs=1)}
    assert outcomes == {"ctl-robust-g0_0_0-r0": "failed", "bottle-robust-g0_0_0-r0": "done"}


def _meta(path: Path, name: str) -> dict:
    import json

    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return {k: json.loads(v) for m in make_reader(f).iter_metadata() if m.name == name for k, v in m.metadata.items()}


def test_an_edited_campaign_reruns_the_runs_it_changed(tmp_path):
    import hashlib

    from upright_cli.sim import options_digest

    text = "name: e\narrangements: [bottle]\nmodes: [robust, none]\ngoals: [[0, 0, 0]]\nduration: 0.1\n"
    f = _write(tmp_path, text)
    _, runs = load_campaign(f, tmp_path / "runs")
    assert {o.status for o in run_campaign(runs, jobs=2)} == {"done"}
    log = runs[0].log
    meta = _meta(log, "upright")
    assert meta["options_digest"] == options_digest(runs[0].options) and len(meta["options_digest"]) == 16
    assert meta["campaign"] == {"name": "e", "file": str(f), "digest": hashlib.sha256(f.read_bytes()).hexdigest()[:16]}
    # a comment changes the file's digest, not any run's options: nothing to do
    f.write_text("# a note\n" + text)
    _, runs = load_campaign(f, tmp_path / "runs")
    assert {o.status for o in run_campaign(runs, jobs=2)} == {"skipped"}
    # the duration, then the seed change: both runs are done again, each old log kept until then
    for edit, changed in (("duration: 0.1\n", "duration: 0.12\n"), ("modes: [robust, none]\n", "modes: [robust, none]\nseed: 3\n")):
        text = text.replace(edit, changed)
        f.write_text(text)
        _, runs = load_campaign(f, tmp_path / "runs")
        before = log.stat().st_ino
        outcomes = run_campaign(runs, jobs=2)
        assert [o.status for o in outcomes] == ["done", "done"], outcomes
        assert all("options changed: log replaced" in o.detail for o in outcomes)
        assert log.stat().st_ino != before and not list((tmp_path / "runs" / "e").glob("*.new"))
        assert _meta(log, "upright")["options_digest"] == options_digest(runs[0].options)
    assert read_run(log, topics=()).config["options"]["seed"] == 3
    # a run added, and one run's overrides changed: those two alone are done
    f.write_text(text.replace("modes: [robust, none]", "modes: [robust]")
                 + "runs:\n  - {arrangement: bottle, mode: none, goal: [0, 0, 0], overrides: {mu_scale: 0.5}}\n"
                 + "  - {arrangement: bottle, mode: none, goal: [1, 0, 0]}\n")
    _, runs = load_campaign(f, tmp_path / "runs")
    status = {o.run_id: o.status for o in run_campaign(runs, jobs=2)}
    assert status == {"bottle-robust-g0_0_0-r0": "skipped", "bottle-none-g0_0_0-r0": "done",
                      "bottle-none-g1_0_0-r0": "done"}, status


def test_a_stale_log_stays_when_its_rerun_fails(tmp_path):
    text = GRID.format(name="k")
    f = _write(tmp_path, text)
    _, runs = load_campaign(f, tmp_path / "runs")
    run_campaign(runs, jobs=1)
    old = runs[0].log.read_bytes()
    # vibration on the fixed-base panda is refused when the simulation is built: the rerun (other
    # options, so the complete log in its place is stale) fails
    f.write_text(text + "overrides: {robot: panda, vibration: 0.1}\n")
    log = runs[0].log
    _, runs = load_campaign(f, tmp_path / "runs")
    assert runs[0].log == log
    (o,) = run_campaign(runs, jobs=1)
    assert o.status == "failed" and log.read_bytes() == old and not list(log.parent.glob("*.new"))


def test_a_second_campaign_on_the_same_folder_is_refused(tmp_path):
    f = _write(tmp_path, LONG)
    proc, folder = _start(tmp_path, logs=2)
    try:
        logs = {p: p.stat().st_ino for p in folder.glob("*.mcap")}
        second = subprocess.run([sys.executable, "-m", "upright_cli.cli", "campaign", str(f), "--out",
                                 str(tmp_path / "runs"), "-j", "2"], capture_output=True, text=True, timeout=90)
        lines = second.stderr.strip().splitlines()
        assert second.returncode == 2 and len(lines) == 1, second.stderr
        assert lines[0] == (f"Error: {folder} is in use by another upright campaign (pid {proc.pid}); "
                            "wait for it or use another --out")
        # the first campaign's logs in progress are still there, the same files
        assert {p: p.stat().st_ino for p in logs} == logs
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        proc.communicate(timeout=60)
    assert proc.returncode == 130


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="process checks read /proc")
def test_sigterm_to_one_worker_fails_no_other_run(tmp_path):
    text = "name: q\narrangements: [bottle]\nmodes: [none, upward, full, robust]\ngoals: [[0, 0, 0]]\nduration: 1.5\n"
    proc, folder = _start(tmp_path, text, logs=2)
    worker = next(p for p in _children(proc.pid) if "spawn_main" in Path(f"/proc/{p}/cmdline").read_text())
    os.kill(worker, signal.SIGTERM)
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0 and "failed: " not in err.decode(), err.decode()[-2000:]
    assert "4 run, 0 already complete, 0 failed" in out.decode()
    assert sorted(p.name for p in folder.glob("*.mcap*")) == sorted(
        f"bottle-{m}-g0_0_0-r0.mcap" for m in ("none", "upward", "full", "robust"))
    assert all(log_is_complete(p) for p in folder.glob("*.mcap"))


def _interrupted_outside_the_loop(opt):
    """In a worker: the run as a SIGTERM leaves it when it comes between the run's set-up and its
    loop, or while its summary is written (the loop's handler raises there; nothing catches it)."""
    import upright_cli.sim as sim
    from upright_cli.campaign import _run_one
    from upright_cli.sim.loop import _Interrupt

    def interrupted(*args, **kwargs):
        raise _Interrupt

    sim.run_simulation = interrupted
    return _run_one(opt)


def test_a_worker_interrupted_outside_its_loop_takes_no_further_run():
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool

    from upright_cli.campaign import _worker_init
    from upright_cli.sim import SimOptions

    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(1, mp_context=ctx, initializer=_worker_init, initargs=(ctx.Event(), os.getpid())) as pool:
        first = pool.submit(_interrupted_outside_the_loop, SimOptions())
        second = pool.submit(os.getpid)  # a queued run: the stopped worker must not take it
        assert isinstance(first.exception(timeout=120), BrokenProcessPool), first.exception()
        assert isinstance(second.exception(timeout=120), BrokenProcessPool)
