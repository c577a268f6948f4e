"""Public names imported on first use (PEP 562), for the package ``__init__``s: ``import spinup_mc``
costs JAX's import and no more, and each command pays only for the modules its stages use.
Imports nothing of the package (it sits in the lowest layer)."""

import importlib


def lazy_names(namespace: dict, modules: dict[str, tuple[str, ...]]):
    """``(__getattr__, __dir__)`` for the package whose globals are ``namespace``. ``modules`` maps a
    relative module to the names it defines; a module listed under its own name (``".analysis":
    ("analysis",)``) is itself the attribute."""
    package = namespace["__name__"]
    where = {name: module for module, names in modules.items() for name in names}

    def __getattr__(name):
        if name not in where:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        module = importlib.import_module(where[name], package)
        value = module if where[name].rsplit(".", 1)[-1] == name else getattr(module, name)
        namespace[name] = value  # later look-ups skip this function
        return value

    def __dir__():
        return sorted(set(namespace) | set(namespace["__all__"]))

    return __getattr__, __dir__
