"""Campaigns: grids of simulation runs launched with one command (``upright campaign FILE``).

```yaml
name: fig5                       # runs go to <out>/<name>/
description: The paper's Fig. 5 grid
arrangements: [bottle, arch, cups]
modes: [none, upward, full, robust]
goals: [[-2, 1, 0], [2, 0, -0.25], [0, -2, 0.25]]
repeats: 3
duration: 10.0
seed: 0                          # repeat r of every cell uses seed + r
mu_noise: 0.05                   # seeded perturbation of the simulated friction (repeats differ)
scenarios: [scenarios/throw_front.yaml]   # optional grid dimension (default: no scenario)
tasks: [null, tasks/square.yaml] # optional: task files instead of the goals (null: the goals); a task's
                                 # runs last its own duration unless `duration` is given
# scenario, config_path and robot files: as given, or relative to this file's folder
overrides: {latency: none}       # any other run option, for every run (robot: ur10 runs them on another robot)
sweeps:                          # optional: each option swept alone (disturbances, latency, mu_noise, realtime)
  mu_scale: [1.0, 0.5, 0.2]      # run ids get -mu_scale0.5 ...; the nominal run once, as -nominal
runs:                            # optional extra runs, each with its own overrides
  - {arrangement: box, mode: full, goal: [2, 0, -0.25], repeat: 0, overrides: {mu_noise: 0.2}}
```

Bounds: ``repeats`` at most 1000 and at most 10,000 runs in all; ``name`` is one plain file
name (letters, digits, ``_ . -``, not starting with a dot); ``goals``, ``duration``, ``seed``,
``mu_noise`` and every override are the run options of :data:`upright_cli.sim.OPTIONS`, with
their bounds. Every run's options are checked when the file is loaded (a bad one is the error
``FILE: run 'ID': field 'OPTION': PROBLEM``); a run whose arrangement, robot, scenario or
controller file cannot be loaded is reported as failed with the reason and the others run.

Every run has a fixed log path ``<out>/<name>/<arrangement>-<mode>-g<goal>[-<scenario>]-r<repeat>.mcap``
(``-t<task>`` in place of ``-g<goal>`` for a task's run).
A run whose log is complete (footer and the summary of an uninterrupted run) and records the
run's own options (its ``options_digest``) is skipped, so an interrupted campaign resumes
where it stopped; a complete log of other options (the file was edited) is replaced once the
run's new log is complete; any other log (a killed or interrupted run) is deleted and the run
starts again. A campaign holds an exclusive lock on its output folder while it runs.
Runs execute in parallel worker processes; one that fails is reported and the others go on.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

from pydantic import Field

from . import inputs
from .errors import UprightError, did_you_mean, short_repr
from .lifetime import die_with_parent
from .disturbances import SWEPT
from .sim import OPTIONS, CampaignTag, SimOptions, goal_text, option_problems, options_digest, pydantic_type
from .vocabulary import Mode, Strict

#: The grid's typed keys: each is the run option's own declaration (upright_cli.sim.options).
Goal = pydantic_type("goal")
#: Options a campaign may sweep, one at a time (``sweeps:``), and their nominal values
#: (``realtime: [true]``: every cell both in the synchronous loop and in real time); a CoM
#: offset is a point, not a level: it is set per run (``runs:`` overrides).
SWEEPABLE = {**{k: v for k, v in SWEPT.items() if k != "com_offset"}, "mu_noise": None, "realtime": False}
#: Run options a campaign may override: every run option but what the grid sets and what
#: says where a run goes or how it is watched.
OVERRIDABLE = set(OPTIONS) - {"arrangement", "mode", "goal", "duration", "seed", "out", "name", "gui", "log_file",
                              "task"}


class CampaignError(UprightError):
    """A campaign file is malformed."""


MAX_REPEATS = 1000
MAX_RUNS = 10_000


class ExtraRun(Strict):
    arrangement: str
    mode: Mode
    goal: Goal
    repeat: int = Field(0, ge=0, lt=MAX_REPEATS)
    overrides: dict = {}


class Exclusion(Strict):
    """Grid cells to leave out: every cell matching all the keys given (at least one)."""

    arrangement: str | None = None
    mode: Mode | None = None
    goal: Goal | None = None
    scenario: str | None = None

    def matches(self, arrangement: str, mode: str, goal, scenario: str | None) -> bool:
        """Whether the cell is left out; ``goal`` None for a task's cell (no goal excludes it)."""
        return ((self.arrangement is None or self.arrangement == arrangement)
                and (self.mode is None or self.mode == mode)
                and (self.goal is None or goal is not None and [float(g) for g in self.goal] == [float(g) for g in goal])
                and (self.scenario is None or self.scenario == scenario))


