"""The write-up regenerated from its committed results (docs/design.md §The write-up, regenerated).

    python analysis/render.py                       # rewrite every generated block and figure
    python analysis/render.py --check               # exit 1 if any is out of date with the results
    python analysis/render.py --from-runs runs/final   # refresh analysis/results/ from run logs

``analysis/results/<campaign>.csv`` holds one row per run of a campaign (the columns of
``upright report``'s summary.csv, missing values written ``nan``), made from the campaign's logs
by ``--from-runs``. Every output registered in :data:`OUTPUTS` is made from those tables alone:

- a **block**: the text between ``<!-- render: NAME -->`` and ``<!-- /render -->`` in
  analysis/README.md, a table with the numbers quoted about it. ``--check`` compares the text.
- a **figure**: a PNG in analysis/figures/ carrying, in its ``upright-render`` text chunk, the
  digest of what it was drawn from: its name and the bytes of its results tables. ``--check``
  compares the digest, so a figure is out of date when one cell of its tables changes, and the
  check does not depend on how another machine's fonts rasterise. The drawing code is not in the
  digest (each change to it would re-commit every figure): after changing it, ``--force``
  redraws them all.

Every figure the README shows is an output: ``--check`` fails on an image no output makes.
"""

from __future__ import annotations

import argparse
import hashlib
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "tools"))

DIGEST_KEY = "upright-render"
BLOCK = re.compile(r"<!-- render: (?P<name>[\w.-]+) -->\n(?P<body>.*?)<!-- /render -->", re.S)
IMAGE = re.compile(r"\]\(figures/(?P<file>[^)\s]+)\)")


class RenderError(Exception):
    """A results table missing or malformed, or the README's markers broken: one line."""


class Results:
    """The results tables of an analysis directory (``root/results/<name>.csv``), each read once."""

    def __init__(self, root: Path):
        self.dir = root / "results"
        self._frames: dict = {}

    def path(self, name: str) -> Path:
        """``<name>.csv``, or ``name`` itself for a record with its own suffix (``bench.json``)."""
        return self.dir / (name if name.endswith(".json") else f"{name}.csv")

    def __getitem__(self, name: str):
        """A table as a DataFrame (a copy: a block may change it), or a JSON record as it was written."""
        if name not in self._frames:
            p = self.path(name)
            if not p.is_file():
                raise RenderError(f"{p}: no such results table (python analysis/render.py --from-runs DIR makes it)")
            if name.endswith(".json"):
                import json

                self._frames[name] = json.loads(p.read_text(encoding="utf-8"))
            else:
                from upright_cli.report.rows import MIXED_COLUMNS, TEXT_COLUMNS
                from upright_cli.report.table_text import read_csv

                self._frames[name] = read_csv(p, mixed=MIXED_COLUMNS, text=TEXT_COLUMNS)
        import copy

        return copy.deepcopy(self._frames[name])


@dataclass(frozen=True)
class Block:
    """A generated block of analysis/README.md: ``make(*tables)`` is its Markdown, called with the
    frames of ``sources`` in order (a block of no tables, the campaign list, is made from the
    :class:`Results` themselves)."""

    name: str
    sources: tuple[str, ...]
    make: Callable[..., str]

    def markdown(self, results: Results) -> str:
        """The block's text as the results make it now; a failure is one line naming the block."""
        try:
            md = self.make(*(results[n] for n in self.sources)) if self.sources else self.make(results)
        except RenderError:
            raise
        except Exception as exc:  # a table without the rows a block needs: say which, not a traceback
            raise RenderError(f"block '{self.name}' cannot be made from results {', '.join(self.sources) or '(none)'}: "
                              f"{type(exc).__name__}: {exc}") from None
        return md.strip("\n") + "\n"


@dataclass(frozen=True)
class Figure:
    """A generated figure, analysis/figures/<file>: ``make(*tables, path)`` draws it at path, called
    with the frames of ``sources`` in order."""

    file: str
    sources: tuple[str, ...]
    make: Callable[..., None]

    def draw(self, results: Results, path: Path) -> None:
        try:
            self.make(*(results[n] for n in self.sources), path)
        except RenderError:
            raise
        except Exception as exc:
            raise RenderError(f"figures/{self.file} cannot be drawn from results {', '.join(self.sources)}: "
                              f"{type(exc).__name__}: {exc}") from None


