"""Lazy submodules for the package and its layers (PEP 562).

`binscal --help` and the log reader need no JAX, whose import is a large part of a command's
start-up, so no package `__init__` imports its modules eagerly: `attach` gives a package a
module-level `__getattr__` that imports a submodule on first access (`binscal_jax.nav.sins`
works after `import binscal_jax`), in the manner of scientific-python's `lazy_loader`.
"""

import importlib


def attach(package: str, submodules, names=None):
    """`(__getattr__, __dir__, __all__)` for `package`: its `submodules` load on first
    access, and each of `names` (a mapping name -> submodule) is that submodule's attribute.
    """
    submodules = tuple(submodules)
    names = dict(names or {})

    def __getattr__(name):
        if name in submodules:
            return importlib.import_module(f"{package}.{name}")
        if name in names:
            return getattr(importlib.import_module(f"{package}.{names[name]}"), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__():
        return sorted({*submodules, *names})

    return __getattr__, __dir__, [*submodules, *names]
