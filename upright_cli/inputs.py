"""The one loader of every input file (docs/design.md §Input files): arrangements, robot files,
scenarios, controller configurations and campaigns are all read, parsed and validated here.

The pipeline, written once:

1. the file is read through :func:`upright_cli.files.read_text` (regular files only, size
   limit, UTF-8);
2. its YAML is parsed by :func:`upright_cli.errors.parse_yaml` (control characters, depth and
   alias-expansion limits);
3. the document is validated into the kind's strict pydantic model;
4. the first problem becomes ONE one-line error ``FILE: ITEM: field 'F': PROBLEM``: ITEM names
   the list entry it is in (``object 'bottle'``, ``contact [tray, bottle]``, ``joint 'elbow'``,
   ``run 'box-full-g2,0,-0.25-r0'``), F the key below it. An unknown key is reported before any
   other problem (a misspelt key usually also makes a required one "missing"), with the closest
   key the model knows as a suggestion.

Each kind says how its list entries are named (:class:`Entries`) and which error type it
raises; nothing else about the pipeline differs between kinds.
"""

from __future__ import annotations

import types
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, ValidationError

from .errors import FileError, InputProblem, UprightError, did_you_mean, parse_yaml, validation_problem
from .files import read_text


def quoted(key: str = "name") -> Callable[[Any], str | None]:
    """An entry named by the string under ``key``, written ``'value'``."""
    def label(entry: Any) -> str | None:
        value = entry.get(key) if isinstance(entry, dict) else None
        return f"'{value}'" if isinstance(value, str) and value else None

    return label


def pair(key: str | None = None) -> Callable[[Any], str | None]:
    """An entry named by a list of names (the entry itself, or the list under ``key``), written ``[a, b]``."""
    def label(entry: Any) -> str | None:
        value = entry.get(key) if key is not None and isinstance(entry, dict) else entry if key is None else None
        if isinstance(value, list) and value and all(isinstance(v, (str, int, float)) for v in value):
            return "[" + ", ".join(str(v) for v in value) + "]"
        return None

    return label


@dataclass(frozen=True)
class Entries:
    """How the entries of one list of a file are named in messages: ``kind 'label'`` (label
    from the entry, e.g. its name) or ``kind #n`` (1-based) when the entry has no usable label."""

    kind: str
    label: Callable[[Any], str | None] = quoted()

    def item(self, entry: Any, index: int) -> str:
        label = self.label(entry)
        return f"{self.kind} {label}" if label else f"{self.kind} #{index + 1}"


@dataclass(frozen=True)
class Kind:
    """One kind of input file.

    model: its strict schema; error: the error type raised (a :class:`FileError` subclass is
    built from the message's parts, any other :class:`UprightError` from the one-line message);
    entries: how the entries of each list (by key) are named; expected: what the document
    must be, for the message when it is not a mapping; sections: name a problem outside any list
    entry by its top-level section (``arm: field 'root'``) instead of by the whole path;
    empty_ok: an empty file is the empty mapping (every key has a default).
    """

    model: type[BaseModel]
    error: type[UprightError]
    entries: Mapping[str, Entries]
    expected: str
    sections: bool = False
    empty_ok: bool = False

    def fail(self, source: str, item: str | None, field: str | None, problem: str) -> UprightError:
        """The kind's error for one problem."""
        if issubclass(self.error, FileError):
            return self.error(source, item, field, problem)
        return self.error(str(FileError(source, item, field, problem)))


@dataclass(frozen=True)
class Loaded:
    """A file read and validated: its text, its YAML document and the validated model."""

    text: str
    raw: Any
    spec: Any


def read_document(kind: Kind, path: str | Path, source: str | None = None) -> tuple[str, Any]:
    """The text and YAML document of the file at ``path``; the kind's error naming ``source``
    (default the path) for an unreadable file or invalid YAML."""
    source = str(path) if source is None else source
    try:
        text = read_text(path)
    except InputProblem as p:
        raise kind.fail(source, None, None, p.problem) from None
    return text, parse_document(kind, text, source)


def parse_document(kind: Kind, text: str, source: str) -> Any:
    """The YAML document in ``text``, which must be a mapping (None for an empty file)."""
    try:
        raw = parse_yaml(text)
    except InputProblem as p:
        raise kind.fail(source, None, None, p.problem) from None
    if raw is None and kind.empty_ok:
        return {}
    if not isinstance(raw, dict):
        raise kind.fail(source, None, None, f"expected a mapping {kind.expected}")
    return raw


