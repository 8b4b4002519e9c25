"""The layer rules of ``socialnav_lib`` (docs/architecture.md), from one table: every module is
parsed with :mod:`ast` (imports inside functions included) and may import only modules of its
own layer and of the layers below it; a stage module imports no other stage module. The rule
function is also run on constructed import tables, to show that it fails on a planted upward
import."""

from __future__ import annotations

import ast
import re
from collections.abc import Mapping
from pathlib import Path

import socialnav_lib

PACKAGE = Path(socialnav_lib.__file__).parent
NAME = "socialnav_lib"

LAYERS = {
    "__init__": 0,
    "core": 0,
    "world": 1,
    "demos": 2,
    "real_world": 3,
    "methods": 4,
    "experiments": 5,
    "figures": 6,
    "stages": 7,
    "report": 8,
    "pipeline": 9,
    "notebook_runner": 9,
    "notebook": 9,
    "score_clips": 9,
}
"""The rank of each layer, low to high, by the name below ``socialnav_lib`` (a subpackage, or a
top-level module of the entry layer). A module may import modules of its own rank and of lower
ones only. ``__init__`` is the package itself: Python runs it before any of its modules, so it
imports none of them (checked below), and any module may read its ``__version__``."""


def module_name(path: Path) -> str:
    """The dotted name of the module at ``path`` under :data:`PACKAGE` (a package's
    ``__init__.py`` is the package)."""
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported(code: str, module: str, is_package: bool, known: set[str]) -> set[str]:
    """Every module of ``known`` that the source ``code`` of ``module`` imports, lazy imports
    inside functions included, relative imports made absolute; ``from X import name`` imports
    ``X.name`` when that is a module of ``known``, else ``X``."""
    package = module.split(".") if is_package else module.split(".")[:-1]
    out = set()
    for node in ast.walk(ast.parse(code, module)):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package[: len(package) - node.level + 1] + [base] * bool(base))
            names = (f"{base}.{a.name}" for a in node.names)
            out |= {name if name in known else base for name in names}
    return {m for m in out if m == NAME or m.startswith(NAME + ".")}


def import_table() -> dict[str, set[str]]:
    """``{module: the socialnav_lib modules it imports}`` for every module of the package."""
    paths = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}
    known = set(paths)
    return {m: imported(p.read_text(), m, p.name == "__init__.py", known) for m, p in paths.items()}


