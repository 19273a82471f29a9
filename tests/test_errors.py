"""Errors: every error a library module raises is an InterSegError of its layer (the CLI alone
prints them, as one ``error: ...`` line), and io converts the reading libraries' errors by name,
never with a blanket ``except Exception``."""

from __future__ import annotations

import ast
import builtins
import importlib
import inspect
from pathlib import Path

import pytest

from interseg_cli.errors import InterSegError

PACKAGE = Path(__file__).resolve().parent.parent / "interseg_cli"
CLI = ("commands", "cli.py")
# module __getattr__ must raise AttributeError (the import system relies on it)
ALLOWED = {("_lazy.py", "AttributeError")}
BUILTIN_ERRORS = {
    n for n, v in vars(builtins).items() if isinstance(v, type) and issubclass(v, BaseException)
}


def library_files() -> list[Path]:
    return [p for p in sorted(PACKAGE.rglob("*.py")) if p.relative_to(PACKAGE).parts[0] not in CLI]


def raised_builtins(path: Path) -> list[tuple[str, int]]:
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Raise) and node.exc is not None:
            exc = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
            if isinstance(exc, ast.Name) and exc.id in BUILTIN_ERRORS:
                out.append((exc.id, node.lineno))
    return sorted(out, key=lambda t: t[1])


def test_no_library_module_raises_a_builtin_error():
    bad = [
        f"{p.relative_to(PACKAGE)}:{line} raises {name}"
        for p in library_files()
        for name, line in raised_builtins(p)
        if (str(p.relative_to(PACKAGE)), name) not in ALLOWED
    ]
    assert bad == []


def test_the_check_sees_a_builtin_raise(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("def f(x):\n    if x:\n        raise ValueError('no')\n    raise KeyError\n")
    assert raised_builtins(f) == [("ValueError", 3), ("KeyError", 4)]


def test_io_converts_library_errors_by_name():
    blanket = []
    for p in sorted((PACKAGE / "io").rglob("*.py")):
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.ExceptHandler):
                names = ast.unparse(node.type) if node.type is not None else "(bare)"
                if names in ("Exception", "BaseException", "(bare)"):
                    blanket.append(f"{p.name}:{node.lineno} except {names}")
    assert blanket == []


@pytest.mark.parametrize(
    "layer", ["io", "sim", "perception", "features", "learning", "robot", "online", "eval", "viz"]
)
def test_each_layer_owns_its_errors(layer):
    mod = importlib.import_module(f"interseg_cli.{layer}.errors")
    classes = [c for _, c in inspect.getmembers(mod, inspect.isclass) if c.__module__ == mod.__name__]
    assert classes and all(issubclass(c, InterSegError) for c in classes)
