"""notebook_runner: parameter parsing and validation, papermill execution, error reports."""

from __future__ import annotations

import sys
from pathlib import Path

import nbformat
import numpy as np
import pytest

import socialnav_lib
from socialnav_lib.experiments.profiles import get_profile
from socialnav_lib.notebook_runner import (
    NotebookError,
    _literal,
    check_pairing,
    main,
    notebook_parameters,
    run_notebook,
    validate_parameters,
)

NOTEBOOK = """# %% [markdown]
# # Tiny notebook

# %%
import os
import sys

import socialnav_lib

# %% tags=["parameters"]
n = 3  # number of items
scale = 1.5  # a float factor [m]
name = "x"  # a label
out_dir = None  # any value

# %%
print("RESULT", sys.executable, n * scale, name)
print("CWD", os.getcwd(), "LIB", socialnav_lib.__file__)

# %%
assert n < 10, "n too large"
"""


@pytest.fixture()
def notebook(tmp_path: Path) -> Path:
    path = tmp_path / "01_tiny_test.py"
    path.write_text(NOTEBOOK)
    return path


def _outputs(path: Path) -> str:
    nb = nbformat.read(path, as_version=4)
    return "".join(o.get("text", "") for c in nb.cells for o in c.get("outputs", []))


def test_parameters_parsed_with_types_and_comments(notebook):
    params = notebook_parameters(notebook)
    assert params == {
        "n": (3, int, "number of items"),
        "scale": (1.5, float, "a float factor [m]"),
        "name": ("x", str, "a label"),
        "out_dir": (None, type(None), "any value"),
    }


def test_run_injects_parameters_and_keeps_executed_copy(notebook, tmp_path):
    out = tmp_path / "out" / "tiny.ipynb"
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    assert run_notebook(notebook, out, {"n": 4, "scale": 2}, cwd=run_dir, progress=False) == out
    text = _outputs(out)
    # the kernel ran in `cwd` and imported this checkout's socialnav_lib (even if not installed)
    assert f"CWD {run_dir} LIB {socialnav_lib.__file__}" in text
    # 4 * 2.0: the int given for a float parameter became a float; the kernel is this interpreter
    assert f"RESULT {sys.executable} 8.0 x" in text
    nb = nbformat.read(out, as_version=4)
    injected = [c for c in nb.cells if "injected-parameters" in c.metadata.get("tags", [])]
    assert len(injected) == 1 and "n = 4" in injected[0].source
    assert nb.metadata.papermill["input_path"] == str(notebook)
    assert not list(out.parent.glob(".run-*"))  # temporary directory cleaned up


def test_unknown_parameter_names_it_and_the_notebook(notebook):
    with pytest.raises(ValueError, match="unknown parameter 'm'") as info:
        validate_parameters(notebook, {"m": 1})
    assert "01_tiny_test.py" in str(info.value) and "n, name, out_dir, scale" in str(info.value)


def test_wrong_type_names_expected_and_given(notebook):
    with pytest.raises(ValueError, match=r"parameter 'n' expects int, got float"):
        validate_parameters(notebook, {"n": 4.0})
    with pytest.raises(ValueError, match=r"parameter 'n' expects int, got bool"):
        validate_parameters(notebook, {"n": True})
    assert validate_parameters(notebook, {"out_dir": "a"}) == {"out_dir": "a"}  # None: any
    converted = validate_parameters(notebook, {"n": np.int64(2), "name": Path("p"), "scale": 1})
    assert converted == {"n": 2, "name": "p", "scale": 1.0} and type(converted["scale"]) is float


def test_non_literal_parameter_is_rejected(tmp_path):
    path = tmp_path / "bad.py"
    path.write_text('# %% tags=["parameters"]\nn = len([1])  # not a literal\n')
    with pytest.raises(ValueError, match=r"bad.py: parameter 'n' .* must be a literal"):
        notebook_parameters(path)


