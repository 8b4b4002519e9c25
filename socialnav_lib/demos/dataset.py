"""The demonstration dataset: 160 demonstrations, their split, and their versioned storage.

Paper Sec. IV-A "Data Collection": 10 demonstrations per sub-scenario (4 scenarios x N = 4..7),
split per sub-scenario into train / validation / test so that every split holds every
sub-scenario. Here the demonstrations come from :class:`~socialnav_lib.demos.demonstrator.Demonstrator`
(docs/protocol.md, Demonstrations); all of them are collected in batched rollouts.

On disk (``save_dataset`` / ``load_dataset``) a dataset is a directory with

- ``records.npz``: the episode records (:func:`socialnav_lib.world.records.save_records`);
- ``manifest.json``: schema version, the generator config (``DemoConfig`` and ``WorldConfig``),
  size and SHA-256 of every file, counts and the split indices. It is written last, so a
  directory whose writing was interrupted has no valid manifest.

The one loader rejects a truncated file, a checksum mismatch, a schema mismatch or a NaN with a
ValueError that names the file and the field.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from socialnav_lib import __version__
from socialnav_lib.core.artefacts import canonical, digest, read_json_object
from socialnav_lib.core.atomic import sha256_file, write_json
from socialnav_lib.core.executor import executor_for, map_jobs
from socialnav_lib.core.seeding import DEMO_SEED_BASE
from socialnav_lib.demos.demonstrator import Demonstrator, DemonstratorConfig
from socialnav_lib.world.metrics import aggregate, aggregate_by
from socialnav_lib.world.records import RECORDS_FILE, EpisodeRecord, load_records, save_records
from socialnav_lib.world.rollout import Ending, rollout
from socialnav_lib.world.scenarios import SUB_SCENARIOS, config_seed, make_config
from socialnav_lib.world.sim import WorldConfig

SCHEMA_VERSION = 2
"""Version of the on-disk layout; bump it when the manifest or the records change meaning
(2: a demonstration ends standing on its goal and is recorded on for ``hold_time``)."""
MANIFEST_FILE = "manifest.json"
"""File of the manifest inside a dataset directory."""
SPLITS = ("train", "val", "test")
"""Split names, in order."""


@dataclass(frozen=True)
class DemoConfig:
    """How the demonstrations are generated (the ``default`` profile's values)."""

    per_sub_scenario: int = 10
    """Demonstrations per sub-scenario (paper: 10, so 160 in all)."""
    split: tuple[int, int, int] = (7, 1, 2)
    """(train, val, test) demonstrations per sub-scenario; sums to ``per_sub_scenario``."""
    seed_base: int = DEMO_SEED_BASE
    """Seed range of the demonstration configurations (``scenarios.config_seed``)."""
    time_limit: float = 60.0
    """Episode time limit [s] (docs/protocol.md, Evaluation protocol)."""
    stop_radius: float = 0.1
    """A demonstration arrives when the robot stands (v = omega = 0) within this distance of
    its goal [m], as a teleoperator stops on the goal (the success radius of 0.75 m scores
    episodes; it is never the end of a recording)."""
    hold_time: float = 10.0
    """Seconds recorded after the arrival with the robot standing on its goal [s]: the longest
    hold the validation study compares (``validation.HOLD_TIMES``); a method trained with a
    shorter hold sees each demonstration cut (:meth:`Dataset.with_hold`)."""
    batch_size: int = 160
    """Environments per batched rollout (all at once by default; results do not depend on it)."""
    demonstrator: DemonstratorConfig = field(default_factory=DemonstratorConfig)
    """The planner's constants."""
    sub_scenarios: tuple[tuple[int, int], ...] = tuple(SUB_SCENARIOS)
    """(scenario, N) pairs to collect (all 16 of the paper; a subset for tests)."""

    @property
    def ending(self) -> Ending:
        """How a demonstration's rollout ends: standing within ``stop_radius`` of the goal,
        then ``hold_time`` seconds more."""
        return Ending(radius=self.stop_radius, at_rest=True, hold=self.hold_time)

    def __post_init__(self) -> None:
        if self.per_sub_scenario < 1:
            raise ValueError(
                f"DemoConfig.per_sub_scenario: expected >= 1, got {self.per_sub_scenario}"
            )
        if len(self.split) != 3 or min(self.split) < 1 or sum(self.split) != self.per_sub_scenario:
            raise ValueError(
                f"DemoConfig.split: expected 3 counts >= 1 (train, val, test) summing to "
                f"per_sub_scenario = {self.per_sub_scenario}, got {self.split}"
            )
        if self.batch_size < 1 or self.time_limit <= 0:
            raise ValueError("DemoConfig.batch_size / time_limit: expected positive values")
        if not self.stop_radius > 0 or not self.hold_time >= 0:
            raise ValueError(
                f"DemoConfig.stop_radius / hold_time: expected > 0 m and >= 0 s, got "
                f"{self.stop_radius} and {self.hold_time}"
            )
        object.__setattr__(self, "sub_scenarios", tuple(tuple(p) for p in self.sub_scenarios))
        unknown = [p for p in self.sub_scenarios if p not in SUB_SCENARIOS]
        if unknown or not self.sub_scenarios:
            raise ValueError(
                f"DemoConfig.sub_scenarios: expected pairs of {SUB_SCENARIOS}, got {unknown}"
            )


@dataclass(frozen=True, eq=False)
class Dataset:
    """Demonstration records and their split (indices into ``records``)."""

    records: tuple[EpisodeRecord, ...]
    """All demonstrations, sub-scenario by sub-scenario (order of ``SUB_SCENARIOS``)."""
    split: dict[str, tuple[int, ...]]
    """Split name -> indices into ``records``; the three splits partition the records."""
    generator: dict
    """JSON description of what generated the data (:func:`generator_config`)."""
    collection_seconds: float | None = None
    """Wall time of the collection [s] (None if unknown)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "records", tuple(self.records))
        object.__setattr__(
            self, "split", {k: tuple(int(i) for i in v) for k, v in self.split.items()}
        )
        if set(self.split) != set(SPLITS):
            raise ValueError(f"Dataset.split: expected keys {SPLITS}, got {sorted(self.split)}")
        every = sorted(i for v in self.split.values() for i in v)
        if every != list(range(len(self.records))):
            raise ValueError("Dataset.split: the splits must partition the record indices")
        subs = {_sub(r) for r in self.records}
        for name in SPLITS:
            missing = subs - {_sub(self.records[i]) for i in self.split[name]}
            if missing:
                raise ValueError(
                    f"Dataset.split: split {name!r} lacks sub-scenarios {sorted(missing)}"
                )

    @property
    def train(self) -> list[EpisodeRecord]:
        """Training demonstrations."""
        return [self.records[i] for i in self.split["train"]]

    @property
    def val(self) -> list[EpisodeRecord]:
        """Validation demonstrations."""
        return [self.records[i] for i in self.split["val"]]

    @property
    def test(self) -> list[EpisodeRecord]:
        """Test demonstrations."""
        return [self.records[i] for i in self.split["test"]]

    @property
    def ending(self) -> Ending:
        """The :class:`~socialnav_lib.world.rollout.Ending` the demonstrations were recorded with
        (from the generator's ``demos.stop_radius`` and ``demos.hold_time``)."""
        demos = self.generator.get("demos")
        if not isinstance(demos, dict) or not {"stop_radius", "hold_time"} <= set(demos):
            raise ValueError(
                "Dataset.generator: field 'demos' lacks 'stop_radius' / 'hold_time' (a dataset "
                "of schema 1, recorded to the success circle; recollect it)"
            )
        return Ending(radius=demos["stop_radius"], at_rest=True, hold=demos["hold_time"])

    def with_hold(self, hold: float) -> list[EpisodeRecord]:
        """Every demonstration cut ``hold`` seconds after its arrival (the robot standing on its
        goal; ``hold`` at most the recorded ``hold_time``), aligned with ``records``. A record
        that never arrived is kept whole."""
        ending = self.ending
        if not 0 <= hold <= ending.hold + 1e-9:
            raise ValueError(
                f"hold: expected 0 .. {ending.hold} s (the recorded hold time), got {hold}"
            )
        out = []
        for rec in self.records:
            i = ending.arrival_index(rec)
            steps = round(hold / float(np.diff(rec.t[:2])[0])) if len(rec.t) > 1 else 0
            out.append(rec if i is None else rec.head(i + steps + 1))
        return out


def _sub(rec: EpisodeRecord) -> tuple[int, int]:
    return (int(rec.scenario), int(rec.n_peds))


def generator_config(cfg: DemoConfig, world: WorldConfig) -> dict:
    """The JSON description of a dataset's generator (compared to decide on reuse)."""
    return {"demos": canonical(cfg, "demos"), "world": canonical(world, "world")}


def split_indices(records: list[EpisodeRecord], split: tuple[int, int, int]) -> dict:
    """Per sub-scenario, in collection order: the first split[0] records -> train, the next
    split[1] -> val, the rest -> test (paper: the split is made on the sub-scenario level)."""
    by_sub: dict[tuple[int, int], list[int]] = {}
    for i, r in enumerate(records):
        by_sub.setdefault(_sub(r), []).append(i)
    out: dict[str, list[int]] = {name: [] for name in SPLITS}
    for idx in by_sub.values():
        out["train"] += idx[: split[0]]
        out["val"] += idx[split[0] : split[0] + split[1]]
        out["test"] += idx[split[0] + split[1] :]
    return {k: sorted(v) for k, v in out.items()}


@dataclass(frozen=True)
class _Batch:
    """One batched rollout of the demonstrator (:func:`_roll_out_batch`); picklable."""

    cfg: DemoConfig
    world: WorldConfig
    configs: tuple
    """The batch's scenario configurations."""
    desc: str
    progress: bool


def _roll_out_batch(batch: _Batch) -> list[EpisodeRecord]:
    """The demonstrator's records of one :class:`_Batch`."""
    return rollout(
        batch.world,
        list(batch.configs),
        Demonstrator(batch.cfg.demonstrator),
        time_limit=batch.cfg.time_limit,
        progress=batch.progress,
        desc=batch.desc,
        ending=batch.cfg.ending,
    )


def collect_demonstrations(
    cfg: DemoConfig, world: WorldConfig, progress: bool = True, workers: int = 1
) -> Dataset:
    """Run the demonstrator on ``cfg.per_sub_scenario`` configurations of each of
    ``cfg.sub_scenarios`` (seeds ``scenarios.config_seed(s, n, i, cfg.seed_base)``, the same as
    ``scenarios.generate``), in batched rollouts of at most ``cfg.batch_size`` environments,
    split evenly over ``workers`` processes (``executor.executor_for``; 0 or 1: in this process,
    with a bar per batch). The records do not depend on the batching."""
    configs = [
        make_config(s, n, config_seed(s, n, i, cfg.seed_base), world)
        for s, n in cfg.sub_scenarios
        for i in range(cfg.per_sub_scenario)
    ]
    size = min(cfg.batch_size, -(-len(configs) // max(1, workers)))
    batches = [configs[i : i + size] for i in range(0, len(configs), size)]
    jobs = [
        _Batch(
            cfg,
            world,
            tuple(b),
            f"demonstrations {k + 1}/{len(batches)}",
            progress and workers <= 1,
        )
        for k, b in enumerate(batches)
    ]
    start = time.perf_counter()
    with executor_for(workers) as executor:
        done = map_jobs(executor, _roll_out_batch, jobs, "demonstrations", progress and workers > 1)
    records = [r for batch in done for r in batch]
    seconds = round(time.perf_counter() - start, 1)
    split = split_indices(records, cfg.split)
    return Dataset(records, split, generator_config(cfg, world), collection_seconds=seconds)


def save_dataset(directory: str | Path, dataset: Dataset) -> Path:
    """Write ``dataset`` into ``directory`` (records, then the manifest; each atomically).

    Returns the manifest's path."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    (directory / MANIFEST_FILE).unlink(missing_ok=True)  # no valid manifest while writing
    save_records(directory / RECORDS_FILE, list(dataset.records))
    path = directory / RECORDS_FILE
    os.chmod(path, 0o644)  # readable like the other outputs (the temp file was private)
    per_sub = {f"{s}_{n}": 0 for s, n in SUB_SCENARIOS}
    for r in dataset.records:
        per_sub[f"{r.scenario}_{r.n_peds}"] = per_sub.get(f"{r.scenario}_{r.n_peds}", 0) + 1
    manifest = {
        "schema_version": SCHEMA_VERSION,
        "generator": dataset.generator,
        "files": {RECORDS_FILE: {"sha256": sha256_file(path), "bytes": path.stat().st_size}},
        "counts": {"total": len(dataset.records), **{k: len(v) for k, v in dataset.split.items()}},
        "per_sub_scenario": per_sub,
        "split": {k: list(v) for k, v in dataset.split.items()},
        "collection_seconds": dataset.collection_seconds,
        "library_version": __version__,
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    write_json(directory / MANIFEST_FILE, manifest)
    return directory / MANIFEST_FILE


def read_manifest(directory: str | Path) -> dict | None:
    """The manifest of the dataset in ``directory``, or None if there is none (or it is not
    valid JSON); used to decide whether a stored dataset can be reused."""
    path = Path(directory) / MANIFEST_FILE
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def content_digest(directory: str | Path) -> str:
    """The digest of the dataset in ``directory`` as an input of other artefacts: of its records
    file only, not of its manifest, which holds the collection time and date, so that
    demonstrations collected again, equal record for record, keep every downstream key."""
    return digest(Path(directory) / RECORDS_FILE)


def load_dataset(directory: str | Path) -> Dataset:
    """Read and verify a dataset written by :func:`save_dataset`.

    FileNotFoundError if there is no manifest; ValueError naming the file and the field for a
    malformed manifest, a schema version other than :data:`SCHEMA_VERSION`, a truncated file
    (size), a checksum mismatch, a record field holding NaN, or counts / splits that disagree
    with the records."""
    directory = Path(directory)
    mpath = directory / MANIFEST_FILE
    if not mpath.is_file():
        raise FileNotFoundError(f"{mpath}: no dataset manifest (collect the demonstrations first)")
    manifest = read_json_object(mpath)
    for key in ("schema_version", "generator", "files", "counts", "split"):
        if key not in manifest:
            raise ValueError(f"{mpath}: missing field '{key}'")
    if manifest["schema_version"] != SCHEMA_VERSION:
        raise ValueError(
            f"{mpath}: field 'schema_version' is {manifest['schema_version']!r}, expected "
            f"{SCHEMA_VERSION} (written by another version; recollect with force=True)"
        )
    if set(manifest["files"]) != {RECORDS_FILE}:
        raise ValueError(
            f"{mpath}: field 'files' lists {sorted(manifest['files'])}, expected {[RECORDS_FILE]}"
        )
    for name, meta in manifest["files"].items():
        path = directory / name
        if not path.is_file():
            raise ValueError(f"{path}: missing (listed in {MANIFEST_FILE} field 'files')")
        size = path.stat().st_size
        if size != meta["bytes"]:
            raise ValueError(
                f"{path}: truncated or altered: {size} bytes, {MANIFEST_FILE} field "
                f"'files.{name}.bytes' says {meta['bytes']}"
            )
        digest = sha256_file(path)
        if digest != meta["sha256"]:
            raise ValueError(
                f"{path}: checksum mismatch: SHA-256 {digest}, {MANIFEST_FILE} field "
                f"'files.{name}.sha256' says {meta['sha256']}"
            )
    records = load_records(directory / RECORDS_FILE)  # ValueError naming file and field (NaN)
    if len(records) != manifest["counts"].get("total"):
        raise ValueError(
            f"{mpath}: field 'counts.total' is {manifest['counts'].get('total')}, but "
            f"{directory / RECORDS_FILE} holds {len(records)} records"
        )
    try:
        seconds = manifest.get("collection_seconds")
        return Dataset(records, manifest["split"], manifest["generator"], seconds)
    except ValueError as exc:
        raise ValueError(f"{mpath}: field 'split': {exc}") from exc


def quality(records: list[EpisodeRecord], ending: Ending | None = None) -> dict:
    """The demonstrations' quality, scored like a method's (the "Demonstrations" row):
    :func:`~socialnav_lib.world.metrics.aggregate` over all records and per scenario. With the
    ``ending`` they were recorded with, ``stop`` says how they end: how many stand on their
    goal (``arrived``), the mean time of that stop [s], the largest distance of a last recorded
    position to its goal [m], and the stop radius and hold time."""
    out = {
        "method": records[0].method if records else "",
        "overall": aggregate(records),
        "per_scenario": {str(s): row for s, row in aggregate_by(records).items()},
        "n_demos": len(records),
    }
    if ending is not None:
        stops = [ending.arrival_index(r) for r in records]
        times = [float(r.t[i]) for r, i in zip(records, stops, strict=True) if i is not None]
        last = [float(np.linalg.norm(r.robot_pose[-1, :2] - r.robot_goal)) for r in records]
        out["stop"] = {
            "radius": ending.radius,
            "hold_time": ending.hold,
            "arrived": len(times),
            "mean_stop_time": float(np.mean(times)) if times else None,
            "max_final_distance": max(last) if last else None,
        }
    return out