class CampaignSpec(Strict):
    name: str = Field(pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.-]{0,99}$")  # one path component, never . or ..
    description: str = ""
    arrangements: list[str] = []
    modes: list[Mode] = []
    goals: list[Goal] = []
    scenarios: list[str | None] = [None]
    tasks: list[str | None] = [None]  # task files (upright_cli.tasks), each replacing the goal of its runs
    repeats: int = Field(1, ge=1, le=MAX_REPEATS)
    duration: pydantic_type("duration") = 10.0
    seed: pydantic_type("seed") = 0  # repeat r runs with seed + r, checked as the run's own seed
    mu_noise: pydantic_type("mu_noise") = 0.0
    overrides: dict = {}
    runs: Annotated[list[ExtraRun], Field(max_length=MAX_RUNS)] = []
    sweeps: dict[str, Annotated[list[bool | float | str | None], Field(min_length=1, max_length=50)]] = {}
    exclude: list[Exclusion] = []


@dataclass(frozen=True)
class CampaignRun:
    """One run of a campaign: its id (the log's file stem) and its options; ``invalid`` says why
    it cannot run (a file it names does not load), "" if it can. ``replaces``: the run has a
    complete log of other options (the campaign file was edited), which stays until the new
    log is complete: the run is written to :attr:`target` and renamed over :attr:`log`."""

    run_id: str
    options: SimOptions
    invalid: str = ""
    replaces: bool = False

    @property
    def log(self) -> Path:
        return Path(self.options.log_file)

    @property
    def target(self) -> Path:
        """Where the run writes its log: :attr:`log`, or beside it while it replaces a stale one
        (a name a report's ``*.mcap`` walk does not pick up)."""
        return self.log.with_name(self.log.name + ".new") if self.replaces else self.log


@dataclass(frozen=True)
class RunOutcome:
    """status: "done", "skipped" (already complete) or "failed" (with the reason)."""

    run_id: str
    status: str
    detail: str = ""


def _run_label(entry) -> str | None:
    """An extra run named by its run id, when its arrangement, mode, goal and repeat make one."""
    if not isinstance(entry, dict):
        return None
    arr, mode, goal, repeat = (entry.get(k) for k in ("arrangement", "mode", "goal", "repeat"))
    repeat = 0 if repeat is None else repeat
    if not (isinstance(arr, str) and isinstance(mode, str) and isinstance(goal, list) and len(goal) == 3
            and all(isinstance(g, (int, float)) and not isinstance(g, bool) for g in goal) and isinstance(repeat, int)):
        return None
    return f"'{Path(arr).stem}-{mode}-g{goal_text(goal)}-r{repeat}'"


#: A campaign file as the input loader sees it (upright_cli/inputs.py).
_KIND = inputs.Kind(CampaignSpec, CampaignError, {"runs": inputs.Entries("run", _run_label)},
                    "with name, arrangements, modes, goals, ...", empty_ok=True)


def _check_overrides(source: str, item: str | None, overrides: dict) -> dict:
    for k in overrides:
        if k not in OVERRIDABLE:
            hint = did_you_mean(k, sorted(OVERRIDABLE)) or f"allowed: {', '.join(sorted(OVERRIDABLE))}"
            raise _KIND.fail(source, item, f"overrides.{k}", f"unknown run option ({hint})")
    return dict(overrides)