def figure_digest(fig: Figure, results: Results) -> str:
    """The digest a figure drawn now from ``results`` would carry."""
    h = hashlib.sha256(fig.file.encode() + b"\0")
    for name in fig.sources:
        p = results.path(name)
        if not p.is_file():
            raise RenderError(f"{p}: no such results table (needed by figures/{fig.file})")
        h.update(name.encode() + b"\0" + p.read_bytes().replace(b"\r\n", b"\n"))  # a checkout's line endings
    return h.hexdigest()[:32]


def stamped_digest(path: Path) -> str | None:
    """The digest a figure file carries (None: no file, or not one this command drew)."""
    from PIL import Image

    if not path.is_file():
        return None
    with Image.open(path) as im:
        return getattr(im, "text", {}).get(DIGEST_KEY)


def _stamp(path: Path, digest: str) -> None:
    from PIL import Image, PngImagePlugin

    with Image.open(path) as im:
        im.load()
        info = PngImagePlugin.PngInfo()
        for k, v in getattr(im, "text", {}).items():
            info.add_text(k, v)
        info.add_text(DIGEST_KEY, digest)
        im.save(path, pnginfo=info)


def blocks_of(text: str, readme: Path) -> dict[str, str]:
    found: dict[str, str] = {}
    for m in BLOCK.finditer(text):
        if m["name"] in found:
            raise RenderError(f"{readme}: block '{m['name']}' appears twice")
        found[m["name"]] = m["body"]
    opened = len(re.findall(r"<!-- render: ", text))
    if opened != len(found) or text.count("<!-- /render -->") != opened:
        raise RenderError(f"{readme}: {opened} '<!-- render: NAME -->' markers but {text.count('<!-- /render -->')} "
                          f"'<!-- /render -->', or a name that is not [A-Za-z0-9_.-]")
    return found


class _State:
    """An analysis directory's README and results, and which outputs are out of date."""

    def __init__(self, root: Path, outputs):
        self.root, self.results, self.readme = root, Results(root), root / "README.md"
        self.text = self.readme.read_text(encoding="utf-8")
        self.have = blocks_of(self.text, self.readme)
        self.blocks = [o for o in outputs if isinstance(o, Block)]
        self.figures = [o for o in outputs if isinstance(o, Figure)]
        self.sources = {n for o in outputs for n in o.sources}

    def missing_blocks(self) -> list[str]:
        return [f"{self.readme}: no block '{b.name}' (add '<!-- render: {b.name} -->' … '<!-- /render -->')"
                for b in self.blocks if b.name not in self.have]

    def stale_blocks(self):
        """(block, its text now) for every block whose README text differs."""
        return [(b, md) for b in self.blocks if b.name in self.have
                for md in [b.markdown(self.results)] if self.have[b.name] != md]

    def stale_figures(self, force: bool = False):
        """(figure, path, digest now) for every figure whose stamped digest differs (all: ``force``)."""
        out = []
        for f in self.figures:
            path, digest = self.root / "figures" / f.file, figure_digest(f, self.results)
            if force or stamped_digest(path) != digest:
                out.append((f, path, digest))
        return out


def check(root: Path, outputs=None) -> list[str]:
    """What is out of date in the analysis directory ``root`` (empty: nothing)."""
    st = _State(root, OUTPUTS if outputs is None else outputs)
    problems = st.missing_blocks()
    for b, _ in st.stale_blocks():
        what = f"results {', '.join(b.sources)}" if b.sources else "the campaign files"
        problems.append(f"{st.readme}: block '{b.name}' is out of date with {what}")
    known = {b.name for b in st.blocks}
    problems += [f"{st.readme}: block '{n}' is made by no output of render.py" for n in st.have if n not in known]
    problems += [f"{path}: out of date with results {', '.join(f.sources)}" for f, path, _ in st.stale_figures()]
    problems += stale_results(st.results, st.sources)
    made = {f.file for f in st.figures}
    for m in IMAGE.finditer(st.text):
        if m["file"] not in made:
            problems.append(f"{st.readme}: figures/{m['file']} is made by no output of render.py")
    return problems


