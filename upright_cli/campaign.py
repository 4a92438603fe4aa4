"""Campaigns: grids of simulation runs launched with one command (``upright campaign FILE``).

```yaml
name: fig5                       # runs go to <out>/<name>/
description: The paper's Fig. 5 grid
arrangements: [bottle, arch, cups]
modes: [none, upward, full, robust]
goals: [[-2, 1, 0], [2, 0, -0.25], [0, 2, 0.25]]
repeats: 3
duration: 10.0
seed: 0                          # repeat r of every cell uses seed + r
mu_noise: 0.05                   # seeded perturbation of the simulated friction (repeats differ)
scenarios: [scenarios/throw_front.yaml]   # optional grid dimension (default: no scenario)
# scenario and config_path files: as given, or relative to this file's folder
overrides: {latency: none}       # any other run option, for every run
runs:                            # optional extra runs, each with its own overrides
  - {arrangement: box, mode: full, goal: [2, 0, -0.25], repeat: 0, overrides: {mu_noise: 0.2}}
```

Every run has a fixed log path ``<out>/<name>/<arrangement>-<mode>-g<goal>[-<scenario>]-r<repeat>.mcap``.
A run whose log is complete (footer and the summary of an uninterrupted run) is skipped, so
an interrupted campaign resumes where it stopped; any other log (a killed or interrupted
run) is deleted and the run starts again.
Runs execute in parallel worker processes; one that fails is reported and the others go on.
"""

from __future__ import annotations

import dataclasses
import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from .errors import UprightError, read_yaml, validation_problem
from .sim import SimOptions, goal_text

Mode = Literal["none", "upward", "full", "robust", "aligned"]
Goal = Annotated[list[float], Field(min_length=3, max_length=3)]
#: Run options a campaign may override (everything of SimOptions but what the grid sets).
OVERRIDABLE = {f.name for f in dataclasses.fields(SimOptions)} - {"arrangement", "mode", "goal", "duration", "seed",
                                                                   "out", "name", "gui", "log_file"}


