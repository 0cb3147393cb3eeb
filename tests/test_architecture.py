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


# a named tuple's own methods: public API despite the underscore
_NAMEDTUPLE = {"_replace", "_asdict", "_fields", "_field_defaults", "_make"}


def _private(n: str) -> bool:
    return n.startswith("_") and not n.startswith("__") and n not in _NAMEDTUPLE


def _private_uses(path, parts):
    """Private names of another package module used here: `from mod import _x`; `mod._x`
    or `mod.obj._x` on a name an import binds (`from binscal_jax.nav import sins`,
    `import binscal_jax.nav.sins as sins`, `import binscal_jax as bj` then
    `bj.nav.sins._x`); and `getattr(mod, "_x")`."""
    tree = ast.parse(path.read_text(), str(path))
    here = ".".join(parts)
    name = path.relative_to(PACKAGE.parent)
    bound = set()  # local names an import binds
    out = []
    for mod, names, line in _imported(path, parts):
        dotted = ".".join(mod)
        for n in names:
            if _private(n) and dotted != here:
                out.append(f"{name}:{line}: from {dotted} import {n}")
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            bound.update(a.asname or a.name for a in node.names)
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "binscal_jax":
                    bound.add(a.asname or "binscal_jax")

    def base(node):  # the name a chain a.b.c starts from, and the chain as written
        chain = []
        while isinstance(node, ast.Attribute):
            chain.insert(0, node.attr)
            node = node.value
        return (node.id, ".".join([node.id, *chain])) if isinstance(node, ast.Name) else (None, "")

    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and _private(node.attr):
            root, chain = base(node.value)
            if root in bound:
                out.append(f"{name}:{node.lineno}: {chain}.{node.attr}")
        elif (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name)
            and node.func.id == "getattr"
            and len(node.args) >= 2
            and isinstance(node.args[1], ast.Constant)
            and isinstance(node.args[1].value, str)
            and _private(node.args[1].value)
        ):
            root, chain = base(node.args[0])
            if root in bound:
                out.append(f"{name}:{node.lineno}: getattr({chain}, {node.args[1].value!r})")
    return out


# Benchmarks that measure an internal against what replaced it, and so name it: the
# hand-written Levenberg-Marquardt swapped for optimistix's solvers (bench_traditional).
# Nothing else.
BENCHMARK_EXCEPTIONS = {
    ("benchmarks/bench_traditional.py", "tr._levenberg_marquardt"),
    ("benchmarks/bench_traditional.py", "tr._jacobian"),
    ("benchmarks/bench_traditional.py", "tr._corrected_outputs"),
}


def _scripts(folder: str, pattern: str):
    return [
        u for p in sorted((PACKAGE.parent / folder).glob(pattern)) for u in _private_uses(p, [])
    ]


@pytest.mark.parametrize("where", ["package", "notebooks", "benchmarks"])
def test_no_private_name_crosses_a_module_boundary(where):
    if where == "package":
        found = [u for path, parts in _modules() for u in _private_uses(path, parts)]
    elif where == "notebooks":
        found = _scripts("notebooks", "[0-9]*.py")
    else:
        found = [u for u in _scripts("benchmarks", "*.py")
                 if (u.split(":")[0], u.split(": ", 1)[1]) not in BENCHMARK_EXCEPTIONS]  # fmt: skip
    assert found == []


def test_the_private_name_check_catches_each_form(tmp_path, monkeypatch):
    # the check itself can fail: every way of reaching another module's `_x` is reported,
    # a module's own private names and a named tuple's methods are not
    fake = tmp_path / "binscal_jax"
    (fake / "nav").mkdir(parents=True)
    (fake / "nav" / "a.py").write_text("_x = 1\n_y = _x\n")
    (fake / "nav" / "b.py").write_text(
        "import binscal_jax as bj\n"
        "import binscal_jax.nav.a as a2\n"
        "from . import a\n"
        "from .a import _x\n"
        "a._x\n"
        "bj.nav.a._x\n"
        "a2._y\n"
        "getattr(a, '_x')\n"
        "a.T._replace\n"
        "_own = 2\n"
        "_own\n"
    )
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE", fake)
    found = [u for path, parts in _modules() for u in _private_uses(path, parts)]
    assert found == [
        "binscal_jax/nav/b.py:4: from nav.a import _x",
        "binscal_jax/nav/b.py:5: a._x",
        "binscal_jax/nav/b.py:6: bj.nav.a._x",
        "binscal_jax/nav/b.py:7: a2._y",
        "binscal_jax/nav/b.py:8: getattr(a, '_x')",
    ]
