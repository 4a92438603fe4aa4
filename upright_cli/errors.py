"""The package's exception types and the one safe way it reads a user's file.

Everything a user can cause derives from :class:`UprightError`. Every error survives
pickling (campaign runs raise them in worker processes and the parent reports them).

Input files are read by :func:`read_text` / :func:`parse_yaml` with limits
(``docs/design.md`` §Input files): regular files only (a FIFO or device would block or never
end), at most :data:`MAX_FILE_BYTES`, UTF-8, YAML nested at most :data:`MAX_DEPTH` deep and, with
aliases expanded, at most :data:`MAX_NODES` nodes (an alias "bomb" of a few lines otherwise
expands into gigabytes).
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

#: Largest input file read [bytes].
MAX_FILE_BYTES = 1 << 20
#: Deepest nesting of YAML collections accepted.
MAX_DEPTH = 32
#: Most YAML nodes accepted once aliases are expanded (a 1 MiB file without aliases has fewer;
#: a campaign of 10,000 listed runs about 700,000).
MAX_NODES = 1_000_000


class UprightError(Exception):
    """Root of every error the library raises on bad input or an impossible request."""


class FileError(UprightError):
    """A user's file is malformed or inconsistent.

    The message is one line: ``FILE: ITEM: field 'FIELD': PROBLEM``, where ITEM names the
    entry (``object 'bottle'``, ``contact [tray, bottle]``, ``joint 'elbow_joint'``) and FIELD
    the key; either may be absent.
    """

    def __init__(self, source: str, item: str | None, field: str | None, problem: str):
        self.source, self.item, self.field, self.problem = source, item, field, problem
        parts = [source]
        if item:
            parts.append(item)
        if field:
            parts.append(f"field '{field}'")
        parts.append(problem)
        super().__init__(": ".join(parts))

    def __reduce__(self):
        # Exception pickles as cls(*self.args), and args holds only the joined message
        return (type(self), (self.source, self.item, self.field, self.problem))


class ArrangementError(FileError):
    """An arrangement file is malformed or physically inconsistent."""


class RobotFileError(FileError):
    """A robot file is malformed, or names a URDF, link or joint that does not fit it."""


class InputProblem(Exception):
    """What is wrong with a file's bytes or YAML (no file name: callers add it)."""

    def __init__(self, problem: str):
        self.problem = problem
        super().__init__(problem)


def short_repr(value, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def validation_problem(error: dict) -> str:
    """The problem one pydantic error describes, phrased for a one-line message (the
    offending value is shortened: it may be a whole document)."""
    if error["type"] == "extra_forbidden":
        return "unknown key"
    if error["type"] == "missing":
        return "required but missing"
    if error["type"] == "finite_number":
        return f"must be a finite number (got {short_repr(error.get('input'))})"
    msg = error["msg"].replace("\n", " ")
    msg = msg[:1].lower() + msg[1:]
    return f"{msg} (got {short_repr(error.get('input'))})"


def read_text(path) -> str:
    """The UTF-8 text of the regular file at ``path``; :class:`InputProblem` otherwise.

    The file is opened non-blocking and checked before any read, so a FIFO, a device such as
    /dev/zero or a directory is refused instead of hanging or reading forever."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise InputProblem(f"cannot read file ({exc.strerror})") from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise InputProblem("is a directory, not a file")
        if not stat.S_ISREG(st.st_mode):
            raise InputProblem("not a regular file (a FIFO, socket or device cannot be read)")
        if st.st_size > MAX_FILE_BYTES:
            raise InputProblem(f"file is too large ({st.st_size} bytes; at most {MAX_FILE_BYTES})")
        with os.fdopen(fd, "rb", closefd=False) as f:
            data = f.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise InputProblem(f"cannot read file ({exc.strerror})") from None
    finally:
        os.close(fd)
    if len(data) > MAX_FILE_BYTES:
        raise InputProblem(f"file is too large (more than {MAX_FILE_BYTES} bytes)")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputProblem(f"not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})") from None


def parse_yaml(text: str):
    """The YAML document in ``text`` (None if empty), read with the safe loader under the
    depth and expanded-size limits; :class:`InputProblem` for invalid or oversized YAML."""
    import yaml

    class Loader(yaml.SafeLoader):
        depth = 0

        def compose_node(self, parent, index):
            self.depth += 1
            if self.depth > MAX_DEPTH:
                raise InputProblem(f"YAML nested more than {MAX_DEPTH} levels deep"
                                   f" at line {self.peek_event().start_mark.line + 1}")
            try:
                return super().compose_node(parent, index)
            finally:
                self.depth -= 1

    loader = Loader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _check_expanded_size(node)
        return loader.construct_document(node)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        what = getattr(exc, "problem", None) or "syntax error"
        raise InputProblem(f"not valid YAML ({what})" + (f" at line {mark.line + 1}" if mark else "")) from None
    except RecursionError:
        raise InputProblem(f"YAML nested more than {MAX_DEPTH} levels deep") from None
    finally:
        loader.dispose()


def _check_expanded_size(root) -> None:
    """Raise if the node graph, aliases expanded, exceeds MAX_NODES nodes or is cyclic."""
    import yaml

    sizes: dict[int, int] = {}
    active: set[int] = set()

    def size(node) -> int:
        key = id(node)
        if key in sizes:
            return sizes[key]
        if key in active:
            raise InputProblem("YAML alias refers to the collection that contains it")
        active.add(key)
        n = 1
        if isinstance(node, yaml.SequenceNode):
            n += sum(size(c) for c in node.value)
        elif isinstance(node, yaml.MappingNode):
            n += sum(size(k) + size(v) for k, v in node.value)
        active.discard(key)
        if n > MAX_NODES:
            raise InputProblem(f"YAML expands to more than {MAX_NODES} nodes (aliases expanded)")
        sizes[key] = n
        return n

    size(root)


def read_yaml(path, error: type[UprightError] = UprightError):
    """The YAML document in the file at ``path``; any problem with the file or its YAML
    raises ``error`` with a one-line message naming the file (and the line, for a syntax error)."""
    try:
        return parse_yaml(read_text(path))
    except InputProblem as p:
        raise error(f"{path}: {p.problem}") from None


def check_output_dir(path, what: str = "output directory", create: bool = True) -> Path:
    """Create the directory ``path`` (and parents) if needed; :class:`UprightError` with a
    one-line message if it cannot be (a file in the way, a read-only filesystem, …).

    create=False: only check, creating nothing, that the nearest existing ancestor is a
    writable directory (so bad input found later leaves no empty directory behind)."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise UprightError(f"cannot create {what} '{p}': a file of that name is in the way")
    if not create:
        q = p.absolute()
        while not q.exists() and q != q.parent:
            q = q.parent
        if not q.is_dir():
            raise UprightError(f"cannot create {what} '{p}': '{q}' is a file, not a directory")
        if not os.access(q, os.W_OK | os.X_OK):
            raise UprightError(f"cannot create {what} '{p}': '{q}' is not writable")
        return p
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UprightError(f"cannot create {what} '{p}': {exc.strerror or exc}") from None
    if not p.is_dir():
        raise UprightError(f"cannot create {what} '{p}': not a directory")
    if not os.access(p, os.W_OK | os.X_OK):
        raise UprightError(f"cannot write to {what} '{p}': permission denied")
    return p
