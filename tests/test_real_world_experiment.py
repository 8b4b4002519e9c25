"""The real-world stage (Table III): window frame, Ground Truth, replay evaluation, missing data,
results format, cached jobs. Tiny hand-made windows; the real data only where fetched."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from socialnav_lib import metrics
from socialnav_lib import real_world as rw
from socialnav_lib import real_world_experiment as rwe
from socialnav_lib import windows as W
from socialnav_lib.bc import BCConfig
from socialnav_lib.cnmp import CNMPConfig
from socialnav_lib.gfae import GFAEConfig
from socialnav_lib.records import load_records
from socialnav_lib.report_tables import real_world_runs, table_iii_section
from socialnav_lib.rollout import ReferencePath
from socialnav_lib.stats import load_paper_reference

CFG = rwe.RealWorldConfig()
DATA = Path(rw.DEFAULT_DEST)
HAVE_DATA = all(p.is_file() for p in rwe.scene_paths("navwareset", DATA))


def window(t0=0.0, heading=0.6, speed=0.47, side=1.2, seed=0) -> W.Window:
    """A 5 s window (20 Hz) of an ego walking straight at ``heading`` past 2 people: one
    walking beside it ``side`` m to its left, one coming the other way 2.5 m to its right."""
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
    return W.make_window(tracks, 0, t0)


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


def test_window_frame_is_rigid_and_keeps_the_metrics():
    w = window(heading=2.0)
    f = rwe.to_window_frame(w)
    np.testing.assert_allclose(f.ego_xy[0], 0.0, atol=1e-12)
    assert f.ego_heading0 == 0.0 and f.goal[1] == pytest.approx(0.0, abs=1e-9)  # goal on +x
    assert f.goal[0] == pytest.approx(np.linalg.norm(w.goal - w.ego_xy[0]))
    d = np.linalg.norm(w.peds_xy - w.ego_xy[:, None], axis=-1)
    np.testing.assert_allclose(np.linalg.norm(f.peds_xy - f.ego_xy[:, None], axis=-1), d)
    a = metrics.episode_metrics(W.ground_truth_record(w))
    b = metrics.episode_metrics(W.ground_truth_record(f))
    assert a == pytest.approx(b)
    assert f.info["frame_heading"] == pytest.approx(w.ego_heading0)


def test_ground_truth_of_a_collision_free_recording_succeeds_without_collisions():
    ws = [rwe.to_window_frame(window(heading=h, side=s)) for h, s in ((0.3, 1.2), (2.0, 0.8))]
    records = rwe.ground_truth_records(ws, CFG)
    agg = metrics.aggregate(records)
    assert agg["success"] == 100.0 and agg["collisions"] == 0.0
    mdtp = [metrics.mdtp(r) for r in records]
    assert mdtp == pytest.approx([1.2 - 0.2, 0.8 - 0.2], abs=1e-9)  # the walker beside, - r_ped
    assert records[0].thresholds.time_limit == CFG.time_limit == 10.0


@pytest.mark.skipif(not HAVE_DATA, reason=f"real data not fetched: {rw.FETCH_COMMAND}")
def test_navwareset_ground_truth_and_following_it_by_replay():
    cfg = replace(CFG, windows=W.WindowConfig(n_test=12))
    test = [
        rwe.to_window_frame(w)
        for w in W.dataset_windows("navwareset", DATA, cfg.windows, False)["test"]
    ]
    gt = [metrics.episode_metrics(r) for r in rwe.ground_truth_records(test, cfg)]
    assert all(m["success"] == 1.0 and m["collisions"] == 0.0 for m in gt)  # none recorded
    ep = [metrics.episode_metrics(r) for r in rwe.evaluate_policy(FollowRecorded(test), test, cfg)]
    assert [m["success"] for m in ep] == [m["success"] for m in gt]
    np.testing.assert_allclose([m["mdtp"] for m in ep], [m["mdtp"] for m in gt], atol=0.1)
    # collisions agree except where the recording itself comes within the tracking error
    # (0.1 m) of the collision distance r_robot (a person passing 0.28 m away in window 0)
    clear = [abs(m["mdtp"] - CFG.world.robot_radius) > 0.1 for m in gt]
    assert sum(clear) >= 10
    for c, a, b in zip(clear, ep, gt, strict=True):
        assert not c or a["collisions"] == b["collisions"]


def test_replaying_the_recorded_path_reproduces_the_ground_truth_metrics():
    test = [
        rwe.to_window_frame(window(heading=h, side=s, seed=i))
        for i, (h, s) in enumerate(((0.0, 1.0), (1.5, 0.7), (-2.5, 1.5)))
    ]
    records = rwe.evaluate_policy(FollowRecorded(test), test, CFG)
    for rec, w, gt in zip(records, test, rwe.ground_truth_records(test, CFG), strict=True):
        a, b = metrics.episode_metrics(rec), metrics.episode_metrics(gt)
        assert a["success"] == b["success"] == 1.0 and a["collisions"] == b["collisions"]
        assert a["mdtp"] == pytest.approx(b["mdtp"], abs=0.05)
        assert a["navigation_time"] == pytest.approx(b["navigation_time"], abs=0.5)
        # the replayed people are the recorded ones at every control step
        k = np.rint(rec.t * 20).astype(int)
        np.testing.assert_allclose(rec.ped_pos, w.peds_xy[k, : w.n_peds], atol=1e-9)


def test_missing_data_names_the_fetch_command_and_writes_nothing(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    with pytest.raises(FileNotFoundError) as err:
        rwe.run_experiment(CFG, out, data_dir=tmp_path / "no_data", n_runs=1, progress=False)
    assert "python -m socialnav_lib.real_world fetch --from ../shared/data" in str(err.value)
    assert str(tmp_path / "no_data") in str(err.value)
    assert list(out.iterdir()) == []


def test_windows_round_trip(tmp_path):
    ws = {"train": [window(), window(t0=1.0)], "test": [rwe.to_window_frame(window(heading=1.0))]}
    rwe.save_windows(tmp_path / "w.npz", ws)
    back = rwe.load_windows(tmp_path / "w.npz")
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


def fake_outcome(n_runs=5) -> rwe.DatasetOutcome:
    """GE+CNMP replays the recorded ego; BC's episodes are shifted 0.5 m towards people."""
    test = [rwe.to_window_frame(window(heading=h, side=1.5)) for h in (0.0, 1.0, 2.0)]
    gt = rwe.ground_truth_records(test, CFG)
    rng = np.random.default_rng(0)
    bc = []
    for _ in range(n_runs):
        shift = 0.5 + 0.05 * rng.random()  # closer to the walker on the left: smaller MDTP
        bc.append([replace(r, robot_pose=r.robot_pose + [0, shift, 0], method="BC") for r in gt])
    cnmp = [[replace(r, method="GE+CNMP") for r in gt]] * n_runs
    jobs = [
        {
            "method": m,
            "run": r,
            "parameter_count": 10,
            "train_seconds": 1.0,
            "eval_seconds": 0.5,
            "train_artefact": f"/c/t{m}{r}",
            "eval_artefact": f"/c/e{m}{r}",
        }
        for m in rwe.METHODS
        for r in range(n_runs)
    ]
    records = {"BC": bc, "GE+CNMP": cnmp, rwe.GROUND_TRUTH: [gt] * n_runs}
    return rwe.DatasetOutcome("navwareset", test, records, jobs)


