"""The root error type survives pickling; YAML is parsed within its depth and alias-expansion limits."""

import inspect
import pickle

import pytest

import upright_cli.arrangement  # noqa: F401  (every module with an error type, so all subclasses exist)
import upright_cli.campaign  # noqa: F401
import upright_cli.mpc.config  # noqa: F401
import upright_cli.report  # noqa: F401
import upright_cli.scenario  # noqa: F401
from test_bad_input import within
from upright_cli.errors import MAX_DEPTH, MAX_NODES, ArrangementError, InputProblem, UprightError, parse_yaml


def _subclasses(cls):
    for sub in cls.__subclasses__():
        yield sub
        yield from _subclasses(sub)


def _example(cls):
    """An instance built from its constructor's signature: strings, or lists where annotated."""
    if cls is ArrangementError:
        return cls("a.yaml", "object 'bottle'", "mass", "must be positive")
    params = list(inspect.signature(cls.__init__).parameters.values())[1:]
    if not params or params[0].kind is inspect.Parameter.VAR_POSITIONAL:
        return cls("f.yaml: field 'x': bad")
    return cls(*[[] if "list" in str(p.annotation) else f"value of {p.name}" for p in params
                 if p.default is inspect.Parameter.empty and p.kind is not inspect.Parameter.VAR_KEYWORD])


@pytest.mark.parametrize("cls", [UprightError, *_subclasses(UprightError)], ids=lambda c: c.__name__)
def test_every_error_survives_pickling(cls):
    e = _example(cls)
    back = pickle.loads(pickle.dumps(e))
    assert type(back) is cls and str(back) == str(e)
    if cls is ArrangementError:
        assert (back.source, back.item, back.field, back.problem) == ("a.yaml", "object 'bottle'", "mass", "must be positive")


def test_error_classes_were_found():
    names = {c.__name__ for c in _subclasses(UprightError)}
    assert {"ArrangementError", "ScenarioError", "ConfigError", "CampaignError"} <= names


# ---- YAML limits ---------------------------------------------------------------------------------


def _bomb(levels: int) -> str:
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    for i in range(1, levels + 1):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]")
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("levels", [9, 30])
def test_alias_bombs_are_refused_quickly(levels):
    with pytest.raises(InputProblem, match=f"more than {MAX_NODES} nodes"):
        within(60, lambda: parse_yaml(_bomb(levels)))  # 10**30 nodes would never finish


def test_small_aliases_are_fine():
    assert parse_yaml(_bomb(2))["a2"][0][0] == ["x"] * 10  # 10 x 10 x 10 leaves: fine
    doc = parse_yaml("common: &c {mu_noise: 0.1}\nruns:\n  - overrides: *c\n")
    assert doc["runs"][0]["overrides"] == {"mu_noise": 0.1}


def test_deep_nesting_and_recursive_aliases_are_refused():
    with pytest.raises(InputProblem, match=f"more than {MAX_DEPTH} levels"):
        parse_yaml("[" * 5000 + "]" * 5000)
    with pytest.raises(InputProblem, match=f"more than {MAX_DEPTH} levels"):
        parse_yaml("a:\n" + "".join("  " * i + f" b{i}:\n" for i in range(1, 40)) + "  " * 40 + " 1\n")
    with pytest.raises(InputProblem, match="contains it"):
        parse_yaml("a: &a [1, *a]\n")
    assert parse_yaml("[" * 10 + "]" * 10) == [[[[[[[[[[]]]]]]]]]]


def test_characters_yaml_refuses_are_named_with_their_line():
    for text, line, what in (("a: 1\nb: \x01\n", 2, "control character U+0001"),
                             ("a: 1 # \x7f\n", 1, "control character U+007F"),
                             ("a: [1,\n 2]\nb: x\x85y\x9b\n", 3, "control character U+009B"),
                             ("a: \ufffe\n", 1, "character U+FFFE")):
        with pytest.raises(InputProblem) as info:
            parse_yaml(text)
        assert info.value.problem == f"line {line}: contains {what}, which YAML does not allow"
    # tabs, CR LF, NEL, a BOM and characters beyond the BMP are YAML's own
    assert parse_yaml("\ufeffa: 'x\ty\U0001F600'\r\nb: c\x85\n") == {"a": "x\ty\U0001F600", "b": "c"}
