"""Real-world data: readers, fetch with checksums, 20 Hz windows, crowd selection."""

from __future__ import annotations

import hashlib
import json
import math
import shutil
import subprocess
import sys
import urllib.error
from pathlib import Path

import numpy as np
import pytest

from socialnav_lib.core.layout import REPOSITORY, Layout
from socialnav_lib.real_world import fetch as rf
from socialnav_lib.real_world import readers as rw
from socialnav_lib.real_world import windows as W
from socialnav_lib.world.records import Thresholds

SHARED = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"
needs_shared = pytest.mark.skipif(not SHARED.is_dir(), reason=f"{SHARED} (shared data) not present")


def make_tracks(t, xy, present=None, ego=None, ids=None) -> rw.Tracks:
    """A hand-made scene: t (T,), xy (T, A, 2), present (T, A) (default: all)."""
    t, xy = np.asarray(t, float), np.asarray(xy, float)
    present = np.ones(xy.shape[:2], bool) if present is None else np.asarray(present, bool)
    xy = np.where(present[..., None], xy, np.nan)
    ids = np.arange(xy.shape[1]) if ids is None else np.asarray(ids)
    return rw.Tracks(t, ids, xy, present, ego, "test", "hand_made", "<memory>")


# --------------------------------------------------------------------------- resampling


def test_resample_keeps_positions_at_original_time_stamps():
    rng = np.random.default_rng(0)
    t = np.cumsum(np.r_[0.0, rng.uniform(0.07, 0.13, 40)])  # irregular ~10 Hz stamps
    xy = rng.normal(size=(41, 3, 2))
    present = np.ones((41, 3), bool)
    present[10:15, 1] = False  # a hole in agent 1's track
    present[30:, 2] = False  # agent 2 leaves
    tracks = make_tracks(t, xy, present)
    out, pres = W.resample(tracks, t)
    np.testing.assert_array_equal(pres, present)
    np.testing.assert_array_equal(out[present], xy[present])  # bit-exact
    assert np.isnan(out[~present]).all()


def test_resample_interpolates_linearly_and_never_extrapolates():
    t = np.array([0.0, 0.1, 0.3])
    xy = np.array([[[0.0, 0.0]], [[1.0, 2.0]], [[3.0, 2.0]]])
    tracks = make_tracks(t, xy)
    out, pres = W.resample(tracks, np.array([0.05, 0.2, 0.25, 0.3, 0.31, -0.01]))
    np.testing.assert_allclose(out[:4, 0], [[0.5, 1.0], [2.0, 2.0], [2.5, 2.0], [3.0, 2.0]])
    assert pres[:, 0].tolist() == [True, True, True, True, False, False]


def test_window_grid_is_5s_at_20hz():
    cfg = W.WindowConfig()
    assert cfg.n_steps == 101
    np.testing.assert_allclose(np.diff(cfg.times), 0.05)
    assert cfg.times[-1] == pytest.approx(5.0)


# --------------------------------------------------------------------------- crowd selection


def crowd_scene(seed=1, T=51, n=14):
    """Ego walking along +x, n humans wandering around it at 0..15 m (10 Hz)."""
    rng = np.random.default_rng(seed)
    t = np.arange(T) * 0.1
    ego = np.c_[0.4 * t, np.zeros(T)]
    start = rng.uniform(-12, 12, size=(n, 2))
    vel = rng.uniform(-1.0, 1.0, size=(n, 2))
    humans = start[None] + t[:, None, None] * vel[None]  # (T, n, 2)
    present = np.concatenate([np.ones((T, 1), bool), rng.uniform(size=(T, n)) > 0.1], axis=1)
    return make_tracks(t, np.concatenate([ego[:, None], humans], axis=1), present, ego=0)


def test_crowd_is_exactly_the_nearest_10_within_10m_at_known_distances():
    # 14 humans at known distances, standing still around a standing ego at the origin.
    d = np.array([0.5, 1, 2, 3, 4, 5, 6, 7, 8, 9.5, 9.9, 10.5, 12, 15])
    ang = np.linspace(0, 2 * np.pi, len(d), endpoint=False)
    pos = np.c_[d * np.cos(ang), d * np.sin(ang)]
    xy = np.repeat(np.concatenate([[[0.0, 0.0]], pos])[None], 2, axis=0)  # (2, 15, 2)
    ids = np.r_[100, 200 + np.arange(14)]
    tracks = make_tracks([0.0, 6.0], xy, ego=0, ids=ids)
    w = W.make_window(tracks, 0, 0.0)
    expected = set(200 + np.arange(10))  # the ten nearest; 9.9 m is the 11th within 10 m
    for k in range(len(w.t)):
        assert set(w.peds_id[k][w.peds_present[k]].tolist()) == expected
    assert w.peds_present.all()
    np.testing.assert_allclose(np.linalg.norm(w.peds_xy[0], axis=-1), d[:10])  # nearest first
    # with a 5 m radius only the humans at 0.5..5 m are kept, the other slots empty
    w5 = W.make_window(tracks, 0, 0.0, W.WindowConfig(crowd_radius=5.0))
    assert set(w5.peds_id[0][w5.peds_present[0]].tolist()) == set(200 + np.arange(6))
    assert not w5.peds_present[:, 6:].any() and (w5.peds_id[:, 6:] == -1).all()


