"""What the report says about the campaigns its runs came from: logs that one campaign made
from different versions of its file (its digest changed between runs) are not one experiment."""

from __future__ import annotations

import os
from pathlib import Path

#: How many hex digits of a digest a warning shows.
_SHOWN = 12


def _where(root: Path, files) -> str:
    """The folder under ``root`` that holds all of ``files`` (relative names), as a path."""
    parents = [os.path.dirname(f) for f in files]
    common = os.path.commonpath(parents) if all(parents) else ""
    return str(root / common) if common else str(root)


def campaign_warnings(runs, root: Path) -> list[str]:
    """One line per campaign (by name) whose logs carry more than one digest of the campaign
    file: how many runs came from the version most of them used and how many from each other,
    and what to do (rerun the campaign: its changed runs are made again). Runs without a
    campaign stamp are not counted."""
    if runs.empty or "campaign_digest" not in runs:
        return []
    out = []
    stamped = runs[runs["campaign_digest"] != ""]
    for name, g in stamped.groupby("campaign", sort=True):
        counts = sorted(g.groupby("campaign_digest")["file"].count().items(), key=lambda dn: (-dn[1], dn[0]))
        if len(counts) < 2:
            continue
        (first, n_first), rest = counts[0], counts[1:]
        files = g.loc[g["campaign_digest"] == first, "campaign_file"]
        file = Path(files.mode().iloc[0]).name if len(files) else f"{name}.yaml"
        others = ", ".join(f"{n} from another (digest {d[:_SHOWN]})" for d, n in rest)
        out.append(f"{_where(root, g['file'])}: {n_first} run{'s' if n_first != 1 else ''} from one version of "
                   f"{file} (digest {first[:_SHOWN]}), {others}: rerun the campaign to replace them")
    return out
