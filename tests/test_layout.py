"""The layout: every path under an output folder comes from ``socialnav_lib.core.layout``."""

import ast
from pathlib import Path

import pytest

from socialnav_lib.core.layout import Layout

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "socialnav_lib"
FOLDERS = ("data", "figures", "cache", "results", "demonstrations", "embeddings", "episodes")


def _path_literals(path: Path) -> list[tuple[int, str]]:
    """(line, text) of each place in ``path`` that spells a folder of the output layout: a
    string constant of FOLDERS joined with ``/`` (``root / "data"``), or a constant that starts
    with ``data/`` or ``figures/``."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div):
            for side in (node.left, node.right):
                if isinstance(side, ast.Constant) and side.value in FOLDERS:
                    found.append((side.lineno, side.value))
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            if node.value.startswith(("data/", "figures/")):
                found.append((node.lineno, node.value))
    return found


def _docstring_lines(path: Path) -> set[int]:
    lines = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        body = getattr(node, "body", None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr):
            value = body[0].value
            if isinstance(value, ast.Constant) and isinstance(value.value, str):
                lines.update(range(value.lineno, value.end_lineno + 1))
    return lines


def test_no_module_or_notebook_but_the_layout_spells_a_folder_of_the_output():
    offenders = []
    files = [*PACKAGE.rglob("*.py"), *(ROOT / "notebooks").glob("*.py")]
    for path in sorted(files):
        if path.name == "layout.py":
            continue
        docs = _docstring_lines(path)
        offenders += [
            f"{path.relative_to(ROOT)}:{line}: {text!r}"
            for line, text in _path_literals(path)
            if line not in docs
        ]
    assert not offenders, "paths spelled outside layout.py:\n" + "\n".join(offenders)


def test_the_layout_puts_everything_under_its_root(tmp_path):
    layout = Layout(tmp_path)
    paths = [
        layout.demonstrations,
        layout.cache,
        layout.gfae(3),
        *layout.embeddings(3),
        layout.episodes,
        layout.results("training.json"),
        layout.timings("smoke"),
        layout.executed("smoke", "06_train_policies.py"),
        layout.crowd_retraining.root,
        layout.real_world_data,
        layout.figure("scenarios.png"),
        layout.report,
    ]
    for p in paths:
        assert p.is_relative_to(tmp_path), p
    assert len(set(paths)) == len(paths)
    assert layout.executed("smoke", "06_train_policies.py").name == "06_train_policies.ipynb"
    assert layout.gfae(3).name == "gfae_run3.safetensors"
    # the crowd study's own root is a layout of the same shape inside this one
    assert layout.crowd_retraining.cache.is_relative_to(layout.data)
    assert not any(p.exists() for p in paths)  # building a layout creates nothing


@pytest.mark.parametrize("root", ["out", Path("out")])
def test_a_layout_takes_a_string_or_a_path(root):
    assert Layout(root).root == Path("out")
    assert Layout(root) == Layout(Path("out"))
