"""Seeded fuzzing of the input files: every shipped arrangement, a scenario, a controller
configuration and a campaign, with one value replaced by something wrong. Each mutant must
give exit status 0 (it is still valid) or 2 (one line naming the file), never a traceback or
an internal error, and never exit 0 with a non-finite number in it.

``UPRIGHT_FUZZ=N`` runs N mutants per file instead of the default."""

import math
import os
import random
import zlib
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from upright_cli.cli import main

ROOT = Path(__file__).resolve().parent.parent
N = int(os.environ.get("UPRIGHT_FUZZ", "25"))
WRONG = [math.nan, math.inf, -math.inf, 1e300, -1e300, 1e-300, 0, -1, 10**30, "abc", "", None, True, [], {}, [1, 2],
         [math.nan, 0, 0], {"x": 1}]


def _leaves(node, path=()):
    yield path
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _leaves(v, path + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _leaves(v, path + (i,))


def _replace(node, path, value):
    if not path:
        return value
    node = node.copy()
    node[path[0]] = value if len(path) == 1 else _replace(node[path[0]], path[1:], value)
    return node


def _non_finite(node) -> bool:
    if isinstance(node, float):
        return not math.isfinite(node)
    if isinstance(node, dict):
        return any(_non_finite(v) for v in node.values())
    if isinstance(node, list):
        return any(_non_finite(v) for v in node)
    return False


def mutants(text: str, seed: int, n: int):
    doc = yaml.safe_load(text)
    paths = [p for p in _leaves(doc) if p]
    rng = random.Random(seed)
    for _ in range(n):
        path = rng.choice(paths)
        if rng.random() < 0.1 and isinstance(path[-1], str):  # an unknown key beside a known one
            yield _replace(doc, path[:-1] + ("unknown_key",), 1)
        else:
            yield _replace(doc, path, rng.choice(WRONG))


SCENARIO = """
base_home: [-2.0, 1.0, 0.0]
obstacles:
  - {name: pillar, position: [0.5, 1.0, 1.0], radius: 0.3}
sudden:
  - {name: box, radius: 0.2, position: null, moves_to: [0.2, -0.5, 0.5], at: 1.0}
projectiles:
  - {name: ball, radius: 0.1, mass: 0.27, launch_time: 0.0, position: [3.0, 0.0, 0.55], velocity: [-3.3, 0.0, 2.6],
     visible_above: 1.0, measurement_noise: 0.005, perturbation: {position: 0.05, velocity: 0.15}}
"""
CONFIG = (ROOT / "upright_cli" / "data" / "controller.yaml").read_text()
CAMPAIGN = """
name: fuzz
arrangements: [bottle]
modes: [robust]
goals: [[2, 0, -0.25]]
repeats: 2
duration: 0.5
seed: 3
mu_noise: 0.05
overrides: {latency: none, mu_noise: 0.1, physics_dt: 0.001, control_period: 0.01}
runs:
  - {arrangement: bottle, mode: full, goal: [0, 0, 0], repeat: 0, overrides: {mu_noise: 0.2}}
"""

TARGETS = [(f"arrangement-{p.stem}", p.read_text(), "inspect") for p in sorted((ROOT / "arrangements").glob("*.yaml"))]
TARGETS += [("scenario", SCENARIO, "plan-scenario"), ("config", CONFIG, "plan-config"), ("campaign", CAMPAIGN, "campaign")]


def _command(kind: str, f: Path, out: Path) -> list[str]:
    return {"inspect": ["inspect", "--json", str(f)],
            # plan with a single SQP iteration: loads and builds everything a run does
            "plan-scenario": ["plan", "--scenario", str(f), "--iterations", "1"],
            "plan-config": ["plan", "--config", str(f), "--iterations", "1"],
            "campaign": ["campaign", str(f), "--dry-run", "--out", str(out)]}[kind]


@pytest.mark.parametrize("name,text,kind", TARGETS, ids=[t[0] for t in TARGETS])
def test_mutants_exit_0_or_2_never_a_traceback(tmp_path, name, text, kind):
    runner = CliRunner()
    outcomes = {0: 0, 2: 0}
    for i, doc in enumerate(mutants(text, seed=zlib.crc32(name.encode()), n=N)):
        f = tmp_path / f"{name}-{i}.yaml"
        f.write_text(yaml.safe_dump(doc, sort_keys=False))
        r = runner.invoke(main, _command(kind, f, tmp_path / "out"))
        where = f"{f.name}: {yaml.safe_dump(doc, default_flow_style=True, width=10**6)[:300]}\n{r.output[-500:]}"
        assert r.exit_code in (0, 2), where
        assert "Traceback" not in r.output and "internal error" not in r.output, where
        if r.exit_code == 2:
            lines = r.output.strip().splitlines()
            assert len(lines) == 1 and f.name in lines[0], where
        else:
            assert not _non_finite(doc), "accepted a non-finite number: " + where
        outcomes[r.exit_code] += 1
    assert outcomes[2] > 0  # the mutations did reach the validation
