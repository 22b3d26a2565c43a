"""No import circles among xr1cli's modules.

The graph is read with ``ast`` from every ``xr1cli/**/*.py``. What counts as an edge A -> B:

- every ``import B`` / ``from B import x`` in A, at module level *and* inside functions (a function-level import
  hides a circle from Python's import machinery, not from a reader);
- ``from P import m`` where ``P.m`` is a module counts as A -> P.m; any other name counts as A -> P;
- relative imports are resolved against A's package.

Not counted: imports under ``if TYPE_CHECKING:`` (never executed), and the implicit import of a module's parent
packages (``import a.b.c`` runs ``a/__init__`` and ``a/b/__init__`` first; that is Python's doing, not a design
dependency).
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import xr1cli

ROOT = Path(xr1cli.__file__).parent

# Circles that run through xr1cli/models or xr1cli/train, whose files are edited elsewhere: each entry
# is the set of modules of one circle, sorted. An allowed circle that disappears fails the test too, so that this
# list only shrinks.
ALLOWED: set[tuple[str, ...]] = set()


def module_names() -> dict[Path, str]:
    names = {}
    for path in sorted(ROOT.rglob("*.py")):
        parts = path.relative_to(ROOT.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        names[path] = ".".join(parts)
    return names


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imports(tree: ast.AST) -> list[ast.Import | ast.ImportFrom]:
    """Every import statement, skipping the bodies of ``if TYPE_CHECKING:``."""
    found: list[ast.Import | ast.ImportFrom] = []

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.Import | ast.ImportFrom):
            found.append(node)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    return found


def imports_with_lines() -> list[tuple[Path, int, str, str]]:
    """(file, line, importer, imported) for every import of one xr1cli module by another."""
    names = module_names()
    known = set(names.values())
    found = []
    for path, name in names.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in _imports(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            else:
                base = node.module or ""
                if node.level:
                    anchor = package.split(".")
                    anchor = anchor[: len(anchor) - (node.level - 1)]
                    base = ".".join([*anchor, base] if base else anchor)
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names]
            for target in targets:
                # `import a.b.c` where only a.b exists: the longest known prefix
                while target and target not in known:
                    target = target.rpartition(".")[0]
                if target and target != name:
                    found.append((path, node.lineno, name, target))
    return found


def import_graph() -> dict[str, set[str]]:
    """Module -> the xr1cli modules it imports."""
    graph: dict[str, set[str]] = {name: set() for name in module_names().values()}
    for _, _, importer, imported in imports_with_lines():
        graph[importer].add(imported)
    return graph


def circles(graph: dict[str, set[str]]) -> list[tuple[str, ...]]:
    """The strongly connected components with more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[tuple[str, ...]] = []

    def connect(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(tuple(sorted(component)))

    for v in sorted(graph):
        if v not in index:
            connect(v)
    return sorted(found)


def test_the_graph_sees_module_and_function_level_imports():
    graph = import_graph()
    assert "xr1cli.errors" in graph["xr1cli.cli.main"]  # module level
    assert "xr1cli.cli.registry" in graph["xr1cli.cli.main"]  # inside _register()


def test_the_circle_finder_finds_a_circle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert circles(graph) == [("a", "b", "c")]


def test_no_import_circles():
    found = set(circles(import_graph()))
    new = sorted(found - ALLOWED)
    assert not new, "import circles:\n" + "\n".join(" <-> ".join(c) for c in new)
    gone = sorted(ALLOWED - found)
    assert not gone, "allowed circles that no longer exist (remove them from ALLOWED):\n" + "\n".join(map(str, gone))


def reachable(graph: dict[str, set[str]], start: str) -> set[str]:
    """Every module ``start`` imports, directly or through others (function-level imports included)."""
    seen: set[str] = set()
    todo = [start]
    while todo:
        for w in graph[todo.pop()] - seen:
            seen.add(w)
            todo.append(w)
    return seen


def test_inference_reaches_no_training_module():
    """The inference API loads checkpoints and builds its inputs without the training stack."""
    graph = import_graph()
    assert "xr1cli.train.loop" in reachable(graph, "xr1cli.cli.policy_train")  # the walk finds training where it is
    training = sorted(m for m in reachable(graph, "xr1cli.policy") if m.split(".")[:2] == ["xr1cli", "train"])
    assert not training, f"xr1cli.policy imports training modules: {training}"


def test_importing_the_inference_api_imports_no_training_module():
    code = "import sys, xr1cli.policy; print(sorted(m for m in sys.modules if m.startswith('xr1cli.train')))"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_env(), timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT.parent)}


def test_hardware_imports_nothing_from_deploy():
    """hardware/ holds drivers and emulation; the deploy loop, its sources and scenes build on it, never the reverse."""
    graph = import_graph()
    assert "xr1cli.robots.safety" in graph["xr1cli.hardware.robot.backend"]  # the graph sees hardware's imports
    wrong = sorted(
        f"{a} -> {b}"
        for a, targets in graph.items()
        if a.startswith("xr1cli.hardware")
        for b in targets
        if b.startswith("xr1cli.deploy")
    )
    assert not wrong, "hardware/ imports deploy/:\n" + "\n".join(wrong)


def _asks_the_robot(tree: ast.AST) -> list[int]:
    """Lines of ``getattr(robot…, …)`` / ``hasattr(robot…, …)``: a loop guessing what a robot can tell."""
    return [
        node.lineno
        for node in ast.walk(tree)
        if isinstance(node, ast.Call)
        and isinstance(node.func, ast.Name)
        and node.func.id in ("getattr", "hasattr")
        and node.args
        and "robot" in ast.unparse(node.args[0])
    ]


def test_deploy_never_asks_the_robot_about_the_task():
    """What an episode is about comes from its scene (xr1cli.robots.scene), not from probing the robot."""
    assert _asks_the_robot(ast.parse("x = getattr(robot, 'success', None)")) == [1]  # the check can fail
    found = {
        str(path.relative_to(ROOT)): lines
        for path in sorted((ROOT / "deploy").rglob("*.py"))
        if (lines := _asks_the_robot(ast.parse(path.read_text())))
    }
    assert not found, found


def test_the_cli_caps_the_openmp_spin_before_torch_is_loaded():
    """libgomp reads GOMP_SPINCOUNT once, when torch loads it: the CLI must set it before any import of torch,
    and leave a value the user chose alone (docs/policy.md, "Training speed")."""
    code = "import os, sys, xr1cli.cli.main; print(os.environ['GOMP_SPINCOUNT'], 'torch' in sys.modules)"
    env = {k: v for k, v in _env().items() if k != "GOMP_SPINCOUNT"}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["1000", "False"]
    r = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env={**env, "GOMP_SPINCOUNT": "7"}, timeout=300
    )
    assert r.stdout.split() == ["7", "False"]
