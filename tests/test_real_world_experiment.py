"""The real-world experiment (Table III): window frame and files (``real_world.store``),
replay evaluation with each robot's limits and the rows that learn nothing
(``real_world.replay``), results format 2 and Fig. 6's rule (``experiments.real_world_results``), cached
jobs (``experiments.real_world``), the stage (``stages.real_world``). Tiny hand-made windows and a
toy window source; the real data only where fetched."""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from socialnav_lib.core.layout import Layout
from socialnav_lib.core.results import RealWorld
from socialnav_lib.experiments import real_world as rwe
from socialnav_lib.experiments import real_world_results as rwres
from socialnav_lib.experiments.profiles import get_profile
from socialnav_lib.experiments.real_world_setup import RealWorldConfig
from socialnav_lib.figures import common
from socialnav_lib.methods.bc.model import BCConfig
from socialnav_lib.methods.cnmp.model import CNMPConfig
from socialnav_lib.methods.gfae.model import GFAEConfig
from socialnav_lib.real_world import fetch as rf
from socialnav_lib.real_world import navwareset as C
from socialnav_lib.real_world import readers as rw
from socialnav_lib.real_world import replay as rwr
from socialnav_lib.real_world import store as rww
from socialnav_lib.real_world import windows as W
from socialnav_lib.report import table3 as report_tables
from socialnav_lib.stages import real_world as real_world_stage
from socialnav_lib.world import metrics
from socialnav_lib.world.records import RECORDS_FILE, load_records
from socialnav_lib.world.rollout import ReferencePath

DATA = Layout(Path(__file__).resolve().parents[1]).real_world_data
HAVE_DATA = (DATA / "navwareset_tracks" / "01_poses").is_dir()
LIMIT = 7.5


