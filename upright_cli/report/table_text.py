"""Tables as text files: the report's CSV outputs, safe to open in a spreadsheet.

A spreadsheet reads a cell that begins with ``=``, ``+``, ``-`` or ``@`` (and, in some, a tab
or a carriage return) as a formula, so a run, configuration or scenario named ``=2+5`` (a file
name the user chose) would become a live formula in summary.csv. Every text cell beginning
with one of those characters is written with a single quote ``'`` in front, which spreadsheets
take as "this is text" (and show without the quote); :func:`read_csv` strips it again when
reading a table back. Numbers are numbers and stay as they are, and so does text that is
only a signed number or a comma-separated list of them (a goal offset ``-2,1,0``): no
spreadsheet evaluates that into anything but itself.
"""

from __future__ import annotations

import re
from pathlib import Path

#: What begins a formula in a spreadsheet cell.
FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r")
_NUMBER = r"-?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?"
_NUMBERS = re.compile(rf"{_NUMBER}(?:,{_NUMBER})*")


def spreadsheet_text(cell):
    """``cell`` as a spreadsheet reads it as text: a string beginning with a formula character
    gets a leading ``'`` (unless it is only numbers, see the module docstring); anything else
    is returned as it is."""
    if isinstance(cell, str) and cell.startswith(FORMULA_STARTS) and not _NUMBERS.fullmatch(cell):
        return "'" + cell
    return cell


def write_csv(df, path: Path, missing: str = "", float_format: str | None = None) -> None:
    """``df`` as CSV at ``path`` (no index), its text cells made safe (:func:`spreadsheet_text`);
    a missing value (NaN, None) written as ``missing`` ("" for a spreadsheet; ``nan`` where the
    table is read back by :func:`read_csv`, so that an empty text cell stays distinct);
    ``float_format`` (e.g. ``%.7g``) for a large table whose last digits nobody reads."""
    from pandas.api.types import is_numeric_dtype

    safe = df.copy()
    for col in safe.columns:
        if not is_numeric_dtype(safe[col]):  # text, or mixed (a latency: "none" or 0.05 s)
            safe[col] = safe[col].map(spreadsheet_text)
    safe.to_csv(path, index=False, na_rep=missing, float_format=float_format)


def read_csv(path: Path, missing: str = "nan", mixed: tuple[str, ...] = (), text: tuple[str, ...] = ()):
    """A table :func:`write_csv` wrote with ``missing``, as the DataFrame it was: the quote
    :func:`spreadsheet_text` put before a formula character taken off again, ``missing`` read as
    NaN, an empty cell as the empty text it was, numbers and booleans as themselves.

    mixed: columns whose cells are numbers or words (a latency: 0.05 or "none"); CSV cannot say
    which, so pandas reads the whole column as text, and their numbers are made floats again.
    text: columns that are text whatever their cells look like (a hex digest may be all digits,
    or digits and one ``e``, which pandas would read as a number)."""
    import pandas as pd
    from pandas.api.types import is_numeric_dtype

    df = pd.read_csv(path, keep_default_na=False, na_values=[missing], low_memory=False,
                     dtype={c: str for c in text})
    for col in df.columns:
        if not is_numeric_dtype(df[col]):
            df[col] = df[col].map(_unquoted)
    for col in mixed:
        if col in df.columns and not is_numeric_dtype(df[col]):
            df[col] = df[col].map(_number_or_text).astype(object)
    return df


def _number_or_text(cell):
    if isinstance(cell, str) and re.fullmatch(_NUMBER, cell):
        return float(cell)
    return cell


def _unquoted(cell):
    if isinstance(cell, str) and cell.startswith("'") and cell[1:].startswith(FORMULA_STARTS):
        return cell[1:]
    return cell
