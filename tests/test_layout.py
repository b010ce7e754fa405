"""The package layout holds: no import circle in src/, layers that import one way.

Every import statement counts — at module level, inside functions and under
``if TYPE_CHECKING:`` — because each one is a dependency a reader has to follow.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import networkx as nx
import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGES = ("htnexec", "depal")
ROBOTICS = ("pybullet", "pybullet_utils", "pinocchio", "ompl")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {
        _module_name(path): path
        for package in PACKAGES
        for path in sorted((SRC / package).rglob("*.py"))
    }


def _imports(name: str, path: Path, known: set[str]) -> list[tuple[str, int]]:
    """(imported name, line) for every import statement; ours resolved to a module."""
    is_package = path.name == "__init__.py"
    package = name if is_package else name.rpartition(".")[0]
    out: list[tuple[str, int]] = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            out += [(alias.name, node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join([*base, *([node.module] if node.module else [])])
            else:
                target = node.module or ""
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                out.append((sub if sub in known else target, node.lineno))
    return out


def _graph() -> nx.DiGraph:
    modules = _modules()
    known = set(modules)
    g = nx.DiGraph()
    g.add_nodes_from(known)
    for name, path in modules.items():
        for target, line in _imports(name, path, known):
            if target in known and target != name:
                g.add_edge(name, target, line=line)
    return g


def _external(prefix: str) -> dict[str, set[str]]:
    """Top-level packages each of our modules under ``prefix`` imports."""
    modules = _modules()
    out: dict[str, set[str]] = {}
    for name, path in modules.items():
        if name == prefix or name.startswith(prefix + "."):
            out[name] = {t.split(".")[0] for t, _ in _imports(name, path, set(modules))}
    return out


def test_there_is_no_import_circle_in_src() -> None:
    g = _graph()
    cycles = sorted(sorted(c) for c in nx.simple_cycles(g))
    described = []
    for cycle in cycles[:5]:
        ring = nx.find_cycle(g.subgraph(cycle))
        described.append(" -> ".join(f"{a} (line {g.edges[a, b]['line']})" for a, b in ring)
                         + f" -> {ring[0][0]}")
    assert not cycles, "import circles:\n" + "\n".join(described)


def test_htnexec_imports_nothing_of_depal_or_robotics() -> None:
    bad = {m: sorted(pkgs & {"depal", *ROBOTICS}) for m, pkgs in _external("htnexec").items()}
    assert {m: p for m, p in bad.items() if p} == {}


def test_the_selection_imports_no_simulator_and_no_other_part() -> None:
    g = _graph()
    for module in [m for m in g if m.startswith("depal.selection")]:
        outside = [t for t in g.successors(module)
                   if not t.startswith("depal.selection") and t != "depal.errors"]
        assert outside == [], f"{module} imports {outside}"
    robotics = {m: pkgs & set(ROBOTICS) for m, pkgs in _external("depal.selection").items()}
    assert {m: p for m, p in robotics.items() if p} == {}


CELL_LAYERS = [
    ["frames", "box_fit", "timing", "bullet_client", "sleeping"],
    ["tilted"],
    ["layout", "knowledge"],
    ["kinematics", "placement", "compute"],
    ["scene"],
    ["planning"],
    ["world", "motion", "escape", "trajectories"],
    ["grasps", "suction", "camera"],
    ["label_reading", "height_field"],
    ["perception", "placing", "carrying"],
    ["robot"],
]


def test_the_cell_layers_import_one_way() -> None:
    g = _graph()
    level = {f"depal.cell.{m}": k for k, layer in enumerate(CELL_LAYERS) for m in layer}
    assert set(level) == {m for m in g if m.startswith("depal.cell.")}, "a cell module is unlayered"
    for module, k in level.items():
        for target in g.successors(module):
            if target in level:
                assert level[target] < k, (
                    f"{module} (layer {k}) imports {target} (layer {level[target]})")
            else:
                assert target.startswith(("depal.selection", "depal.errors")), (
                    f"{module} imports {target}: the cell sits on the selection only")


def test_the_command_line_is_imported_by_nothing_but_its_entry_points() -> None:
    g = _graph()
    for module in g:
        if module.startswith("depal.cli"):
            importers = {m for m in g.predecessors(module) if not m.startswith("depal.cli")}
            assert importers <= {"depal.__main__"}, f"{module} is imported by {importers}"
    assert not any(t.startswith("depal") for t in g.successors("htnexec.cli"))


LONG_BUT_ONE_CONCEPT = {
    "htnexec.parser": "the LALR driver, its error table and the semantic checks of one parse",
    "htnexec.executive": "one class: the tick (evaluate, dispatch, resources, pre-empt, retry)",
    "htnexec.view": "one class: the live widget; what it reads and draws is in its neighbours",
    "depal.cell.robot": "one class: the arm's skills, generators sharing one motion state "
                        "(what a safe stop brakes along); timing and planning live elsewhere",
}


def test_no_module_is_much_over_600_lines_unless_it_is_one_concept() -> None:
    long = {name: n for name, path in _modules().items()
            if (n := len(path.read_text(encoding="utf-8").splitlines())) > 650}
    assert set(long) <= set(LONG_BUT_ONE_CONCEPT), f"modules over 650 lines: {long}"


@pytest.mark.parametrize("package", ["depal", "depal.selection", "depal.cell", "depal.logistics",
                                     "depal.site", "depal.site.link", "depal.site.reporting",
                                     "depal.experiments"])
def test_importing_a_part_loads_no_simulator(package: str) -> None:
    code = (f"import sys, {package}\n"
            f"print(','.join(m for m in {ROBOTICS!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_the_names_users_import_from_depal_resolve() -> None:
    import depal

    for name in depal.__all__:
        assert getattr(depal, name) is not None, name
    from depal import Box, Pallet, select

    assert select(Pallet(boxes=[Box(id="b1", size=(0.3, 0.3, 0.3), center=(1.2, 0.0, 0.15))]),
                  w=0.0).selected == "b1"
