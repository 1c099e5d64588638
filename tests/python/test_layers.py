"""The layers point one way: every import of agv, edge and arm, read from the source (ast, nothing
is imported), against the one table below of what each part may import. No part imports one
above it, no two parts import each other, and no product module imports the test harness."""

from __future__ import annotations

import ast
import textwrap
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PACKAGES = {"agv": REPO / "python" / "agv", "edge": REPO / "edge", "arm": REPO / "arm"}
EXTENSIONS = frozenset({"agv._core"})  # compiled modules: no source to read

# What each part may import besides itself, bottom up: a part, then the parts it may import.
# A module belongs to the longest part naming it (agv.hardware.sim is a part of its own, the rest
# of agv.hardware another).
LAYER_TABLE = """
    # the C++ core (one extension module), and the arm model over it (through arm.core_binding)
    agv._core
    arm                  agv._core
    # the robot side; agv/__init__.py holds the version only, so loading the core runs no agv code
    agv                  agv._core
    agv.map
    agv.ranges
    agv.vda5050          agv.map
    agv.edge_client
    agv.control          agv._core
    agv.vision           agv._core
    agv.sim              agv.map agv.ranges
    agv.config           agv._core agv.edge_client agv.ranges agv.sim arm
    agv.hardware         arm
    agv.hardware.sim     agv.hardware agv.map agv.sim
    agv.hardware.jetank  agv.hardware agv.config arm
    agv.hardware.check   agv.hardware agv.hardware.jetank agv.config arm
    agv.runtime          agv.hardware
    agv.mission          agv.map agv.config agv.edge_client agv.hardware agv.runtime
                         agv.control agv.vision arm
    agv.camera           agv.sim
    agv.report           agv.map
    agv.dashboard        agv.map agv.config agv.edge_client agv.hardware.sim agv.mission
    agv.wiring           agv._core agv.map agv.edge_client agv.control agv.vision agv.sim
                         agv.config agv.hardware agv.hardware.sim agv.hardware.jetank
                         agv.runtime agv.mission agv.camera agv.report agv.vda5050 arm
    agv.__main__         agv.config agv.dashboard agv.hardware agv.map agv.report agv.wiring
    # the fleet's master control, beside the robot loop
    agv.fleet            agv.map agv.vda5050 agv.edge_client
    agv.fleet.dashboard  agv.fleet agv.map agv.vda5050
    # the fleet in the simulated cell: the robots' missions, the servers, the report
    agv.fleet.cell       agv.fleet agv.map agv.edge_client agv.sim
    agv.fleet.robots     agv.fleet agv.fleet.cell agv.config agv.edge_client agv.hardware
                         agv.hardware.sim agv.mission agv.runtime agv.sim agv.vda5050 agv.wiring
    agv.fleet.session    agv.fleet agv.fleet.cell agv.fleet.robots agv.config agv.edge_client
                         agv.hardware agv.map agv.sim agv.vda5050 agv.wiring
    agv.fleet.report     agv.fleet agv.fleet.session agv.map agv.report
    agv.fleet.__main__   agv.fleet agv.fleet.cell agv.fleet.dashboard agv.fleet.report
                         agv.fleet.session agv.config agv.map agv.sim agv.vda5050 agv.wiring
    # the edge server knows nothing of agv or arm; edge/__init__.py: create_app
    edge.errors
    edge.config
    edge.vision          edge.config edge.errors
    edge.serve           edge.config edge.errors edge.vision
    edge.train           edge.vision
    edge.web             edge.config edge.errors edge.serve edge.vision
    edge                 edge.web
    edge.__main__        edge edge.errors edge.web
"""


def parse_layers(text: str) -> dict[str, set[str]]:
    """The table as {part: parts it may import}; an indented line continues the one above."""
    layers: dict[str, set[str]] = {}
    last = ""
    for line in textwrap.dedent(text).splitlines():
        words = line.split("#", 1)[0].split()
        if not words:
            continue
        if line[0].isspace():
            layers[last] |= set(words)
        else:
            last, *allowed = words
            layers[last] = set(allowed)
    return layers


