"""ETH/UCY window source: the keep rules on hand-made pedestrians, the interaction test, the
time blocks, leave-one-scene-out splits with their caps, config validation, the real scenes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from socialnav_lib.core.layout import Layout
from socialnav_lib.real_world import eth_ucy as E
from socialnav_lib.real_world import readers as rw
from socialnav_lib.real_world.windows import WindowConfig

ROOT = Path(__file__).resolve().parents[1]
DATA = Layout(ROOT).real_world_data


def make_tracks(xy, scene="hand_made", dt=0.1, present=None) -> rw.Tracks:
    """A hand-made ETH/UCY scene: agents' positions (T, A, 2) every ``dt`` s, no ego."""
    xy = np.asarray(xy, float)
    present = np.ones(xy.shape[:2], bool) if present is None else np.asarray(present, bool)
    t = np.arange(len(xy)) * dt
    xy = np.where(present[..., None], xy, np.nan)
    return rw.Tracks(t, np.arange(xy.shape[1]), xy, present, None, "eth_ucy", scene, "<memory>")


def walker(speed: float, y: float = 0.0, n: int = 51, dt: float = 0.1) -> np.ndarray:
    """(n, 2) pedestrian walking along +x at ``speed`` [m/s] from (0, y)."""
    t = np.arange(n) * dt
    return np.c_[speed * t, np.full(n, y)]


def standing(xy, n: int = 51) -> np.ndarray:
    return np.repeat(np.asarray(xy, float)[None], n, axis=0)


# --------------------------------------------------------------------------- keep rules


@pytest.mark.parametrize(
    ("speed", "kept"),
    [(0.28, False), (0.32, True), (0.78, True), (0.9, False)],  # 1.4, 1.6, 3.9, 4.5 m in 5 s
)
def test_an_ego_is_kept_only_if_it_travels_1_5_to_4_m(speed, kept):
    tracks = make_tracks(np.stack([walker(speed), standing([0.0, 5.0])], axis=1))
    windows = E.pedestrian_windows(tracks, "zara1")
    assert [w.ego_id for w in windows] == ([0] if kept else [])  # the standing one never moves
    for w in windows:
        assert w.t_start == 0.0 and w.dataset == "eth_ucy" and w.peds_present[:, 0].all()
        np.testing.assert_allclose(w.goal, [5 * speed, 0.0])
        assert w.info == {
            "scene": "hand_made",
            "part": "zara1",
            "robot": "pedestrian",
            "v_max": 0.8,
            "a_max": 1.0,
            "mean_speed": pytest.approx(speed),
            "interaction": False,
            "block": "other",  # a 5 s scene has no room for a training or validation block
        }


def test_an_ego_alone_or_absent_for_part_of_the_window_is_dropped():
    far = make_tracks(np.stack([walker(0.5), standing([0.0, 10.5])], axis=1))
    assert E.pedestrian_windows(far, "eth") == []  # nobody within 10 m
    present = np.ones((51, 2), bool)
    present[30:, 1] = False  # walker 1 leaves after 2.9 s: crowd, not an ego
    tracks = make_tracks(np.stack([walker(0.5), walker(0.5, y=3.0)], axis=1), present=present)
    (w,) = E.pedestrian_windows(tracks, "eth")
    assert w.ego_id == 0 and w.peds_present[:59, 0].all() and not w.peds_present[59:, 0].any()


@pytest.mark.parametrize(("person", "interaction"), [((2.0, 0.0), True), ((2.0, -3.0), False)])
def test_a_person_on_the_straight_line_makes_an_interaction_window(person, interaction):
    tracks = make_tracks(np.stack([walker(0.8), standing(person)], axis=1))
    (w,) = E.pedestrian_windows(tracks, "eth")
    assert w.info["interaction"] is interaction


# --------------------------------------------------------------------------- blocks


def test_blocks_leave_one_window_length_between_train_and_the_last_15_percent():
    cfg = E.EthUcyWindowConfig()
    # a 100 s scene: val from 85 s; train windows end by 80 s
    cases = {0.0: "train", 75.0: "train", 75.5: "other", 84.9: "other", 85.0: "val", 95: "val"}
    for t0, block in cases.items():
        assert E.block_of(t0, 100.0, cfg) == block


# --------------------------------------------------------------------------- splits


def pair_scene(scene: str) -> rw.Tracks:
    """40 s at 2.5 Hz: two pedestrians side by side 1 m apart (each other's interaction) and a
    third one 3 m aside of them (no interaction), all at 0.5 m/s."""
    n = 101
    people = [walker(0.5, y, n=n, dt=0.4) for y in (0.0, 1.0, 4.0)]
    return make_tracks(np.stack(people, axis=1), scene=scene, dt=0.4)


@pytest.fixture(scope="module")
def parts() -> dict:
    return {
        g: [w for s in ss for w in E.pedestrian_windows(pair_scene(s), g)]
        for g, ss in E.GROUPS.items()
    }