def test_results_json_has_the_format_report_tables_reads(tmp_path):
    res = rwe.results_json(fake_outcome(), CFG, seconds=12.0)
    assert set(res["methods"]) == {"BC", "GE+CNMP", "Ground Truth"}
    for m in res["methods"].values():
        assert set(m) == set(metrics.METRIC_KEYS) and all(len(v) == 5 for v in m.values())
    assert res["n_runs"] == 5 and res["n_test_windows"] == 3 and res["time_limit"] == 10.0
    assert res["methods"]["Ground Truth"]["success"] == [100.0] * 5
    assert res["parameter_count"] == {"BC": 10, "GE+CNMP": 10}
    (path,) = rwe.write_results(tmp_path, {"navwareset": res})
    assert path == tmp_path / "data" / "results" / "real_world_navwareset.json"
    loaded = {path.name: json.loads(path.read_text())}
    runs = real_world_runs(loaded, "navwareset")
    np.testing.assert_allclose(runs["GE+CNMP"]["mdtp"], res["methods"]["GE+CNMP"]["mdtp"])
    section = table_iii_section(loaded, load_paper_reference())
    assert "3 test windows per run" in section
    table = rwe.table_iii(res)
    assert table.splitlines()[0].startswith("| Method | MDTP (m)")
    cnmp_row = next(line for line in table.splitlines() if line.startswith("| GE+CNMP"))
    assert cnmp_row.split("|")[2].strip().startswith("**")  # MDTP: significantly better
    assert "**" not in cnmp_row.split("|")[3]  # collisions: 0 for both, not significant
    assert "**" not in next(line for line in table.splitlines() if "Ground Truth" in line)


