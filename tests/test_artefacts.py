"""artefacts: stable keys, compute once then reuse, corruption detection, atomicity, races."""

from __future__ import annotations

import json
import multiprocessing
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from socialnav_lib.core.artefacts import (
    ArtefactStore,
    created_at,
    digest,
    force_once,
    key,
    reusable,
    verify,
)

VERSIONS = {"demo": 1, "race": 1}
"""The code versions of the toy stages of these tests."""


@dataclass(frozen=True)
class Cfg:
    seed: int = 0
    sizes: tuple[int, ...] = (64, 64)
    goal: np.ndarray | None = None
    out: Path = Path("data/x")


def test_key_is_stable_and_sensitive():
    a = {"b": 1, "a": [1.0, 2.0], "c": {"y": np.float64(0.5), "x": np.arange(3)}}
    b = {"c": {"x": np.arange(3), "y": 0.5}, "a": (1.0, 2.0), "b": 1}  # reordered, tuple, float
    assert key(a, ["sha256:1"]) == key(b, ["sha256:1"])
    assert key(a, ["sha256:1"]) != key(a, ["sha256:2"])
    assert key(a) != key({**a, "b": 2})
    assert key({"b": True}) != key({"b": 1})  # JSON keeps bool and int apart
    assert key(Cfg(goal=np.array([1.0, 2.0]))) == key(Cfg(goal=np.array([1.0, 2.0])))
    assert key(Cfg(goal=np.array([1.0, 2.0]))) != key(Cfg(goal=np.array([1.0, 2.5])))
    assert key(Cfg()) == key({"seed": 0, "sizes": [64, 64], "goal": None, "out": "data/x"})
    assert len(key(Cfg())) == 16 and all(ch in "0123456789abcdef" for ch in key(Cfg()))
    with pytest.raises(TypeError, match=r"config\.f"):
        key({"f": object()})


def _writer(calls: list):
    def compute(tmp: Path) -> None:
        calls.append(tmp)
        (tmp / "sub").mkdir()
        (tmp / "a.txt").write_text("hello")
        (tmp / "sub" / "b.bin").write_bytes(bytes(range(10)))

    return compute


def test_compute_once_then_reuse_with_meta(tmp_path):
    store, calls = ArtefactStore(tmp_path, VERSIONS), []
    p1 = store.load_or_compute("demo", {"seed": 3}, ["sha256:in"], _writer(calls))
    p2 = store.load_or_compute("demo", {"seed": 3}, ["sha256:in"], _writer(calls))
    assert p1 == p2 == store.entry("demo", {"seed": 3}, ["sha256:in"])
    assert p1.name == key({"seed": 3}, ["sha256:in"], code_version=1)
    assert len(calls) == 1 and (p1 / "sub" / "b.bin").read_bytes() == bytes(range(10))
    meta = store.meta(p1)
    assert meta["seed"] == 3 and meta["inputs"] == ["sha256:in"] and meta["config"] == {"seed": 3}
    assert set(meta["files"]) == {"a.txt", "sub/b.bin"} and meta["wall_time_s"] >= 0
    assert set(meta["versions"]) == {"python", "numpy", "torch", "socialnav_lib"}
    assert meta["code_version"] == 1
    store.load_or_compute("demo", {"seed": 3}, ["sha256:in"], _writer(calls), force=True)
    assert len(calls) == 2
    assert sorted(p.name for p in (tmp_path / "demo").iterdir()) == [p1.name]  # no leftovers


def test_force_since_recomputes_each_artefact_at_most_once(tmp_path):
    store, calls = ArtefactStore(tmp_path, VERSIONS), []
    old = store.load_or_compute("demo", {"seed": 3}, [], _writer(calls))
    assert reusable(old) and not reusable(old, True)
    since = time.time() + 1e-3  # a pipeline call with --force starts after `old` was made
    while time.time() <= since:
        time.sleep(1e-3)
    assert not reusable(old, since)
    first = store.load_or_compute("demo", {"seed": 3}, [], _writer(calls), force=since)
    assert len(calls) == 2 and created_at(first) >= since and reusable(first, since)
    again = store.load_or_compute("demo", {"seed": 3}, [], _writer(calls), force=since)
    assert again == first and len(calls) == 2  # a later stage of the same call reuses it
    store.load_or_compute("demo", {"seed": 4}, [], _writer(calls), force=since)
    assert len(calls) == 3  # a missing artefact is computed as always
    store.load_or_compute("demo", {"seed": 3}, [], _writer(calls), force=True)
    assert len(calls) == 4  # force=True still recomputes every time
    assert force_once(True, since) == since and force_once(False, since) is False
    assert force_once(True, 0.0) is True and force_once(False, 0.0) is False
    with pytest.raises(ValueError, match="force_since"):
        force_once(True, -1.0)
    with pytest.raises(ValueError, match="force"):
        reusable(first, "yes")


@pytest.mark.parametrize("damage", ["flip_byte", "delete_meta", "delete_file", "extra_file"])
def test_corrupted_entry_is_detected_and_recomputed(tmp_path, damage):
    store, calls = ArtefactStore(tmp_path, VERSIONS), []
    entry = store.load_or_compute("demo", {"seed": 1}, [], _writer(calls))
    if damage == "flip_byte":
        blob = bytearray((entry / "sub" / "b.bin").read_bytes())
        blob[4] ^= 0xFF
        (entry / "sub" / "b.bin").write_bytes(bytes(blob))
    elif damage == "delete_meta":
        (entry / "meta.json").unlink()
    elif damage == "delete_file":
        (entry / "a.txt").unlink()
    else:
        (entry / "stray.txt").write_text("?")
    assert verify(entry) is None
    again = store.load_or_compute("demo", {"seed": 1}, [], _writer(calls))
    assert again == entry and len(calls) == 2 and verify(entry) is not None
    assert (entry / "sub" / "b.bin").read_bytes() == bytes(range(10))


