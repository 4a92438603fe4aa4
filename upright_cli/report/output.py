"""Writing a report: summary.csv, the figures and index.html, all renamed into place together."""

from __future__ import annotations

import base64
import html
import os
import stat
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

from ..errors import UprightError
from ..files import read_bytes, starts_with, write_files
from .fig5 import plot_fig5
from .fig7 import plot_fig7
from .campaigns import campaign_warnings
from .robustness import plot_robustness, robustness_runs, robustness_table, robustness_title
from .rows import collect_runs
from .table_text import write_csv
from .paths import plot_paths
from .tables import without_unswept, fig5_runs, fig7_runs, figure_series, path_runs, summarise


class NoRunsError(UprightError):
    """A report directory holds no usable run log; ``skipped`` lists (file, reason) for each
    ``*.mcap`` that was found and why it could not be used."""

    def __init__(self, message: str, skipped: list[tuple[str, str]]):
        super().__init__(message)
        self.skipped = skipped

    def __reduce__(self):
        return (type(self), (str(self), self.skipped))


@dataclass
class Report:
    """runs: one row per readable run; skipped: (file, reason); table: grouped summary;
    files: what was written, by name; figures: per figure file name, the label of the series
    it shows and the run files it was drawn from; warnings: what the reader should know about
    the runs (logs of one campaign from different versions of its file), one line each."""

    runs: object
    skipped: list[tuple[str, str]]
    table: object
    files: dict[str, Path]
    figures: dict[str, dict] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)


def _output_dir(root: Path) -> Path:
    """root/report, created if missing; a symbolic link or a non-directory there is refused
    (writing through a link would overwrite whatever it points at)."""
    out = root / "report"
    try:
        os.mkdir(out)
    except FileExistsError:
        pass
    except OSError as exc:
        raise UprightError(f"{out}: cannot create the report directory ({exc.strerror})") from None
    st = os.lstat(out)
    if stat.S_ISLNK(st.st_mode):
        raise UprightError(f"{out}: is a symbolic link; refusing to write the report through it (remove the link)")
    if not stat.S_ISDIR(st.st_mode):
        raise UprightError(f"{out}: exists and is not a directory")
    return out


def _img(alt: str, path: Path) -> str:
    """The PNG at ``path`` embedded as a data URL, described by ``alt``."""
    data = read_bytes(path, limit=MAX_FIGURE_BYTES)
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{base64.b64encode(data).decode()}">'


#: The summary's columns a reader looks for first, in this order; the others follow.
SUMMARY_FIRST = ["disturbance", "level", "arrangement", "goal", "mode", "runs", "dropped_runs", "error_mean_mm",
                 "error_min_mm", "error_max_mm", "goal_distance_m", "compute_mean_ms", "compute_max_ms"]
#: The runs table's columns shown at once (all of them under "every column").
RUN_FIRST = ["file", "arrangement", "mode", "goal", "config", "dropped", "dropped_objects", "error_max_mm",
             "goal_distance_m", "compute_mean_ms", "failed_updates"]


def _table(df, digits: int) -> str:
    """A table in a box of its own that scrolls sideways if it must, not the page."""
    return (f'<div class="scroll">{df.to_html(index=False, float_format=lambda x: f"{x:.{digits}g}", na_rep="")}'
            "</div>")


def _summary_html(table) -> str:
    """The summary, one table per series (scenario × configuration × duration, a heading each),
    its key columns first; the disturbance columns only where a sweep has rows."""
    parts = []
    for (scenario, config, duration), part in table.groupby(["scenario", "config", "duration_s"], sort=False):
        part = without_unswept(part.drop(columns=["scenario", "config", "duration_s"]))
        first = [c for c in SUMMARY_FIRST if c in part]
        part = part[first + [c for c in part.columns if c not in first]]
        where = "free space" if scenario == "-" else f"scenario {scenario}"
        parts.append(f"<h3>{html.escape(where)}, controller {html.escape(config)}, {duration:g} s runs</h3>"
                     + _table(part, 3))
    return "".join(parts)


def _runs_html(runs) -> str:
    """The runs, their key columns at once and every column under a disclosure."""
    first = [c for c in RUN_FIRST if c in runs]
    return (_table(runs[first], 4) + "<details><summary>every column</summary>"
            + _table(runs[first + [c for c in runs.columns if c not in first]], 4) + "</details>")


def _html(title: str, table, runs, skipped, figures: dict[str, tuple[str, Path]], captions: dict[str, str],
          warnings: list[str]) -> str:
    """index.html, readable in a 1400 px window: the tables' key columns first, each table
    scrolling in its own box; figures: per key, (file name, where its PNG is now), each
    described by its caption."""
    skipped_html = ("<ul>" + "".join(f"<li><code>{html.escape(f)}</code>: {html.escape(r)}</li>" for f, r in skipped)
                    + "</ul>") if skipped else "<p>none</p>"
    warnings_html = ("<h2>Warnings</h2><ul>" + "".join(f"<li>{html.escape(w)}</li>" for w in warnings)
                     + "</ul>") if warnings else ""
    figs = "".join(f"<figure>{_img(captions.get(k) or name, p)}<figcaption>{html.escape(captions.get(k, ''))}"
                   "</figcaption></figure>" for k, (name, p) in figures.items())
    return f"""<!doctype html><html><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>body{{font-family:sans-serif;margin:1.5em;max-width:1340px}} table{{border-collapse:collapse;font-size:12px}}
td,th{{border:1px solid #ccc;padding:2px 5px;text-align:right}} th{{background:#f3f3f3}} img{{max-width:100%}}
.scroll{{max-width:100%;overflow-x:auto}} h3{{font-size:14px;margin:1.2em 0 0.3em}}</style></head><body>
<h1>{html.escape(title)}</h1>
<p>{len(runs)} runs read, {len(skipped)} skipped. Runs of different scenarios, controller configurations
or durations are never averaged together.</p>
{warnings_html}
{figs}
<h2>Summary by series, arrangement, goal and mode</h2>
{_summary_html(table)}
<h2>Skipped logs</h2>{skipped_html}
<h2>Runs</h2>
{_runs_html(runs)}
</body></html>"""