def tiny_cfg() -> rwe.RealWorldConfig:
    return replace(
        CFG,
        windows=W.WindowConfig(n_test=2),
        gfae=GFAEConfig(hidden=8, decoder_hidden=8, max_epochs=1, patience=1),
        gfae_max_graphs=50,
        cnmp=CNMPConfig(hidden=8, iterations=4, eval_every=2, n_val_tasks=8, time_horizon=10.0),
        bc=BCConfig(hidden=8, epochs=1),
    )


def test_jobs_are_cached_and_resumable(tmp_path):
    ws = {
        "train": [rwe.to_window_frame(window(heading=h, seed=i)) for i, h in enumerate((0, 1, 2))],
        "val": [rwe.to_window_frame(window(heading=-1.0))],
        "test": [rwe.to_window_frame(window(heading=h)) for h in (0.5, -2.0)],
    }
    (tmp_path / "windows").mkdir()
    rwe.save_windows(tmp_path / "windows" / rwe.WINDOWS_FILE, ws)
    paths = {"navwareset": tmp_path / "windows" / rwe.WINDOWS_FILE}
    cfg = replace(tiny_cfg(), datasets=("navwareset",))
    jobs = rwe.make_jobs(cfg, paths, tmp_path / "cache", n_runs=1, seed=3)
    assert [(j.method, j.run, j.seed) for j in jobs] == [("GE+CNMP", 0, 3), ("BC", 0, 3)]
    assert not any(rwe.job_cached(j) for j in jobs)
    first = rwe.run_jobs(jobs, workers=1, progress=False)
    assert [r["computed"] for r in first] == [["gfae", "train", "eval"], ["train", "eval"]]
    assert all(rwe.job_cached(j) for j in jobs)
    again = rwe.run_jobs(jobs, workers=1, progress=False)
    assert [r["computed"] for r in again] == [[], []]
    for a, b in zip(first, again, strict=True):
        assert (
            a["train_artefact"] == b["train_artefact"] and a["eval_artefact"] == b["eval_artefact"]
        )
    records = load_records(Path(first[0]["eval_artefact"]) / rwe.RECORDS_FILE)
    assert len(records) == 2 and {r.method for r in records} == {"GE+CNMP"}
    # another run seed is another job; evaluation settings change only the evaluation
    other = rwe.make_jobs(replace(cfg, time_margin=3.0), paths, tmp_path / "cache", 1, seed=3)
    done = rwe.run_jobs(other, workers=1, progress=False)
    assert [r["computed"] for r in done] == [["eval"], ["eval"]]