def stale_results(results: Results, names) -> list[str]:
    """Results tables that are not the whole of their campaign file as it is now: rows made by
    another version of the file (by the campaign digest each log records), or fewer rows than
    the file makes."""
    from campaigns import campaign_files

    problems = []
    files = campaign_files(results.dir.parent)
    for name in sorted(names):
        if name not in files or not results.path(name).is_file():
            continue
        c, df = files[name], results[name]
        other = df[df["campaign_digest"] != c.digest]
        if len(other):
            problems.append(f"{results.path(name)}: {len(other)} of {len(df)} runs were made by another version of "
                            f"{c.path.name} (digest {', '.join(sorted(set(other.campaign_digest)))}; the file's is "
                            f"{c.digest}): rerun the campaign, then --from-runs")
        elif len(df) != c.runs:
            problems.append(f"{results.path(name)}: {len(df)} runs, {c.path.name} makes {c.runs}")
    return problems


def render(root: Path, outputs=None, force: bool = False) -> list[str]:
    """Rewrite every block and figure of ``root`` that is out of date (every figure with
    ``force``); the ones rewritten. The README is written only if a block changed."""
    st = _State(root, OUTPUTS if outputs is None else outputs)
    missing = st.missing_blocks()
    if missing:
        raise RenderError(missing[0])
    text, done = st.text, []
    for b, md in st.stale_blocks():
        text = text.replace(f"<!-- render: {b.name} -->\n{st.have[b.name]}<!-- /render -->",
                            f"<!-- render: {b.name} -->\n{md}<!-- /render -->")
        done.append(f"block {b.name}")
    if done:
        st.readme.write_text(text, encoding="utf-8")
    for f, path, digest in st.stale_figures(force):
        path.parent.mkdir(exist_ok=True)
        f.draw(st.results, path)
        _stamp(path, digest)
        done.append(f"figures/{f.file}")
    return done


def from_runs(runs: Path, root: Path, only=()) -> list[str]:
    """Write ``root/results/<name>.csv`` for every campaign file ``root/<file>.yaml`` whose runs
    are in ``runs/<name>/`` (only those named in ``only``, if any, each of which must have its
    file and its folder); the tables written, with a note per campaign whose logs disagree."""
    import pandas as pd
    from campaigns import campaign_files

    from upright_cli.report import collect_runs
    from upright_cli.report.campaigns import campaign_warnings
    from upright_cli.report.table_text import write_csv

    files = campaign_files(root)
    for name in only:
        if name not in files:
            raise RenderError(f"--campaign {name}: no campaign file in {root} has that name "
                              f"(one of: {', '.join(sorted(files))})")
        if not (runs / name).is_dir():
            raise RenderError(f"--campaign {name}: no folder {runs / name} of its runs")
    out = root / "results"
    out.mkdir(exist_ok=True)
    written = []
    for name in sorted(files, key=lambda n: files[n].path.name):
        folder = runs / name
        if not folder.is_dir() or (only and name not in only):
            continue
        df, skipped = collect_runs(folder)
        if df.empty:
            continue
        df = df.sort_values("file", ignore_index=True)
        extract = EXTRACTORS.get(name)
        if extract is not None:  # what only a log's messages tell, a few columns per run
            df = pd.concat([df, pd.DataFrame([_extracted(extract, folder / f) for f in df["file"]])], axis=1)
        write_csv(df, out / f"{name}.csv", missing="nan")
        notes = [f"{len(skipped)} logs skipped"] if skipped else []
        notes += campaign_warnings(df, folder)
        written.append(f"results/{name}.csv: {len(df)} runs" + (f" ({'; '.join(notes)})" if notes else ""))
    times = runs / "wall_times.txt"
    if times.is_file():
        written.append(_wall_times(times, out / "wall_times.csv", only))
    return written