def window(t0=0.0, heading=0.6, speed=0.47, side=1.2, seed=0, robot="HSR") -> W.Window:
    """A 5 s window (20 Hz) of an ego driving straight at ``heading`` past 2 people: one
    walking beside it ``side`` m to its left, one coming the other way 2.5 m to its right. Its
    info is what a source gives (robot limits, mean speed, interaction flag)."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, 8.01, 0.1)
    u = np.array([np.cos(heading), np.sin(heading)])
    n = np.array([-u[1], u[0]])
    ego = (speed * t)[:, None] * u + np.array([3.0, -1.0])
    peds = [ego + side * n, ego[::-1] - 2.5 * n + 0.1 * rng.standard_normal(2)]
    xy = np.stack([ego, *peds], axis=1)  # (T, 3, 2)
    tracks = rw.Tracks(
        t=t,
        agent_ids=np.arange(3),
        xy=xy,
        present=np.ones(xy.shape[:2], bool),
        ego=0,
        dataset="navwareset",
        scene="toy",
        source="toy",
    )
    w = W.make_window(tracks, 0, t0)
    v_max, a_max = (0.5, 0.4) if robot == "HSR" else (1.0, 1.4)
    info = {
        "scene": f"toy_{seed}",
        "part": f"toy_{seed}",
        "robot": robot,
        "v_max": v_max,
        "a_max": a_max,
        "mean_speed": C.mean_speed(w),
        "interaction": C.is_interaction(w),
    }
    return replace(w, info=info)


class FollowRecorded:
    """A policy whose reference is the recorded ego path of each window (time-stamped)."""

    name, replan_period = "follow", 0.5

    def __init__(self, windows):
        self.windows = windows

    def reset(self, configs, world):
        assert len(configs) == len(self.windows)

    def plan(self, obs):
        t = np.stack([w.t for w in self.windows])  # (B, T) s since the episode start
        return ReferencePath(t, np.stack([w.ego_xy for w in self.windows]))


@dataclass(frozen=True)
class ToySource:
    """A window source of hand-made windows: part i = one window each run; run r tests on part
    r, validates on part r + 1 and trains on the rest (the contract of ``WindowSource``)."""

    n_parts: int = 4
    config: C.ClipWindowConfig = field(default_factory=C.ClipWindowConfig)
    scale: float = 6.0
    name = "toy"
    title = "Toy"
    n_folds = 2
    reference = "Ground Truth, other"
    fold_rule = "part r tests, part r + 1 validates"
    time_limit = LIMIT

    def input_files(self, root):
        return [Path(root) / "toy.txt"]

    def parts(self, root, progress):
        return {
            f"toy_{i}": [window(heading=0.5 * i, seed=i, robot=("HSR", "Jackal")[i % 2])]
            for i in range(self.n_parts)
        }

    def split(self, parts, r):
        names = sorted(parts)
        return {
            "test": parts[names[r]],
            "val": parts[names[r + 1]],
            "train": [w for n in names if n not in names[r : r + 2] for w in parts[n]],
            rww.REFERENCE_SPLIT: parts[names[-1]],
        }

    def fold_info(self, parts, r):
        return {"run": r, "test_scenes": [sorted(parts)[r]]}


def test_window_frame_is_rigid_and_keeps_the_metrics():
    w = window(heading=2.0)
    f = rww.to_window_frame(w)
    np.testing.assert_allclose(f.ego_xy[0], 0.0, atol=1e-12)
    assert f.ego_heading0 == 0.0 and f.goal[1] == pytest.approx(0.0, abs=1e-9)  # goal on +x
    assert f.goal[0] == pytest.approx(np.linalg.norm(w.goal - w.ego_xy[0]))
    d = np.linalg.norm(w.peds_xy - w.ego_xy[:, None], axis=-1)
    np.testing.assert_allclose(np.linalg.norm(f.peds_xy - f.ego_xy[:, None], axis=-1), d)
    a = metrics.episode_metrics(W.ground_truth_record(w))
    b = metrics.episode_metrics(W.ground_truth_record(f))
    assert a == pytest.approx(b)
    assert f.info["frame_heading"] == pytest.approx(w.ego_heading0)


def test_windows_round_trip(tmp_path):
    ws = {"train": [window(), window(t0=1.0)], "test": [rww.to_window_frame(window(heading=1.0))]}
    rww.save_windows(tmp_path / "w.npz", ws)
    back = rww.load_windows(tmp_path / "w.npz")
    assert list(back) == ["train", "test"] and len(back["train"]) == 2
    for a, b in zip(ws["train"] + ws["test"], back["train"] + back["test"], strict=True):
        for name in ("t", "ego_xy", "peds_xy", "peds_present", "peds_id", "goal"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        assert (a.ego_heading0, a.t_start, a.scene, a.info) == (
            b.ego_heading0,
            b.t_start,
            b.scene,
            b.info,
        )


def test_each_window_is_replayed_with_the_limits_of_the_robot_that_drove_it():
    hsr, jackal = window(robot="HSR"), window(robot="Jackal", seed=1)
    assert rwr.replay_world(hsr).v_max == 0.5 and rwr.replay_world(jackal).a_max == 1.4
    seen = []

    def policy_for(ws):
        seen.append([w.info["robot"] for w in ws])
        return FollowRecorded(ws)

    records = rwr.evaluate_policy(policy_for, [hsr, jackal, window(robot="HSR", seed=2)], LIMIT)
    assert seen == [["HSR", "HSR"], ["Jackal"]] and len(records) == 3
    speeds = [r.robot_vel[:, 0].max() for r in records]
    assert speeds[0] <= 0.5 + 1e-9 and speeds[2] <= 0.5 + 1e-9  # the HSR's limit, in order
    with pytest.raises(ValueError, match="v_max"):
        rwr.replay_world(replace(hsr, info={}))


def test_replaying_the_recorded_path_reproduces_the_ground_truth_metrics():
    test = [
        rww.to_window_frame(window(heading=h, side=s, seed=i, robot="Jackal"))
        for i, (h, s) in enumerate(((0.0, 1.0), (1.5, 0.7), (-2.5, 1.5)))
    ]
    records = rwr.evaluate_policy(FollowRecorded, test, LIMIT)
    for rec, w, gt in zip(records, test, rwr.ground_truth_records(test, LIMIT), strict=True):
        a, b = metrics.episode_metrics(rec), metrics.episode_metrics(gt)
        assert a["success"] == b["success"] == 1.0 and a["collisions"] == b["collisions"]
        assert a["mdtp"] == pytest.approx(b["mdtp"], abs=0.05)
        assert a["navigation_time"] == pytest.approx(b["navigation_time"], abs=0.5)
        # the replayed people are the recorded ones at every control step
        k = np.rint(rec.t * 20).astype(int)
        np.testing.assert_allclose(rec.ped_pos, w.peds_xy[k, : w.n_peds], atol=1e-9)


def test_reference_rows_of_a_clip_through_the_pipeline(tmp_path):
    """A clip's Ground Truth scores 100 % success; the Straight line enters the personal zone
    of the person standing on its line, Stand still never arrives."""
    from tests.test_navwareset_clips import clip_tracks, detour_robot, standing

    (w,) = C.clip_windows(clip_tracks(tmp_path, detour_robot(), standing((2.0, 0.0))))
    w = rww.to_window_frame(replace(w, info=w.info | {"v_max": 1.3, "a_max": 1.4}))
    split = {"test": [w], rww.REFERENCE_SPLIT: [w]}
    rows = rwr.reference_records(split, LIMIT, "Ground Truth, other")
    assert list(rows) == ["Straight line", "Stand still", "Ground Truth", "Ground Truth, other"]
    assert metrics.aggregate(rows["Ground Truth"])["success"] == 100.0
    assert metrics.pzic(rows["Ground Truth"][0]) == 0
    assert metrics.pzic(rows["Straight line"][0]) >= 1
    assert metrics.success(rows["Straight line"][0])
    assert not metrics.success(rows["Stand still"][0])


def test_missing_data_names_the_fetch_command_and_writes_nothing(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    cfg = RealWorldConfig(sources=(ToySource(),))
    with pytest.raises(FileNotFoundError) as err:
        rwe.run_experiment(cfg, Layout(out), Layout(out).real_world_data, n_runs=1, progress=False)
    assert "python -m socialnav_lib.real_world fetch --dest" in str(err.value)
    assert f"--dest {Layout(out).real_world_data}" in str(err.value)
    assert list(out.iterdir()) == []


def toy_layout(root: Path) -> Layout:
    """A project root whose fetched data are the toy source's one input file."""
    layout = Layout(root)
    layout.real_world_data.mkdir(parents=True)
    (layout.real_world_data / "toy.txt").write_text("toy")
    return layout