def load_campaign(path: str | Path, out: str | Path = "runs") -> tuple[CampaignSpec, list[CampaignRun]]:
    """Parse a campaign file into its runs (grid first, then the extra runs)."""
    source = str(path)
    text, raw = inputs.read_document(_KIND, path)
    if isinstance(raw, dict):
        grid = 1  # arrangements x modes x goals (any absent or empty: no grid runs) x scenarios
        for key in ("arrangements", "modes", "goals", "scenarios", "tasks"):
            given = isinstance(raw.get(key), list)
            grid *= len(raw[key]) if given else int(key in ("scenarios", "tasks"))
        if isinstance(raw.get("sweeps"), dict):
            grid *= 1 + sum(len(v) for v in raw["sweeps"].values() if isinstance(v, list))
        repeats = raw.get("repeats", 1)
        extra = len(raw["runs"]) if isinstance(raw.get("runs"), list) else 0
        if isinstance(repeats, int) and not isinstance(repeats, bool) and 1 <= repeats <= MAX_REPEATS \
                and grid * repeats + extra > MAX_RUNS:
            raise CampaignError(f"{source}: {grid * repeats + extra} runs; at most {MAX_RUNS} in one campaign (split it)")
    spec = inputs.validate(_KIND, raw, source)
    common = _check_overrides(source, None, spec.overrides)
    for i, ex in enumerate(spec.exclude):
        if ex.arrangement is ex.mode is ex.goal is ex.scenario is None:
            raise CampaignError(f"{source}: field 'exclude.{i}': give at least one of arrangement, mode, goal, scenario")
        if ex.arrangement is not None and ex.arrangement not in spec.arrangements:
            raise CampaignError(f"{source}: field 'exclude.{i}.arrangement': {short_repr(ex.arrangement)} is not "
                                "one of the campaign's arrangements")
        if ex.mode is not None and ex.mode not in spec.modes:
            raise CampaignError(f"{source}: field 'exclude.{i}.mode': {ex.mode!r} is not one of the campaign's modes")
    folder = Path(out) / spec.name
    runs: list[CampaignRun] = []
    tag_of_file = CampaignTag(spec.name, source, _text_digest(text))

    def add(arr, mode, goal, repeat, extra, scenario=None, sweep_tag="", task=None):
        scenario = extra.pop("scenario", scenario)
        tag = f"-{Path(scenario).stem}" if isinstance(scenario, str) and scenario else ""
        target = f"t{Path(task).stem}" if isinstance(task, str) and task else f"g{goal_text(goal)}"
        run_id = f"{Path(arr).stem}-{mode}-{target}{tag}{sweep_tag}-r{repeat}"
        for key, value in (("scenario", scenario), ("config_path", extra.get("config_path")), ("task", task)):
            if (why := OPTIONS[key].problem(value)) is not None:  # before it is used as a path
                raise CampaignError(f"{source}: run '{run_id}': field '{key}': {why}")
        if scenario:
            extra["scenario"] = str(_relative_to(path, scenario))
        if task:
            extra["task"] = str(_relative_to(path, task))
        if extra.get("config_path"):
            extra["config_path"] = str(_relative_to(path, extra["config_path"]))
        if extra.get("robot") and Path(extra["robot"]).suffix in (".yaml", ".yml"):  # a file, not a shipped name
            extra["robot"] = str(_relative_to(path, extra["robot"]))
        fields = {"mu_noise": spec.mu_noise, **extra}
        if task and "duration" not in raw and extra["task"] not in durations:  # each task file read once
            durations[extra["task"]] = _task_duration(extra["task"], spec.duration)
        duration = durations[extra["task"]] if task and "duration" not in raw else spec.duration
        opt = SimOptions(arrangement=arr, mode=mode, goal=tuple(float(g) for g in goal), duration=duration,
                         seed=spec.seed + repeat, out=str(folder), log_file=str(folder / f"{run_id}.mcap"),
                         campaign=tag_of_file, **fields)
        bad = option_problems(opt)
        if bad:
            raise CampaignError(f"{source}: run '{run_id}': field '{bad[0][0]}': {bad[0][1]}")
        if run_id in seen:
            raise CampaignError(f"{source}: run '{run_id}' appears twice")
        seen.add(run_id)
        runs.append(CampaignRun(run_id, opt))

    seen: set[str] = set()
    durations: dict[str, float] = {}  # a task file's own duration [s], by its path

    points = _sweep_points(source, spec.sweeps, common)
    # a task replaces the goal: its runs are not repeated once per goal (a campaign of tasks alone
    # needs no goals)
    targets = [(goal, None) for goal in spec.goals if None in spec.tasks]
    targets += [(spec.goals[0] if spec.goals else (0.0, 0.0, 0.0), task) for task in spec.tasks if task]
    for scenario in spec.scenarios:
        for arr in spec.arrangements:
            for goal, task in targets:
                for mode in spec.modes:
                    if any(ex.matches(arr, mode, None if task else goal, scenario) for ex in spec.exclude):
                        continue
                    for tag, values in points:
                        for r in range(spec.repeats):
                            add(arr, mode, goal, r, {**common, **values}, scenario, tag, task)
    for i, extra in enumerate(spec.runs):
        add(extra.arrangement, extra.mode, extra.goal, extra.repeat,
            {**common, **_check_overrides(source, _KIND.entries["runs"].item(raw["runs"][i], i),
                                          extra.overrides)})
    if not runs:
        raise CampaignError(f"{source}: no runs (give arrangements, modes and goals, or runs)")
    return spec, _mark_unloadable(runs)