def test_crowd_matches_brute_force_and_keeps_slot_identities():
    tracks = crowd_scene(n=14)
    cfg = W.WindowConfig()
    w = W.make_window(tracks, 0, 0.0, cfg)
    xy, present = W.resample(tracks, cfg.times)
    for k in range(len(w.t)):
        d = np.linalg.norm(xy[k, 1:] - xy[k, 0], axis=-1)
        ok = present[k, 1:] & (d <= 10.0)
        want = set((np.flatnonzero(ok)[np.argsort(d[ok])][:10] + 1).tolist())
        got = w.peds_id[k][w.peds_present[k]]
        assert set(got.tolist()) == want
        for slot in np.flatnonzero(w.peds_present[k]):  # positions are the person's positions
            np.testing.assert_allclose(w.peds_xy[k, slot], xy[k, w.peds_id[k, slot]])
    # a person in the crowd at consecutive steps keeps its slot
    for k in range(1, len(w.t)):
        for slot in np.flatnonzero(w.peds_present[k]):
            person = w.peds_id[k, slot]
            if person in w.peds_id[k - 1]:
                assert w.peds_id[k - 1, slot] == person
    assert np.isfinite(w.peds_xy).all()


def test_slots_change_person_only_across_an_empty_step_when_possible():
    chosen = [[1, 2], [1, 3], [1, 3], [3]]
    slots = W._assign_slots(chosen, 3)
    # 2 leaves at step 1 and 3 arrives: 3 takes slot 2 (empty before), not 2's slot 1
    assert slots.tolist() == [[1, 2, -1], [1, -1, 3], [1, -1, 3], [-1, -1, 3]]


# --------------------------------------------------------------------------- windows


def test_window_goal_heading_and_drop_rules():
    t = np.arange(61) * 0.1
    ego = np.c_[np.zeros(61), 0.5 * t]  # walks along +y at 0.5 m/s
    other = np.c_[np.full(61, 2.0), np.zeros(61)]
    tracks = make_tracks(t, np.stack([ego, other], axis=1), ego=0)
    w = W.make_window(tracks, 0, 0.5)
    np.testing.assert_allclose(w.goal, [0.0, 2.75])
    np.testing.assert_allclose(w.ego_xy[0], [0.0, 0.25])
    assert w.ego_heading0 == pytest.approx(math.pi / 2)
    assert W.keep_window(w)
    assert not W.keep_window(w, W.WindowConfig(min_displacement=3.0))  # moved 2.5 m
    assert not W.keep_window(w, W.WindowConfig(max_ego_speed=0.4))  # 0.5 m/s is too fast
    alone = W.make_window(tracks, 0, 0.5, W.WindowConfig(crowd_radius=1.0))  # nobody within 1 m
    assert not alone.peds_present.any() and not W.keep_window(alone)
    with pytest.raises(ValueError, match="not present over the whole window"):
        W.make_window(tracks, 0, 2.0)  # ends at 7 s > 6 s recorded


# --------------------------------------------------------------------------- simulator, GT


def straight_window(speed=0.5):
    t = np.arange(61) * 0.1
    ego = np.c_[speed * t, np.zeros(61)]
    peds = np.stack([np.c_[speed * t, np.full(61, 1.0)], np.c_[6 - 0.3 * t, np.full(61, -2.0)]], 1)
    present = np.ones((61, 3), bool)
    present[40:, 2] = False
    tracks = make_tracks(t, np.concatenate([ego[:, None], peds], axis=1), present, ego=0)
    return W.make_window(tracks, 0, 0.0)


