"""The package's shape: modules import one another in one direction (no circles, counting the
imports inside functions), and no class grows past about 200 lines."""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "upright_cli"


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path, name: str) -> set[str]:
    """Package modules that ``path`` imports, anywhere in it (top level or inside functions)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            base = package
            for _ in range(node.level - 1):
                base = base.rpartition(".")[0]
            target = f"{base}.{node.module}" if node.level and node.module else (base if node.level else node.module)
            for alias in node.names:  # "from . import x" may name a module
                out.add(f"{target}.{alias.name}")
            out.add(target)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return out


def _graph() -> dict[str, set[str]]:
    modules = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph = {}
    for name, path in modules.items():
        # a package's __init__ re-exports its modules, so an edge to a package leads on to its
        # parts; a module's import of its own package is of a sibling (``from . import x`` is
        # recorded as ``pkg.x`` too), not of the __init__, so that edge is left out
        graph[name] = {m for m in _imports(path, name) if m in modules and m != name and not name.startswith(m + ".")}
    return graph


def _cycle(graph) -> list[str]:
    state, stack = {}, []

    def visit(n):
        state[n] = "open"
        stack.append(n)
        for m in sorted(graph[n]):
            if state.get(m) == "open":
                return stack[stack.index(m):] + [m]
            if m not in state and (c := visit(m)):
                return c
        state[n] = "done"
        stack.pop()
        return []

    for n in sorted(graph):
        if n not in state and (c := visit(n)):
            return c
    return []


def test_no_import_circles():
    graph = _graph()
    assert "upright_cli.mpc.controller" in graph and graph["upright_cli.mpc.problem"]  # the walk found the package
    assert _cycle(graph) == [], " -> ".join(_cycle(graph))


#: The layers, in import order: a module imports only from its own layer or those before it.
#: Data flows the other way: files are read into arrangements and robots, which the balancing
#: and robot models turn into the MPC's rows; a simulation runs the MPC and writes a log that
#: reports and replays read (docs/design.md §Conventions). A module prefix covers a subpackage.
LAYERS = [
    ("foundation", {"", "_quiet", "errors", "files", "lifetime", "palette", "vocabulary", "provenance", "geometry", "disturbances", "log", "mpc.model",
                    "mpc.pattern"}),
    ("inputs", {"inputs", "shapes", "arrangement", "robot_file", "obstacles", "scenario", "estimation", "mpc.config", "mpc.qp"}),
    ("models", {"contacts", "feasibility", "friction", "balancing", "urdf", "robot", "tasks"}),
    ("controller", {"mpc"}),
    ("runs", {"planning", "bench", "scene", "sim", "runtime"}),
    ("studies", {"campaign", "ray_engine", "report", "report.logs", "report.rows", "report.tables", "report.fig5",
                 "report.fig7", "report.robustness", "report.campaigns", "report.table_text", "report.output",
                 "replay", "replay_stream"}),
    ("interface", {"cli"}),
]


def _layer(module: str) -> int:
    """The layer of a module: that of its longest listed prefix."""
    name = module.removeprefix("upright_cli").removeprefix(".")
    best, rank = -1, None
    for i, (_, names) in enumerate(LAYERS):
        for n in names:
            if (name == n or name.startswith(n + ".") or n == "") and len(n) > best:
                best, rank = len(n), i
    return rank


def test_imports_follow_the_layers():
    graph = _graph()
    upward = [f"{a} ({LAYERS[_layer(a)][0]}) imports {b} ({LAYERS[_layer(b)][0]})"
              for a, targets in graph.items() for b in targets if _layer(b) > _layer(a)]
    assert upward == []
    assert _layer("upright_cli.mpc.constraints.base") == 3 and _layer("upright_cli.mpc.model") == 0
    assert _layer("upright_cli.sim.world") == 4 and _layer("upright_cli.cli") == 6


def test_no_class_over_about_200_lines():
    long = []
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef) and node.end_lineno - node.lineno + 1 > 210:
                long.append(f"{path.relative_to(PACKAGE)}:{node.name} ({node.end_lineno - node.lineno + 1} lines)")
    assert long == []


def test_the_circle_finder_finds_circles():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b", "a.x"}, "b": set(), "a.x": {"b"}}) == []
    # through a package's re-exports: c imports the package p, whose module p.x imports c
    assert _cycle({"c": {"p"}, "p": {"p.x"}, "p.x": {"c"}}) == ["c", "p", "p.x", "c"]


def test_only_the_interface_imports_the_planning_module():
    """``upright plan``'s module is a run of its own: the robot service the other runs share
    (shared_robot, goal_from_offset, home_state) lives in the robot layer, not in it."""
    graph = _graph()
    assert sorted(m for m, targets in graph.items() if "upright_cli.planning" in targets) == ["upright_cli.cli"]
