"""GFAE stages: graph splits, ablation job caching and resumption, embeddings z_t, t-SNE states."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from socialnav_lib.core.artefacts import ArtefactStore, digest
from socialnav_lib.core.executor import JobError
from socialnav_lib.core.layout import Layout
from socialnav_lib.core.results import GFAEAblation
from socialnav_lib.core.seeding import rng
from socialnav_lib.core.stats import clustering_scores
from socialnav_lib.demos.dataset import Dataset, split_indices
from socialnav_lib.demos.embedding_store import load_embeddings
from socialnav_lib.demos.graphs import crowd_graphs, graphs_from_records, raw_states
from socialnav_lib.experiments import gfae_study as emb
from socialnav_lib.figures.embeddings import plot_tsne
from socialnav_lib.methods.gfae.model import (
    GFAEConfig,
    embed,
    load_gfae,
    run_ablation_job,
    save_gfae,
)
from socialnav_lib.report.table2 import table_ii
from socialnav_lib.report.table2 import table_ii_runs as ablation_runs
from socialnav_lib.report.tsne import tsne_table
from socialnav_lib.world.records import EpisodeRecord

N_MAX = 7
TINY = GFAEConfig(hidden=8, decoder_hidden=8, batch_size=64, max_epochs=2, patience=2)
CALLS: list[tuple[str, str, int]] = []
"""(layer, pooling, seed) of every training the stand-in job functions ran (serial executor)."""


def counting_job(job):
    """``run_ablation_job`` that records each call."""
    CALLS.append((job.cfg.layer, job.cfg.pooling, job.run))
    return run_ablation_job(job)


def failing_after_5(job):
    """``counting_job`` that raises on the 6th call: an interruption mid-ablation."""
    if len(CALLS) == 5:
        raise RuntimeError("injected interruption")
    return counting_job(job)


def _record(scenario: int, n_peds: int, seed: int) -> EpisodeRecord:
    """A hand-made demonstration: the robot drives along y = 5 from x = 2; scenario 1 has
    pedestrians walking towards it, scenario 2 a standing group above its path."""
    g = rng(seed, "record")
    T = 30 + 5 * (seed % 3)
    t = np.arange(T) * 0.1
    x = 2.0 + 0.6 * t
    pose = np.stack([x, np.full(T, 5.0) + g.normal(0, 0.05, T), np.zeros(T)], axis=1)
    if scenario == 1:
        start = np.stack([np.full(n_peds, 18.0), 3.0 + np.arange(n_peds)], axis=1)
        ped = start[None] + np.array([-0.8, 0.0]) * t[:, None, None]
    else:
        place = np.array([9.0, 7.5]) + 0.5 * np.stack(
            [np.cos(np.arange(n_peds)), np.sin(np.arange(n_peds))], axis=1
        )
        ped = np.broadcast_to(place, (T, n_peds, 2)).copy()
    ped = ped + g.normal(0, 0.05, ped.shape)
    return EpisodeRecord(
        t=t, robot_pose=pose, robot_vel=np.zeros((T, 2)), ped_pos=ped,
        ped_vel=np.zeros((T, n_peds, 2)), ped_present=np.ones((T, n_peds), bool),
        ped_kind=np.zeros(n_peds, int), robot_goal=np.array([20.0, 5.0]), scenario=scenario,
        n_peds=n_peds, seed=seed, method="test",
    )  # fmt: skip


@pytest.fixture(scope="module")
def dataset() -> Dataset:
    """12 records: scenarios 1 and 2 x N = 4, 5 x 3 demonstrations, split 1/1/1."""
    records = [
        _record(s, n, 100 * s + 10 * n + i) for s in (1, 2) for n in (4, 5) for i in range(3)
    ]
    return Dataset(records, split_indices(records, (1, 1, 1)), {"world": {"n_max": N_MAX}})


@pytest.fixture()
def graphs_path(tmp_path, dataset):
    return emb.cached_graph_splits(ArtefactStore(tmp_path / "cache"), dataset, "sha256:x", 3)


def _jobs(tmp_path, graphs_path, root="cache", n_runs=1):
    store = ArtefactStore(tmp_path / root)
    return emb.ablation_cached_jobs(store, graphs_path, TINY, n_runs=n_runs, seed=0)


def test_graph_splits_follow_the_dataset_split(dataset) -> None:
    splits = emb.graph_splits(dataset, stride=4)
    for name in ("train", "val", "test"):
        recs = getattr(dataset, name)
        assert len(splits[name]) == sum(-(-len(r.t) // 4) for r in recs)
    rec = dataset.test[1]
    g = crowd_graphs(rec.robot_pose[[4], :2], rec.ped_pos[[4]], rec.ped_present[[4]], N_MAX)
    first = -(-len(dataset.test[0].t) // 4)
    np.testing.assert_array_equal(splits["test"].x[first + 1], g.x[0])  # record 1, step 4


def test_graph_splits_are_an_artefact(tmp_path, dataset) -> None:
    store = ArtefactStore(tmp_path)
    a = emb.cached_graph_splits(store, dataset, "sha256:a", 3)
    assert emb.cached_graph_splits(store, dataset, "sha256:a", 3) == a  # reused
    assert emb.cached_graph_splits(store, dataset, "sha256:b", 3) != a  # other dataset
    assert emb.cached_graph_splits(store, dataset, "sha256:a", 2) != a  # other stride


def test_ablation_jobs_are_cached(tmp_path, graphs_path) -> None:
    jobs = _jobs(tmp_path, graphs_path, n_runs=2)
    assert len(jobs) == 18 and len({j.key for j in jobs}) == 18
    assert {j.job.run for j in jobs} == {0, 1} and not any(j.cached() for j in jobs)
    CALLS.clear()
    first = emb.run_ablation(jobs, workers=0, progress=False, job_fn=counting_job)
    assert len(CALLS) == 18 and not any(r["cached"] for r in first)
    for r in first:
        entry = Path(r["artefact"])
        assert entry.parent == tmp_path / "cache" / emb.ABLATION_KIND
        assert {p.name for p in entry.iterdir()} == {
            "model.safetensors",
            "model.json",
            "result.json",
            "meta.json",
        }
    made = [ArtefactStore(tmp_path).meta(r["artefact"])["created_at"] for r in first]
    CALLS.clear()
    second = emb.run_ablation(jobs, workers=0, progress=False, job_fn=counting_job)
    assert CALLS == [] and all(r["cached"] for r in second)  # nothing retrained
    assert [r["test_mse"] for r in second] == [r["test_mse"] for r in first]
    assert [ArtefactStore(tmp_path).meta(r["artefact"])["created_at"] for r in second] == made
    forced = [replace(j, force=True) for j in jobs[:2]]
    emb.run_ablation(forced, workers=0, progress=False, job_fn=counting_job)
    assert len(CALLS) == 2  # force retrains


def test_interrupted_ablation_resumes(tmp_path, graphs_path) -> None:
    CALLS.clear()
    reference = emb.run_ablation(
        _jobs(tmp_path, graphs_path, "uninterrupted"), workers=0, progress=False
    )
    jobs = _jobs(tmp_path, graphs_path, "interrupted")
    with pytest.raises(JobError, match="injected interruption"):
        emb.run_ablation(jobs, workers=0, progress=False, job_fn=failing_after_5)
    assert [j.cached() for j in jobs] == [True] * 5 + [False] * 4
    done_before = {tuple(c) for c in CALLS}
    CALLS.clear()
    resumed = emb.run_ablation(jobs, workers=0, progress=False, job_fn=counting_job)
    assert len(CALLS) == 4 and not done_before & set(CALLS)  # only the unfinished jobs
    assert [r["cached"] for r in resumed] == [True] * 5 + [False] * 4
    assert [r["test_mse"] for r in resumed] == [r["test_mse"] for r in reference]


def test_results_file_and_main_gfae(tmp_path, graphs_path, dataset) -> None:
    results = emb.run_ablation(_jobs(tmp_path, graphs_path, n_runs=2), workers=0, progress=False)
    layout = Layout(tmp_path)
    path = layout.results(GFAEAblation.FILE)
    summary = GFAEAblation(**emb.ablation_summary(results, 12.0, path))
    summary.write(layout)
    on_disk = json.loads(path.read_text())
    assert GFAEAblation.read(layout) == summary
    assert on_disk["seconds"] == 12.0 and on_disk["jobs_trained"] == 18
    runs = ablation_runs({"gfae_ablation.json": on_disk})  # what the report reads
    assert len(runs) == 9 and all(len(v) == 2 for v in runs.values())
    table = table_ii(on_disk)
    best = min(runs, key=lambda k: np.mean(runs[k]))
    row = next(line for line in table.splitlines() if line.startswith(f"| {best[0]} "))
    assert f"**{np.mean(runs[best]):.5f} ±" in row and len(table.splitlines()) == 5
    tm = [r for r in results if (r["layer"], r["pooling"]) == ("transformer", "max")]
    assert on_disk["runs"]["transformer/max"] == [r["test_mse"] for r in tm]
    cached = emb.run_ablation(_jobs(tmp_path, graphs_path, n_runs=2), workers=0, progress=False)
    again = emb.ablation_summary(cached, 0.5, path)
    assert again["seconds"] == 12.0 and again["seconds_this_call"] == 0.5  # training time kept
    paths = emb.export_main_gfae(Layout(tmp_path), results)
    assert paths == [Layout(tmp_path).gfae(0), Layout(tmp_path).gfae(1)]
    graphs, _ = graphs_from_records(dataset.records[:2], N_MAX)
    for r in tm:
        ref, _ = load_gfae(f"{r['artefact']}/{emb.MODEL_FILE}")
        main = emb.load_main_gfae(Layout(tmp_path), r["run"])
        np.testing.assert_array_equal(embed(main, graphs), embed(ref, graphs))
    # a damaged or replaced exported model is never used: its checkpoint sidecar says so
    path = Layout(tmp_path).gfae(1)
    data = bytearray(path.read_bytes())
    data[-1] ^= 0x01
    path.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="gfae_run1.json field 'sha256'"):
        emb.load_main_gfae(Layout(tmp_path), 1)
    path.with_suffix(".json").unlink()
    with pytest.raises(FileNotFoundError, match="gfae_run1.json"):
        load_gfae(path)


def test_embeddings_aligned_and_deterministic(tmp_path, graphs_path, dataset) -> None:
    results = emb.run_ablation(_jobs(tmp_path, graphs_path), workers=0, progress=False)
    emb.export_main_gfae(Layout(tmp_path), results)
    model = emb.load_main_gfae(Layout(tmp_path), 0)
    zs = emb.embed_records(model, dataset.records, N_MAX)
    assert [len(z) for z in zs] == [len(r.t) for r in dataset.records]  # one z per step
    assert all(z.shape[1] == TINY.embedding_dim and z.dtype == np.float32 for z in zs)
    rec, j = dataset.records[7], 11
    g = crowd_graphs(rec.robot_pose[[j], :2], rec.ped_pos[[j]], rec.ped_present[[j]], N_MAX)
    np.testing.assert_allclose(zs[7][j], embed(model, g)[0], rtol=1e-5, atol=1e-6)
    again = emb.embed_records(model, dataset.records, N_MAX)
    assert all(np.array_equal(a, b) for a, b in zip(zs, again, strict=True))

    path, reused = emb.embed_dataset(Layout(tmp_path), dataset, "sha256:d", run=0)
    assert not reused
    loaded = load_embeddings(Layout(tmp_path), 0, dataset.records)
    assert all(np.array_equal(a, b) for a, b in zip(zs, loaded, strict=True))
    assert emb.embed_dataset(Layout(tmp_path), dataset, "sha256:d", run=0) == (path, True)
    save_gfae(Layout(tmp_path).gfae(0), model, model.cfg)  # the same model, saved again
    assert emb.embed_dataset(Layout(tmp_path), dataset, "sha256:d", run=0) == (path, True)
    with torch.no_grad():
        next(model.parameters())[0] += 1e-3
    save_gfae(Layout(tmp_path).gfae(0), model, model.cfg)  # another model
    assert emb.embed_dataset(Layout(tmp_path), dataset, "sha256:d", run=0) == (path, False)
    assert emb.embed_dataset(Layout(tmp_path), dataset, "sha256:e", run=0) == (path, False)
    with pytest.raises(ValueError, match="lengths"):
        load_embeddings(Layout(tmp_path), 0, dataset.records[1:] + dataset.records[:1])
    path.write_bytes(path.read_bytes()[:-8])  # truncated
    with pytest.raises(ValueError, match="checksum"):
        load_embeddings(Layout(tmp_path), 0)
    with pytest.raises(FileNotFoundError, match="run 3"):
        load_embeddings(Layout(tmp_path), 3)


def test_tsne_uses_the_same_states_in_both_spaces(tmp_path, dataset) -> None:
    dim = 6
    zs = [rng(i, "z").normal(size=(len(r.t), dim)).astype(np.float32) for i, r in enumerate(dataset.records)]  # fmt: skip
    zs = [z + 3.0 * r.scenario for z, r in zip(zs, dataset.records, strict=True)]
    states = emb.tsne_states(dataset.records, zs, n_points=80, n_max=N_MAX)
    assert len(states.scenario) == 80 and states.raw.shape == (80, 2 * (N_MAX + 1))
    all_graphs, _ = graphs_from_records(dataset.records, N_MAX)
    steps = np.cumsum([0] + [len(r.t) for r in dataset.records])
    for p, (i, j) in enumerate(states.index):
        np.testing.assert_array_equal(states.z[p], zs[i][j])
        np.testing.assert_array_equal(states.raw[p], raw_states(all_graphs)[steps[i] + j])
        assert states.scenario[p] == dataset.records[i].scenario
    assert states.index[0].tolist() == [0, 0] and states.index[-1, 0] == len(dataset.records) - 1

    cfg = emb.TSNEConfig(n_points=80, perplexity=10.0)
    out = emb.tsne_analysis(states, seed=0, cfg=cfg)
    scores = out["scores"]
    for name, X in (("raw", states.raw), ("gfae", states.z), ("gfae_tsne2d", out["gfae_2d"])):
        assert scores[name].items() >= clustering_scores(X, states.scenario, 5, 0).items()
    assert scores["gfae"]["knn_accuracy"] == 1.0  # z separated by construction
    grouped = emb.knn_accuracy_by_demo(states.raw, states.scenario, states.index[:, 0], 5, 0)
    assert scores["raw"]["knn_accuracy_by_demo"] == grouped
    assert out["raw_2d"].shape == out["gfae_2d"].shape == (80, 2)
    np.testing.assert_array_equal(emb.tsne_analysis(states, 0, cfg)["gfae_2d"], out["gfae_2d"])
    assert "GFAE z, 2-D t-SNE" in tsne_table(scores)
    png = plot_tsne(out["raw_2d"], out["gfae_2d"], states.scenario, tmp_path / "t.png")
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_dataset_digest_keys_the_graphs(tmp_path, dataset) -> None:
    folder = tmp_path / "demos"
    folder.mkdir()
    (folder / "records.npz").write_bytes(b"one")
    store = ArtefactStore(tmp_path / "cache")
    a = emb.cached_graph_splits(store, dataset, digest(folder), 3)
    (folder / "records.npz").write_bytes(b"two")
    assert emb.cached_graph_splits(store, dataset, digest(folder), 3) != a


def test_knn_by_demo_ignores_same_demonstration_neighbours() -> None:
    """States clustered by demonstration but not by scenario: the state-level k-NN accuracy
    is about 1 (a state's neighbours are its own demonstration's), the grouped one is not."""
    g = rng(0, "knn")
    demo = np.repeat(np.arange(12), 20)
    labels = np.where(demo % 2 == 0, 1, 2)  # scenario alternates over demonstrations
    X = g.normal(size=(12, 3))[demo] * 10 + g.normal(size=(240, 3)) * 0.1
    assert clustering_scores(X, labels)["knn_accuracy"] > 0.99
    grouped = emb.knn_accuracy_by_demo(X, labels, demo)
    assert grouped < 0.9
    X_sep = X + 100.0 * labels[:, None]  # now the scenario separates the space
    assert emb.knn_accuracy_by_demo(X_sep, labels, demo) == 1.0
    with pytest.raises(ValueError, match="demonstrations per label"):
        emb.knn_accuracy_by_demo(X[:20], labels[:20], demo[:20])
