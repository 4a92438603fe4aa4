"""Shared fixtures: a small real campaign (four short runs), used by the campaign and report tests."""

import pytest

from upright_cli.campaign import load_campaign, run_campaign

CAMPAIGN = """
name: mini
arrangements: [bottle]
modes: [robust, none]
goals: [[2, 0, -0.25]]
repeats: 2
duration: 0.3
mu_noise: 0.1
"""


@pytest.fixture(scope="session")
def campaign(tmp_path_factory):
    root = tmp_path_factory.mktemp("campaign")
    f = root / "mini.yaml"
    f.write_text(CAMPAIGN)
    spec, runs = load_campaign(f, root / "runs")
    outcomes = run_campaign(runs, jobs=2)
    return root, f, spec, runs, outcomes
