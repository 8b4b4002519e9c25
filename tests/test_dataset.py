"""The demonstration dataset: splits, versioned storage, the loader's rejections, determinism."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace

import numpy as np
import pytest

from socialnav_lib.core.atomic import sha256_file
from socialnav_lib.demos import dataset as ds
from socialnav_lib.report.table1 import quality_table
from socialnav_lib.world.records import RECORDS_FILE, load_records, save_records
from socialnav_lib.world.sim import WorldConfig

WORLD = WorldConfig()
TINY = ds.DemoConfig(
    per_sub_scenario=3, split=(1, 1, 1), time_limit=4.0, sub_scenarios=((1, 4), (4, 5))
)
ARRAYS = ("t", "robot_pose", "robot_vel", "ped_pos", "ped_vel", "ped_present", "ped_kind")


@pytest.fixture(scope="module")
def tiny():
    """6 short demonstrations (2 sub-scenarios x 3)."""
    return ds.collect_demonstrations(TINY, WORLD, progress=False)


@pytest.fixture()
def saved(tiny, tmp_path):
    ds.save_dataset(tmp_path / "demos", tiny)
    return tmp_path / "demos"


def _assert_same_records(a, b):
    assert len(a) == len(b)
    for ra, rb in zip(a, b, strict=True):
        for name in ARRAYS:
            np.testing.assert_array_equal(getattr(ra, name), getattr(rb, name), err_msg=name)
        assert (ra.scenario, ra.n_peds, ra.seed, ra.method) == (
            rb.scenario,
            rb.n_peds,
            rb.seed,
            rb.method,
        )
        assert ra.info == rb.info and ra.thresholds == rb.thresholds


def test_every_split_holds_every_sub_scenario(tiny):
    subs = {(1, 4), (4, 5)}
    for name in ds.SPLITS:
        records = getattr(tiny, name)
        assert len(records) == 2
        assert {(r.scenario, r.n_peds) for r in records} == subs
    assert len({r.seed for r in tiny.records}) == 6
    assert all(r.info["style"]["comfort_distance"] >= 1.2 for r in tiny.records)


def test_default_split_is_7_1_2_of_160():
    cfg = ds.DemoConfig()
    assert cfg.per_sub_scenario * len(cfg.sub_scenarios) == 160 and cfg.split == (7, 1, 2)
    with pytest.raises(ValueError, match="split"):
        ds.DemoConfig(split=(7, 2, 2))
    with pytest.raises(ValueError, match="split"):
        ds.DemoConfig(per_sub_scenario=3, split=(2, 1, 0))  # a split without the sub-scenario


def test_save_load_roundtrip_is_exact(tiny, saved):
    loaded = ds.load_dataset(saved)
    _assert_same_records(tiny.records, loaded.records)
    assert loaded.split == tiny.split
    assert loaded.generator == ds.generator_config(TINY, WORLD)
    assert loaded.collection_seconds == tiny.collection_seconds > 0
    manifest = json.loads((saved / ds.MANIFEST_FILE).read_text())
    assert manifest["schema_version"] == ds.SCHEMA_VERSION
    assert manifest["counts"] == {"total": 6, "train": 2, "val": 2, "test": 2}
    assert ds.read_manifest(saved)["generator"] == ds.generator_config(TINY, WORLD)


def test_truncated_file_is_rejected_naming_file_and_field(saved):
    path = saved / RECORDS_FILE
    path.write_bytes(path.read_bytes()[:-100])
    with pytest.raises(ValueError, match=r"records\.npz.*bytes"):
        ds.load_dataset(saved)


def test_checksum_mismatch_is_rejected_naming_file_and_field(saved):
    path = saved / RECORDS_FILE
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF  # same size, one byte changed
    path.write_bytes(bytes(data))
    with pytest.raises(ValueError, match=r"records\.npz.*sha256"):
        ds.load_dataset(saved)


def test_nan_field_is_rejected_naming_file_and_field(saved):
    path = saved / RECORDS_FILE
    records = load_records(path)
    bad = records[1].ped_pos.copy()
    bad[3, 0, 1] = np.nan
    records[1] = replace(records[1], ped_pos=bad)
    save_records(path, records)
    manifest = json.loads((saved / ds.MANIFEST_FILE).read_text())  # checksums made consistent
    manifest["files"][RECORDS_FILE] = {"sha256": sha256_file(path), "bytes": path.stat().st_size}
    (saved / ds.MANIFEST_FILE).write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match=r"records\.npz.*ped_pos"):
        ds.load_dataset(saved)


def test_schema_mismatch_is_rejected_naming_file_and_field(saved):
    manifest = json.loads((saved / ds.MANIFEST_FILE).read_text())
    manifest["schema_version"] = ds.SCHEMA_VERSION + 1
    (saved / ds.MANIFEST_FILE).write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match=r"manifest\.json.*schema_version"):
        ds.load_dataset(saved)


def test_missing_manifest_and_record_field_are_reported(saved, tmp_path):
    other = tmp_path / "other"
    shutil.copytree(saved, other)
    (other / ds.MANIFEST_FILE).unlink()
    with pytest.raises(FileNotFoundError, match="manifest"):
        ds.load_dataset(other)
    with np.load(saved / RECORDS_FILE) as data:  # a records file without one field
        arrays = {k: data[k] for k in data.files if k != "2/robot_vel"}
    path = saved / RECORDS_FILE
    np.savez_compressed(path, **arrays)
    manifest = json.loads((saved / ds.MANIFEST_FILE).read_text())
    manifest["files"][RECORDS_FILE] = {"sha256": sha256_file(path), "bytes": path.stat().st_size}
    (saved / ds.MANIFEST_FILE).write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match=r"records\.npz.*robot_vel"):
        ds.load_dataset(saved)


def test_same_seed_same_records_whatever_the_batching(tiny):
    again = ds.collect_demonstrations(replace(TINY, batch_size=4), WORLD, progress=False)
    _assert_same_records(tiny.records, again.records)
    assert again.split == tiny.split
    split = ds.collect_demonstrations(TINY, WORLD, progress=False, workers=2)  # 2 processes
    _assert_same_records(tiny.records, split.records)
    assert split.split == tiny.split


def test_quality_table_has_the_six_metrics(tiny):
    q = ds.quality(list(tiny.records))
    assert set(q["per_scenario"]) == {"1", "4"} and q["overall"]["n_episodes"] == 6
    table = quality_table(q)
    for name in ("IZIC", "PZIC", "MDTP", "Collisions", "Navigation Time", "Success"):
        assert name in table
