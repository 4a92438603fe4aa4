"""The campaign files of analysis/ and how much of each the committed results hold
(analysis/README.md, the list at the top). Rendered by analysis/render.py."""

from __future__ import annotations

import functools
import tempfile
from pathlib import Path
from typing import NamedTuple


class CampaignFile(NamedTuple):
    """A campaign file: its path, the digest its runs' logs record, the runs it makes, its
    description (one line)."""

    path: Path
    digest: str
    runs: int
    description: str


@functools.lru_cache(maxsize=4)
def campaign_files(root: Path) -> dict[str, CampaignFile]:
    """Every ``root/*.yaml`` campaign file by its campaign name, each loaded once."""
    import yaml

    from upright_cli.campaign import load_campaign

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for f in sorted(root.glob("*.yaml")):
            raw = yaml.safe_load(f.read_text(encoding="utf-8")) or {}
            spec, runs = load_campaign(f, tmp)
            digest = runs[0].options.campaign.digest if runs else ""
            out[spec.name] = CampaignFile(f, digest, len(runs), " ".join(str(raw.get("description", "")).split()))
    return out


def table(root: Path, rows_of) -> str:
    """Per campaign file: its description, the runs it makes, and the rows of its results table
    (``rows_of(name)``, None where none is committed: "—"): a campaign whose results hold fewer
    rows than it makes was run in an earlier, smaller version or not yet rerun."""
    lines = ["| file | experiment | runs | results rows |", "|---|---|---|---|"]
    for name, c in sorted(campaign_files(root).items(), key=lambda kv: kv[1].path.name):
        rows = rows_of(name)
        lines.append(f"| `{c.path.name}` | {c.description} | {c.runs} | {'—' if rows is None else rows} |")
    return "\n".join(lines)