def _extracted(extract: Callable[[Path], dict], log: Path) -> dict:
    try:
        return extract(log)
    except Exception as exc:  # a log the extractor cannot read: name it, not a traceback
        raise RenderError(f"{log}: {getattr(extract, '__module__', '')}.{extract.__name__} failed: "
                          f"{type(exc).__name__}: {exc}") from None


def _wall_times(src: Path, dst: Path, only=()) -> str:
    """``analysis/rerun.sh``'s wall-time lines (``NAME SECONDS s``) into results/wall_times.csv, a
    row per campaign (only those in ``only``, if any; the others' rows stay as they were): its
    longest entry (a resumed campaign's later entries time only what was left, so an
    interrupted campaign's row is a lower bound)."""
    import pandas as pd

    from upright_cli.report.table_text import read_csv, write_csv

    rows = {}
    if dst.is_file():
        old = read_csv(dst)
        rows = dict(zip(old["campaign"].astype(str), old["wall_s"].astype(int)))
    new: dict[str, int] = {}
    for line in src.read_text(encoding="utf-8").splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[2] == "s" and parts[1].isdigit() and (not only or parts[0] in only):
            new[parts[0]] = max(new.get(parts[0], 0), int(parts[1]))
    rows.update(new)
    write_csv(pd.DataFrame({"campaign": list(rows), "wall_s": list(rows.values())}), dst, missing="nan")
    return f"results/{dst.name}: {len(new)} campaigns updated, {len(rows)} in all"


# ---- the outputs -------------------------------------------------------------------------------

def _report_fig5(df, path: Path, row: str, label: str = "default") -> None:
    """One row of the report's Fig. 5 (``row``: error or compute) of a campaign's free-space runs."""
    import tempfile

    from upright_cli.report import fig5_runs, series_label
    from upright_cli.report.fig5 import plot_fig5

    runs = fig5_runs(df)
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        plot_fig5(runs, t / "all.png", path if row == "error" else t / "error.png",
                  path if row == "compute" else t / "compute.png",
                  label=series_label(label, float(runs.duration_s.max())))


def _report_fig7(df, path: Path) -> None:
    from upright_cli.report import series_label, setting_text
    from upright_cli.report.fig7 import plot_fig7
    from upright_cli.report.tables import fig7_runs

    runs = fig7_runs(df)
    plot_fig7(runs, path, f"{series_label('default', float(runs.duration_s.max()))} — {setting_text(runs, duration=False)}",
              names={"throw_front": "head-on (throw_front)", "throw_side": "side-on (throw_side)"})


def _report_paths(df, path: Path) -> None:
    from upright_cli.report.tables import path_runs
    from upright_cli.report.paths import plot_paths

    plot_paths(path_runs(df), path)


def _report_robustness(df, path: Path) -> None:
    from upright_cli.report import plot_robustness, robustness_runs, robustness_table, robustness_title

    title, engine = robustness_title(robustness_runs(df)), "/".join(sorted(set(df.physics)))
    # a MuJoCo series is named "... in mujoco" already; PyBullet's, the default engine, is not
    plot_robustness(robustness_table(df), path, title if f"in {engine}" in title else f"{title}, in {engine}")