def _task_duration(task: str, otherwise: float) -> float:
    """A task's own duration (:func:`upright_cli.tasks.files.default_duration`); ``otherwise``
    when it does not load (its runs are then marked invalid with the loader's message)."""
    from .tasks.files import default_duration, load_task

    try:
        return default_duration(load_task(task))
    except UprightError:
        return otherwise


def _text_digest(text: str) -> str:
    """First 16 hex digits of the SHA-256 of the campaign file's text (as read, once, by the loader)."""
    import hashlib

    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _sweep_points(source: str, sweeps: dict, common: dict) -> list[tuple[str, dict]]:
    """(run-id tag, overrides) of every point of the sweeps: each option swept alone from the
    others' nominal values, the nominal run once (tag ``-nominal``); no sweeps: one plain point."""
    if not sweeps:
        return [("", {})]
    points = [("-nominal", {})]
    for key, values in sweeps.items():
        if key not in SWEEPABLE:
            raise CampaignError(f"{source}: field 'sweeps.{key}': cannot be swept (sweepable: "
                                f"{', '.join(sorted(SWEEPABLE))})")
        nominal = common.get(key, SWEEPABLE[key])
        for v in values:
            if v == nominal:
                continue  # the nominal run stands for it
            if isinstance(v, bool):
                text = "" if v else "-off"
            else:
                text = "none" if v is None else (f"{v:g}" if isinstance(v, (int, float)) else str(v))
            points.append((f"-{key}{text}", {key: v}))
    return points


def _mark_unloadable(runs: list[CampaignRun]) -> list[CampaignRun]:
    """The runs, each whose arrangement, robot, scenario or controller file does not load marked
    ``invalid`` with the loader's one-line message (each distinct file is loaded once)."""
    from .arrangement import load_arrangement
    from .mpc.config import load_config
    from .robot_file import load_robot_file
    from .scenario import load_scenario
    from .tasks import load_task

    problems: dict[tuple[str, str], str] = {}

    def problem(kind: str, name: str | None, load) -> str:
        if name is None:
            return ""
        if (kind, name) not in problems:
            try:
                load(name)
                problems[kind, name] = ""
            except UprightError as exc:
                problems[kind, name] = str(exc)
            except Exception as exc:  # a loader's own failure on one file is still that file's runs' alone
                first = (str(exc).splitlines() or [""])[0]
                problems[kind, name] = f"{name}: cannot be loaded ({type(exc).__name__}: {first})"
        return problems[kind, name]

    out = []
    for r in runs:
        o = r.options
        why = (problem("arrangement", o.arrangement, load_arrangement) or problem("robot", o.robot, load_robot_file)
               or problem("scenario", o.scenario, load_scenario) or problem("task", o.task, load_task)
               or problem("config", o.config_path, load_config))
        out.append(dataclasses.replace(r, invalid=why) if why else r)
    return out


def _relative_to(campaign_file, p: str) -> Path:
    """A scenario or controller-configuration path as given if it exists, else relative to the
    campaign file's folder."""
    q = Path(p)
    if q.exists() or q.is_absolute():
        return q
    alt = Path(campaign_file).parent / q
    return alt if alt.exists() else q


def log_is_complete(path: Path) -> bool:
    """The run ran to its end: the log has its footer and a summary of an uninterrupted run."""
    return _read_complete(path) is not None


