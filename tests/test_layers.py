"""The package's imports point one way: base -> io -> groundtruth -> sim / perception ->
robot / viz -> features -> learning -> online -> eval -> jobs -> commands.

Read from the source (an AST walk, no import): every ``import interseg_cli...`` statement,
module-level or inside a function, except those under ``if TYPE_CHECKING:``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "interseg_cli"

# Lowest first. Components of one layer may not import each other (except in the base layer).
LAYERS: list[set[str]] = [
    {
        "interseg_cli",
        "errors",
        "jsonsafe",
        "config",
        "_lazy",
        "atomic",
        "outputs",
        "seeds",
        "procs",
        "msg",
        "executor",
    },
    {"io"},
    {"groundtruth"},
    {"sim", "perception"},
    {"robot", "viz"},
    {"features"},
    {"learning"},
    {"online"},
    {"eval"},
    {"jobs"},
    {"commands", "cli"},
]
LAYER_OF = {name: i for i, layer in enumerate(LAYERS) for name in layer}


def module_name(path: Path, package: Path = PACKAGE) -> str:
    parts = path.relative_to(package.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def component(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    skip: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            for sub in node.body:
                skip.update(id(n) for n in ast.walk(sub))
    return skip


def imports_of(path: Path, package_dir: Path = PACKAGE) -> list[tuple[str, int]]:
    """(imported interseg_cli module, line) of every import statement in ``path``."""
    tree = ast.parse(path.read_text(), str(path))
    skip = _type_checking_nodes(tree)
    me = module_name(path, package_dir)
    package = me if path.name == "__init__.py" else me.rpartition(".")[0]
    out: list[tuple[str, int]] = []
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names if a.name.startswith("interseg_cli")]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if not target.startswith("interseg_cli"):
                continue
            # ``from interseg_cli.x import y`` may name submodule x.y
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                out.append((sub if _is_module(sub, package_dir) else target, node.lineno))
    return out


def _is_module(name: str, package_dir: Path) -> bool:
    rel = Path(*name.split(".")[1:])
    return (package_dir / rel).with_suffix(".py").exists() or (package_dir / rel / "__init__.py").exists()


def graph() -> dict[str, set[tuple[str, int]]]:
    return {module_name(p): set(imports_of(p)) for p in sorted(PACKAGE.rglob("*.py"))}


def test_every_component_has_a_layer():
    comps = {component(m) for m in graph()}
    assert comps - set(LAYER_OF) == set()


def test_no_import_points_up_or_sideways():
    bad = []
    for mod, targets in graph().items():
        a = component(mod)
        for target, line in sorted(targets):
            b = component(target)
            if a != b and LAYER_OF[a] > 0 and LAYER_OF[b] >= LAYER_OF[a]:
                bad.append(f"{mod}:{line} imports {target}")
    assert bad == []


def import_cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    cycles: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return cycles


def test_no_import_cycle_between_modules():
    """Function-level imports included: a cycle hidden inside a function is still a cycle."""
    edges = {m: {t for t, _ in ts if t != m} for m, ts in graph().items()}
    assert import_cycles(edges) == []


def test_the_cycle_finder_finds_a_hidden_cycle():
    edges = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert import_cycles(edges) == [["a", "b", "c"]]


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        ("from interseg_cli.commands._common import user_errors\n", "interseg_cli.commands._common"),
        ("def f():\n    from interseg_cli.eval import metrics\n", "interseg_cli.eval.metrics"),
        ("from ..jobs import study\n", "interseg_cli.jobs.study"),
        ("import interseg_cli.eval.metrics as m\n", "interseg_cli.eval.metrics"),
        (
            "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from interseg_cli.jobs import study\n",
            None,
        ),
    ],
)
def test_the_walk_sees_imports_at_any_depth(tmp_path, source, expected):
    """The checker itself: it reads imports inside functions, resolves relative ones and skips
    type-checking-only ones."""
    pkg = tmp_path / "interseg_cli"
    for sub in ("online", "commands", "eval", "jobs"):
        (pkg / sub).mkdir(parents=True)
        (pkg / sub / "__init__.py").write_text("")
    for mod in ("commands/_common.py", "eval/metrics.py", "jobs/study.py"):
        (pkg / mod).write_text("")
    (pkg / "online" / "x.py").write_text(source)
    found = [t for t, _ in imports_of(pkg / "online" / "x.py", pkg)]
    assert found == ([expected] if expected else [])