def tiny_cfg(**source) -> RealWorldConfig:
    return RealWorldConfig(
        sources=(ToySource(**source),),
        gfae=GFAEConfig(hidden=8, decoder_hidden=8, max_epochs=1, patience=1),
        gfae_max_graphs=50,
        cnmp=CNMPConfig(hidden=8, iterations=4, eval_every=2, n_val_tasks=8, time_horizon=10.0),
        bc=BCConfig(hidden=8, epochs=1),
    )


def test_the_stage_runs_folds_and_writes_format_2_results(tmp_path):
    layout = toy_layout(tmp_path)
    out = rwe.run_experiment(
        tiny_cfg(), layout, layout.real_world_data, n_runs=2, workers=1, progress=False
    )
    outcome = out["toy"]
    assert outcome.rows == [
        "BC",
        "GE+CNMP",
        "Straight line",
        "Stand still",
        "Ground Truth",
        "Ground Truth, other",
    ]
    res = rwres.results_json(outcome, seconds=3.0)
    assert res["format"] == 2 and res["n_runs"] == 2 and res["n_test_windows"] == 2
    assert res["interval_of"] == rwres.INTERVAL_OF == report_tables.INTERVAL_OF
    for row in res["rows"]:
        assert set(res["methods"][row]) == set(metrics.METRIC_KEYS)
        assert all(len(v) == 2 for v in res["methods"][row].values())
        lo, hi = res["intervals"][row]["mdtp"]
        assert lo <= np.mean(res["methods"][row]["mdtp"]) <= hi
    assert res["methods"]["Ground Truth"]["success"] == [100.0, 100.0]
    assert res["folds"][1] == {
        "run": 1,
        "test_scenes": ["toy_1"],
        "n_train": 2,
        "n_val": 1,
        "n_test": 1,
        "n_reference": 1,
    }
    assert res["robots"] == {
        "HSR": {"v_max": 0.5, "a_max": 0.4},
        "Jackal": {"v_max": 1.0, "a_max": 1.4},
    }
    assert res["rules"]["time_limit"] == LIMIT and res["rules"]["min_travel"] == 1.5
    check = res["ground_truth_check"]  # every window's MDTP is 1 m: no difference
    assert (
        check["mdtp"]["difference"] == pytest.approx(0.0, abs=1e-12) and not check["mdtp"]["better"]
    )
    assert RealWorld.from_json(res).to_json() == res  # every field of the results class
    windows, records = rwres.samples(outcome, 1)
    assert list(records) == ["BC", "GE+CNMP", "Straight line"] and len(windows) == 1