def test_failing_cell_names_notebook_cell_and_exception(notebook, tmp_path):
    out = tmp_path / "tiny.ipynb"
    with pytest.raises(NotebookError) as info:
        run_notebook(notebook, out, {"n": 40}, progress=False)
    err = info.value
    assert err.cell == 5  # markdown, import, parameters, print, assert: the fifth cell
    msg = str(err)
    assert "01_tiny_test.py" in msg and "cell 5" in msg
    assert 'assert n < 10, "n too large"' in msg and "AssertionError: n too large" in msg
    assert not out.exists() and err.executed.is_file()  # failed copy kept aside


def test_cli_literal_parsing():
    assert _literal("3") == 3 and _literal("0.5") == 0.5 and _literal("True") is True
    assert _literal("[1, 2]") == [1, 2] and _literal("smoke") == "smoke"


def test_cli_lists_parameters_and_reports_bad_ones(notebook, tmp_path, capsys):
    assert main([str(notebook), "--list"]) == 0
    assert "scale: float = 1.5  # a float factor [m]" in capsys.readouterr().out
    assert main([str(notebook), str(tmp_path / "o.ipynb"), "-p", "m", "1"]) == 2  # a bad argument
    assert "unknown parameter 'm'" in capsys.readouterr().err


SCENARIOS_NOTEBOOK = Path(socialnav_lib.__file__).parent.parent / "notebooks" / "01_scenarios.py"


@pytest.mark.parametrize(
    ("parameter", "value", "expected"),
    [
        ("duration", -5.0, "seconds > 0"),
        ("duration", 0.0, "seconds > 0"),
        ("robot_speed", -1.0, "a speed >= 0 m/s"),
        ("n_peds", 9, "4..7 pedestrians"),
        ("seed", -1, "an integer >= 0"),
        ("profile", "laptop", "one of smoke, default, paper"),
    ],
)
def test_a_parameter_out_of_range_is_refused_before_a_kernel_starts(
    tmp_path, monkeypatch, capsys, parameter, value, expected
):
    import papermill

    def no_kernel(*args, **kwargs):
        raise AssertionError("a kernel was started")

    monkeypatch.setattr(papermill, "execute_notebook", no_kernel)
    with pytest.raises(ValueError, match=f"parameter '{parameter}': expected {expected}, got"):
        run_notebook(SCENARIOS_NOTEBOOK, tmp_path / "o.ipynb", {parameter: value})
    argv = [str(SCENARIOS_NOTEBOOK), str(tmp_path / "o.ipynb"), "-p", parameter, repr(value)]
    assert main(argv) == 2  # a bad argument, found before a kernel starts
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"parameter '{parameter}'" in err
    assert not list(tmp_path.iterdir())  # nothing written
    assert validate_parameters(SCENARIOS_NOTEBOOK, {"duration": 5, "robot_speed": 0.0})


def test_a_paired_ipynb_newer_than_its_py_is_refused_naming_it(notebook, tmp_path, monkeypatch):
    import os

    import papermill

    def no_kernel(*args, **kwargs):
        raise AssertionError("a kernel was started")

    monkeypatch.setattr(papermill, "execute_notebook", no_kernel)
    paired = notebook.with_suffix(".ipynb")
    nbformat.write(nbformat.v4.new_notebook(), paired)
    stamp = notebook.stat().st_mtime
    os.utime(paired, (stamp + 10, stamp + 10))  # edited in Jupyter after the .py
    with pytest.raises(ValueError, match=f"{paired} is newer than {notebook}"):
        run_notebook(notebook, tmp_path / "out" / "o.ipynb")
    assert not (tmp_path / "out").exists()  # nothing written
    os.utime(paired, (stamp - 10, stamp - 10))  # in sync: the .py was saved last
    check_pairing(notebook)


JOBS_NOTEBOOK = """# %%
from socialnav_lib.core.executor import SerialExecutor, map_jobs

# %% tags=["parameters"]
n = 3  # jobs

# %%
print("RESULTS", map_jobs(SerialExecutor(), abs, [-k for k in range(n)], "toy jobs"))
"""


