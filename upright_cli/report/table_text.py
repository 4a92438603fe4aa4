"""Tables as text files: the report's CSV outputs."""

from __future__ import annotations

from pathlib import Path


def write_csv(df, path: Path) -> None:
    """``df`` as CSV at ``path`` (no index)."""
    df.to_csv(path, index=False)
