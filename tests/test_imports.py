"""The package's plan, held: each module imports only its own layer and the layers below it, the
modules import one another without a cycle, and none imports another inside a function to hide an
edge (the subcommands excepted: they import lazily so that `ovruf --help` stays quick)."""

import ast
from pathlib import Path

import networkx as nx
import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "ovruf"

# Lowest first. A module may import its own layer and any layer before it, never one after it.
# `ovruf` itself (the package's __init__) is the public surface: it loads the rest lazily, so it
# stands low, and any module may import its __version__.
LAYERS = (
    ("ovruf", "ovruf.errors", "ovruf.protocol"),
    ("ovruf.util",),
    ("ovruf.navigation",),
    ("ovruf.scenes",),
    ("ovruf.sim",),
    ("ovruf.opponents",),
    ("ovruf.perception",),
    ("ovruf.trial",),
    # a study's statistics, over records: every run's Results summarises with them, so they stand
    # below the engine, while the rest of study/ (sweeps, held-out stages) runs the engine
    ("ovruf.study.stats", "ovruf.study.aggregates"),
    ("ovruf.engine",),
    ("ovruf.study",),
    ("ovruf.report",),
    # the viewer's window replays a stored trial and shows a live one's MjData: the envs' "human"
    # mode opens it, while the viewer's live trials step an env, above them
    ("ovruf.video", "ovruf.viewer.window", "ovruf.viewer.keys"),
    ("ovruf.paper",),
    ("ovruf.envs",),
    ("ovruf.viewer",),
    ("ovruf.api",),
    ("ovruf.cli",),
)


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imported(node: ast.AST, module: str, is_package: bool) -> list[str]:
    """The ovruf modules an import statement names, resolved to dotted names."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names if a.name.split(".")[0] == "ovruf"]
    if not isinstance(node, ast.ImportFrom):
        return []
    if node.level:
        base = module.split(".") if is_package else module.split(".")[:-1]
        base = base[: len(base) - (node.level - 1)]
        target = ".".join(base + ([node.module] if node.module else []))
    else:
        target = node.module or ""
    if target.split(".")[0] != "ovruf":
        return []
    # "from ovruf.util import jit" names a module; "from ovruf.protocol import V_MAX" a value of one
    names = [f"{target}.{a.name}" for a in node.names]
    return [n for n in names if n in _MODULES] or [target]


_FILES = sorted(PACKAGE.rglob("*.py"))
_MODULES = {_module_name(p) for p in _FILES}


def _graph():
    g = nx.DiGraph()
    function_level = []
    for path in _FILES:
        module = _module_name(path)
        tree = ast.parse(path.read_text())
        g.add_node(module)
        for node in tree.body:
            for target in _imported(node, module, path.name == "__init__.py"):
                if target != module:
                    g.add_edge(module, target)
        for fn in ast.walk(tree):
            if isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
                for node in ast.walk(fn):
                    if _imported(node, module, path.name == "__init__.py"):
                        function_level.append(f"{module}.{fn.name}")
    return g, function_level


def layer(module: str) -> int:
    """The index in LAYERS of the layer a module belongs to: its longest listed prefix."""
    best = None
    for i, names in enumerate(LAYERS):
        for name in names:
            inside = module == name or (name != "ovruf" and module.startswith(name + "."))
            if inside and (best is None or len(name) > best[1]):
                best = (i, len(name))
    if best is None:
        raise LookupError(f"{module} belongs to no layer of tests/test_imports.py's LAYERS")
    return best[0]


def upward(g) -> list[str]:
    return sorted(f"{a} -> {b}" for a, b in g.edges if layer(b) > layer(a))


def test_every_module_belongs_to_a_layer():
    for module in _MODULES:
        layer(module)


# upward edges still to remove; none now
TO_FIX: list[str] = []


def test_no_module_imports_a_layer_above_its_own():
    g, _ = _graph()
    assert upward(g) == TO_FIX


def test_the_contract_fails_on_an_upward_import():
    g, _ = _graph()
    assert g.has_edge("ovruf.engine.session", "ovruf.engine.backends")  # the graph sees the edges it must
    g.add_edge("ovruf.sim.world", "ovruf.report.summary")
    assert upward(g) == sorted(TO_FIX + ["ovruf.sim.world -> ovruf.report.summary"])
    with pytest.raises(LookupError, match="ovruf.elsewhere"):
        layer("ovruf.elsewhere")


def test_the_module_graph_has_no_cycle():
    g, _ = _graph()
    # a package imports its submodules; that is not a cycle between modules
    def nested(a, b):
        return a.startswith(b + ".") or b.startswith(a + ".")

    cycles = [c for c in nx.simple_cycles(g)
              if not all(nested(a, b) for a, b in zip(c, c[1:] + c[:1], strict=True))]
    assert not cycles, f"import cycles: {cycles[:3]}"


def test_no_module_but_the_subcommands_imports_inside_a_function():
    _, function_level = _graph()
    assert [f for f in function_level if not f.startswith("ovruf.cli.commands.")] == []


def test_the_leaves_import_nothing_of_ovruf():
    g, _ = _graph()
    for leaf in ("ovruf.errors", "ovruf.sim.assets"):
        assert list(g.successors(leaf)) == [], leaf


def test_no_command_imports_another():
    # what two commands share lives in ovruf.cli.common (or scene_flags, which is no command), so
    # that a command can change without another's flags or output changing with it
    from ovruf.cli import SUBCOMMANDS

    commands = {f"ovruf.cli.commands.{name}" for name in SUBCOMMANDS}
    found = []
    for path in _FILES:
        module = _module_name(path)
        if module not in commands:
            continue
        for node in ast.walk(ast.parse(path.read_text())):  # at the top and inside functions alike
            found += [f"{module} -> {t}" for t in _imported(node, module, False)
                      if t != module and any(t == c or t.startswith(c + ".") for c in commands)]
    assert found == []
