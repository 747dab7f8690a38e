"""Which package modules a workflow script runs: its ``ergorl`` imports, followed transitively.

The workflow lists these files as each rule's inputs (relative paths), so editing a module
reruns exactly the rules whose scripts import it, directly or through other modules, and a
moved checkout or a fresh clone sees the same inputs. Imports inside functions count too
(a lazy import is still code the rule runs). Standard library only: the Snakefile imports
this at parse time.
"""

from __future__ import annotations

import ast
from functools import cache
from pathlib import Path

PACKAGE = "ergorl"


def module_file(module: str, src_root: Path) -> Path | None:
    """``ergorl.sim.executor`` -> ``src_root/ergorl/sim/executor.py`` (or the package's
    ``__init__.py``); ``None`` when no such module exists."""
    base = src_root.joinpath(*module.split("."))
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def _module_name(path: Path, src_root: Path) -> str:
    parts = path.relative_to(src_root).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imported(tree: ast.AST, module: str, is_package: bool, src_root: Path) -> set[str]:
    """Fully qualified ``ergorl`` modules that ``tree`` imports (``from m import name``
    counts ``m.name`` when that is a module, else ``m``)."""
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolve against this module's package
                package = module.split(".") if is_package else module.split(".")[:-1]
                anchor = package[: len(package) - (node.level - 1)]
                base = ".".join(anchor + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            found.add(base)
            for alias in node.names:
                if module_file(f"{base}.{alias.name}", src_root) is not None:
                    found.add(f"{base}.{alias.name}")
    return {name for name in found if name == PACKAGE or name.startswith(PACKAGE + ".")}


def _with_parents(module: str) -> list[str]:
    parts = module.split(".")
    return [".".join(parts[: i + 1]) for i in range(len(parts))]


@cache
def _direct(path: Path, src_root: Path) -> frozenset[Path]:
    tree = ast.parse(path.read_text(), filename=str(path))
    inside = src_root in path.parents
    module = _module_name(path, src_root) if inside else "__main__"
    files = set()
    for name in _imported(tree, module, path.name == "__init__.py", src_root):
        for parent in _with_parents(name):  # importing a.b.c runs a/__init__ and a/b/__init__ too
            file = module_file(parent, src_root)
            if file is not None:
                files.add(file)
    return frozenset(files)


def package_dependencies(script: str | Path, src_root: str | Path) -> list[Path]:
    """Every ``ergorl`` source file ``script`` runs, transitively, sorted.

    ``src_root`` is the folder that holds the ``ergorl`` package (``src/`` of the checkout).
    """
    src_root = Path(src_root).resolve()
    seen: set[Path] = set()
    todo = list(_direct(Path(script).resolve(), src_root))
    while todo:
        path = todo.pop()
        if path not in seen:
            seen.add(path)
            todo.extend(_direct(path, src_root) - seen)
    return sorted(seen)
