"""The package's layers point one way: no module imports itself back through others."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import stackplan

PACKAGE = Path(stackplan.__file__).parent


def module_name(path: Path) -> str:
    parts = ["stackplan", *path.relative_to(PACKAGE).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph() -> dict[str, set[str]]:
    """Every module of the package to the package modules it imports (anywhere in it, lazy
    imports inside functions included; not those under ``if TYPE_CHECKING:``, which never
    run)."""
    modules = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        edges: set[str] = set()
        tree = ast.parse(path.read_text(), filename=str(path))
        for block in ast.walk(tree):
            if isinstance(block, ast.If) and ast.unparse(block.test).endswith("TYPE_CHECKING"):
                block.body = []
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                # "from a import b" imports the module a.b when there is one
                targets = [
                    f"{node.module}.{a.name}"
                    if f"{node.module}.{a.name}" in modules
                    else node.module
                    for a in node.names
                ]
            else:
                continue
            edges |= {t for t in targets if t in modules and t != name}
        graph[name] = edges
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle of ``graph`` (its modules in order), or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(module: str) -> list[str] | None:
        state[module] = 1
        path.append(module)
        for target in sorted(graph[module]):
            if state.get(target) == 1:
                return [*path[path.index(target) :], target]
            if target not in state and (cycle := visit(target)):
                return cycle
        path.pop()
        state[module] = 2
        return None

    for module in sorted(graph):
        if module not in state and (cycle := visit(module)):
            return cycle
    return None


def test_the_cycle_finder_finds_a_circle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set(), "c": {"a", "b"}}) is None


def test_no_module_of_the_package_imports_itself_back():
    graph = import_graph()
    assert "stackplan.physics.build" in graph["stackplan.planning.contact"]  # the walk sees edges
    cycle = find_cycle(graph)
    assert cycle is None, "import circle: " + " -> ".join(cycle or [])


def test_the_judge_and_the_planners_do_not_import_each_other():
    graph = import_graph()

    def reaches(start: str, prefix: str) -> bool:
        seen, todo = set(), [start]
        while todo:
            module = todo.pop()
            if module.startswith(prefix):
                return True
            if module not in seen:
                seen.add(module)
                todo.extend(graph[module])
        return False

    assert not reaches("stackplan.verify", "stackplan.planning")
    planners = [m for m in graph if m.startswith("stackplan.planning")]
    assert planners and not any(reaches(m, "stackplan.verify") for m in planners)
    loaded = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys, stackplan.verify; "
            "print(sorted(m for m in sys.modules if m.startswith('stackplan.planning')))",
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    assert loaded.stdout.strip() == "[]"
