"""NavWareSet robot clips: both CSV formats, malformed files, scene labels and folds, window
cutting (travel rule, interaction test, robot limits), the reference policies in replay."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from socialnav_lib.core.layout import Layout
from socialnav_lib.demos.reference_policies import StandStill, StraightLine
from socialnav_lib.real_world import fetch as rf
from socialnav_lib.real_world import navwareset as C
from socialnav_lib.real_world import navwareset_scenes as S
from socialnav_lib.real_world import readers as rw
from socialnav_lib.real_world.windows import ground_truth_record, window_to_config
from socialnav_lib.world import metrics
from socialnav_lib.world.rollout import rollout

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT / ".." / "shared" / "data"  # the local copy the nox sessions fetch from
T0_NS = 1730817548102506496  # a clip's first Unix time stamp [ns]
STEP_NS = 100_000_000  # 10 Hz


def stamps(n: int) -> list[int]:
    return [T0_NS + k * STEP_NS for k in range(n)]


def num(x) -> str:
    """A float written so that it reads back exactly."""
    return repr(float(x))


def write_wide(path: Path, robot: np.ndarray, people: np.ndarray) -> Path:
    """A wide-format clip: robot (T, 2) and five people (T, 5, 2), 10 Hz."""
    lines = [",".join(rw.WIDE_COLUMNS)]
    for ts, r, p in zip(stamps(len(robot)), robot, people, strict=True):
        lines.append(",".join([str(ts), num(r[0]), num(r[1]), "0.5", *map(num, p.ravel())]))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return path


def write_long(path: Path, robot: np.ndarray, people: dict[int, np.ndarray]) -> Path:
    """A long-format clip: robot (T, 2) and participants {id: (T, 2)}, one row each per stamp."""
    lines = [",".join(rw.LONG_COLUMNS)]
    for k, ts in enumerate(stamps(len(robot))):
        for pid, xy in people.items():
            x, y = robot[k]
            lines.append(f"{ts},{num(xy[k, 0])},{num(xy[k, 1])},{pid},{num(x)},{num(y)},0.5")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return path


def line_robot(speed: float, n: int = 51) -> np.ndarray:
    """(n, 2) robot driving along +x at ``speed`` [m/s], sampled at 10 Hz."""
    t = np.arange(n) * 0.1
    return np.c_[speed * t, np.zeros(n)]


def standing(xy, n: int = 51) -> np.ndarray:
    return np.repeat(np.asarray(xy, float)[None], n, axis=0)


# --------------------------------------------------------------------------- reader


def test_both_formats_read_to_the_same_table(tmp_path):
    rng = np.random.default_rng(3)
    robot = np.cumsum(rng.normal(0.03, 0.01, size=(30, 2)), axis=0)
    people = rng.uniform(-5, 5, size=(30, 5, 2))
    wide = rw.read_navwareset_clip(write_wide(tmp_path / "w" / "01_poses" / "a.csv", robot, people))
    by_id = {k + 1: people[:, k] for k in (3, 0, 4, 1, 2)}  # rows of a stamp in any order
    long = rw.read_navwareset_clip(write_long(tmp_path / "l" / "01_poses" / "b.csv", robot, by_id))
    for tracks in (wide, long):
        assert tracks.ego == 0 and tracks.dataset == "navwareset" and tracks.scene == "01_poses"
        np.testing.assert_array_equal(tracks.agent_ids, np.arange(6))
    np.testing.assert_array_equal(long.t, wide.t)
    np.testing.assert_array_equal(long.xy, wide.xy)
    np.testing.assert_array_equal(long.present, wide.present)
    assert wide.present.all()
    np.testing.assert_array_equal(wide.xy[:, 0], robot)  # the robot is agent 0
    np.testing.assert_array_equal(wide.xy[:, 1:], people)


def test_long_clip_keeps_its_one_participant_and_times_in_seconds_from_its_start(tmp_path):
    robot = line_robot(0.5, n=4)
    path = write_long(tmp_path / "c.csv", robot, {3: standing([1.0, 2.0], 4)})
    text = path.read_text().replace(str(T0_NS + 3 * STEP_NS), str(T0_NS + 250_000_001))
    path.write_text(text)  # an irregular last stamp: 0.250000001 s after the first
    tracks = rw.read_navwareset_clip(path, scene="scene_07")
    np.testing.assert_array_equal(tracks.agent_ids, [0, 3])
    np.testing.assert_allclose(tracks.t, [0.0, 0.1, 0.2, 0.250000001], rtol=0, atol=1e-15)
    assert tracks.scene == "scene_07" and tracks.present.all()
    np.testing.assert_array_equal(tracks.xy[:, 1], standing([1.0, 2.0], 4))


WIDE = ",".join(rw.WIDE_COLUMNS)
LONG = ",".join(rw.LONG_COLUMNS)


def wide_row(k: int, x2="3.0") -> str:
    return f"{T0_NS + k * STEP_NS},1.0,2.0,0.1,3.0,3.0,{x2},3.0," + ",".join(["4.0"] * 6)


def long_row(k: int, pid="2", robot_x="1.0", ts=None) -> str:
    return f"{ts or T0_NS + k * STEP_NS},3.0,3.0,{pid},{robot_x},2.0,0.1"


@pytest.mark.parametrize(
    ("lines", "row", "column"),
    [
        (["timestamp,a,b", "1,2,3"], 1, None),  # neither format
        ([WIDE.replace(",y5", ""), wide_row(0)], 1, "y5"),  # a participant column missing
        ([LONG.replace(",column", ""), long_row(0)], 1, None),  # no column: neither format
        ([LONG.replace(",robot_yaw_rad", ""), long_row(0)], 1, "robot_yaw_rad"),
        ([WIDE, wide_row(0), wide_row(1, x2="abc")], 3, "x2"),  # non-numeric field
        ([WIDE, wide_row(0), wide_row(1, x2="inf")], 3, "x2"),
        ([WIDE, wide_row(0), wide_row(1), wide_row(1)], 4, "timestamp"),  # time repeated
        ([LONG, long_row(0), long_row(2), long_row(1)], 4, "timestamp"),  # time goes back
        ([LONG, long_row(0), long_row(0, pid="3"), long_row(0)], 4, "timestamp"),  # twice
        ([LONG, long_row(0), long_row(1, pid="7")], 3, "column"),  # no participant 7
        ([LONG, long_row(0), long_row(0, pid="3", robot_x="1.5")], 3, "robot_x"),
        ([LONG, long_row(0), long_row(1, ts="1.5e")], 3, "timestamp"),
    ],
)
def test_malformed_clip_is_rejected_naming_file_row_and_column(tmp_path, lines, row, column):
    path = tmp_path / "01_poses" / "track.csv"
    path.parent.mkdir()
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ValueError) as err:
        rw.read_navwareset_clip(path)
    message = str(err.value)
    assert str(path) in message and f"row {row}" in message
    if column is not None:
        assert repr(column) in message or f"['{column}']" in message


def test_a_clip_of_one_time_stamp_is_rejected(tmp_path):
    path = tmp_path / "c.csv"
    path.write_text(f"{LONG}\n{long_row(0)}\n{long_row(0, pid='3')}\n")
    with pytest.raises(ValueError, match="at least 2 distinct time samples"):
        rw.read_navwareset_clip(path)


# --------------------------------------------------------------------------- sources


def test_sources_pin_the_481_clips_at_the_public_commit():
    tracks = [s for s in rf.load_sources() if s.path.startswith(rw.TRACKS_DIR + "/")]
    assert len(tracks) == 481
    assert {s.path.split("/")[1] for s in tracks} == {
        lab.folder.split("/")[1] for lab in S.SCENE_LABELS.values()
    }
    for s in tracks:
        assert s.repo == "anr-navware/NavWareSet-Quant"
        assert s.commit == "3c10aa8b43dfc8588fafc465b62ee21a45c03d6a"
        assert s.repo_path == "selected_tracks/" + s.path.removeprefix(rw.TRACKS_DIR + "/")
        assert len(s.sha256) == 64 and s.size > 0


@pytest.mark.skipif(not (SHARED / rw.TRACKS_DIR).is_dir(), reason="shared clips not present")
def test_every_shared_clip_is_pinned_and_the_labels_are_the_readme_table():
    on_disk = {p.relative_to(SHARED).as_posix() for p in (SHARED / rw.TRACKS_DIR).glob("*/*.csv")}
    assert on_disk == {s.path for s in rf.load_sources() if s.path.startswith(rw.TRACKS_DIR)}
    readme = (SHARED / rw.TRACKS_DIR / "README.md").read_text()
    cells = {}
    for line in readme.splitlines():
        parts = [p.strip() for p in line.strip().strip("|").split("|")]
        if len(parts) == 5 and parts[0] in S.SCENARIOS:
            cells[parts[0]] = [tuple(int(n) for n in re.findall(r"\d+", p)) for p in parts[1:]]
    assert len(cells) == 5
    for scenario, row in cells.items():
        for (robot, compliant), scenes in zip(S._README_COLUMNS, row, strict=True):
            for n in scenes:
                assert S.SCENE_LABELS[n] == S.SceneLabel(n, scenario, robot, compliant)
    assert sum(len(s) for row in cells.values() for s in row) == len(S.SCENE_LABELS) == 34


# --------------------------------------------------------------------------- labels, folds


def test_labels_and_clip_listing(tmp_path):
    assert S.compliant_scenes("HSR") == (1, 2, 3, 5, 6, 28, 31)
    assert S.compliant_scenes("Jackal") == (15, 16, 17, 19, 20, 41, 43, 46)
    assert S.SCENE_LABELS[13] == S.SceneLabel(13, "Circular Crossing", "HSR", False)
    assert S.SCENE_LABELS[1].name == "scene_01"
    with pytest.raises(ValueError, match="unknown NavWareSet scene 4"):
        S.scene_label(4)
    with pytest.raises(FileNotFoundError, match="fetch --dest"):
        S.scene_clips(1, tmp_path)
    folder = tmp_path / S.SCENE_LABELS[1].folder
    for name in ("track_b.csv", "track_a.csv"):
        write_long(folder / name, line_robot(0.3), {1: standing([0.0, 5.0])})
    (folder / "notes.txt").write_text("not a clip")
    assert [p.name for p in S.scene_clips(1, tmp_path)] == ["track_a.csv", "track_b.csv"]
    clips = S.load_clips(1, tmp_path, verify=False)
    assert [c.scene for c in clips] == ["scene_01", "scene_01"]
    with pytest.raises(ValueError, match="no pinned checksum"):
        S.load_clips(1, tmp_path)  # hand-made files are not the published ones


def test_folds_never_share_a_scene_and_each_holds_compliant_scenes_of_both_robots():
    folds = S.scene_folds()
    assert folds == S.scene_folds()  # deterministic
    flat = [n for f in folds for n in f]
    assert len(folds) == 5 and len(flat) == len(set(flat))
    assert sorted(flat) == sorted(S.compliant_scenes())
    for fold in folds:
        labels = [S.SCENE_LABELS[n] for n in fold]
        assert len(fold) == 3 and all(lab.compliant for lab in labels)
        assert {lab.robot for lab in labels} == set(S.ROBOTS)
        strata = [(lab.scenario, lab.robot) for lab in labels]
        assert len(set(strata)) == len(strata)  # no stratum twice in a fold
    with pytest.raises(ValueError, match="n_folds"):
        S.scene_folds(16)


@pytest.mark.parametrize("r", range(5))
def test_fold_split_trains_on_the_other_folds_less_one_validation_scene_per_robot(r):
    folds = S.scene_folds()
    split = S.fold_split(r, folds)
    assert split.test == folds[r]
    parts = (split.train, split.val, split.test)
    assert sorted(n for p in parts for n in p) == sorted(S.compliant_scenes())
    assert sum(map(len, parts)) == len({n for p in parts for n in p})  # disjoint
    assert sorted(S.SCENE_LABELS[n].robot for n in split.val) == ["HSR", "Jackal"]
    assert set(split.val) <= {n for j, f in enumerate(folds) if j != r for n in f}


# --------------------------------------------------------------------------- windows


def clip_tracks(tmp_path, robot, person, name="c.csv") -> rw.Tracks:
    return rw.read_navwareset_clip(write_long(tmp_path / name, robot, {1: person}))


@pytest.mark.parametrize(("speed", "kept"), [(0.28, 0), (0.32, 1)])  # 1.4 m / 1.6 m in 5 s
def test_a_window_is_kept_only_if_the_robot_travels_1_5_m(tmp_path, speed, kept):
    tracks = clip_tracks(tmp_path, line_robot(speed), standing([0.0, 5.0]))
    assert C.window_starts(tracks.duration, C.ClipWindowConfig().windows).tolist() == [0.0]
    windows = C.clip_windows(tracks)
    assert len(windows) == kept
    for w in windows:
        assert w.t.shape == (101,) and w.peds_xy.shape == (101, 10, 2)
        np.testing.assert_allclose(w.goal, [5 * speed, 0.0])
        assert w.info["clip"] == "c.csv" and w.info["mean_speed"] == pytest.approx(speed)


def test_window_starts_are_1s_apart_and_inside_the_clip():
    cfg = C.ClipWindowConfig().windows
    assert C.window_starts(7.3, cfg).tolist() == [0.0, 1.0, 2.0]
    assert C.window_starts(4.95, cfg).tolist() == []


def detour_robot(n: int = 51) -> np.ndarray:
    """(n, 2) robot going from (0, 0) to (4, 0) via (2, 2.5) at 1.28 m/s, 10 Hz: it passes a
    person standing at (2, 0) 1.56 m away, outside the personal zone."""
    t = np.arange(n) * 0.1
    up = np.c_[0.8 * t, t]
    down = np.c_[2 + 0.8 * (t - 2.5), 2.5 - (t - 2.5)]
    return np.where((t <= 2.5)[:, None], up, down)


@pytest.mark.parametrize(("person", "interaction"), [((2.0, 0.0), True), ((2.0, -3.0), False)])
def test_a_person_on_the_straight_line_makes_an_interaction_window(tmp_path, person, interaction):
    tracks = clip_tracks(tmp_path, detour_robot(), standing(person))
    (w,) = C.clip_windows(tracks)
    assert C.mean_speed(w) == pytest.approx(np.hypot(0.8, 1.0))
    assert w.info["interaction"] is interaction == C.is_interaction(w)
    gt = ground_truth_record(w, 0.1, C.ClipWindowConfig().thresholds)
    assert metrics.pzic(gt) == 0  # the recorded robot itself keeps out of the personal zone


def test_the_straight_line_policy_enters_the_personal_zone_of_the_standing_person(tmp_path):
    cfg = C.ClipWindowConfig()
    (w,) = C.clip_windows(clip_tracks(tmp_path, detour_robot(), standing((2.0, 0.0))))
    limits = C.RobotLimits("Jackal", v_max=1.0, a_max=1.0, n_clips=1, percentile=95.0)
    world, configs = limits.world(), [window_to_config(w)]
    straight = rollout(
        world, configs, StraightLine([C.mean_speed(w)]), time_limit=cfg.time_limit, progress=False
    )[0]
    assert metrics.pzic(straight) >= 1 and metrics.mdtp(straight) < 0.2
    assert straight.info == {"speed": pytest.approx(C.mean_speed(w))}
    still = rollout(world, configs, StandStill(), time_limit=cfg.time_limit, progress=False)[0]
    assert metrics.pzic(still) == 0 and not metrics.success(still)
    assert still.t[-1] == pytest.approx(cfg.time_limit) == 7.5


def test_straight_line_rejects_a_speed_per_environment_of_the_wrong_length():
    with pytest.raises(ValueError, match="2 speeds for 1 environments"):
        StraightLine([0.5, 0.6]).reset([object()], None)
    with pytest.raises(ValueError, match="speed"):
        StraightLine(-1.0)


def test_the_recorded_robot_of_a_clip_scored_as_ground_truth_succeeds(tmp_path):
    cfg = C.ClipWindowConfig()
    tracks = clip_tracks(tmp_path, line_robot(0.4, n=81), standing([1.0, 1.5], n=81))
    windows = C.clip_windows(tracks, cfg)
    assert [w.t_start for w in windows] == [0.0, 1.0, 2.0, 3.0]
    for w in windows:
        rec = ground_truth_record(w, 0.1, cfg.thresholds)
        assert metrics.success(rec) and rec.thresholds.time_limit == 7.5
        assert metrics.navigation_time(rec) == pytest.approx(3.2)  # 1.25 m at 0.4 m/s: 3.125 s


def test_robot_limits_are_the_95th_percentiles_of_a_known_speed_profile(tmp_path):
    t = np.arange(101) * 0.1  # 10 s: 0.5 m/s^2 from rest for 2 s, then 1 m/s
    x = np.where(t <= 2.0, 0.25 * t**2, 1.0 + (t - 2.0))
    tracks = clip_tracks(tmp_path, np.c_[x, np.zeros_like(t)], standing([0.0, 5.0], n=101))
    v, a = C.speed_and_acceleration(tracks)
    assert len(v) == 100 and len(a) == 95
    np.testing.assert_allclose(v[:3], [0.025, 0.075, 0.125])
    limits = C.robot_limits("HSR", [tracks])
    assert limits.v_max == pytest.approx(1.0) and limits.a_max == pytest.approx(0.5)
    world = limits.world()
    assert world.v_max == limits.v_max and world.a_max == limits.a_max and world.hall is None
    still = clip_tracks(tmp_path, standing([1.0, 1.0], n=101), standing([0.0, 5.0], n=101), "s")
    with pytest.raises(ValueError, match="positive limits"):
        C.robot_limits("HSR", [still])


# --------------------------------------------------------------------------- the real clips

DATA = Layout(ROOT).real_world_data


@pytest.mark.skipif(not (DATA / rw.TRACKS_DIR).is_dir(), reason=f"{DATA} holds no NavWareSet clips")
def test_smoke_the_fetched_clips_of_one_scene_per_robot():
    counts = C.scene_window_counts([1, 15], DATA, progress=False)
    for n, row in counts.items():
        assert row["clips"] == len(S.scene_clips(n, DATA)) and 0 < row["interaction"] <= row["kept"]
    (w, *_) = C.load_scene_windows(15, DATA)
    assert w.scene == "scene_15" and w.ego_id == 0 and C.travel(w) >= 1.5
