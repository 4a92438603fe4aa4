"""README.md's sample outputs are what the commands print today.

Every indented ``$ upright ...`` line in README.md followed by indented output is run (in README
order, in a scratch folder that sees the repository's arrangements, scenarios, tasks and robots),
and its output compared with the sample line by line:

- exactly for the commands whose output is a pure function of the files (``robot``,
  ``inspect``, ``min-friction``), where ``...`` in a sample stands for a machine's own path;
- for the others (simulations, plans, benchmarks, reports), with every number masked: their
  numbers depend on the machine and its load, but the lines, columns, words and units a reader
  is shown must be the ones printed (a status ``PIQP_SOLVED`` where the code prints ``solved``,
  or a report column that is gone, fails).

``python tests/test_readme.py`` rewrites README.md's samples with what the commands print now
(the same parser, the same scratch folder); read the diff before committing it.
"""

import os
import re
import shlex
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
EXACT = {"robot", "inspect", "min-friction"}
NUMBER = re.compile(r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?")
STAMP = re.compile(r"\d{8}T\d{6}-[0-9a-f]{4}")  # a log's time stamp and suffix


def samples(text: str) -> list[tuple[int, str, list[str]]]:
    """(line number, command, output lines) of each sample with output, in README order."""
    lines = text.split("\n")
    out = []
    for i, line in enumerate(lines):
        if not line.startswith("    $ upright "):
            continue
        body = []
        for k, nxt in enumerate(lines[i + 1:], i + 1):
            if not nxt.strip():  # a blank line inside the block, if indented output follows
                after = next((x for x in lines[k + 1:] if x.strip()), "")
                if after.startswith("    ") and not after.startswith("    $ "):
                    body.append("")
                    continue
                break
            if not nxt.startswith("    ") or nxt.startswith("    $ "):
                break
            body.append(nxt[4:])
        while body and not body[-1].strip():
            body.pop()
        if body:
            out.append((i + 1, line[len("    $ "):].split("  #")[0].strip(), body))
    return out


def samples_kind(command_line: str) -> str:
    """The subcommand of a sample's ``$ upright ...`` line."""
    return command_line.split()[2]


def masked(line: str) -> str:
    return " ".join(NUMBER.sub("#", STAMP.sub("STAMP", line)).split())


def same(expected: str, got: str, exact: bool) -> bool:
    if not exact:
        return masked(expected) == masked(got)
    if "..." in expected:
        pattern = ".*".join(re.escape(part) for part in expected.split("..."))
        return re.fullmatch(pattern, got) is not None
    return expected.rstrip() == got.rstrip()


def make_scratch(d: Path) -> Path:
    """``d`` with links to the repository's input folders: the samples' relative paths resolve,
    and what they write (runs/, plan.png) stays out of the checkout."""
    for name in ("arrangements", "scenarios", "tasks", "robots"):
        (d / name).symlink_to(REPO / name, target_is_directory=True)
    return d


def printed(command: str, cwd: Path) -> subprocess.CompletedProcess:
    exe = shutil.which("upright")
    assert exe, "the package is not installed (pip install -e .)"
    env = {**os.environ, "COLUMNS": "200"}
    return subprocess.run([exe, *shlex.split(command)[1:]], cwd=cwd, capture_output=True, text=True, timeout=600,
                          env=env)


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    return make_scratch(tmp_path_factory.mktemp("readme"))


README_SAMPLES = samples((REPO / "README.md").read_text(encoding="utf-8"))


def test_the_readme_has_samples_of_every_main_command():
    kinds = {cmd.split()[1] for _, cmd, _ in README_SAMPLES}
    assert {"sim", "report", "robot", "inspect", "min-friction", "plan", "bench"} <= kinds


@pytest.mark.parametrize("line, command, expected", README_SAMPLES,
                         ids=[f"L{n}-{c.split()[1]}" for n, c, _ in README_SAMPLES])
def test_a_readme_sample_is_what_the_command_prints(scratch, line, command, expected):
    r = printed(command, scratch)
    assert r.returncode == 0, r.stderr[-2000:]
    got = r.stdout.rstrip("\n").split("\n")
    exact = command.split()[1] in EXACT
    diff = [f"  README.md:{line + 1 + k}: {e!r}\n  printed:      {g!r}"
            for k, (e, g) in enumerate(zip(expected, got)) if not same(e, g, exact)]
    assert len(got) == len(expected) and not diff, (
        f"README.md line {line}, `{command}`: the sample is not what it prints "
        f"({len(expected)} lines against {len(got)}):\n" + "\n".join(diff) + "\nprinted:\n" + r.stdout)


if __name__ == "__main__":  # rewrite the samples with what the commands print now
    import tempfile

    readme = REPO / "README.md"
    lines = readme.read_text(encoding="utf-8").split("\n")
    with tempfile.TemporaryDirectory() as tmp:
        where = make_scratch(Path(tmp))
        outputs = []
        for line, command, expected in samples("\n".join(lines)):  # in order: the report reads the sims' runs
            r = printed(command, where)
            if r.returncode != 0:
                raise SystemExit(f"README.md line {line}: `{command}` failed: {r.stderr[-500:]}")
            outputs.append((line, len(expected), r.stdout.rstrip("\n").split("\n")))
        for line, n, got in reversed(outputs):  # the last first, so the earlier line numbers hold
            old = [x[4:] for x in lines[line:line + n]]
            exact = samples_kind(lines[line - 1]) in EXACT
            # a line that already matches keeps its elisions ("..." for a machine's own path)
            new = [e if k < len(old) and "..." in e and same(e, g, exact) else g
                   for k, (e, g) in enumerate(zip(old + [""] * len(got), got))]
            lines[line:line + n] = [f"    {g}".rstrip() for g in new]
    readme.write_text("\n".join(lines), encoding="utf-8")
