"""analysis/render.py: the write-up's generated blocks and figures against the committed results
(`--check` passes on the repository, fails when one cell of one results table changes, and a
render from the results makes the check pass again)."""

import csv
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ANALYSIS = Path(__file__).resolve().parents[1] / "analysis"
RENDER = ANALYSIS / "render.py"


def run(*args):
    return subprocess.run([sys.executable, str(RENDER), *args], capture_output=True, text=True, timeout=600)


@pytest.fixture
def copy(tmp_path):
    """The analysis directory's README, results and figures, to change without touching the repository."""
    root = tmp_path / "analysis"
    root.mkdir()
    shutil.copy(ANALYSIS / "README.md", root / "README.md")
    for f in ANALYSIS.glob("*.yaml"):  # the campaign files: their digests and run counts are checked too
        shutil.copy(f, root / f.name)
    for d in ("inertial", "arrangements", "scenarios", "slack", "projectile", "guards", "bench"):
        if (ANALYSIS / d).is_dir():  # what the campaign files name
            shutil.copytree(ANALYSIS / d, root / d)
    shutil.copytree(ANALYSIS / "results", root / "results")
    shutil.copytree(ANALYSIS / "figures", root / "figures")
    return root


def test_the_committed_write_up_is_up_to_date_with_its_results():
    r = run("--check")
    assert r.returncode == 0, r.stdout + r.stderr


def _change_one_cell(path: Path, column: str) -> None:
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    i, kept = rows[0].index(column), rows[0].index("dropped")
    k = next(k for k in range(1, len(rows)) if rows[k][kept] == "False")  # a kept run's error shows in the table
    rows[k][i] = repr(float(rows[k][i]) * 3 + 1.0)
    with open(path, "w", newline="", encoding="utf-8") as f:
        csv.writer(f, lineterminator="\n").writerows(rows)


def test_one_changed_cell_makes_its_block_and_figure_out_of_date(copy):
    assert run("--check", "--root", str(copy)).returncode == 0
    _change_one_cell(copy / "results" / "inertial.csv", "error_max_mm")
    r = run("--check", "--root", str(copy))
    assert r.returncode == 1
    stale = r.stdout.strip().split("\n")
    assert len(stale) == 2, r.stdout
    assert "block 'inertial' is out of date with results inertial" in stale[0]
    assert stale[1].endswith("figures/inertial.png: out of date with results inertial")
    # rendered again from the changed results, the copy is up to date; the repository is untouched
    r = run("--root", str(copy))
    assert r.returncode == 0 and "rewrote block inertial" in r.stdout and "rewrote figures/inertial.png" in r.stdout
    assert run("--check", "--root", str(copy)).returncode == 0
    assert run("--check").returncode == 0


def test_a_hand_edited_block_or_a_broken_marker_is_caught(copy):
    readme = copy / "README.md"
    text = readme.read_text(encoding="utf-8")
    readme.write_text(text.replace("Drop counts agree in", "Drop counts agreed in", 1), encoding="utf-8")
    r = run("--check", "--root", str(copy))
    assert r.returncode == 1 and "block 'engines_fig5' is out of date" in r.stdout
    readme.write_text(text.replace("<!-- /render -->", "", 1), encoding="utf-8")
    r = run("--check", "--root", str(copy))
    assert r.returncode == 2 and r.stderr.startswith("Error: ") and "markers" in r.stderr


def test_a_missing_results_table_is_one_line_and_exit_2(copy):
    (copy / "results" / "stacks.csv").unlink()
    r = run("--check", "--root", str(copy))
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "stacks.csv: no such results table" in r.stderr