def _read_complete(path: Path):
    """The log at ``path`` (RunData) if it is complete, else None."""
    from .log import read_run

    if not path.exists():
        return None
    try:
        run = read_run(path, topics=())
    except UprightError:
        return None
    complete = run.complete and run.summary is not None and not run.summary.get("interrupted", False)
    return run if complete else None


def recorded_digest(data) -> str | None:
    """The ``options_digest`` a log read back (:class:`~upright_cli.log.RunData`) records in its
    ``upright`` metadata; for a log written before digests were recorded, the digest of the
    options its ``config`` metadata holds. None if the log has neither."""
    digest = data.upright.get("options_digest")
    if isinstance(digest, str):
        return digest
    options = data.config.get("options")
    return options_digest(options) if isinstance(options, dict) else None


def log_state(run: CampaignRun) -> str:
    """"complete" (a complete log of the run's options), "stale" (a complete log of other
    options: the campaign file changed since), "not a file" (a link or special file there:
    never read, nor replaced) or "missing" (no log, or one cut off)."""
    from .files import target_problem

    if target_problem(run.log, ours=True):  # a link, a directory, a FIFO, ...
        return "not a file"
    data = _read_complete(run.log)  # one read: completeness and the recorded digest
    if data is None:
        return "missing"
    return "complete" if recorded_digest(data) == options_digest(run.options) else "stale"


def _remove_own(path: Path) -> None:
    """Remove a regular file the campaign wrote (a cut-off log); a link there is left alone."""
    from .files import target_problem

    if path.exists() and not target_problem(path, ours=True):
        path.unlink()


#: In a worker process: set once the campaign is stopping (queued runs then do not start).
_STOP = None
#: Attempts a run gets when its worker process crashes (a crash breaks the whole pool, so
#: runs that were merely queued or running beside it are tried again in a new one).
ATTEMPTS = 2


def _worker_init(stop, parent_pid: int) -> None:
    """Runs in each worker as it starts. Ctrl-C is the parent's to handle: it stops the runs
    with SIGTERM, which a running simulation turns into a clean finish and which otherwise
    ends the worker at once. On Linux the worker gets SIGTERM when its parent dies, so a
    killed campaign leaves no runs going."""
    global _STOP
    import signal

    from .mpc.solvers import single_blas_thread

    _STOP = stop
    single_blas_thread()  # one run per core; and a run's numbers must not depend on the engine's threads
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, lambda signum, frame: os._exit(1))  # idle or setting up: nothing to save
    die_with_parent(parent_pid)


def _run_one(opt: SimOptions, write_to: Path | None = None) -> dict | None:
    """Worker: one simulation (its log at ``write_to`` if given); its summary as a dict
    (raises on failure); None if the campaign is stopping and the run did not start."""
    from .sim import run_simulation

    if _STOP is not None and _STOP.is_set():
        return None
    try:
        summary = run_simulation(opt, write_to=write_to).as_dict()
    except Exception:
        raise  # the run's own failure: reported, and the worker takes the next run
    except BaseException:
        # SIGTERM that came while the run was being set up for its loop or summed up after it
        # (outside the loop's handler) escapes as an exception; returned, it would leave this
        # worker alive to take a queued run after its pool was stopped, and that run's log would
        # then be in the way of the run's retry ("File exists")
        os._exit(1)
    if summary["interrupted"]:
        # SIGTERM (workers ignore SIGINT): from the parent stopping the campaign or, via the
        # parent-death signal, because the parent is gone. The log is closed; this worker must
        # not take the next queued run.
        os._exit(1)
    return summary


def batches(todo: list[CampaignRun], jobs: int) -> list[tuple[list[CampaignRun], int]]:
    """The runs in the order they are run, as (runs, how many at a time): the synchronous ones
    ``jobs`` at a time, then the real-time ones one at a time — their timing is what they
    measure, so no other run may share the machine with them."""
    return [([r for r in todo if not r.options.realtime], jobs), ([r for r in todo if r.options.realtime], 1)]


class CampaignInterrupted(UprightError):
    """Ctrl-C (or SIGTERM) stopped a campaign; ``outcomes`` are those of the runs that finished."""

    def __init__(self, outcomes: list[RunOutcome]):
        self.outcomes = outcomes
        super().__init__(f"interrupted after {sum(o.status == 'done' for o in outcomes)} runs")

    def __reduce__(self):
        return (type(self), (self.outcomes,))