def test_hand_made_parts_hold_every_block(parts):
    for group, ws in parts.items():
        per_scene = 36 * 3  # starts 0..35 s, three egos
        assert len(ws) == per_scene * len(E.GROUPS[group])
        assert {w.info["part"] for w in ws} == {group}
        assert sum(w.info["interaction"] for w in ws) == len(ws) * 2 // 3
        blocks = [w.info["block"] for w in ws if w.scene == E.GROUPS[group][0]]
        assert blocks.count("train") == 25 * 3 and blocks.count("val") == 2 * 3  # to 29 s; 34 s on


@pytest.mark.parametrize("r", range(5))
def test_split_leaves_the_test_group_out_of_train_and_val(parts, r):
    source = E.EthUcySource()
    split = source.split(parts, r)
    assert split == source.split(parts, r)  # deterministic
    test_group = list(E.GROUPS)[r]
    for name in ("train", "val"):
        assert split[name] and all(w.info["part"] != test_group for w in split[name])
        assert all(w.info["block"] == name for w in split[name])
    assert {w.info["part"] for w in split["train"]} == set(E.GROUPS) - {test_group}
    assert split["test"] and all(w.info["part"] == test_group for w in split["test"])
    assert all(w.info["interaction"] for w in split["test"])
    assert len(split["test"]) == sum(w.info["interaction"] for w in parts[test_group])
    for scene in {w.scene for w in split["val"]}:  # train and val windows >= 5 s apart
        train_end = max(w.t_start + 5.0 for w in split["train"] if w.scene == scene)
        val_start = min(w.t_start for w in split["val"] if w.scene == scene)
        assert val_start - train_end >= 5.0
    info = source.fold_info(parts, r)
    assert info["test_scenes"] == list(E.GROUPS[test_group]) and info["run"] == r
    assert not set(info["train_scenes"]) & set(info["test_scenes"])
    assert info["reference_scenes"] == []


def test_split_caps_are_respected_and_evenly_spread(parts):
    cfg = E.EthUcyWindowConfig(max_train_per_group=10, max_val_per_group=4, max_test=7)
    split = E.EthUcySource(cfg).split(parts, 2)  # test on univ, its 2 scenes
    for name, cap in (("train", 10), ("val", 4)):
        per_group = [sum(w.info["part"] == g for w in split[name]) for g in E.GROUPS if g != "univ"]
        assert per_group == [cap] * 4
    test = split["test"]
    assert len(test) == 7 and [w.scene for w in test[:1] + test[-1:]] == [
        "students001",
        "students003",
    ]
    assert test[0].t_start == 0.0 and test[-1].t_start == 35.0  # the ends of the ordered list


def test_source_checks_its_run_and_parts(parts):
    source = E.EthUcySource()
    assert (source.name, source.n_folds, source.scale, source.reference) == (
        "eth_ucy",
        5,
        4.0,
        None,
    )
    with pytest.raises(ValueError, match="run r"):
        source.split(parts, 5)
    with pytest.raises(ValueError, match="parts: expected the groups"):
        source.split({g: ws for g, ws in parts.items() if g != "eth"}, 0)
    files = source.input_files("root")
    assert len(files) == 6 and files[2] == Path("root") / rw.SCENES["students001"].path


# --------------------------------------------------------------------------- config


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"min_travel": 0.0}, "min_travel"),
        ({"min_travel": 4.5}, "min_travel"),  # above max_ego_speed * duration = 4 m
        ({"val_fraction": 1.0}, "val_fraction"),
        ({"val_fraction": 0.0}, "val_fraction"),
        ({"max_train_per_group": 0}, "max_train_per_group"),
        ({"max_val_per_group": 2.5}, "max_val_per_group"),
        ({"max_test": True}, "max_test"),
        ({"time_factor": -1.0}, "time_factor"),
    ],
)
def test_config_errors_name_the_field(kwargs, name):
    with pytest.raises(ValueError, match=f"EthUcyWindowConfig.{name}"):
        E.EthUcyWindowConfig(**kwargs)


def test_config_defaults_and_derived_values():
    cfg = E.EthUcyWindowConfig()
    assert cfg.windows == WindowConfig() and cfg.max_travel == 4.0
    assert cfg.time_limit == 7.5 == cfg.thresholds.time_limit


# --------------------------------------------------------------------------- the real scenes


@pytest.mark.skipif(
    not (DATA / rw.SCENES["crowds_zara01"].path).is_file(), reason=f"{DATA} holds no ETH/UCY data"
)
def test_smoke_the_windows_of_zara1_follow_the_rules():
    tracks = rw.load_scene("crowds_zara01", DATA)
    windows = E.pedestrian_windows(tracks, "zara1")
    assert windows and any(w.info["interaction"] for w in windows)
    assert {w.info["block"] for w in windows} <= set(E.BLOCKS)
    keys = [(w.t_start, w.ego_id) for w in windows]
    assert keys == sorted(keys)
    for w in windows:
        assert 1.5 <= np.linalg.norm(w.goal - w.ego_xy[0]) <= 4.0 and w.peds_present.any()
        assert w.t_start + 5.0 <= tracks.duration and w.ego_id not in w.peds_id
    assert all(p.is_file() for p in E.EthUcySource().input_files(DATA))
