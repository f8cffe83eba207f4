"""Imports flow one way (DESIGN §1): no module imports a layer above its own, and no
modules of one layer import each other in a circle.

Every import counts: top-level or inside a function, absolute or relative, and any string
literal naming a module of the package (``import_module("pe_mujoco.algos")``, lazy
``"module:attribute"`` tables, entry points), so a circle hidden behind a module loaded by
string is still a circle.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "pe_mujoco"

# layers:start (DESIGN §1, lowest first; modules of one layer may import each other)
LAYERS: list[tuple[str, ...]] = [
    ("config", "files", "validate", "jit_cache", "assets"),
    ("grid", "forces", "observe", "sensing"),
    ("physics",),
    ("envs",),
    ("policies",),
    ("evaluation",),
    ("algos",),
    # A trained actor as a graph for a robot reads runs as ``algos`` loads them.
    ("video", "replay", "export"),
    # A study is reported, and a sweep is restored from a report's data: one layer.
    ("study", "report"),
    # ``pe-mujoco bench`` is a command, its benchmarks commands of their own.
    ("commands", "bench"),
]
# The order as DESIGN §1 states it.
DESIGN_ORDER = [("config",), ("grid", "forces", "observe", "sensing"), ("physics",), ("envs",),
                ("policies",), ("evaluation",), ("algos",), ("video", "replay", "export"),
                ("study", "report"),
                ("commands", "bench")]
# layers:end
# The package root is a facade of lazy names over every layer.
FACADE = "pe_mujoco"
MODULE_STRING = re.compile(r"^pe_mujoco(\.[A-Za-z_]\w*)+(:[A-Za-z_]\w*)?$")


def layer_of(module: str) -> int:
    parts = module.split(".")
    assert parts[0] == "pe_mujoco", module
    if len(parts) == 1:
        return len(LAYERS)
    for rank, names in enumerate(LAYERS):
        if parts[1] in names:
            return rank
    raise AssertionError(f"pe_mujoco.{parts[1]} is in no layer of DESIGN §1; add it to LAYERS")


def module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imported_modules(source: str, name: str, is_package: bool) -> list[tuple[int, str]]:
    """``(line, absolute module)`` of every import and module-naming string of module
    ``name`` whose text is ``source``."""
    package = name if is_package else name.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if node.module is None:  # ``from . import x``: x may be a submodule
                found += [(node.lineno, f"{target}.{a.name}") for a in node.names]
            else:
                found.append((node.lineno, target))
        elif (isinstance(node, ast.Constant) and isinstance(node.value, str)
              and MODULE_STRING.match(node.value)):
            found.append((node.lineno, node.value.partition(":")[0]))
    return [(line, m) for line, m in found if m == "pe_mujoco" or m.startswith("pe_mujoco.")]


def upward_imports(source: str, name: str, is_package: bool = False) -> list[str]:
    if name == FACADE:
        return []
    own = layer_of(name)
    return [f"{name}:{line} imports {target} (layer {layer_of(target)} > {own})"
            for line, target in imported_modules(source, name, is_package)
            if layer_of(target) > own]


SOURCES = sorted(PACKAGE.rglob("*.py"))


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(PACKAGE.parent)))
def test_no_module_imports_a_higher_layer(path):
    assert upward_imports(path.read_text(), module_name(path), path.name == "__init__.py") == []


def test_every_kind_of_import_is_seen():
    """The checker itself: an upward import hidden in a function, a relative import and an
    ``import_module`` string are all reported; same-layer and downward ones are not."""
    source = ("import importlib\n"
              "from ..config import Scenario\n"
              "from .base import Policy\n"
              "def f():\n"
              "    from ..algos import trainer\n"
              "    importlib.import_module('pe_mujoco.algos.runs')\n"
              "from .. import evaluation\n")
    found = upward_imports(source, "pe_mujoco.policies.probe")
    assert len(found) == 3, found
    for target in ("pe_mujoco.algos", "pe_mujoco.algos.runs", "pe_mujoco.evaluation"):
        assert any(f" imports {target} (" in f for f in found), (target, found)


def import_graph(sources: dict[str, tuple[str, bool]]) -> dict[str, set[str]]:
    """Module -> the modules of the package it imports, for ``{module: (source,
    is_package)}``. A name that is no module (``from . import attribute``) counts as its
    module; the facade is left out, as it imports every layer lazily by design."""
    graph: dict[str, set[str]] = {}
    for name, (source, is_package) in sources.items():
        if name == FACADE:
            continue
        targets = set()
        for _, target in imported_modules(source, name, is_package):
            while target not in sources and "." in target:
                target = target.rpartition(".")[0]
            if target not in (name, FACADE):
                targets.add(target)
        graph[name] = targets
    return graph


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The import circles of ``graph``: its strongly connected parts of two or more modules
    (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for target in sorted(graph.get(node, ())):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            part = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                part.append(member)
                if member == node:
                    break
            if len(part) > 1:
                found.append(sorted(part))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def test_no_import_circle():
    sources = {module_name(p): (p.read_text(), p.name == "__init__.py") for p in SOURCES}
    assert circles(import_graph(sources)) == []


def test_circles_are_seen():
    """The checker itself: a circle of two modules of one folder, and one closed through a
    module loaded by string (a lazy table naming ``module:attribute``), are both reported; an
    import of a lower module alone is not."""
    sources = {
        "pe_mujoco.envs": ("", True),
        "pe_mujoco.envs.front": ("from .physics_probe import World\n", False),
        "pe_mujoco.envs.physics_probe": ("def f():\n    from .front import Task\n", False),
        "pe_mujoco.envs.lower": ("from .. import config\n", False),
        "pe_mujoco.config": ("", False),
        "pe_mujoco.experiments.probe_table": (
            "import importlib\n"
            "TABLE = {'env': 'pe_mujoco.experiments.probe_job:run'}\n", False),
        "pe_mujoco.experiments.probe_job": (
            "from .probe_table import goal\nfrom ..envs import lower\n", False),
    }
    found = circles(import_graph(sources))
    assert found == [["pe_mujoco.envs.front", "pe_mujoco.envs.physics_probe"],
                     ["pe_mujoco.experiments.probe_job", "pe_mujoco.experiments.probe_table"]
                     ], found
    del sources["pe_mujoco.experiments.probe_table"]
    sources["pe_mujoco.envs.front"] = ("from . import lower\n", False)
    assert circles(import_graph(sources)) == []


def test_design_document_states_the_same_order():
    design = (PACKAGE.parent / "docs" / "DESIGN.md").read_text()
    order = " → ".join(", ".join(names) for names in DESIGN_ORDER)
    assert order in design