def validate(kind: Kind, raw: Any, source: str):
    """``raw`` validated into ``kind.model``; the kind's error for the first problem (an unknown
    key first)."""
    try:
        return kind.model.model_validate(raw)
    except ValidationError as exc:
        errors = exc.errors()
        e = next((x for x in errors if x["type"] == "extra_forbidden"), errors[0])
        raise kind.fail(source, *describe(kind, raw, e)) from None


def load(kind: Kind, path: str | Path, source: str | None = None) -> Loaded:
    """Read, parse and validate the file at ``path`` (see the module docstring)."""
    source = str(path) if source is None else source
    text, raw = read_document(kind, path, source)
    return Loaded(text, raw, validate(kind, raw, source))


def parse(kind: Kind, text: str, source: str) -> Loaded:
    """Parse and validate a document given as text."""
    raw = parse_document(kind, text, source)
    return Loaded(text, raw, validate(kind, raw, source))


# ---- a pydantic error as ITEM, FIELD, PROBLEM ---------------------------------------------------

def describe(kind: Kind, raw: Any, error: Mapping) -> tuple[str | None, str | None, str]:
    """The item, field and problem of one pydantic error on the document ``raw``."""
    loc = list(error["loc"])
    models: list[type[BaseModel]] = [kind.model]
    node: Any = raw
    item, path, owner = None, [], None  # owner: the models holding the last key
    last_key = None
    for k, part in enumerate(loc):
        if isinstance(part, int):
            entry = node[part] if isinstance(node, list) and 0 <= part < len(node) else None
            if last_key in kind.entries:
                item, path = kind.entries[last_key].item(entry, part), []
            else:
                path.append(str(part))
            node = entry
            continue
        field_models = [m for m in models if part in m.model_fields]
        if field_models:
            owner = field_models
            models = [t for m in field_models for t in _models_in(m.model_fields[part].annotation)]
        elif _tagged(models, part):  # the tag pydantic puts in a discriminated union's path
            models = _tagged(models, part)
            continue
        else:
            owner = models
        path.append(part)
        last_key = part
        node = node.get(part) if isinstance(node, dict) else None
    problem = validation_problem(error)
    if error["type"] == "extra_forbidden" and path:
        known = [f for m in (owner or []) for f in m.model_fields]
        hint = did_you_mean(path[-1], known)
        if hint:
            problem += f" ({hint})"
    if error["type"] in ("union_tag_invalid", "union_tag_not_found"):
        path.append(str(error.get("ctx", {}).get("discriminator", "'type'")).strip("'"))
    if item is None and kind.sections and len(path) > 1:  # a key of a section: "arm: field 'root'"
        item, path = path[0], path[1:]
    return item, ".".join(path) or None, problem


def _models_in(annotation: Any) -> list[type[BaseModel]]:
    """The models an annotation can hold (through lists, unions, Annotated, dict values)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    out: list[type[BaseModel]] = []
    if typing.get_origin(annotation) in (Literal,):
        return out
    for arg in typing.get_args(annotation):
        if not isinstance(arg, (str, int, float, types.NoneType)) or isinstance(arg, type):
            out += _models_in(arg)
    return out


def _tagged(models: list[type[BaseModel]], tag: str) -> list[type[BaseModel]]:
    """The models of a union whose Literal field takes the value ``tag``."""
    return [m for m in models if any(typing.get_origin(f.annotation) is Literal and tag in typing.get_args(f.annotation)
                                     for f in m.model_fields.values())]


# ---- numbers with a unit ------------------------------------------------------------------------

def length(limit: float, low: float | None = None, *, positive: bool = False) -> Any:
    """A length [m] in ``[low, limit]`` (``low`` defaults to ``-limit``; ``positive``: above 0).

    The bounds are for nonsense, not for the unusual: a value past them says that lengths are
    in metres, the usual mistake behind one (a radius of 350 meaning millimetres)."""
    lo = -limit if low is None else low

    def check(v: float) -> float:
        if positive and v <= 0:
            raise ValueError(f"must be positive (got {v:g} m)")
        if lo <= v <= limit:
            return v
        if lo == -limit:
            raise ValueError(f"must be within ±{limit:g} m (got {v:g}); lengths are in metres")
        if v > limit:
            raise ValueError(f"must be at most {limit:g} m (got {v:g}); lengths are in metres")
        raise ValueError(f"must be at least {lo:g} m (got {v:g})")

    return Annotated[float, AfterValidator(check)]
