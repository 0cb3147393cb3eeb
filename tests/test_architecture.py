"""The package's layers, checked on its source: imports flow one way, downwards, and no
private name crosses a module boundary (what another module needs has a public name)."""

import ast
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "binscal_jax"

# Lowest first. A module may import its own layer and the layers below it, never above.
# model, sim and noise share a rank: each builds on nav only.
LAYERS = {
    "errors": 0, "units": 0, "_types": 0, "lazy": 0, "jsonfile": 0,
    "nav": 1,
    "model": 2, "sim": 2, "noise": 2,
    "calib": 3,
    "tuning": 4,
    "io": 5,
    "plots": 6,
    "cli": 7,
}  # fmt: skip
SAME_RANK_OK = {"model", "sim", "noise"}  # must not import one another either


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        yield path, parts


def _layer(parts):
    return parts[0] if parts else None  # None: the package's own __init__


def _imported(path, parts):
    """(dotted module under binscal_jax, names, lineno) for every import of the package."""
    tree = ast.parse(path.read_text(), str(path))
    pkg = parts if path.name == "__init__.py" else parts[:-1]
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg[: len(pkg) - (node.level - 1)]
                mod = base + (node.module.split(".") if node.module else [])
            elif node.module and node.module.split(".")[0] == "binscal_jax":
                mod = node.module.split(".")[1:]
            else:
                continue
            yield mod, [a.name for a in node.names], node.lineno
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "binscal_jax":
                    yield a.name.split(".")[1:], [], node.lineno


def _violations():
    out = []
    for path, parts in _modules():
        here = _layer(parts)
        if here is None:
            continue
        for mod, names, line in _imported(path, parts):
            targets = [mod + [n] for n in names] if mod == [] else [mod]
            for t in targets:
                there = t[0] if t else None
                if there is None or there == here or there not in LAYERS:
                    continue
                up = LAYERS[there] > LAYERS[here]
                side = LAYERS[there] == LAYERS[here] and here in SAME_RANK_OK
                if up or side:
                    out.append(f"{path.relative_to(PACKAGE)}:{line}: {here} imports {there}")
    return out


def test_no_layer_imports_a_layer_above_it():
    assert _violations() == []


def test_the_layer_check_catches_an_upward_import(tmp_path, monkeypatch):
    # the check itself can fail: a nav module importing calib is reported
    fake = tmp_path / "binscal_jax"
    (fake / "nav").mkdir(parents=True)
    (fake / "nav" / "x.py").write_text("from ..calib import calibrate\n")
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE", fake)
    assert _violations() == ["nav/x.py:1: nav imports calib"]


def _private_uses(path, parts):
    """Private names of another package module used here: `mod._x` on a module imported
    from the package, or `from mod import _x`."""
    tree = ast.parse(path.read_text(), str(path))
    here = ".".join(parts)
    name = path.relative_to(PACKAGE.parent)
    modules = {}  # local name -> dotted module of the package
    out = []
    for mod, names, line in _imported(path, parts):
        dotted = ".".join(mod)
        for n in names:
            if n.startswith("_") and not n.startswith("__") and dotted != here:
                out.append(f"{name}:{line}: from {dotted} import {n}")
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            for a in node.names:
                modules[a.asname or a.name] = a.name
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Attribute)
            and isinstance(node.value, ast.Name)
            and node.value.id in modules
            and node.attr.startswith("_")
            and not node.attr.startswith("__")
        ):
            out.append(f"{name}:{node.lineno}: {node.value.id}.{node.attr}")
    return out


@pytest.mark.parametrize("where", ["package", "notebooks"])
def test_no_private_name_crosses_a_module_boundary(where):
    if where == "package":
        found = [u for path, parts in _modules() for u in _private_uses(path, parts)]
    else:
        root = PACKAGE.parent / "notebooks"
        found = [u for p in sorted(root.glob("[0-9]*.py")) for u in _private_uses(p, [])]
    assert found == []