LAYERS = parse_layers(LAYER_TABLE)
# the test and benchmark machinery, and the scripts beside it: never imported by the product
HARNESS = frozenset(
    {"harness", "tools", "tests"}
    | {p.stem for p in (REPO / "tools").glob("*.py")}
    | {p.stem for p in (REPO / "tests" / "python").glob("*.py")}
)


@dataclass(frozen=True)
class Import:
    """One import statement's target, where it stands."""

    module: str  # the importing module
    target: str  # the imported module (or the package a name is taken from)
    line: int


def module_names(packages: Mapping[str, Path]) -> dict[str, Path]:
    """Every module of the packages by dotted name (a package by its own name)."""
    names = {}
    for package, folder in packages.items():
        for path in sorted(folder.rglob("*.py")):
            parts = [package, *path.relative_to(folder).with_suffix("").parts]
            if parts[-1] == "__init__":
                parts.pop()
            names[".".join(parts)] = path
    return names


def imports_of(module: str, path: Path, known: Iterable[str], is_package: bool) -> Iterable[Import]:
    """The imports in one source file, relative ones resolved, `from a import b` as a.b if b is
    a module."""
    known = set(known)
    here = module.split(".") if is_package else module.split(".")[:-1]
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            yield from (Import(module, alias.name, node.lineno) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                prefix = here[: len(here) - node.level + 1]
                base = ".".join([*prefix, *([base] if base else [])])
            for alias in node.names:
                name = f"{base}.{alias.name}"
                yield Import(module, name if name in known else base, node.lineno)


def all_imports(packages: Mapping[str, Path]) -> list[Import]:
    """Every import of every module of the packages."""
    names = module_names(packages)
    known = set(names) | EXTENSIONS
    found: list[Import] = []
    for module, path in names.items():
        found.extend(imports_of(module, path, known, path.name == "__init__.py"))
    return found


def part_of(module: str, parts: Iterable[str]) -> str | None:
    """The longest part naming the module (None: no part does)."""
    owners = [p for p in parts if module == p or module.startswith(p + ".")]
    return max(owners, key=len, default=None)


def layer_problems(
    packages: Mapping[str, Path], layers: Mapping[str, set[str]], harness: Iterable[str]
) -> list[str]:
    """Each module that no part of the table holds, and each import that crosses the table:
    upward or sideways, or into the harness."""
    harness = set(harness)
    problems = [
        f"{module} is in no part of LAYERS: declare its layer"
        for module in module_names(packages)
        if part_of(module, layers) is None
    ]
    for imp in all_imports(packages):
        top = imp.target.split(".")[0]
        source = part_of(imp.module, layers)
        if source is None:
            continue
        if top in harness:
            problems.append(f"{imp.module}:{imp.line} imports {imp.target} (test machinery)")
        elif top in packages:
            target = part_of(imp.target, layers)
            if target != source and target not in layers[source]:
                allowed = ", ".join(sorted(layers[source])) or "nothing"
                problems.append(
                    f"{imp.module}:{imp.line} imports {imp.target}: {source} may import {allowed}"
                )
    return sorted(set(problems))


def part_graph(found: Iterable[Import], parts: Iterable[str]) -> dict[str, dict[str, Import]]:
    """part -> the parts it imports, each with one import that does it."""
    parts = list(parts)
    graph: dict[str, dict[str, Import]] = {}
    for imp in found:
        source, target = part_of(imp.module, parts), part_of(imp.target, parts)
        if source and target and source != target:
            graph.setdefault(source, {}).setdefault(target, imp)
    return graph


def cycles(graph: Mapping[str, Iterable[str]]) -> list[list[str]]:
    """The strongly connected groups of more than one node (Tarjan's algorithm), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    groups: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        for nxt in graph.get(node, ()):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            group: list[str] = []
            while not group or group[-1] != node:
                group.append(stack.pop())
            if len(group) > 1:
                groups.append(sorted(group))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return sorted(groups)


def cycle_text(group: list[str], graph: Mapping[str, Mapping[str, Import]]) -> str:
    """A cycle with one import of each of its edges."""
    edges = [
        f"{imp.module}:{imp.line} -> {imp.target}"
        for a in group
        for b, imp in graph.get(a, {}).items()
        if b in group
    ]
    return f"{' <-> '.join(group)} ({'; '.join(edges)})"


def test_no_module_imports_above_its_layer_or_the_harness() -> None:
    problems = layer_problems(PACKAGES, LAYERS, HARNESS)
    assert not problems, "\n".join(problems)


def test_no_two_parts_import_each_other() -> None:
    graph = part_graph(all_imports(PACKAGES), LAYERS)
    assert not [cycle_text(g, graph) for g in cycles(graph)]


def test_the_table_itself_points_one_way() -> None:
    assert cycles(LAYERS) == []
    assert all(target in LAYERS for targets in LAYERS.values() for target in targets)


def test_arm_touches_the_core_through_one_module_and_the_core_loads_no_agv_code() -> None:
    found = all_imports(PACKAGES)
    into_agv = {imp.module for imp in found if imp.target.split(".")[0] == "agv"}
    assert {m for m in into_agv if m.startswith("arm")} == {"arm.core_binding"}
    from_agv = {imp.target for imp in found if imp.module == "agv"}
    assert {t for t in from_agv if t.split(".")[0] in PACKAGES} == {"agv._core"}  # stdlib aside


def write(root: Path, files: dict[str, str]) -> Path:
    """A synthetic package tree under root from {relative path: source}."""
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return root


GOOD = {
    "pkg/__init__.py": "",
    "pkg/low/__init__.py": "",
    "pkg/low/a.py": "import json\n",
    "pkg/high/__init__.py": "",
    "pkg/high/b.py": "from ..low import a\nfrom pkg.low.a import json\n",
}
TOY_LAYERS = {"pkg": set(), "pkg.low": set(), "pkg.high": {"pkg.low"}}


def toy_check(tmp_path: Path, extra: dict[str, str]) -> tuple[list[str], list[list[str]]]:
    """The checker on the toy package with extra files: (layer problems, cycles)."""
    packages = {"pkg": write(tmp_path, {**GOOD, **extra}) / "pkg"}
    problems = layer_problems(packages, TOY_LAYERS, {"harness"})
    return problems, cycles(part_graph(all_imports(packages), TOY_LAYERS))


def test_the_checker_passes_a_clean_package(tmp_path: Path) -> None:
    assert toy_check(tmp_path, {}) == ([], [])


def test_the_checker_finds_an_upward_import_and_the_cycle_it_makes(tmp_path: Path) -> None:
    problems, found_cycles = toy_check(tmp_path, {"pkg/low/a.py": "from pkg.high import b\n"})
    assert problems == ["pkg.low.a:1 imports pkg.high.b: pkg.low may import nothing"]
    assert found_cycles == [["pkg.high", "pkg.low"]]


@pytest.mark.parametrize(
    ("source", "problem"),
    [
        ("import harness.fault_matrix\n", "pkg.low.c:1 imports harness.fault_matrix (test"),
        ("def f():\n    from ..high.b import a\n", "pkg.low.c:2 imports pkg.high.b: pkg.low"),
    ],
)
def test_the_checker_finds_the_harness_and_imports_inside_functions(
    tmp_path: Path, source: str, problem: str
) -> None:
    problems, _ = toy_check(tmp_path, {"pkg/low/c.py": source})
    assert len(problems) == 1 and problems[0].startswith(problem)


def test_the_checker_wants_every_module_in_a_layer(tmp_path: Path) -> None:
    packages = {"pkg": write(tmp_path, {**GOOD, "pkg/new/m.py": ""}) / "pkg"}
    layers = {"pkg.low": set(), "pkg.high": {"pkg.low"}}
    assert layer_problems(packages, layers, set()) == [
        "pkg is in no part of LAYERS: declare its layer",
        "pkg.new.m is in no part of LAYERS: declare its layer",
    ]