def layer(module: str) -> str:
    """The layer of ``module``: the name below ``socialnav_lib`` (``__init__`` for the package
    itself)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def violations(table: Mapping[str, set[str]], layers: Mapping[str, int] = LAYERS) -> list[str]:
    """Every breach of the layer rules in the import table ``table`` (``{module: imported
    modules}``), as ``"module imports target (reason)"``, sorted: a module or target of no layer
    of ``layers``, an import of a higher layer, a stage module importing another."""
    out = []
    for module, targets in table.items():
        if layer(module) not in layers:
            out.append(f"{module} is in no layer (add its layer to LAYERS)")
            continue
        for target in targets:
            mine, theirs = layer(module), layer(target)
            if theirs not in layers:
                out.append(f"{module} imports {target} (in no layer)")
            elif layers[theirs] > layers[mine]:
                out.append(f"{module} imports {target} ({theirs} is above {mine})")
            elif (
                mine == theirs == "stages"
                and module.count(".") == target.count(".") == 2
                and module != target
            ):
                out.append(f"{module} imports {target} (a stage imports another stage)")
    return sorted(out)


def test_every_module_imports_only_its_own_layer_and_those_below():
    table = import_table()
    assert {"socialnav_lib.stages.scenarios", "socialnav_lib.world.sim.simulator"} <= set(table)
    assert not table[NAME], f"the package's __init__ imports {table[NAME]}"
    bad = violations(table)
    assert not bad, "layer rules broken:\n" + "\n".join(bad)


def test_the_rule_fails_on_a_planted_upward_import_and_another_stage():
    assert violations({"socialnav_lib.world.metrics": {"socialnav_lib.methods.cnmp.model"}}) == [
        "socialnav_lib.world.metrics imports socialnav_lib.methods.cnmp.model "
        "(methods is above world)"
    ]
    table = {
        "socialnav_lib.stages.real_world": {
            "socialnav_lib.stages",  # the stage registry: allowed
            "socialnav_lib.stages.real_world",
            "socialnav_lib.stages.scenarios",
            "socialnav_lib.figures.plots",
        },
        "socialnav_lib.demos.dataset": {"socialnav_lib.core.stats", "socialnav_lib.world"},
        "socialnav_lib.demos.graphs": {"socialnav_lib.methods.gfae.model"},
        "socialnav_lib.pipeline": {"socialnav_lib.report.build", "socialnav_lib"},
        "socialnav_lib.utils": set(),
    }
    assert violations(table) == [
        "socialnav_lib.demos.graphs imports socialnav_lib.methods.gfae.model "
        "(methods is above demos)",
        "socialnav_lib.stages.real_world imports socialnav_lib.stages.scenarios "
        "(a stage imports another stage)",
        "socialnav_lib.utils is in no layer (add its layer to LAYERS)",
    ]


def test_the_import_parser_sees_every_spelling():
    code = (
        "import socialnav_lib.world.metrics\nfrom . import cnmp\nfrom .table import METHODS\n"
        "from socialnav_lib.core import stats, seeding as s\nimport numpy\n"
        "def f():\n    from ..stages.scenarios import run\n    from socialnav_lib import report\n"
    )
    known = {"socialnav_lib.core.stats", "socialnav_lib.methods.cnmp", "socialnav_lib.report"}
    assert imported(code, "socialnav_lib.methods.registry", False, known) == {
        "socialnav_lib.world.metrics",
        "socialnav_lib.methods.cnmp",
        "socialnav_lib.methods.table",
        "socialnav_lib.core.stats",
        "socialnav_lib.core",  # seeding is not a known module: its package stands for it
        "socialnav_lib.stages.scenarios",
        "socialnav_lib.report",
    }
    assert imported("from . import x\n", "socialnav_lib.world", True, set()) == {
        "socialnav_lib.world"
    }


# --- the README's layout table and the docs name the tree as it is ------------------------------

ROOT = PACKAGE.parent
PATH_IN_TEXT = re.compile(r"socialnav_lib/[\w/]*\w(?:\.py|\.json|/)?")


def test_the_readme_layout_table_has_a_row_per_layer_and_names_only_paths_that_exist():
    text = (ROOT / "README.md").read_text()
    table = text[text.index("## Layout") :].split("\n## ", 1)[0]
    rows = {m.group(1) for m in re.finditer(r"^\| `socialnav_lib/(\w+)[/.`]", table, re.M)}
    assert set(LAYERS) - {"__init__"} <= rows | {"notebook_runner", "notebook", "score_clips"}
    subpackages = {p.parent.name for p in PACKAGE.glob("*/__init__.py")}
    assert subpackages <= rows, f"subpackages without a row in the README: {subpackages - rows}"
    assert subpackages == {k for k in LAYERS if (PACKAGE / k).is_dir()}, "a subpackage has no rank"


def test_every_package_path_the_docs_name_exists():
    texts = [ROOT / "README.md", *(ROOT / "docs").glob("*.md"), *(ROOT / "notebooks").glob("*.py")]
    missing = sorted(
        f"{t.relative_to(ROOT)}: {m}"
        for t in texts
        for m in PATH_IN_TEXT.findall(t.read_text())
        if not (ROOT / m).exists()
    )
    assert not missing, f"paths that do not exist: {missing}"


def cycles(table: Mapping[str, set[str]]) -> list[list[str]]:
    """The import cycles of ``table`` (its strongly connected components of more than one
    module, each sorted), found by Tarjan's algorithm."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in table.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while (w := stack.pop()) != v:
                comp.append(w)
            if comp:
                out.append(sorted([v, *comp]))

    for v in sorted(table):
        if v not in index:
            visit(v)
    return out


def test_no_module_imports_itself_through_others():
    assert cycles(import_table()) == []
    planted = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert cycles(planted) == [["a", "b", "c"]]
