"""The campaign files of analysis/ and how much of each the committed results hold
(analysis/README.md, the list at the top). Rendered by analysis/render.py."""

from __future__ import annotations

import tempfile
from pathlib import Path


def table(root: Path, results_dir: Path) -> str:
    """Per campaign file: its description, the runs it makes, and the rows of its results table
    (— where none is committed yet): a campaign whose results hold fewer rows than it makes was
    run in an earlier, smaller version or not yet rerun."""
    import yaml

    from upright_cli.campaign import load_campaign
    from upright_cli.report.table_text import read_csv

    lines = ["| file | experiment | runs | results rows |", "|---|---|---|---|"]
    with tempfile.TemporaryDirectory() as out:
        for f in sorted(root.glob("*.yaml")):
            raw = yaml.safe_load(f.read_text(encoding="utf-8")) or {}
            spec, runs = load_campaign(f, out)
            csv = results_dir / f"{spec.name}.csv"
            rows = len(read_csv(csv)) if csv.is_file() else None
            description = " ".join(str(raw.get("description", "")).split())
            lines.append(f"| `{f.name}` | {description} | {len(runs)} | {'—' if rows is None else rows} |")
    return "\n".join(lines)