#: Largest figure embedded in index.html [bytes] (ours are a few hundred kB).
MAX_FIGURE_BYTES = 64 << 20

#: How each kind of output is told from a file upright did not write (files.target_problem):
#: by its signature; summary.csv and robustness.csv by their first column's name.
_SIGNATURES = {".png": b"\x89PNG", ".html": b"<!doctype html>", "summary.csv": b"file,",
               "robustness.csv": b"disturbance,"}


def _ours(path: Path) -> bool:
    """Whether the existing output at ``path`` is one a report wrote (so it may be replaced)."""
    sig = _SIGNATURES.get(path.name) or _SIGNATURES.get(path.suffix)
    return sig is not None and starts_with(sig)(path)


class _Output(NamedTuple):
    """One output file: its name in DIR/report, the key of :attr:`Report.files`, and the
    function that writes it, given the temporary path of every output by name."""

    name: str
    key: str
    write: Callable[[dict[str, Path]], None]


def write_report(root: str | Path) -> Report:
    """Read every run under ``root`` and write ``root/report/``: CSV, figures, HTML (see the
    package docstring). Every output is written to a temporary file first and all are renamed
    into place together once all are written (:func:`upright_cli.files.write_files`), so an
    interruption (Ctrl-C while a figure is drawn) leaves the previous report whole. Raises
    :class:`NoRunsError` (nothing written) when no log is usable, :class:`UprightError` when an
    output path is a link, not a regular file, or a file the report did not write."""
    root = Path(root)
    runs, skipped = collect_runs(root)
    if runs.empty:
        found = f"{len(skipped)} *.mcap skipped" if skipped else "no *.mcap files"
        raise NoRunsError(f"{root}: no usable run logs ({found})", skipped)
    table = summarise(runs)
    plan5 = figure_series(fig5_runs(runs), "fig5")
    plan7 = figure_series(fig7_runs(runs), "fig7")
    robust = robustness_table(runs)
    along = path_runs(runs)
    warnings = campaign_warnings(runs, root)

    outputs = [_Output("summary.csv", "csv", lambda t: write_csv(runs, t["summary.csv"]))]
    figures, captions, drawn = {}, {}, {}
    for i, (name, label, d) in enumerate(plan5):
        key = "fig5" if i == 0 else name[:-4]
        cells = {}
        if i == 0:  # the main series also as its two rows on their own
            outputs.append(_Output(name, key, lambda t, d=d, label=label, name=name, cells=cells: cells.update(
                plot_fig5(d, t[name], t["fig5_error.png"], t["fig5_compute.png"], label=label))))
            outputs += [_Output("fig5_error.png", "fig5_error", lambda t: None),
                        _Output("fig5_compute.png", "fig5_compute", lambda t: None)]
        else:
            outputs.append(_Output(name, key, lambda t, d=d, label=label, name=name, cells=cells: cells.update(
                plot_fig5(d, t[name], label=label))))
        figures[key], captions[key] = name, f"Fig. 5, {label}"
        drawn[name] = {"label": label, "runs": list(d["file"]), "cells": cells}
    for i, (name, label, d) in enumerate(plan7):
        key = "fig7" if i == 0 else name[:-4]
        stats = {}
        outputs.append(_Output(name, key, lambda t, d=d, label=label, name=name, stats=stats: stats.update(
            plot_fig7(d, t[name], label))))
        figures[key], captions[key] = name, f"Fig. 7, {label}"
        drawn[name] = {"label": label, "runs": list(d["file"]), "stats": stats}
    if not robust.empty:
        lines = {}
        outputs += [_Output("robustness.png", "robustness",
                            lambda t: lines.update(plot_robustness(robust, t["robustness.png"],
                                                                   robustness_title(robustness_runs(runs))))),
                    _Output("robustness.csv", "robustness_csv", lambda t: write_csv(robust, t["robustness.csv"]))]
        figures["robustness"], captions["robustness"] = "robustness.png", \
            "Robustness: drop rate and object error against each disturbance, swept alone"
        drawn["robustness.png"] = {"lines": lines, "runs": list(robustness_runs(runs)["file"])}

    if not along.empty:
        points = {}
        outputs.append(_Output("paths.png", "paths", lambda t: points.update(plot_paths(along, t["paths.png"]))))
        figures["paths"], captions["paths"] = "paths.png", "Balancing versus speed along tray paths"
        drawn["paths.png"] = {"lines": points, "runs": list(along["file"])}

    def page(t: dict[str, Path]) -> None:  # last: it embeds the figures drawn before it
        text = _html(f"upright report: {root}", table, runs, skipped,
                     {k: (n, t[n]) for k, n in figures.items()}, captions, warnings)
        t["index.html"].write_text(text, encoding="utf-8")

    outputs.append(_Output("index.html", "html", page))
    names = [o.name for o in outputs]

    def write_all(*tmps: Path) -> None:
        by_name = dict(zip(names, tmps))
        for o in outputs:
            o.write(by_name)

    paths = write_files(_output_dir(root), names, write_all, _ours)
    files = {o.key: p for o, p in zip(outputs, paths)}
    return Report(runs, skipped, table, files, drawn, warnings)