class CampaignError(UprightError):
    """A campaign file is malformed."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ExtraRun(_Strict):
    arrangement: str
    mode: Mode
    goal: Goal
    repeat: int = Field(0, ge=0)
    overrides: dict = {}


class CampaignSpec(_Strict):
    name: str = Field(pattern=r"^[A-Za-z0-9_.-]+$")
    description: str = ""
    arrangements: list[str] = []
    modes: list[Mode] = []
    goals: list[Goal] = []
    scenarios: list[str | None] = [None]
    repeats: int = Field(1, ge=1)
    duration: float = Field(10.0, gt=0)
    seed: int = 0
    mu_noise: float = Field(0.0, ge=0, le=1)
    overrides: dict = {}
    runs: list[ExtraRun] = []


@dataclass(frozen=True)
class CampaignRun:
    """One run of a campaign: its id (the log's file stem) and its options."""

    run_id: str
    options: SimOptions

    @property
    def log(self) -> Path:
        return Path(self.options.log_file)


@dataclass(frozen=True)
class RunOutcome:
    """status: "done", "skipped" (already complete) or "failed" (with the reason)."""

    run_id: str
    status: str
    detail: str = ""


def _check_overrides(source: str, where: str, overrides: dict) -> dict:
    for k in overrides:
        if k not in OVERRIDABLE:
            raise CampaignError(f"{source}: {where}field 'overrides.{k}': unknown run option "
                                f"(allowed: {', '.join(sorted(OVERRIDABLE))})")
    return dict(overrides)


def load_campaign(path: str | Path, out: str | Path = "runs") -> tuple[CampaignSpec, list[CampaignRun]]:
    """Parse a campaign file into its runs (grid first, then the extra runs)."""
    source = str(path)
    raw = read_yaml(path, CampaignError)
    try:
        spec = CampaignSpec.model_validate(raw if raw is not None else {})
    except ValidationError as exc:
        e = exc.errors()[0]
        field = ".".join(str(p) for p in e["loc"]) or "(top level)"
        raise CampaignError(f"{source}: field '{field}': {validation_problem(e)}") from None
    common = _check_overrides(source, "", spec.overrides)
    folder = Path(out) / spec.name
    runs: list[CampaignRun] = []

    def add(arr, mode, goal, repeat, extra, scenario=None):
        scenario = extra.pop("scenario", scenario)
        tag = f"-{Path(scenario).stem}" if scenario else ""
        run_id = f"{Path(arr).stem}-{mode}-g{goal_text(goal)}{tag}-r{repeat}"
        if scenario:
            extra["scenario"] = str(_relative_to(path, scenario))
        if extra.get("config_path"):
            extra["config_path"] = str(_relative_to(path, extra["config_path"]))
        fields = {"mu_noise": spec.mu_noise, **extra}
        opt = SimOptions(arrangement=arr, mode=mode, goal=tuple(float(g) for g in goal), duration=spec.duration,
                         seed=spec.seed + repeat, out=str(folder), log_file=str(folder / f"{run_id}.mcap"), **fields)
        if any(r.run_id == run_id for r in runs):
            raise CampaignError(f"{source}: run '{run_id}' appears twice")
        runs.append(CampaignRun(run_id, opt))

    for scenario in spec.scenarios:
        for arr in spec.arrangements:
            for goal in spec.goals:
                for mode in spec.modes:
                    for r in range(spec.repeats):
                        add(arr, mode, goal, r, dict(common), scenario)
    for i, extra in enumerate(spec.runs):
        add(extra.arrangement, extra.mode, extra.goal, extra.repeat,
            {**common, **_check_overrides(source, f"runs #{i + 1}: ", extra.overrides)})
    if not runs:
        raise CampaignError(f"{source}: no runs (give arrangements, modes and goals, or runs)")
    return spec, runs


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
    from .log import read_run

    if not path.exists():
        return False
    try:
        run = read_run(path, topics=())
    except UprightError:
        return False
    return run.complete and run.summary is not None and not run.summary.get("interrupted", False)


def _run_one(opt: SimOptions) -> dict:
    """Worker: one simulation; its summary as a dict (raises on failure)."""
    from .sim import run_simulation

    return run_simulation(opt).as_dict()


def run_campaign(runs: list[CampaignRun], jobs: int | None = None, on_outcome=None) -> list[RunOutcome]:
    """Run every run that has no complete log yet, ``jobs`` at a time (default: the core count).
    ``on_outcome(RunOutcome)`` is called as each finishes (or is skipped)."""
    outcomes: list[RunOutcome] = []

    def report(o: RunOutcome):
        outcomes.append(o)
        if on_outcome:
            on_outcome(o)

    todo = []
    for run in runs:
        if log_is_complete(run.log):
            report(RunOutcome(run.run_id, "skipped", "already complete"))
            continue
        if run.log.exists():  # cut off by an interruption: start that run again
            run.log.unlink()
        todo.append(run)
    if not todo:
        return outcomes
    import multiprocessing

    jobs = max(1, jobs or os.cpu_count() or 1)
    with ProcessPoolExecutor(max_workers=min(jobs, len(todo)), mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = {pool.submit(_run_one, run.options): run for run in todo}
        try:
            for fut in as_completed(futures):
                run = futures[fut]
                try:
                    summary = fut.result()
                    detail = f"max error {max(summary['max_error_m'].values()) * 1e3:.1f} mm" + (
                        f", dropped {', '.join(summary['dropped'])}" if summary["dropped"] else "")
                    report(RunOutcome(run.run_id, "done", detail))
                except Exception as exc:  # one bad run must not stop the campaign
                    report(RunOutcome(run.run_id, "failed", f"{type(exc).__name__}: {exc}".splitlines()[0]))
        except KeyboardInterrupt:
            for f in futures:
                f.cancel()
            raise
    return outcomes
