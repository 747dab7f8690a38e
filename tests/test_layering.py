"""The package mirrors the workflow's DAG: a module imports only its own or earlier layers."""

from __future__ import annotations

import ast
from pathlib import Path

from test_workflow import REPO

PACKAGE = REPO / "src" / "ergorl"
# Earlier layers first. Top-level modules (errors, rates, jobs, ...) are the base; the embedded
# stand-in writes through the data stage's format writers, so it comes after data and body;
# evaluation plays the trained policies; report draws every stage's files; `ergorl correct` runs the whole
# pipeline on a user's recording; the CLI sits on top of everything.
LAYERS = ["<base>", "smpl", "data", "body", "embedded", "sim", "risk", "static_optimisation", "prior", "rl", "evaluation", "report", "correct", "cli"]


def layer_of(module: str) -> str:
    parts = module.split(".")
    if len(parts) < 2:
        return "<base>"
    name = parts[1]
    return name if name in LAYERS else "<base>"


def imports(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names if alias.name.startswith("ergorl")}
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("ergorl") and not node.level:
            found.add(node.module)
    return found


def test_no_import_goes_to_a_later_stage():
    backwards = []
    for path in sorted(PACKAGE.rglob("*.py")):
        module = "ergorl." + ".".join(path.relative_to(PACKAGE).with_suffix("").parts)
        source = layer_of(module)
        for target in imports(path):
            if LAYERS.index(layer_of(target)) > LAYERS.index(source):
                backwards.append(f"{module} ({source}) imports {target} ({layer_of(target)})")
    assert not backwards, "\n".join(backwards)


def test_every_subpackage_has_a_layer():
    subpackages = {p.name for p in PACKAGE.iterdir() if p.is_dir() and (p / "__init__.py").is_file()}
    assert subpackages <= set(LAYERS), subpackages - set(LAYERS)
