"""The pipeline's contract: stages, their parameters, profiles and reproducibility checks."""

from __future__ import annotations

import json

import pytest

from socialnav_lib import pipeline
from socialnav_lib.notebook_runner import notebook_parameters, validate_parameters
from socialnav_lib.profiles import PROFILE_NAMES, get_profile

COMMON = {"profile": str, "seed": int, "out_dir": str, "force": bool, "force_since": float}


def test_every_stage_has_its_notebook_with_the_common_parameters():
    for stage in pipeline.STAGES:
        path = pipeline.NOTEBOOKS / stage.notebook
        assert path.is_file(), f"{stage.name}: missing {path}"
        params = notebook_parameters(path)
        for name, kind in COMMON.items():
            assert name in params, f"{stage.notebook}: no parameter {name!r}"
            assert params[name][1] is kind, f"{stage.notebook}: {name} is {params[name][1]}"
        assert params["profile"][0] == "default"
    assert pipeline.stage_names() == [s.name for s in pipeline.STAGES]


def test_unknown_parameter_and_wrong_type_are_named():
    path = pipeline.NOTEBOOKS / pipeline.STAGES[0].notebook
    with pytest.raises(ValueError, match="porfile"):
        validate_parameters(path, {"porfile": "smoke"})
    with pytest.raises(ValueError, match="seed"):
        validate_parameters(path, {"seed": "zero"})


def test_unknown_profile_and_stage_are_named(tmp_path):
    with pytest.raises(ValueError, match="'laptop'"):
        get_profile("laptop")
    with pytest.raises(ValueError, match="'laptop'"):
        pipeline.run("laptop", tmp_path, None, False, 0)
    with pytest.raises(ValueError, match="'tables'"):
        pipeline.run("smoke", tmp_path, ["tables"], False, 0)
    with pytest.raises(SystemExit):
        pipeline.main(["--profile", "laptop"])
    assert set(PROFILE_NAMES) == {"smoke", "default", "paper"}


def _write(root, name, obj):
    path = root / "data" / "results" / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj))


def test_compare_results_ignores_wall_time_but_not_values(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    _write(a, "x.json", {"runs": [1.0, 2.0], "seconds": 3.0, "jobs": [{"cpu_seconds": 1}]})
    _write(b, "x.json", {"runs": [1.0, 2.0], "seconds": 9.0, "jobs": [{"cpu_seconds": 5}]})
    _write(a, "timings_smoke.json", {"scenarios": 1.0})
    _write(b, "timings_smoke.json", {"scenarios": 2.0})
    assert pipeline.compare_results(a, b) == []
    _write(b, "x.json", {"runs": [1.0, 2.5], "seconds": 9.0, "jobs": [{"cpu_seconds": 5}]})
    assert pipeline.compare_results(a, b) == [
        f"x.json: differs between {a / 'data' / 'results'} and {b / 'data' / 'results'}"
    ]
    _write(a, "y.json", {})
    assert any(line.startswith("y.json: only in") for line in pipeline.compare_results(a, b))


KILLED_STAGE = """
import json, os, sys
from pathlib import Path
from socialnav_lib.artefacts import ArtefactStore

store, log = ArtefactStore(Path(sys.argv[1]), {"toy": 1}), Path(sys.argv[2])
for i in range(4):
    def compute(tmp, i=i):
        with log.open("a") as f:
            f.write(f"{i}\\n")
        (tmp / "part.json").write_text("{")  # half-written output
        if i == 2 and os.environ.get("KILL_AT_JOB_2"):
            os.kill(os.getpid(), 9)
        (tmp / "part.json").write_text(json.dumps(i * i))
    entry = store.load_or_compute("toy", {"i": i}, [], compute)
    print(json.loads((entry / "part.json").read_text()))
"""


def test_a_killed_stage_resumes_without_redoing_finished_jobs(tmp_path):
    import os
    import subprocess
    import sys

    script = tmp_path / "stage.py"
    script.write_text(KILLED_STAGE)
    env = dict(os.environ, PYTHONPATH=str(pipeline.ROOT))

    def run(store, log, kill):
        extra = {"KILL_AT_JOB_2": "1"} if kill else {}
        return subprocess.run(
            [sys.executable, str(script), str(store), str(log)],
            env={**env, **extra},
            capture_output=True,
            text=True,
        )

    killed = run(tmp_path / "store", tmp_path / "log", kill=True)
    assert killed.returncode == -9
    resumed = run(tmp_path / "store", tmp_path / "log", kill=False)
    fresh = run(tmp_path / "fresh", tmp_path / "fresh_log", kill=False)
    assert resumed.returncode == 0 and fresh.returncode == 0
    assert resumed.stdout == fresh.stdout == "0\n1\n4\n9\n"
    # jobs 0 and 1 ran once; job 2 ran again after the kill; job 3 once
    assert (tmp_path / "log").read_text().split() == ["0", "1", "2", "2", "3"]


def test_prerequisites_follow_what_each_stage_reads_in_pipeline_order():
    assert pipeline.prerequisites("train_policies") == [
        "demonstrations",
        "gfae_ablation",
        "embeddings_tsne",
        "choose_settings",
    ]
    assert pipeline.prerequisites("scenarios") == []
    names = [s.name for s in pipeline.STAGES]
    for stage in pipeline.STAGES:  # a stage only needs earlier stages
        assert all(names.index(n) < names.index(stage.name) for n in stage.needs), stage.name
    with pytest.raises(ValueError, match="'tables'"):
        pipeline.prerequisites("tables")


def test_a_stage_missing_its_inputs_names_the_stages_to_run_first(tmp_path, monkeypatch):
    from socialnav_lib import notebook_runner

    missing = "FileNotFoundError: data/results/choices.json: no choices made yet"
    hint = pipeline.missing_input_hint("train_policies", missing, ["train_policies"])
    assert hint.endswith("--only demonstrations gfae_ablation embeddings_tsne choose_settings"), (
        hint
    )
    assert (
        pipeline.missing_input_hint("train_policies", "ValueError: bad", ["train_policies"]) == ""
    )
    assert pipeline.missing_input_hint("demonstrations", missing, ["demonstrations"]) == ""

    def fail(path_py, *args, **kwargs):  # what notebook 06 raises on an empty folder
        raise notebook_runner.NotebookError(path_py, 3, "picks = ...", missing, None)

    monkeypatch.setattr(notebook_runner, "run_notebook", fail)
    with pytest.raises(RuntimeError, match="run them first") as err:
        pipeline.run("smoke", tmp_path, ["train_policies"], False, 0)
    assert "choose_settings" in str(err.value) and "demonstrations" in str(err.value)
