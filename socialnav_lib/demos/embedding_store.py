"""The data of run r that later stages read: the crowd states z_t.

Run r's GFAE (trained with seed ``seeding.run_seed``) embeds every control step of every
demonstration; the embeddings z_t live in ``data/embeddings/run{r}.npz`` with a manifest
``run{r}.json`` (``Layout.embeddings``, :func:`save_embeddings`, :func:`load_embeddings`; stage
embeddings_tsne writes them). A method trained on raw crowd states reads the raw padded
positions instead (:func:`raw_crowd_states`); :func:`crowd_states` gives either, aligned with
the dataset's records.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from socialnav_lib.core.atomic import sha256_file, write_json
from socialnav_lib.core.layout import Layout
from socialnav_lib.demos.dataset import Dataset
from socialnav_lib.demos.graphs import graphs_from_records, raw_states
from socialnav_lib.world.records import EpisodeRecord, save_npz


def dataset_n_max(dataset: Dataset) -> int:
    """Pedestrian slots n_max of the world that generated ``dataset`` (its generator config)."""
    try:
        return int(dataset.generator["world"]["n_max"])
    except (KeyError, TypeError) as exc:
        raise ValueError("dataset.generator: expected a field 'world.n_max'") from exc


# --- embeddings z_t ----------------------------------------------------------------------------


def save_embeddings(layout: Layout, run: int, zs: Sequence[np.ndarray], meta: dict) -> Path:
    """Write run ``run``'s embeddings: ``z`` (sum T_i, d) float32 and ``offsets`` (n + 1,)
    int64 (record i is ``z[offsets[i]:offsets[i + 1]]``), then the manifest (``meta`` plus the
    file's SHA-256, the record lengths and d), each atomically. Returns the ``.npz`` path."""
    npz, manifest = layout.embeddings(run)
    lengths = [int(len(z)) for z in zs]
    d = int(zs[0].shape[1]) if zs else 0
    z = np.concatenate(zs).astype(np.float32) if zs else np.zeros((0, d), np.float32)
    offsets = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
    npz.parent.mkdir(parents=True, exist_ok=True)
    manifest.unlink(missing_ok=True)  # no valid manifest while the array file is rewritten
    save_npz(npz, {"z": z, "offsets": offsets})
    write_json(
        manifest,
        meta | {"run": run, "sha256": sha256_file(npz), "lengths": lengths, "embedding_dim": d},
    )
    return npz


def read_embeddings_manifest(layout: Layout, run: int) -> dict | None:
    """The manifest of run ``run``'s embeddings, or None when absent or unreadable."""
    try:
        return json.loads(layout.embeddings(run)[1].read_text())
    except (OSError, ValueError):
        return None


def load_embeddings(
    layout: Layout, run: int, records: Sequence[EpisodeRecord] | None = None
) -> list[np.ndarray]:
    """Run ``run``'s embeddings z_t, one (T_i, d) float32 array per dataset record, in the
    dataset's record order. FileNotFoundError if missing; ValueError naming the file and field
    for a checksum or shape mismatch, or (given ``records``) a length that is not T_i."""
    npz, mpath = layout.embeddings(run)
    manifest = read_embeddings_manifest(layout, run)
    if manifest is None or not npz.is_file():
        raise FileNotFoundError(f"{mpath}: no embeddings of run {run} (run embeddings_tsne)")
    if sha256_file(npz) != manifest.get("sha256"):
        raise ValueError(f"{npz}: checksum mismatch with {mpath.name} field 'sha256'")
    with np.load(npz, allow_pickle=False) as data:
        z, offsets = data["z"], data["offsets"]
    lengths = list(np.diff(offsets))
    if lengths != manifest.get("lengths") or z.shape != (offsets[-1], manifest["embedding_dim"]):
        raise ValueError(f"{npz}: fields 'z'/'offsets' disagree with {mpath.name} 'lengths'")
    zs = [z[offsets[i] : offsets[i + 1]] for i in range(len(lengths))]
    if records is not None:
        steps = [len(r.t) for r in records]
        if steps != lengths:
            raise ValueError(
                f"{mpath}: field 'lengths' does not match the records' steps (other dataset?)"
            )
    return zs


# --- the crowd state of a method ---------------------------------------------------------------


def raw_crowd_states(records: Sequence[EpisodeRecord], n_max: int) -> list[np.ndarray]:
    """Raw padded states (T_i, 2 (n_max + 1)) of every step of every record (robot first, absent
    pedestrians 0; ``graphs.raw_states``), aligned with the records."""
    graphs, _ = graphs_from_records(records, n_max, stride=1)
    states = raw_states(graphs)
    return np.split(states, np.cumsum([len(r.t) for r in records])[:-1]) if records else []


def crowd_states(job_crowd: str, layout: Layout, run: int, dataset: Dataset, n_max: int):
    """The crowd state of every step of every record: run ``run``'s embeddings ("gfae") or raw
    padded states ("raw"), aligned with ``dataset.records``."""
    if job_crowd == "gfae":
        return load_embeddings(layout, run, dataset.records)
    return raw_crowd_states(dataset.records, n_max)