def test_ground_truth_record_is_the_recorded_ego_until_arrival():
    from socialnav_lib.world import metrics

    w = straight_window(speed=0.5)  # 2.5 m in 5 s; within 0.75 m of g from t = 3.5 s
    rec = W.ground_truth_record(w)
    np.testing.assert_allclose(np.diff(rec.t), 0.1)
    assert rec.t[-1] == pytest.approx(3.5)
    np.testing.assert_allclose(rec.robot_pose[:, :2], w.ego_xy[::2][: len(rec.t)])
    np.testing.assert_allclose(rec.robot_pose[:, 2], 0.0, atol=1e-12)
    np.testing.assert_allclose(rec.robot_vel[:, 0], 0.5)
    assert rec.n_peds == 2 and rec.method == "Ground Truth"
    assert metrics.success(rec)
    assert metrics.mdtp(rec) == pytest.approx(1.0 - Thresholds().ped_radius)
    with pytest.raises(ValueError, match="multiple of the window step"):
        W.ground_truth_record(w, dt=0.07)


def test_window_to_config_replays_the_window_in_the_simulator():
    try:
        from socialnav_lib.world.sim import Simulator, WorldConfig
    except ImportError as exc:  # the simulator is built by another part of the project
        pytest.skip(f"socialnav_lib.world.sim not importable yet: {exc}")
    w = straight_window()
    config = W.window_to_config(w)
    assert config.scenario == 0 and config.n_peds == 2
    np.testing.assert_allclose(config.robot_start, w.ego_xy[0])
    np.testing.assert_allclose(config.robot_goal, w.goal)
    assert config.robot_heading == pytest.approx(0.0)
    world = WorldConfig(hall=None, n_max=10)
    sim = Simulator(world, [config])
    state = sim.reset()
    for step in range(31):
        k = round(state.t * 20)  # the window's 20 Hz sample at the simulator's time
        np.testing.assert_allclose(state.ped_pos[0, :2], w.peds_xy[k, :2], atol=1e-9)
        assert state.ped_mask[0, :2].tolist() == w.peds_present[k, :2].tolist()
        if step < 30:
            state = sim.step(state, np.zeros((1, 2)))


# --------------------------------------------------------------------------- malformed input


@pytest.mark.parametrize(
    ("lines", "row", "what"),
    [
        (["0\t1\t1.0\t2.0", "10\t1\t1.5"], 2, "expected 4 columns"),
        (["0\t1\t1.0\t2.0", "10\t1\tx\t2.0"], 2, "is not a number"),
        (["0\t1\t1.0\t2.0", "10\t1\tNaN\t2.0"], 2, "not finite"),
        (["0\t1\t1.0\t2.0", "10\t1\t1.0\t2.0", "0\t2\t1.0\t2.0"], 3, "must not decrease"),
        (["0\t1\t1.0\t2.0", "0\t1\t1.0\t2.5"], 2, "twice in frame"),
        (["0\t1\t1.0\t2.0", "10\t1.5\t1.0\t2.5"], 2, "column 'ped': 1.5 is not an integer"),
    ],
)
def test_eth_ucy_reader_rejects_malformed_rows(tmp_path, lines, row, what):
    path = tmp_path / "students003.txt"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ValueError, match=what) as err:
        rw.read_eth_ucy(path)
    assert str(path) in str(err.value) and f"row {row}" in str(err.value)


def test_readers_name_the_file_of_invalid_utf8_and_of_a_one_row_table(tmp_path):
    eth = tmp_path / "students003.txt"
    eth.write_bytes(b"0\t1\t1.0\t2.0\n10\t1\t1.0\t\xe92.0\n")
    with pytest.raises(ValueError, match="not UTF-8") as err:
        rw.read_eth_ucy(eth)
    assert str(eth) in str(err.value) and "row 2" in str(err.value)
    eth.write_text("0\t1\t1.0\t2.0\n0\t2\t3.0\t2.0\n")  # two people, one frame
    with pytest.raises(ValueError, match="at least 2 distinct time samples") as err:
        rw.read_eth_ucy(eth)
    assert str(eth) in str(err.value)


def test_obsmat_reader_rejects_nan_and_reads_time_from_frames(tmp_path):
    path = tmp_path / "obsmat.txt"
    good = ["780 1 8.0 0 3.0 1 0 0", "786 1 8.4 0 3.0 1 0 0", "792 1 8.8 0 3.0 1 0 0"]
    path.write_text("\n".join(good) + "\n")
    tracks = rw.read_obsmat(path, frames_per_step=6)
    np.testing.assert_allclose(tracks.t, [0.0, 0.4, 0.8])  # 6 frame numbers = 0.4 s
    np.testing.assert_allclose(tracks.xy[:, 0], [[8.0, 3.0], [8.4, 3.0], [8.8, 3.0]])
    path.write_text("\n".join([*good, "798 1 nan 0 3.0 1 0 0"]) + "\n")
    with pytest.raises(ValueError, match="row 4, column 'pos_x'"):
        rw.read_obsmat(path)


