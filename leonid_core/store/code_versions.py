"""Stage code versions: a hash of the source of the leonid_core modules a stage runs.

A stage names its entry modules; :func:`code_version` hashes their source and the source of
every ``leonid_core`` module they import, transitively (:func:`leonid_core_closure`), so a
change of the numerics invalidates exactly the stages it affects.
"""

from __future__ import annotations

import ast
import hashlib
import importlib
import importlib.util
import inspect

__all__ = ["code_version", "leonid_core_closure"]


def code_version(*modules: str) -> str:
    """Short hash of the source of the named modules and of the leonid_core modules they
    import, transitively (the stage's code version)."""
    h = hashlib.sha256()
    for name in leonid_core_closure(modules):
        h.update(name.encode())
        h.update(inspect.getsource(importlib.import_module(name)).encode())
    return h.hexdigest()[:12]


def leonid_core_closure(modules) -> list[str]:
    """The named modules plus every ``leonid_core`` module they import (directly or not), sorted."""
    seen: set[str] = set()
    todo = list(modules)
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        tree = ast.parse(inspect.getsource(importlib.import_module(name)))
        package = name.rpartition(".")[0]
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):  # from .x import y / from leonid_core import x
                base = importlib.util.resolve_name("." * node.level + (node.module or ""), package)
                targets = [base] + [f"{base}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                continue
            for target in targets:
                if target.startswith("leonid_core.") and _is_module(target):
                    todo.append(target)
    return sorted(seen)


def _is_module(name: str) -> bool:
    try:
        return importlib.util.find_spec(name) is not None
    except (ModuleNotFoundError, ValueError):  # a name imported from a module, not a module
        return False
