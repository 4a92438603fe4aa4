"""Reports over many runs (``upright report DIR``): one table row per run, the paper's Fig. 5 and 7.

Every ``*.mcap`` under DIR (recursively, except DIR/report) is read for its configuration and
end-of-run summary. A log is skipped, with the reason, when it is not a regular file (a
symbolic link, which is never followed, a FIFO, a socket, a device), is not MCAP, was cut off
(no summary), was interrupted, or when its configuration or summary is malformed (a missing
key, a value of the wrong type, a non-finite number). A directory with no usable log is an
error (:class:`NoRunsError`), and nothing is written.

Runs are grouped into **series**: runs with the same scenario (the scenario file's stem, empty
for free space), controller configuration (``--config`` file, ``default`` without; the solver
and latency appended when they are not piqp and none, and a digest of the resolved
configuration when one label covers different ones) and duration [s]. Runs that differ only in seed, friction perturbation or where their log lies are
repeats of one experiment; runs of different series are never averaged together.

Outputs in DIR/report/ (each written to a new temporary file and renamed into place):

- ``summary.csv``: one row per run;
- ``fig5.png``: the paper's Fig. 5 from the free-space runs (no scenario) of one series, the
  default controller's if it has any, else the series with the most runs; object error on top
  (one panel per arrangement, bars grouped by goal and coloured by mode), compute time below;
  the two rows also as ``fig5_error.png`` and ``fig5_compute.png``. Every other free-space
  series gets its own ``fig5_<config>_<duration>s.png``; scenario runs are not in Fig. 5;
- ``fig7.png``: the paper's Fig. 7 from the runs with a thrown ball (likewise one series,
  others ``fig7_<config>_<duration>s.png``);
- ``robustness.png`` / ``robustness.csv`` when there are disturbance sweeps (runs with one
  disturbance of :data:`DISTURBANCES` away from nominal, and the undisturbed runs of the same
  cells as every sweep's nominal point): drop rate and object error against each level;
  disturbed runs are kept out of Fig. 5;
- ``paths.png`` when there are runs along tray paths (``ee_path`` tasks): tracking error and
  object error against the path's speed, per arrangement and mode (task runs are cells of their
  task, goal ``task:<name>``, and are not in Fig. 5);
- ``index.html``: self-contained, the warnings, the grouped table, the figures, the skipped
  logs and the runs.

Every output is drawn into a temporary file and all are renamed into place together once all
are written, so an interrupted report leaves the previous one whole. CSV text cells that a
spreadsheet would read as a formula (beginning with ``= + - @``, a tab or CR) get a leading
``'`` (:mod:`.table_text`). A damaged log (a CRC mismatch) is skipped as ``corrupt: ...``.
When the logs of one campaign carry more than one digest of its file, :attr:`Report.warnings`
says so (:mod:`.campaigns`).

Fig. 5 bars. Object error: mean over the runs of each run's largest object error [mm], whiskers
the smallest and largest run; a cell where any run dropped an object is a hatched bar to the
top of the axis labelled "k/n dropped". Compute time (the paper's style): the bar is the mean
over the runs of each run's mean policy-update wall time over the first 6 s (or the whole run
if shorter) [ms], the dot the slowest single update among those runs [ms].

Output safety: DIR/report and the files in it must be, if they exist, a real directory and
regular files a report wrote. A symbolic link there (or a FIFO, a directory where a file goes,
or a file without the signature of the output it would be) is refused with a one-line error
before anything is written, so a report never writes through a link.
"""

from .fig5 import MODE_COLOURS, fig5_cells, plot_fig5
from .fig7 import plot_fig7
from .output import NoRunsError, Report, write_report
from .robustness import DISTURBANCE_AXES, plot_robustness, robustness_runs, robustness_table, robustness_title
from .rows import DEFAULT_CONFIG, DISTURBANCES, collect_runs, config_label
from ..vocabulary import GOAL_ORDER, goal_label
from .tables import ARRANGEMENT_ORDER, MODE_ORDER, SERIES_KEYS, fig5_runs, fig7_runs, figure_series, ordered, \
    series_label, setting_text, summarise

__all__ = ["ARRANGEMENT_ORDER", "DEFAULT_CONFIG", "DISTURBANCES", "DISTURBANCE_AXES", "GOAL_ORDER", "MODE_COLOURS",
           "MODE_ORDER", "NoRunsError", "Report", "SERIES_KEYS", "collect_runs", "config_label", "fig5_cells",
           "fig5_runs", "fig7_runs", "figure_series", "goal_label", "ordered", "plot_fig5", "plot_fig7", "plot_robustness", "robustness_runs",
           "robustness_table", "robustness_title", "series_label", "setting_text", "summarise", "write_report"]