def _outputs():
    from upright_cli.report import setting_text

    import bench
    import campaigns
    import wall_times
    import compare
    import dodges
    import engines
    import latency
    import fig5
    import fig7
    import inertial
    import obstacles
    import paths
    import plans
    import realtime_cells
    import robustness
    import solvers
    import stacks

    fig5s, drops = ("fig5", "fig5_mujoco"), ("robustness_engines", "robustness_engines_mujoco")
    return (
        Block("wall_times", ("wall_times",), wall_times.text),
        Block("campaigns", (), lambda r: campaigns.table(r.dir.parent, lambda n: len(r[n]) if r.path(n).is_file() else None)),
        Block("slack", SLACK, lambda *dfs: compare.slack_table(dict(zip((c.removeprefix("slack_") for c in SLACK), dfs)))),
        Block("slack_unscaled", ("slack_soft", "slack_soft_unscaled"),
              lambda a, b: compare.slack_table({"soft": a, "soft_unscaled": b})),
        Block("slippery", ("slippery",), compare.slippery_table),
        Figure("fig5_error.png", ("fig5",), lambda df, p: _report_fig5(df, p, "error")),
        Figure("fig5_compute.png", ("fig5",), lambda df, p: _report_fig5(df, p, "compute")),
        Block("fig5_table", ("fig5",), fig5.table),
        Block("fig5_claim1", ("fig5",), fig5.claim1),
        Block("fig5_claim2", ("fig5",), fig5.claim2),
        Block("fig5_claim3", ("fig5",), fig5.claim3),
        Block("plans", ("plans",), plans.table),
        *(Figure(file, ("plans",), lambda df, p, f=file: plans.figure(df, f, p)) for file in plans.FIGURES),
        Block("fig7_table", ("projectile",), fig7.table),
        Figure("fig7.png", ("projectile",), _report_fig7),
        Block("projectile_variants", tuple(PROJECTILE_VARIANTS.values()),
              lambda *dfs: fig7.variants(dict(zip(PROJECTILE_VARIANTS, dfs)))),
        Block("projectile_dodges", tuple(PROJECTILE_VARIANTS.values()),
              lambda *dfs: dodges.table(dict(zip(PROJECTILE_VARIANTS, dfs)))),
        Block("bench", ("bench.json",), bench.table),
        Block("claim3_bench", ("bench.json",), bench.growth),
        Block("bench_compare", ("bench.json",), bench.compare_table),
        Block("solvers", SOLVER_PAIRS, lambda *dfs: solvers.table(dict(zip(SOLVER_PAIRS, dfs)))),
        Block("solvers_fig5", ("fig5", "fig5_piqp"), solvers.fig5_pair),
        Block("guards", GUARDS, _guards),
        Block("latency_guard", ("latency_guard",), latency.guard),
        Block("latency_compensated", ("latency_compensated",), latency.compensated),
        Block("latency_compensated_lag", ("latency_compensated_lag",), latency.lagged),
        Block("realtime", ("realtime",), realtime_cells.table),
        Figure("fig5_realtime.png", ("realtime",), realtime_cells.figure),
        Block("obstacles", ("static", "sudden"), lambda static, sudden: obstacles.table({"static": static, "sudden": sudden})),
        Block("paths_square", ("paths",), paths.square),
        Block("paths_circles", ("paths",), paths.circles),
        Figure("paths.png", ("paths",), _report_paths),
        Block("stacks", ("stacks", "stacks_forces"), stacks.table),
        Block("engines_fig5", fig5s, lambda a, b: engines.fig5_table(engines.both(a, b))),
        Block("engines_drops", drops, lambda a, b: engines.drops_table(engines.both(a, b))),
        Figure("engines.png", fig5s, lambda a, b, p: engines.figure(engines.both(a, b), p)),
        Figure("fig5_error_mujoco.png", ("fig5_mujoco",), lambda df, p: _report_fig5(df, p, "error", "default in mujoco")),
        Block("robustness", ("robustness",), robustness.table),
        Figure("robustness.png", ("robustness",), _report_robustness),
        Figure("robustness_engines_pybullet.png", ("robustness_engines",), _report_robustness),
        Figure("robustness_engines_mujoco.png", ("robustness_engines_mujoco",), _report_robustness),
        *(x for name, engine in (("inertial", ""), ("inertial_mujoco", "mujoco")) for x in (
            Block(name, (name,), lambda df: inertial.table(inertial.frame(df))),
            Figure(f"{name}.png", (name,), lambda df, p, e=engine: inertial.figure(inertial.frame(df), p, e, setting_text(df))))),
    )


#: The slack models compared on the same 30 runs
SLACK = ("slack_exact", "slack_soft", "slack_authors")
#: The ground and self-collision rows on and off: in free space, then dodging throws
GUARDS = ("slack_soft", "guards_off", "projectile_nodes", "guards_off_projectile")


