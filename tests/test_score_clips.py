"""score_clips: the checkpoint is checked before any window is cut; --list; the warnings."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from socialnav_lib import score_clips
from socialnav_lib.core.checkpoints import save_checkpoint
from socialnav_lib.core.layout import Layout
from socialnav_lib.experiments.real_world import GFAE_FILE, GFAE_KIND, TRAIN_KIND
from socialnav_lib.methods.policy import MODEL_FILE

NAVWARESET_FOLD_1 = {
    "run": 1,
    "train_scenes": ["scene_03", "scene_05"],
    "val_scenes": ["scene_02"],
    "test_scenes": ["scene_01"],
}


def checkpoint(folder: Path, **info) -> Path:
    """A checkpoint with ``info`` (its tensors do not matter here) in the artefact ``folder``."""
    save_checkpoint(folder / MODEL_FILE, {"w": torch.zeros(1)}, info)
    return folder


def real_world_info(method="BC", dataset="navwareset", fold=1, crowd="raw") -> dict:
    return {"method": method, "dataset": dataset, "fold": fold, "run": fold, "crowd": crowd}


@pytest.fixture()
def project(tmp_path) -> Path:
    """A project folder whose cache holds two real-world policies and whose results give the
    NavWareSet folds (not the ETH/UCY ones)."""
    root = tmp_path / "project"
    policies = Layout(root).cache / TRAIN_KIND
    checkpoint(policies / "k_navware", **real_world_info("GE+CNMP", crowd="gfae"))
    checkpoint(policies / "k_eth", **real_world_info("BC", "eth_ucy", 0))
    results = Layout(root).results("real_world_navwareset.json")
    results.parent.mkdir(parents=True)
    results.write_text(json.dumps({"folds": [NAVWARESET_FOLD_1]}))
    return root


def test_list_names_each_checkpoint_s_method_dataset_fold_and_learnt_scenes(project, capsys):
    assert score_clips.main(["--list", str(project)]) == 0
    lines = capsys.readouterr().out.splitlines()
    policies = Layout(project).cache / TRAIN_KIND
    assert lines == [
        f"{policies / 'k_eth'}  BC  eth_ucy  fold 0  learnt from: unknown (no results file)",
        f"{policies / 'k_navware'}  GE+CNMP  navwareset  fold 1  learnt from: scene_03, scene_05, "
        "scene_02",
    ]
    assert score_clips.main(["--list", str(project / "nothing")]) == 0
    out = capsys.readouterr().out
    assert "no real_world_policies artefact under" in out
    assert (
        "the real-world stage makes them (python -m socialnav_lib.pipeline --only real_world" in out
    )
    eth = {"run": 0, "train_scenes": ["eth", "hotel"], "val_scenes": ["eth", "hotel"]}
    Layout(project).results("real_world_eth_ucy.json").write_text(json.dumps({"folds": [eth]}))
    assert score_clips.main(["--list", str(project)]) == 0
    assert "BC  eth_ucy  fold 0  learnt from: eth, hotel\n" in capsys.readouterr().out  # once


def test_a_wrong_checkpoint_is_refused_saying_what_it_is_before_windows_are_cut(
    project, tmp_path, capsys
):
    sim = checkpoint(tmp_path / "policies" / "k_sim", method="GE+CNMP", crowd="gfae", run=0)
    gfae = tmp_path / GFAE_KIND / "k_gfae"
    gfae.mkdir(parents=True)
    (gfae / GFAE_FILE).write_bytes(b"tensors")
    (tmp_path / "empty").mkdir()
    policies = Layout(project).cache / TRAIN_KIND
    cases = {
        tmp_path / "none": "does not exist",
        gfae: f"a GFAE ({GFAE_KIND} artefact), not a policy",
        gfae / GFAE_FILE: f"a GFAE ({GFAE_KIND} artefact), not a policy",
        tmp_path / "empty": f"no {MODEL_FILE} in it",
        sim: "a simulation checkpoint (GE+CNMP trained on the simulated warehouse",
        policies / "k_navware": f"the GFAE of GE+CNMP (checkpoint {policies / 'k_navware'})",
    }
    clips = tmp_path / "no_clips_here"  # cutting windows first would fail on this
    for path, said in cases.items():
        argv = ["--checkpoint", str(path), "--clips", str(clips), "--robot", "HSR"]
        assert score_clips.main(argv) == 2, path
        err = capsys.readouterr().err
        assert said in err and "no clip" not in err, err
        if "GFAE of" not in said:
            assert "list them: --list PROJECT" in err
    # the checkpoint's file names the same artefact as its folder
    folder, info = score_clips.read_checkpoint(policies / "k_eth" / MODEL_FILE)
    assert folder == policies / "k_eth" and info["dataset"] == "eth_ucy"


def test_warnings_for_another_dataset_and_for_clips_of_a_learnt_scene(project, tmp_path):
    folder, info = score_clips.read_checkpoint(Layout(project).cache / TRAIN_KIND / "k_navware")
    scenes = score_clips.learnt_scenes(folder, info)
    assert scenes == ["scene_03", "scene_05", "scene_02"]
    assert score_clips.clip_scene(tmp_path / "03_poses") == "scene_03"
    assert score_clips.clip_scene(tmp_path / "04_poses") == "04_poses"  # no NavWareSet scene 4
    assert score_clips.warnings(info, scenes, tmp_path / "01_poses") == []  # unseen scene
    (own,) = score_clips.warnings(info, scenes, tmp_path / "03_poses")
    assert own.startswith("the clips' scene scene_03 is one the checkpoint learnt from (fold 1)")
    eth = real_world_info("BC", "eth_ucy", 0)
    (other,) = score_clips.warnings(eth, None, tmp_path / "my_clips")
    assert "learnt from 'eth_ucy' windows" in other and "navwareset robot clips" in other
