"""The package's exception types, and the limits on a YAML document.

Everything a user can cause derives from :class:`UprightError`. Every error survives
pickling (campaign runs raise them in worker processes and the parent reports them).

YAML is parsed by :func:`parse_yaml` with limits (``docs/design.md`` §Input files): nested at
most :data:`MAX_DEPTH` deep and, with aliases expanded, at most :data:`MAX_NODES` nodes (an
alias "bomb" of a few lines otherwise expands into gigabytes). Files are read through
:mod:`upright_cli.files`.
"""

from __future__ import annotations

import re
import unicodedata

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


def did_you_mean(given: str, known) -> str:
    """``did you mean 'x'?`` with x the name in ``known`` closest to ``given`` (difflib's ratio
    at least 0.6), or "" when none is that close: the one suggestion every message makes."""
    import difflib

    close = difflib.get_close_matches(given, list(known), n=1, cutoff=0.6)
    return f"did you mean '{close[0]}'?" if close else ""


def shipped_hint(given: str, names) -> str:
    """`` (shipped: a, b); did you mean 'a'?`` for a file name that is neither a file nor a
    shipped one's name (the stem of ``given`` is compared)."""
    from pathlib import Path

    hint = did_you_mean(Path(given).stem, names)
    return f" (shipped: {', '.join(names)})" + (f"; {hint}" if hint else "")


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
    if error["type"] == "value_error":  # our own validators say what is wrong, value included
        return str(error.get("ctx", {}).get("error", error["msg"]))
    if error["type"] in ("union_tag_invalid", "union_tag_not_found"):
        ctx = error.get("ctx", {})
        expected = ctx.get("expected_tags", "")
        got = f" (got {ctx['tag']!r})" if "tag" in ctx else ""
        return f"must be one of {expected}{got}" if expected else f"required but missing{got}"
    msg = error["msg"].replace("\n", " ")
    msg = msg[:1].lower() + msg[1:]
    return f"{msg} (got {short_repr(error.get('input'))})"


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

    _check_characters(text)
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


#: The characters YAML 1.1 allows in a stream (pyyaml's reader refuses any other).
_PRINTABLE = "\t\n\r\x20-\x7e\x85\xa0-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff"
_NOT_PRINTABLE = re.compile(f"[^{_PRINTABLE}]")


def _check_characters(text: str) -> None:
    """Raise :class:`InputProblem` naming the line of the first character YAML does not allow
    (a C0 control byte such as BEL, DEL, a C1 control, U+FFFE/U+FFFF), even in a comment."""
    m = _NOT_PRINTABLE.search(text)
    if m is None:
        return
    ch = m.group()
    line = text.count("\n", 0, m.start()) + 1
    what = "control character" if unicodedata.category(ch) == "Cc" else "character"
    raise InputProblem(f"line {line}: contains {what} U+{ord(ch):04X}, which YAML does not allow")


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