def _prepare(runs: list[CampaignRun], report) -> list[CampaignRun]:
    """The runs still to do; every other run is reported (invalid, complete, or in the way).
    A complete log of other options than the run's (the file was edited since) is kept until
    its run's new log is complete (:attr:`CampaignRun.replaces`)."""
    todo = []
    for run in runs:
        state = "" if run.invalid else log_state(run)
        if run.invalid:
            report(RunOutcome(run.run_id, "failed", run.invalid))
        elif state == "not a file":  # checked before anything reads it: a link is never followed, nor deleted
            report(RunOutcome(run.run_id, "failed", f"{run.log}: not a regular file; not overwritten"))
        elif state == "complete":
            report(RunOutcome(run.run_id, "skipped", "already complete"))
        else:
            run = dataclasses.replace(run, replaces=state == "stale")
            _remove_own(run.target)  # cut off by an interruption: start that run again
            todo.append(run)
    return todo


def _finish(run: CampaignRun) -> None:
    """A run's new log is complete: it replaces the stale one it was written beside."""
    if run.replaces:
        os.replace(run.target, run.log)


def outcome_of(run: CampaignRun, summary: dict) -> RunOutcome:
    """A finished run's outcome from its summary (as a dict)."""
    detail = ("options changed: log replaced; " if run.replaces else "") + \
        f"max error {max(summary['max_error_m'].values(), default=0.0) * 1e3:.1f} mm" + (
        f", dropped {', '.join(summary['dropped'])}" if summary["dropped"] else "")
    return RunOutcome(run.run_id, "done", detail)


#: The engines a campaign runs on: worker processes on this machine, or Ray tasks.
ENGINES = ("local", "ray")
#: The lock file in a campaign's output folder (docs/design.md §Campaigns).
LOCK_NAME = ".upright-campaign.lock"


@contextlib.contextmanager
def campaign_lock(folders):
    """Hold an exclusive ``flock`` on ``LOCK_NAME`` in each output folder (created if need be)
    while the block runs: a second campaign on the same folder would delete the first's
    in-progress logs as cut off. The holder's pid is written in the file for the message.
    The lock goes with the process (closed descriptor, or death): nothing to clean up."""
    from .files import LockHeld, check_output_dir, lock_file

    fds, mine = [], []
    try:
        for shown in sorted(Path(f) for f in folders):
            folder = shown.absolute()
            if folder in _HELD:  # this process holds it already (the CLI, then run_campaign)
                continue
            check_output_dir(folder, "campaign output directory", create=False)  # why not, if it cannot be
            check_output_dir(folder, "campaign output directory")
            try:
                fds.append(lock_file(folder / LOCK_NAME))
            except LockHeld as held:
                raise UprightError(f"{shown} is in use by another upright campaign (pid {held.holder}); "
                                   "wait for it or use another --out") from None
            _HELD.add(folder)
            mine.append(folder)
        yield
    finally:
        _HELD.difference_update(mine)
        for fd in fds:
            os.close(fd)


#: Output folders whose lock this process holds.
_HELD: set[Path] = set()


def run_campaign(runs: list[CampaignRun], jobs: int | None = None, on_outcome=None, engine: str = "local",
                 address: str | None = None, on_started=None) -> list[RunOutcome]:
    """Run every run that has no complete log of its options yet, ``jobs`` at a time (default:
    the core count), holding :func:`campaign_lock` on the output folders throughout (another
    campaign there: :class:`UprightError`). ``on_outcome(RunOutcome)`` is called as each
    finishes (or is skipped, or is invalid).

    engine "local": worker processes here; real-time runs (``realtime``) after the others, one at a
    time, as their timing is what they measure. Ctrl-C (KeyboardInterrupt) or SIGTERM stops the
    running simulations — each leaves a readable log of an interrupted run, which the next
    invocation starts again — starts no queued run, and raises :class:`CampaignInterrupted`. A
    worker that crashes (a segfault) fails only its own run: the others are tried again, up to
    :data:`ATTEMPTS` times each.

    engine "ray": Ray tasks (:mod:`upright_cli.ray_engine`), on a local instance of ``jobs``
    CPUs or the cluster at ``address``; ``on_started(seconds, cpus)`` once Ray is up. Ctrl-C cancels
    the outstanding tasks (their runs leave no log) and raises :class:`CampaignInterrupted`."""
    if engine not in ENGINES:
        raise UprightError(f"engine '{engine}': one of {', '.join(ENGINES)}")
    if engine == "ray" and any(r.options.realtime for r in runs):
        raise UprightError("option 'engine': real-time runs need the machine to themselves, one at a time; run this "
                           "campaign with --engine local")
    outcomes: list[RunOutcome] = []

    def report(o: RunOutcome):
        outcomes.append(o)
        if on_outcome:
            on_outcome(o)

    with campaign_lock({r.log.parent for r in runs}):
        todo = _prepare(runs, report)
        if todo:
            _execute(todo, report, outcomes, jobs, engine, address, on_started)
    return outcomes


