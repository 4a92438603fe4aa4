"""What the report says about the campaigns its runs came from."""

from __future__ import annotations

from pathlib import Path


def campaign_warnings(runs, root: Path) -> list[str]:
    """Warnings about the campaigns of ``runs`` (none yet)."""
    return []
