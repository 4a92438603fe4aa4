"""What makes two runs of two campaigns the same run (the same arrangement, mode, goal,
scenario, seed and disturbance), for the tables that set one campaign beside another: the two
engines, the two solvers, the rows on and off."""

from __future__ import annotations

import pandas as pd

#: The columns that identify a run across campaigns that differ in one setting.
SAME_RUN = ["arrangement", "mode", "goal", "scenario", "seed", "disturbance", "level"]


def same_runs(a: pd.DataFrame, b: pd.DataFrame, suffixes: tuple[str, str]) -> pd.DataFrame:
    """The runs ``a`` and ``b`` share, one row each, their other columns suffixed (a campaign
    with more repeats contributes only the ones the other has)."""
    keys = [k for k in SAME_RUN if k in a and k in b]
    return a.merge(b, on=keys, suffixes=suffixes)
