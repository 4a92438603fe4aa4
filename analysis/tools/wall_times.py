"""How long each campaign took to rerun (analysis/README.md §Regenerating this write-up), from
``results/wall_times.csv`` (``analysis/rerun.sh``'s record, written by ``render.py --from-runs``)."""

from __future__ import annotations

import pandas as pd


def text(df: pd.DataFrame) -> str:
    """One sentence: each campaign's wall time, longest first, with the total."""
    d = df.sort_values("wall_s", ascending=False)
    parts = [f"{r.campaign} {r.wall_s / 60:.1f} min" if r.wall_s >= 90 else f"{r.campaign} {r.wall_s:.0f} s"
             for r in d.itertuples()]
    return (f"Wall time per campaign on the 2-core machine beside other work, two runs at a time (the real-time "
            f"campaign one at a time) "
            f"({len(d)} campaigns, {d.wall_s.sum() / 3600:.1f} h in all): " + ", ".join(parts) + ".")