def test_the_stage_writes_what_it_returns_and_its_figure(tmp_path, capsys, monkeypatch):
    layout = toy_layout(tmp_path)
    profile = replace(get_profile("smoke"), real_world=tiny_cfg(), n_runs=2, workers=1)
    figures, save = [], common.save_figure
    monkeypatch.setattr(
        common, "save_figure", lambda fig, path: figures.append(fig) or save(fig, path)
    )
    results = real_world_stage.run(profile, layout, seed=1, data_dir=layout.real_world_data)
    (fig,) = figures  # Fig. 6: its words are the tables', its fold count the data's
    assert fig.get_suptitle().endswith("(2 folds by scene)") and "5 folds" not in fig.get_suptitle()
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "Ground Truth (recorded ego)" in labels and not any("demonstration" in x for x in labels)
    bottom = fig.axes[-1]
    assert bottom.get_xlabel() == "x [m] (window frame)"
    assert list(results.datasets) == ["toy"]
    r = results.datasets["toy"]
    path = layout.results(RealWorld.file_of("toy"))
    assert path.name == "real_world_toy.json"
    assert RealWorld.read(layout, path.name) == r
    assert json.loads(path.read_text()) == r.to_json()
    assert (r.dataset_name, r.n_runs, r.rows[:2]) == ("Toy", 2, ["BC", "GE+CNMP"])
    assert r.methods["Ground Truth"]["success"] == [100.0, 100.0]
    assert real_world_stage.figure_path(layout, "toy").stat().st_size > 0
    assert f"wrote {path}" in capsys.readouterr().out
    again = real_world_stage.run(profile, layout, seed=1, data_dir=layout.real_world_data)
    assert replace(again.datasets["toy"], seconds=r.seconds) == r  # every job cached


def test_samples_follow_the_rule_widest_spread_of_the_paths_first_then_by_time():
    test = [window(t0=t, seed=i) for i, t in enumerate((2.0, 1.0, 0.0))]
    straight = rwr.ground_truth_records(test, LIMIT)
    pose = straight[1].robot_pose.copy()
    pose[:, 1] += 2.0
    apart = replace(straight[1], robot_pose=pose)  # BC 2 m beside the others on window 1
    records = {m: [straight] for m in rwres.SAMPLE_ROWS}
    records["BC"] = [[straight[0], apart, straight[2]]]
    outcome = rwe.DatasetOutcome("toy", ToySource(), {}, [{"test": test}], records, [])
    windows, shown = rwres.samples(outcome, 2)
    assert [w.info["scene"] for w in windows] == ["toy_1", "toy_0"]  # widest first, then scene
    assert shown["BC"][0] is apart


def test_path_spread_is_the_mean_widest_gap_with_ended_paths_held():
    rec = rwr.ground_truth_records([window(t0=0.0, seed=0)], LIMIT)[0]
    pose = rec.robot_pose.copy()
    pose[:, 0] += 3.0
    assert rwres.path_spread([rec]) == 0.0
    assert rwres.path_spread([rec, replace(rec, robot_pose=pose)]) == pytest.approx(3.0)
    short = SimpleNamespace(robot_pose=rec.robot_pose[:1])  # an episode of one step: held
    gaps = np.linalg.norm(rec.robot_pose[:, :2] - rec.robot_pose[0, :2], axis=1)
    assert rwres.path_spread([rec, short]) == pytest.approx(gaps.mean())


