"""The pipeline's contract: stages, their parameters, profiles and reproducibility checks."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from socialnav_lib import pipeline
from socialnav_lib.core import result_checks
from socialnav_lib.experiments.profiles import PROFILE_NAMES, get_profile
from socialnav_lib.notebook_runner import notebook_parameters, validate_parameters

COMMON = {"profile": str, "seed": int, "out_dir": str}
FORCE = {"force": bool, "force_since": float}
"""The parameters of every stage notebook, and those of every one whose stage caches anything."""


def test_every_stage_has_its_notebook_with_the_common_parameters():
    without_force = []
    for stage in pipeline.STAGES:
        path = pipeline.NOTEBOOKS / stage.notebook
        assert path.is_file(), f"{stage.name}: missing {path}"
        params = notebook_parameters(path)
        expected = COMMON | (FORCE if "force" in params else {})
        for name, kind in expected.items():
            assert name in params, f"{stage.notebook}: no parameter {name!r}"
            assert params[name][1] is kind, f"{stage.notebook}: {name} is {params[name][1]}"
        assert params["profile"][0] == "default" and params["out_dir"][0] == "."
        for name, (_, _, comment) in params.items():  # papermill skips a line with two "="
            assert comment and "=" not in comment, f"{stage.notebook}: {name}'s comment"
        without_force += [] if "force" in params else [stage.name]
    assert without_force == ["scenarios"]  # its figure is cheap and always redrawn
    assert pipeline.FORCE_PARAMETERS == tuple(FORCE)
    assert pipeline.stage_names() == [s.name for s in pipeline.STAGES]


def test_a_notebook_gets_force_only_where_it_has_the_parameter(tmp_path, monkeypatch):
    from socialnav_lib import notebook_runner

    given = {}

    def record(path_py, out_ipynb, parameters, **kwargs):
        given[Path(path_py).name] = parameters

    monkeypatch.setattr(notebook_runner, "run_notebook", record)
    pipeline.run("smoke", tmp_path, ["scenarios", "demonstrations"], True, 0)
    common = {"profile": "smoke", "seed": 0, "out_dir": str(tmp_path.resolve())}
    assert given["01_scenarios.py"] == common
    assert given["02_demonstrations.py"].pop("force") is True
    assert given["02_demonstrations.py"].pop("force_since") > 0
    assert given["02_demonstrations.py"] == common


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
        "x.json: 1 field(s) differ (runs[1]); largest relative difference 2.0e-01"
    ]
    _write(b, "x.json", {"runs": [1.0, "2"], "jobs": [{"jobs_trained": 0}], "seconds": 1.0})
    assert pipeline.compare_results(a, b) == [
        "x.json: 1 field(s) differ (runs[1]); largest relative difference not a number"
    ]
    _write(a, "y.json", {})
    assert any(line.startswith("y.json: only in") for line in pipeline.compare_results(a, b))


KILLED_STAGE = """
import json, os, sys
from pathlib import Path
from socialnav_lib.core.artefacts import ArtefactStore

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


DEFAULT_ENV = {"cores": 2, "cpu": "x", "libraries": {}, "platform": "Linux", "python": "3.11"}


def _folder_of(root, profile: str, seed: int, n_runs: int):
    """An output folder holding one stage's results under ``profile`` (``n_runs`` runs)."""
    _write(root, "environment.json", {**DEFAULT_ENV, "profile": profile, "seed": seed})
    _write(root, "sim_eval.json", {"n_runs": n_runs, "methods": {}})
    return root


def test_a_folder_of_another_profile_or_seed_is_refused_before_anything_is_written(tmp_path):
    from socialnav_lib.core.layout import Layout
    from socialnav_lib.experiments.folder_profile import check_folder

    root = _folder_of(tmp_path / "project", "default", 0, 5)
    env = (root / "data" / "results" / "environment.json").read_text()
    with pytest.raises(ValueError) as err:
        pipeline.run("smoke", root, ["scenarios"], False, 0)
    message = str(err.value)
    assert "environment.json: profile default, seed 0" in message
    assert "sim_eval.json: n_runs = 5 (profile smoke, seed 0 writes 2)" in message
    assert "--out-dir" in message
    assert (root / "data" / "results" / "environment.json").read_text() == env  # untouched
    assert not (root / "paper_results.md").exists()
    with pytest.raises(ValueError, match="environment.json: profile default, seed 0"):
        check_folder(Layout(root), "default", 3)  # another root seed
    check_folder(Layout(root), "default", 0)  # the folder's own profile and seed
    fresh = tmp_path / "fresh"
    _write(fresh, "environment.json", {**DEFAULT_ENV, "profile": "default", "seed": 0})
    check_folder(Layout(fresh), "smoke", 0)  # no stage results yet: any profile


def test_a_stage_file_of_another_profile_is_named_even_without_environment_json(tmp_path):
    from socialnav_lib.core.layout import Layout
    from socialnav_lib.experiments.folder_profile import check_folder

    root = tmp_path / "p"
    _write(root, "crowd_retraining.json", {"n_runs": 2})
    with pytest.raises(ValueError, match=r"crowd_retraining.json: n_runs = 2 \(profile default"):
        check_folder(Layout(root), "default", 0)
    check_folder(Layout(root), "smoke", 0)