def test_missing_file_names_path_and_fetch_command(tmp_path):
    for read in (rw.read_eth_ucy, rw.read_obsmat, rw.read_navwareset_clip):
        with pytest.raises(FileNotFoundError) as err:
            read(tmp_path / "nope.txt")
        assert str(tmp_path / "nope.txt") in str(err.value)
        assert "python -m socialnav_lib.real_world fetch --dest" in str(err.value)
        assert "shared" not in str(err.value)  # no folder a user does not have
    with pytest.raises(FileNotFoundError, match="fetch --dest"):
        rw.load_scene("students003", root=tmp_path)


# --------------------------------------------------------------------------- fetch


@pytest.fixture
def tiny_sources(tmp_path, monkeypatch):
    """A source folder with two small files and a sources json pinning them."""
    src = tmp_path / "src"
    files = {"navwareset/a.csv": b"a,b\n1,2\n", "eth_ucy/all_data/b.txt": b"0\t1\t2.0\t3.0\n"}
    entries = []
    for rel, data in files.items():
        (src / rel).parent.mkdir(parents=True, exist_ok=True)
        (src / rel).write_bytes(data)
        entries.append(
            dict(
                path=rel,
                repo="owner/repo",
                commit="0" * 40,
                repo_path=f"data/{rel}",
                sha256=hashlib.sha256(data).hexdigest(),
                size=len(data),
            )
        )
    pinned = tmp_path / "sources.json"
    pinned.write_text(json.dumps({"files": entries}))
    monkeypatch.setattr(rf, "SOURCES_FILE", pinned)
    return src, files


def test_fetch_copies_and_verifies(tiny_sources, tmp_path):
    src, files = tiny_sources
    dest = tmp_path / "dest"
    paths = rf.fetch(dest, src, progress=False)
    assert sorted(p.relative_to(dest).as_posix() for p in paths) == sorted(files)
    for rel, data in files.items():
        assert (dest / rel).read_bytes() == data
    rf.verify(dest)
    assert not list(dest.rglob("*.tmp"))
    (dest / "navwareset/a.csv").write_bytes(b"changed")
    with pytest.raises(ValueError, match="does not match the pinned"):
        rf.verify(dest)
    rf.fetch(dest, src, progress=False)  # a wrong file in dest is replaced
    rf.verify(dest)


def test_fetch_rejects_a_tampered_source_file(tiny_sources, tmp_path):
    src, _ = tiny_sources
    (src / "eth_ucy/all_data/b.txt").write_bytes(b"0\t1\t2.0\t3.5\n")
    dest = tmp_path / "dest"
    with pytest.raises(ValueError, match="does not match the pinned") as err:
        rf.fetch(dest, src, progress=False)
    assert str(src / "eth_ucy/all_data/b.txt") in str(err.value)
    assert not (dest / "eth_ucy/all_data/b.txt").exists()
    assert not list(dest.rglob("*.tmp"))


def test_fetch_without_source_or_network_names_the_fetch_command(
    tiny_sources, tmp_path, monkeypatch
):
    urls = []

    def offline(url, timeout=30.0):
        urls.append(url)
        raise urllib.error.URLError("network is unreachable")

    monkeypatch.setattr(rf, "_download", offline)
    with pytest.raises(rf.FetchError) as err:
        rf.fetch(tmp_path / "dest", None, progress=False)
    assert "python -m socialnav_lib.real_world fetch --from DIR" in str(err.value)
    assert urls == [
        "https://raw.githubusercontent.com/owner/repo/" + "0" * 40 + "/data/navwareset/a.csv"
    ]
    assert rf.main(["fetch", "--download", "--dest", str(tmp_path / "d2")]) == 1
    assert rf.main(["fetch", "--dest", str(tmp_path / "d2")]) == 1  # downloads by default
    assert len(urls) == 3 and not (tmp_path / "d2").exists()
    assert (
        rf.main(["fetch", "--from", str(tmp_path / "missing"), "--dest", str(tmp_path / "d3")]) == 2
    )
    with pytest.raises(SystemExit) as exit_:  # two ways at once is refused, not one ignored
        rf.main(["fetch", "--from", str(tmp_path), "--download"])
    assert exit_.value.code == 2 and len(urls) == 3