def _execute(todo: list[CampaignRun], report, outcomes: list[RunOutcome], jobs, engine, address, on_started) -> None:
    """Run ``todo`` on ``engine`` (see :func:`run_campaign`), reporting each outcome."""
    import multiprocessing
    import signal
    from concurrent.futures.process import BrokenProcessPool

    def on_term(signum, frame):  # SIGTERM stops a campaign as Ctrl-C does, on either engine
        raise KeyboardInterrupt

    previous_term = None
    try:
        previous_term = signal.signal(signal.SIGTERM, on_term)
    except ValueError:  # not the main thread
        pass
    if engine == "ray":
        from .ray_engine import run_ray

        try:
            run_ray(todo, lambda run, summary: report(outcome_of(run, summary)),
                    lambda run, why: report(RunOutcome(run.run_id, "failed", why)), jobs, address, on_started)
        except KeyboardInterrupt:
            raise CampaignInterrupted(outcomes) from None
        finally:
            if previous_term is not None:
                signal.signal(signal.SIGTERM, previous_term)
        return
    ctx = multiprocessing.get_context("spawn")
    stop = ctx.Event()
    jobs = max(1, jobs or os.cpu_count() or 1)
    attempts = {run.run_id: 0 for run in todo}
    pool = None
    try:
        for todo, jobs in batches(todo, jobs):
            while todo:
                pool = ProcessPoolExecutor(max_workers=min(jobs, len(todo)), mp_context=ctx, initializer=_worker_init,
                                           initargs=(stop, os.getpid()))
                futures = {pool.submit(_run_one, run.options, run.target if run.replaces else None): run for run in todo}
                todo = []
                for fut in as_completed(futures):
                    run = futures[fut]
                    try:
                        summary = fut.result()
                        if summary is None:
                            continue  # the campaign is stopping
                        _finish(run)
                        report(outcome_of(run, summary))
                    except BrokenProcessPool:
                        attempts[run.run_id] += 1
                        if attempts[run.run_id] < ATTEMPTS:
                            todo.append(run)
                        else:
                            report(RunOutcome(run.run_id, "failed", f"its worker process crashed {ATTEMPTS} times"))
                    except Exception as exc:  # one bad run must not stop the campaign
                        if run.replaces:
                            _remove_own(run.target)  # the stale log stays
                        report(RunOutcome(run.run_id, "failed", f"{type(exc).__name__}: {exc}".splitlines()[0]))
                pool.shutdown(wait=True)
                # a broken pool's futures fail before its other workers are stopped, and a worker
                # that was starting a run may still create that run's log after its future failed:
                # a retried run's leftover log is removed only now, with every worker of the old
                # pool gone (removed earlier, the retry found it recreated: "File exists")
                for run in todo:
                    _remove_own(run.target)
    except KeyboardInterrupt:
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not leave orphans
        try:
            stop.set()
            if pool is not None:
                for proc in list((getattr(pool, "_processes", None) or {}).values()):
                    if proc.is_alive():
                        proc.terminate()  # SIGTERM: the simulation finishes its log as interrupted
                pool.shutdown(wait=True, cancel_futures=True)
        finally:
            signal.signal(signal.SIGINT, previous)
        raise CampaignInterrupted(outcomes) from None
    finally:
        if previous_term is not None:
            signal.signal(signal.SIGTERM, previous_term)
