"""Finding a report's logs: every ``*.mcap`` under the directory, read without following a
link (the rules of :mod:`upright_cli.files`: files found by walking a directory)."""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import NamedTuple

from ..errors import InputProblem, UprightError
from ..files import file_kind, open_regular
from ..log import RunData, read_run


class FoundLog(NamedTuple):
    """One ``*.mcap`` entry of the walk: its name relative to the root, its path, what
    ``lstat`` found (None when it could not stat) and why it is skipped (None: read it)."""

    name: str
    path: Path
    lstat: os.stat_result | None
    reason: str | None


def _link_reason(path: Path, root: Path) -> str:
    """The skip reason of a symbolic link: where it points, and whether that is under root."""
    try:
        target = os.readlink(path)
    except OSError:
        target = "?"
    resolved = Path(os.path.realpath(path))
    where = "inside" if resolved == root.resolve() or root.resolve() in resolved.parents else "outside"
    return f"a symbolic link (to {target}, {where} the directory): links are not followed"


def find_logs(root: Path) -> list[FoundLog]:
    """Every ``*.mcap`` entry under root, sorted by name, without following any symbolic link
    and without entering root/report. Symbolic links to directories are listed too (as
    skipped): their logs are not read, and the reader should know why."""
    found = []
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        d = Path(dirpath)
        if d == root:
            dirnames[:] = [n for n in dirnames if n != "report"]
        for name in list(dirnames):
            p = d / name
            if os.path.islink(p):  # os.walk lists links to directories among the directories
                dirnames.remove(name)
                found.append(FoundLog(str(p.relative_to(root)), p, None, _link_reason(p, root)))
        for name in filenames:
            if not name.endswith(".mcap"):
                continue
            p = d / name
            rel = str(p.relative_to(root))
            try:
                st = os.lstat(p)
            except OSError as exc:
                found.append(FoundLog(rel, p, None, f"cannot stat ({exc.strerror})"))
                continue
            if stat.S_ISLNK(st.st_mode):
                found.append(FoundLog(rel, p, st, _link_reason(p, root)))
            elif not stat.S_ISREG(st.st_mode):
                found.append(FoundLog(rel, p, st, f"{file_kind(st.st_mode)}, not a log file"))
            else:
                found.append(FoundLog(rel, p, st, None))
    return sorted(found, key=lambda f: f.name)


def read_log(log: FoundLog) -> RunData:
    """The metadata and summary of a found log (no messages: ``read_run(topics=())``), read
    through one descriptor opened without following a link and checked to be the file the walk
    saw, so nothing swapped in since is read. Raises :class:`UprightError` (path: reason)."""
    try:
        with open_regular(log.path, follow=False, same_as=log.lstat) as f:
            return read_run(f, topics=(), name=log.path)
    except InputProblem as p:
        raise UprightError(f"{log.path}: {p.problem}") from None