def test_interrupted_compute_leaves_no_entry(tmp_path):
    store = ArtefactStore(tmp_path, VERSIONS)

    def crash(tmp: Path) -> None:
        (tmp / "half.txt").write_text("partial")
        raise KeyboardInterrupt  # e.g. Ctrl-C mid-way

    with pytest.raises(KeyboardInterrupt):
        store.load_or_compute("demo", {"seed": 2}, [], crash)
    assert list((tmp_path / "demo").iterdir()) == []
    with pytest.raises(ValueError, match="meta.json"):
        store.load_or_compute("demo", {}, [], lambda tmp: (tmp / "meta.json").write_text("{}"))


def test_race_loser_discards_its_result(tmp_path):
    """The other process installs the key while this one computes: theirs is kept."""
    store = ArtefactStore(tmp_path, VERSIONS)

    def slow(tmp: Path) -> None:
        (tmp / "who.txt").write_text("loser")
        store.load_or_compute("demo", {"k": 1}, [], lambda t: (t / "who.txt").write_text("winner"))

    entry = store.load_or_compute("demo", {"k": 1}, [], slow)
    assert (entry / "who.txt").read_text() == "winner" and verify(entry) is not None
    assert [p.name for p in (tmp_path / "demo").iterdir()] == [entry.name]


def _race_worker(root: str, tag: str) -> str:
    def compute(tmp: Path) -> None:
        (tmp / "who.txt").write_text(tag)
        time.sleep(0.5)

    entry = ArtefactStore(root, VERSIONS).load_or_compute("race", {"k": 1}, [], compute)
    return (entry / "who.txt").read_text()


def test_two_processes_race_for_one_key(tmp_path):
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        seen = pool.starmap(_race_worker, [(str(tmp_path), "A"), (str(tmp_path), "B")])
    assert seen[0] == seen[1] and seen[0] in ("A", "B")  # both use the single winner
    assert len(list((tmp_path / "race").iterdir())) == 1


def test_digest_depends_on_content_only(tmp_path):
    s1, s2 = ArtefactStore(tmp_path / "one", VERSIONS), ArtefactStore(tmp_path / "two", VERSIONS)
    e1 = s1.load_or_compute("demo", {"a": 1}, [], _writer([]))
    e2 = s2.load_or_compute("demo", {"a": 2}, [], _writer([]))  # other config, same files
    assert digest(e1) == digest(e2) and digest(e1).startswith("sha256:")
    assert digest(e1 / "a.txt") != digest(e1 / "sub" / "b.bin")
    (e2 / "a.txt").write_text("changed")
    with pytest.raises(ValueError, match="checksums"):
        digest(e2)


def test_the_key_hashes_the_stage_code_version_and_unknown_stages_are_refused(tmp_path):
    old, new = ArtefactStore(tmp_path, {"demo": 1}), ArtefactStore(tmp_path, {"demo": 2})
    assert old.key("demo", {"seed": 3}) == old.key("demo", {"seed": 3})
    assert old.key("demo", {"seed": 3}) != new.key("demo", {"seed": 3})
    assert key({"seed": 3}, code_version=1) != key({"seed": 3})
    calls = []
    first = old.load_or_compute("demo", {"seed": 3}, [], _writer(calls))
    second = new.load_or_compute("demo", {"seed": 3}, [], _writer(calls))
    assert first != second and len(calls) == 2  # a new version never reuses the old artefact
    with pytest.raises(ValueError, match="artefact kind 'other': no code version"):
        old.entry("other", {"seed": 3})
    with pytest.raises(ValueError, match="artefact kind 'nonsense': no code version"):
        ArtefactStore(tmp_path).load_or_compute("nonsense", {}, [], _writer(calls))
    with pytest.raises(TypeError, match="code_version"):
        key({}, code_version="1")


def test_the_atomic_writer_leaves_the_old_file_or_the_whole_new_one(tmp_path):
    from socialnav_lib.core.atomic import atomic_path, copy_file, write_json

    path = tmp_path / "sub" / "results.json"
    write_json(path, {"b": 1, "a": [1, 2]})
    assert path.read_text() == '{\n "a": [\n  1,\n  2\n ],\n "b": 1\n}'
    assert path.stat().st_mode & 0o777 == 0o644
    with pytest.raises(RuntimeError, match="interrupted"):
        with atomic_path(path) as tmp:
            tmp.write_text("{ partial")
            raise RuntimeError("interrupted")
    assert json.loads(path.read_text()) == {"a": [1, 2], "b": 1}
    assert sorted(p.name for p in path.parent.iterdir()) == ["results.json"]  # no temp left
    copied = copy_file(path, tmp_path / "other" / "copy.json")
    assert copied.read_bytes() == path.read_bytes() and copied.stat().st_mode & 0o777 == 0o644
    with pytest.raises(FileNotFoundError):
        copy_file(tmp_path / "missing.json", copied)
    assert copied.read_bytes() == path.read_bytes()  # a failed copy leaves the old file
    assert sorted(p.name for p in copied.parent.iterdir()) == ["copy.json"]