def test_the_fetch_runs_with_the_standard_library_alone(tmp_path):
    """nox runs the fetch in a bare environment, before installing anything."""
    code = (
        "import sys, runpy\n"
        "class NoThirdParty:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] in {'numpy', 'torch', 'tqdm', 'scipy'}:\n"
        "            raise ImportError(name)\n"
        "sys.meta_path.insert(0, NoThirdParty())\n"
        "sys.argv = ['fetch', 'verify', '--dest', sys.argv[1]]\n"
        "runpy.run_module('socialnav_lib.real_world', run_name='__main__')\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True, cwd=REPOSITORY
    )
    assert out.returncode == 1 and "ImportError" not in out.stderr, out.stderr
    assert f"{rf.FETCH_COMMAND} --dest {tmp_path}" in out.stderr


def test_a_fetch_that_fails_on_one_file_writes_none(tiny_sources, tmp_path):
    src, files = tiny_sources
    (src / "eth_ucy/all_data/b.txt").write_bytes(b"tampered\n")  # the last of the two files
    dest = tmp_path / "dest"
    with pytest.raises(ValueError, match="b.txt: SHA-256"):
        rf.fetch(dest, src, progress=False)
    assert not dest.exists()  # not half a copy: the verified first file is not written either


def test_fetch_cli_copies(tiny_sources, tmp_path):
    src, files = tiny_sources
    assert rf.main(["fetch", "--from", str(src), "--dest", str(tmp_path / "d")]) == 0
    assert rf.main(["verify", "--dest", str(tmp_path / "d")]) == 0


def test_the_default_data_folder_is_the_repositorys_whatever_the_working_directory(
    tiny_sources, tmp_path, capsys, monkeypatch
):
    assert rf.DEFAULT_DEST == Layout(REPOSITORY).real_world_data and rf.DEFAULT_DEST.is_absolute()
    monkeypatch.chdir(tmp_path)  # elsewhere than the repository
    assert rf.main(["verify"]) == 1  # the tiny pinned files are not in the repository's folder
    err = capsys.readouterr().err
    assert str(rf.DEFAULT_DEST / "navwareset" / "a.csv") in err
    assert f"{rf.FETCH_COMMAND} --dest {rf.DEFAULT_DEST}" in err
    assert not (tmp_path / "data").exists()


def test_sources_table_pins_every_scene_file():
    sources = {s.path: s for s in rf.load_sources()}
    for spec in rw.SCENES.values():
        assert spec.path in sources
    for s in sources.values():
        assert len(s.commit) == 40 and len(s.sha256) == 64 and s.size > 0
        assert s.url.startswith("https://raw.githubusercontent.com/")


# --------------------------------------------------------------------------- the real files


@needs_shared
def test_fetch_from_shared_data_verifies_every_pinned_file(tmp_path):
    paths = rf.fetch(tmp_path / "real_world", SHARED, progress=False)
    assert len(paths) == len(rf.load_sources())
    tampered = tmp_path / "tampered"
    shutil.copytree(SHARED / "navwareset", tampered / "navwareset")
    shutil.copytree(SHARED / "eth_ucy", tampered / "eth_ucy")
    csv = tampered / "navwareset/scene_13/13_robot_and_participants.csv"
    csv.write_text(csv.read_text().replace("3.05,0.5", "3.06,0.5", 1))
    with pytest.raises(ValueError, match="13_robot_and_participants.csv"):
        rf.fetch(tmp_path / "other", tampered, progress=False)


@needs_shared
def test_eth_ucy_readers_read_the_real_files_with_their_timing():
    eth = rw.load_scene("seq_eth", SHARED)
    assert len(eth.agent_ids) == 360 and len(eth.t) == 1448
    assert eth.duration == pytest.approx((12381 - 780) / 15.0, abs=0.5)  # 6 frames = 0.4 s

    def median_speed(tracks):
        v = np.linalg.norm(np.diff(tracks.xy, axis=0), axis=-1) / np.diff(tracks.t)[:, None]
        return float(np.median(v[tracks.present[1:] & tracks.present[:-1]]))

    assert median_speed(eth) == pytest.approx(1.47, abs=0.03)  # README: 1.47 m/s
    # the common 4-column ETH file is about 10/6 too fast at 0.4 s per 10 frames (README)
    biwi = rw.read_eth_ucy(SHARED / "eth_ucy/all_data/biwi_eth.txt")
    assert median_speed(biwi) == pytest.approx(2.45, abs=0.05)
    uni = rw.load_scene("students003", SHARED)
    assert len(uni.agent_ids) == 434 and len(uni.t) == 541
    assert median_speed(uni) == pytest.approx(0.72, abs=0.03)
    t0 = 100.0
    egos = W.kept_egos(uni, t0)
    assert len(egos) >= 10
    w = W.build_windows(uni, [(t0, int(egos[0]))])[0]
    assert w.peds_present.sum(axis=1).max() == 10  # a dense scene fills the crowd
    assert w.ego_id not in w.peds_id
