"""The package's exception types. Everything a user can cause derives from :class:`UprightError`."""


class UprightError(Exception):
    """Root of every error the library raises on bad input or an impossible request."""


class ArrangementError(UprightError):
    """An arrangement file is malformed or physically inconsistent.

    The message is one line: ``FILE: ITEM: field 'FIELD': PROBLEM``, where ITEM names the
    object or contact (``object 'bottle'``, ``contact [tray, bottle]``) and FIELD the key.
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


def validation_problem(error: dict) -> str:
    """The problem one pydantic error describes, phrased for a one-line message."""
    if error["type"] == "extra_forbidden":
        return "unknown key"
    if error["type"] == "missing":
        return "required but missing"
    return f"{error['msg'].lower()} (got {error.get('input')!r})"


def read_yaml(path, error: type[UprightError] = UprightError):
    """The YAML document in the file at ``path``; an unreadable file or invalid YAML raises
    ``error`` with a one-line message naming the file (and the line, for a syntax error)."""
    from pathlib import Path

    import yaml

    source = str(path)
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise error(f"{source}: cannot read file ({exc.strerror})") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        raise error(f"{source}: not valid YAML" + (f" at line {mark.line + 1}" if mark else "")) from None
