"""The packages import only in the directions of docs/architecture.md §2.

Read from the source (every `import`, at the top or inside a function), so a new edge
fails here before it tangles the layers; and the pure `field_sim` modules the brain and
the referee may use are checked to pull in neither pymunk nor Zenoh when imported.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path
from typing import Final

import pytest

REPO: Final = Path(__file__).resolve().parent.parent
PACKAGES: Final = ("cbr", "field_sim", "agents", "referee", "chaos", "bus", "launcher")
# The pure modules of field_sim: no pymunk, no Zenoh (geometry imports nothing of the project).
PURE_FIELD_SIM: Final = (
    "field_sim.geometry",
    "field_sim.errors",
    "field_sim.profile",
    "field_sim.scenarios",
)
# docs/architecture.md §2, "may import": the project's packages (and of field_sim, which
# modules) and the third-party libraries a package may use beyond the standard library.
MAY_IMPORT: Final[dict[str, frozenset[str]]] = {
    "cbr": frozenset({"numpy", "field_sim.geometry"}),
    "field_sim": frozenset({"bus", "numpy", "pymunk"}),
    "agents": frozenset(
        {"cbr", "bus", "field_sim.geometry", "field_sim.errors", "field_sim.profile"}
    ),
    "referee": frozenset(
        {"bus", "numpy", "msgpack", "field_sim.geometry", "field_sim.errors"}
        | {"field_sim.profile", "field_sim.scenarios"}
    ),
    "chaos": frozenset({"bus", "numpy"}),
    "bus": frozenset({"zenoh", "msgpack"}),
}
# Third-party libraries the table names (anything else a package imports beyond the
# standard library and its own modules is an edge too).
THIRD_PARTY: Final = frozenset({"numpy", "pymunk", "zenoh", "msgpack", "matplotlib"})


def _imports(package: str) -> dict[str, set[str]]:
    """Each imported project module or named library, with the files importing it."""
    found: dict[str, set[str]] = {}
    for path in sorted((REPO / package).rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
                if node.module in PACKAGES:  # `from field_sim import geometry`
                    names = [f"{node.module}.{alias.name}" for alias in node.names]
            else:
                continue
            for name in names:
                edge = _edge(package, name)
                if edge is not None:
                    found.setdefault(edge, set()).add(str(path.relative_to(REPO)))
    return found


def _edge(package: str, module: str) -> str | None:
    top = module.split(".")[0]
    if top == package or (top not in PACKAGES and top not in THIRD_PARTY):
        return None
    if top == "field_sim":
        return ".".join(module.split(".")[:2])
    return top


@pytest.mark.parametrize("package", sorted(MAY_IMPORT), ids=sorted(MAY_IMPORT))
def test_a_package_imports_only_what_the_architecture_allows(package: str) -> None:
    wrong = {
        edge: sorted(files)
        for edge, files in _imports(package).items()
        if edge not in MAY_IMPORT[package]
    }
    assert wrong == {}


def test_the_pure_field_sim_modules_pull_in_no_pymunk_and_no_zenoh() -> None:
    script = (
        "import sys\n"
        f"import {', '.join(PURE_FIELD_SIM)}\n"
        "print(sorted(m for m in ('pymunk', 'zenoh') if m in sys.modules))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    assert done.stdout.strip() == "[]"