def test_jobs_are_cached_and_resumable(tmp_path):
    parts = ToySource().parts(None, False)
    (tmp_path / "windows").mkdir()
    rww.save_windows(tmp_path / "windows" / rww.WINDOWS_FILE, parts)
    paths = {"toy": tmp_path / "windows" / rww.WINDOWS_FILE}
    cfg = tiny_cfg()
    with pytest.raises(ValueError, match="n_runs: expected 1..2"):
        rwe.make_jobs(cfg, paths, tmp_path / "cache", n_runs=3)
    jobs = rwe.make_jobs(cfg, paths, tmp_path / "cache", n_runs=1, seed=3)
    assert [(j.method, j.run, j.seed) for j in jobs] == [("GE+CNMP", 0, 3000), ("BC", 0, 3000)]
    assert not any(j.cached() for j in jobs)
    first = rwe.run_jobs(jobs, workers=1, progress=False)
    assert [r["computed"] for r in first] == [["gfae", "train", "eval"], ["train", "eval"]]
    assert all(j.cached() for j in jobs)
    again = rwe.run_jobs(jobs, workers=1, progress=False)
    assert [r["computed"] for r in again] == [[], []]
    for a, b in zip(first, again, strict=True):
        assert (
            a["train_artefact"] == b["train_artefact"] and a["eval_artefact"] == b["eval_artefact"]
        )
    records = load_records(Path(first[0]["eval_artefact"]) / RECORDS_FILE)
    assert len(records) == 1 and {r.method for r in records} == {"GE+CNMP"}
    # another source setting is another job
    other = rwe.make_jobs(tiny_cfg(scale=5.0), paths, tmp_path / "cache", 1, seed=3)
    done = rwe.run_jobs(other, workers=1, progress=False)
    assert [r["computed"] for r in done] == [["gfae", "train", "eval"], ["train", "eval"]]


@pytest.mark.skipif(not HAVE_DATA, reason=f"real data not fetched: {rf.FETCH_COMMAND}")
def test_navwareset_folds_on_the_fetched_clips():
    source = C.NavWareSetSource()
    parts = source.parts(DATA, progress=False)
    assert len(parts) == 34
    seen = set()
    for r in range(source.n_folds):
        split = source.split(parts, r)
        scenes = {k: {w.info["scene"] for w in v} for k, v in split.items()}
        assert not (scenes["train"] & scenes["test"]) and not (scenes["val"] & scenes["test"])
        assert all(w.info["interaction"] and w.info["compliant"] for w in split["test"])
        assert all(not w.info["compliant"] for w in split[rww.REFERENCE_SPLIT])
        seen |= scenes["test"]
    assert len(seen) == 15  # every compliant scene is tested once
    speeds = {w.info["robot"]: w.info["v_max"] for ws in parts.values() for w in ws}
    assert 0.3 < speeds["HSR"] < 0.6 and 0.8 < speeds["Jackal"] < 1.3


def test_a_user_scores_a_checkpoint_on_a_folder_of_clips_in_both_formats(tmp_path, capsys):
    from socialnav_lib import score_clips
    from tests.test_navwareset_clips import detour_robot, standing, write_long, write_wide

    parts = ToySource().parts(None, False)
    (tmp_path / "windows").mkdir()
    rww.save_windows(tmp_path / "windows" / rww.WINDOWS_FILE, parts)
    jobs = rwe.make_jobs(
        tiny_cfg(), {"toy": tmp_path / "windows" / rww.WINDOWS_FILE}, tmp_path / "cache", 1
    )
    ge_cnmp = rwe.run_jobs(jobs, workers=1, progress=False)[0]["train_artefact"]
    clips = tmp_path / "clips"
    write_long(clips / "a.csv", detour_robot(), {1: standing((2.0, 0.0))})
    five = np.stack([standing((2.0, 0.0))] + [standing((9.0, 9.0 + k)) for k in range(4)], axis=1)
    write_wide(clips / "b.csv", detour_robot(), five)
    out = tmp_path / "scores.json"
    argv = ["--checkpoint", ge_cnmp, "--clips", str(clips), "--robot", "Jackal", "--out", str(out)]
    argv += ["--v-max", "1.3", "--a-max", "1.4"]  # a constant-speed clip has no acceleration
    assert score_clips.main(argv) == 0
    printed = capsys.readouterr().out
    assert "2 windows from" in printed and "| GE+CNMP |" in printed
    scores = json.loads(out.read_text())
    assert set(scores) == {"n_windows", "GE+CNMP", "Straight line", "Stand still", "Ground Truth"}
    assert scores["Ground Truth"]["success"]["mean"] == 100.0
    assert scores["Straight line"]["pzic"]["mean"] >= 1.0
    assert score_clips.main([*argv[:3], str(tmp_path / "none"), *argv[4:]]) == 2
    assert "no clip (*.csv) to score" in capsys.readouterr().err