def _guards(soft, off, nodes, off_p) -> str:
    """The rows on and off, in free space (the slack grid's runs of the arrangements
    ``guards_off`` ran) and dodging throws."""
    from upright_cli.report import ARRANGEMENT_ORDER, ordered

    import workarounds

    on = soft[soft.arrangement.isin(set(off.arrangement))]
    arrs = ", ".join(ordered(off.arrangement, ARRANGEMENT_ORDER))
    return "\n\n".join([
        workarounds.table({f"free space, rows on (`slack_soft.yaml`: {arrs})": on,
                           "free space, rows off (`guards_off.yaml`)": off, "throws, rows on (`projectile_nodes.yaml`)": nodes,
                           "the same throws, rows off (`guards_off_projectile.yaml`)": off_p}),
        workarounds.paired(on, off, "Free space"), workarounds.paired(nodes, off_p, "Throws")])


#: The campaigns run with the default solver and again with piqp (§Compute)
SOLVER_PAIRS = ("sudden", "sudden_piqp", "projectile", "projectile_piqp")
#: The projectile formulations compared on the same 40 throws: variant -> campaign
PROJECTILE_VARIANTS = {v: f"projectile_{v}" for v in ("nodes", "path", "authors", "authors_05mm")}


def _extractors() -> dict:
    import dodges
    import paths
    import workarounds

    def both(path):
        return dodges.metrics(path) | workarounds.metrics(path)

    out = {"paths": paths.metrics, **{c: dodges.metrics for c in PROJECTILE_VARIANTS.values()}}
    out.update({c: workarounds.metrics for c in ("slack_soft", "guards_off")})
    out.update({c: both for c in ("projectile_nodes", "guards_off_projectile")})
    return out


OUTPUTS: tuple = _outputs()
#: Per campaign, a function from one run's log to the columns it adds (time series reduced to numbers).
EXTRACTORS: dict = _extractors()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true", help="exit 1 if a block or figure is out of date")
    ap.add_argument("--from-runs", metavar="DIR", type=Path, help="refresh results/ from DIR/<campaign>/ logs")
    ap.add_argument("--campaign", metavar="NAME", action="append", default=[],
                    help="with --from-runs: only this campaign (repeat for several)")
    ap.add_argument("--force", action="store_true", help="redraw every figure (after a change to the drawing code)")
    ap.add_argument("--list", action="store_true", help="print every block and figure with the results it is made from")
    ap.add_argument("--only", metavar="NAME", action="append", default=[],
                    help="render only this block or figure file (repeat for several); the others are left as they are")
    ap.add_argument("--root", type=Path, default=HERE, help="the analysis directory [default: this file's]")
    a = ap.parse_args(argv)
    from upright_cli.errors import UprightError

    try:
        if a.from_runs is not None:
            if not a.from_runs.is_dir():
                raise RenderError(f"{a.from_runs}: not a directory of campaign folders")
            for line in from_runs(a.from_runs, a.root, a.campaign):
                print(line)
            return 0
        if a.list:
            for o in OUTPUTS:
                kind, name = ("figure", f"figures/{o.file}") if isinstance(o, Figure) else ("block", o.name)
                print(f"{kind}\t{name}\t{', '.join(o.sources) or '(the campaign files)'}")
            return 0
        if a.check:
            problems = check(a.root)
            for p in problems:
                print(p)
            return 1 if problems else 0
        outputs = OUTPUTS
        if a.only:
            only = {n.removeprefix("figures/") for n in a.only}  # as --list prints a figure, or its file name
            outputs = tuple(o for o in OUTPUTS if getattr(o, "name", getattr(o, "file", None)) in only)
            unknown = only - {getattr(o, "name", getattr(o, "file", None)) for o in outputs}
            if unknown:
                raise RenderError(f"--only {', '.join(sorted(unknown))}: no such block or figure")
        for line in render(a.root, outputs, force=a.force):
            print(f"rewrote {line}")
        return 0
    except RenderError as exc:
        print(f"Error: {exc}", file=sys.stderr)
        return 2
    except UprightError as exc:  # a campaign file or a log upright cannot read
        print(f"Error: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}", file=sys.stderr)
        return 2
    except OSError as exc:  # --root or --from-runs somewhere that cannot be read
        print(f"Error: {f'{exc.filename}: ' if exc.filename else ''}{exc.strerror or exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