def test_streamed_run_shows_the_cells_output_and_text_bars_on_the_terminal(tmp_path, capsys):
    path = tmp_path / "02_jobs.py"
    path.write_text(JOBS_NOTEBOOK)
    out = tmp_path / "jobs.ipynb"
    run_notebook(path, out, {"n": 3}, progress=False, stream=True)
    shown = capsys.readouterr()
    assert "RESULTS [0, 1, 2]" in shown.out
    assert "toy jobs: 100%" in shown.err and "3/3" in shown.err  # the library's bar
    kept = _outputs(out)
    assert "IProgress" not in shown.err + kept and "Warning" not in shown.err + kept
    assert "RESULTS [0, 1, 2]" in kept  # the executed copy keeps the output too
    assert "toy jobs: 100%" not in kept and "3/3 [" not in kept  # but not the bars
    run_notebook(path, tmp_path / "quiet.ipynb", {"n": 3}, progress=False)
    assert capsys.readouterr().err == ""  # not streamed unless asked


def test_the_executed_copy_keeps_stderr_lines_but_not_progress_bars():
    from socialnav_lib.notebook_runner import _without_bars

    text = (
        "UserWarning: something\n"
        "\rtrain:   0%|          | 0/5 [00:00<?, ?it/s]\rtrain: 100%|##########| 5/5 [00:01<00:00]\n"
        "jobs: 100%|##########| 3/3 [00:02<00:00,  1.5it/s]\n"
        "done 3 jobs\n"
    )
    assert _without_bars(text) == "UserWarning: something\ndone 3 jobs\n"


def test_a_notebook_s_out_dir_is_the_repository_root_s_whatever_the_working_directory(
    tmp_path, monkeypatch
):
    from socialnav_lib.core.layout import Layout
    from socialnav_lib.notebook import ROOT, stage_args

    assert (ROOT / "socialnav_lib").is_dir() and (ROOT / "notebooks").is_dir()
    monkeypatch.chdir(tmp_path)  # as Jupyter, which starts a notebook's kernel in notebooks/
    profile, layout, seed, force = stage_args("smoke", 3, ".")
    assert layout == Layout(ROOT) and seed == 3 and force is False
    assert profile == get_profile("smoke", 3) != get_profile("smoke", 0)
    assert stage_args("smoke", 0, "runs/x").layout == Layout(ROOT / "runs" / "x")
    assert stage_args("smoke", 0, str(tmp_path / "y")).layout == Layout(tmp_path / "y")
    assert stage_args("smoke", 0, ".", True, 0.0).force is True
    assert stage_args("smoke", 0, ".", True, 12.5).force == 12.5
    assert stage_args("smoke", 0, ".", False, 12.5).force is False


def test_the_command_line_refuses_bad_input_in_one_line_before_the_kernel_starts(
    tmp_path, capsys, monkeypatch
):
    from socialnav_lib import notebook_runner

    started = []
    monkeypatch.setattr(notebook_runner, "run_notebook", lambda *a, **k: started.append(a))
    notebook = Path(socialnav_lib.__file__).parents[1] / "notebooks" / "01_scenarios.py"
    for argv, named in (
        (
            [str(tmp_path / "missing.py"), str(tmp_path / "o.ipynb")],
            "missing.py: notebook not found",
        ),
        ([str(notebook), str(tmp_path)], "a folder; name the executed copy"),
        ([str(notebook), str(tmp_path / "o.ipynb"), "-p", "porfile", "smoke"], "porfile"),
    ):
        assert notebook_runner.main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith("error: ") and err.count("\n") == 1 and named in err, err
    assert started == []
    assert notebook_runner.main([str(notebook), str(tmp_path / "o.ipynb"), "-p", "seed", "3"]) == 0
    assert len(started) == 1