def test_bad_command_lines_fail_naming_the_option_before_any_work(tmp_path, capsys):
    root = _folder_of(tmp_path / "project", "default", 0, 5)
    for argv, named in (
        (["--seed", "-1"], "argument --seed: expected an integer >= 0, got -1"),
        (["--only", "trainn"], "argument --only: invalid choice: 'trainn'"),
    ):
        with pytest.raises(SystemExit) as exit_:
            pipeline.main([*argv, "--out-dir", str(tmp_path / "empty")])
        assert exit_.value.code == 2
        assert named in capsys.readouterr().err
    assert not (tmp_path / "empty").exists()
    assert pipeline.main(["--profile", "smoke", "--out-dir", str(root)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and "Traceback" not in err
    assert "holds results of another profile or seed" in err
    with pytest.raises(ValueError, match="--seed: expected an integer >= 0, got -1"):
        pipeline.run("smoke", tmp_path / "empty", None, False, -1)
    assert not (tmp_path / "empty").exists()


def test_another_profile_without_out_dir_writes_to_its_own_folder(monkeypatch):
    calls = []
    monkeypatch.setattr(pipeline, "run", lambda profile, out_dir, *rest: calls.append(out_dir))
    assert pipeline.main(["--profile", "smoke"]) == 0
    assert pipeline.main([]) == 0
    assert pipeline.main(["--profile", "smoke", "--out-dir", "elsewhere"]) == 0
    assert calls == [Path("runs") / "smoke", Path("."), Path("elsewhere")]


def test_field_differences_name_every_differing_field_with_its_relative_difference():
    a = {"m": {"x": 1.0, "y": [1, 2]}, "only_a": 0, "s": "BC"}
    b = {"m": {"x": 1.0 + 1e-15, "y": [1, 2, 3]}, "s": "BC"}
    found = dict(result_checks.field_differences(a, b))
    assert set(found) == {"m.x", "m.y", "only_a"}
    assert found["m.x"] == pytest.approx(1e-15, rel=1e-3)
    assert found["m.y"] == found["only_a"] == float("inf")
    assert result_checks.field_differences(a, a) == []
    assert result_checks.field_differences([float("nan")], [float("nan")]) == []


def test_without_the_real_world_data_the_pipeline_stops_before_the_first_stage(
    tmp_path, monkeypatch, capsys
):
    from socialnav_lib import notebook_runner
    from socialnav_lib.real_world import fetch

    started = []
    monkeypatch.setattr(notebook_runner, "run_notebook", lambda *a, **k: started.append(a))
    monkeypatch.setattr(fetch, "DEFAULT_DEST", tmp_path / "no_data")
    out = tmp_path / "out"
    assert pipeline.main(["--profile", "smoke", "--out-dir", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: the real-world stage's data: ") and err.count("\n") == 1
    assert f"python -m socialnav_lib.real_world fetch --dest {tmp_path / 'no_data'}" in err
    assert started == [] and not out.exists()  # no stage started, nothing written
    pipeline.run("smoke", out, ["scenarios"], False, 0)  # a stage that needs no such data runs
    assert len(started) == 1


def test_bad_output_and_compare_folders_are_refused_before_any_work(tmp_path, monkeypatch, capsys):
    from socialnav_lib import notebook_runner

    started = []
    monkeypatch.setattr(notebook_runner, "run_notebook", lambda *a, **k: started.append(a))
    a_file = tmp_path / "file"
    a_file.write_text("x")
    only = ["--only", "scenarios", "--profile", "smoke"]
    assert pipeline.main([*only, "--out-dir", str(a_file)]) == 2
    assert f"--out-dir {a_file}: a file, not a folder" in capsys.readouterr().err
    missing = tmp_path / "nonexistent"
    assert pipeline.main([*only, "--out-dir", str(tmp_path / "o"), "--compare", str(missing)]) == 2
    assert f"--compare {missing}: no results" in capsys.readouterr().err
    assert started == [] and not (tmp_path / "o").exists()
    # --compare without --out-dir compares the folder the run wrote to
    calls = []
    monkeypatch.setattr(pipeline, "run", lambda *args: calls.append(args))
    monkeypatch.setattr(pipeline, "compare_results", lambda a, b: calls.append((a, b)) or [])
    assert pipeline.main(["--profile", "smoke", "--compare", str(tmp_path)]) == 0
    assert calls[-1] == (Path("runs") / "smoke", tmp_path)


def test_the_committed_results_are_read_from_the_checkouts_last_commit(tmp_path):
    import subprocess

    repo = tmp_path / "repo"
    _write(repo, "sim_eval.json", {"n_runs": 5})
    _write(repo, "environment.json", {"seed": 0})
    git = ["git", "-C", str(repo), "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run([*git, "init", "-q"], check=True)
    subprocess.run([*git, "add", "data"], check=True)
    subprocess.run([*git, "commit", "-qm", "results"], check=True)
    _write(repo, "sim_eval.json", {"n_runs": 3})  # the working tree's, not committed
    dest = pipeline.committed_results(tmp_path / "committed", repo)
    assert dest == tmp_path / "committed"
    assert json.loads((dest / "data/results/sim_eval.json").read_text()) == {"n_runs": 5}
    assert pipeline.compare_results(repo, dest) == [
        "sim_eval.json: 1 field(s) differ (n_runs); largest relative difference 4.0e-01"
    ]
    assert pipeline.committed_results(tmp_path / "x", tmp_path / "not_a_repo") is None
