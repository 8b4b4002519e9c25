"""The GFAE experiments: Table II's ablation, the main GFAE per run, embeddings z_t, t-SNE.

Stage ``gfae_ablation`` (paper Sec. IV-B "Results", Table II):

1. the crowd graphs of every ``stride``-th control step of the train / val / test
   demonstrations (:func:`graph_splits`), stored once as an artefact keyed by the dataset's
   digest and the graph settings (:func:`cached_graph_splits`);
2. 3 graph layers x 3 poolings x ``n_runs`` trainings (:func:`run_ablation`) through an
   Executor, each job an artefact ``<cache>/gfae_ablation/<key>/`` (``result.json`` and
   ``model.safetensors``) keyed by its config, its training seed and the graphs' digest, so an
   interrupted ablation resumes without redoing finished jobs;
3. the test-split reconstruction MSE per job in ``gfae_ablation.json``
   (:func:`ablation_summary`, ``results.GFAEAblation``) and the (TransformerConv, max) model of
   run r copied to ``Layout.gfae(r)`` (:func:`export_main_gfae`): the GFAE every later stage of
   run r uses (the paper's choice, Sec. IV-A).

Stage ``embeddings_tsne`` (paper Fig. 5):

4. z_t for every control step of every demonstration with each run's GFAE
   (:func:`embed_records`), in ``Layout.embeddings(r)`` (``run{r}.npz`` with a manifest
   ``run{r}.json``; ``embedding_store.save_embeddings``, ``embedding_store.load_embeddings``);
5. t-SNE of raw padded states and of z (run 0) for the same evenly subsampled states, and how
   well the scenario labels cluster in each space (:func:`tsne_analysis`).

Run r trains with seed ``1000 seed + r`` (``seeding.run_seed``; docs/protocol.md,
Evaluation protocol: seeds 0..4 for seed 0), so the runs of two root seeds never share a
training seed.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path

import numpy as np

from socialnav_lib.core.artefacts import (
    ArtefactStore,
    Force,
    canonical,
    digest,
    reusable,
)
from socialnav_lib.core.checkpoints import copy_checkpoint
from socialnav_lib.core.executor import run_jobs
from socialnav_lib.core.layout import Layout
from socialnav_lib.core.seeding import run_seed, seed_sequence
from socialnav_lib.core.stats import clustering_scores
from socialnav_lib.demos.dataset import Dataset
from socialnav_lib.demos.embedding_store import (
    dataset_n_max,
    load_embeddings,
    read_embeddings_manifest,
    save_embeddings,
)
from socialnav_lib.demos.graphs import (
    SIM_CENTRE,
    SIM_SCALE,
    CrowdGraphs,
    graphs_from_records,
    raw_states,
    save_graph_splits,
)
from socialnav_lib.methods.gfae.layers import LAYERS, POOLINGS
from socialnav_lib.methods.gfae.model import (
    GFAE,
    AblationJob,
    GFAEConfig,
    ablation_jobs,
    embed,
    load_gfae,
    run_ablation_job,
)
from socialnav_lib.world.records import EpisodeRecord

GRAPHS_KIND = "gfae_graphs"
"""Artefact kind of the crowd-graph splits."""
ABLATION_KIND = "gfae_ablation"
"""Artefact kind of one ablation job (``result.json`` + ``model.safetensors``)."""
GRAPHS_FILE = "graphs.npz"
"""File of the graph splits inside their artefact directory."""
RESULT_FILE = "result.json"
"""File of a job's result inside its artefact directory."""
MODEL_FILE = "model.safetensors"
"""File of a job's trained GFAE inside its artefact directory."""
MAIN_LAYER, MAIN_POOLING = "transformer", "max"
"""The GFAE used downstream: TransformerConv with max pooling (paper Sec. IV-A, Table II)."""


# --- crowd graphs ------------------------------------------------------------------------------


def graph_splits(dataset: Dataset, stride: int = 1) -> dict[str, CrowdGraphs]:
    """Crowd graphs (graphs.py; docs/protocol.md, Models) of every ``stride``-th control step of the
    demonstrations of each split: {'train', 'val', 'test'} -> CrowdGraphs, normalised with the
    simulation hall's centre and scale."""
    n_max = dataset_n_max(dataset)
    return {
        name: graphs_from_records(getattr(dataset, name), n_max, stride=stride)[0]
        for name in ("train", "val", "test")
    }


def cached_graph_splits(
    store: ArtefactStore,
    dataset: Dataset,
    dataset_digest: str,
    stride: int,
    force: Force = False,
) -> Path:
    """Path of the ``.npz`` with :func:`graph_splits` (``graphs.save_graph_splits`` format),
    an artefact keyed by the graph settings and ``dataset_digest`` (``artefacts.digest`` of the
    dataset directory). Its directory's digest is the input of every ablation job."""
    config = {
        "stride": int(stride),
        "n_max": dataset_n_max(dataset),
        "centre": SIM_CENTRE,
        "scale": SIM_SCALE,
    }

    def compute(tmp: Path) -> None:
        save_graph_splits(tmp / GRAPHS_FILE, graph_splits(dataset, stride))

    entry = store.load_or_compute(GRAPHS_KIND, config, [dataset_digest], compute, force)
    return entry / GRAPHS_FILE


# --- the ablation (Table II) -------------------------------------------------------------------


@dataclass(frozen=True)
class CachedJob:
    """One ablation job and where its artefact lives; picklable (for worker processes)."""

    job: AblationJob
    """The training (its ``run`` is the training seed, ``seeding.run_seed``; no
    ``model_path``)."""
    run: int
    """Run index r (0..n_runs-1)."""
    store_root: str
    """Root directory of the :class:`~socialnav_lib.core.artefacts.ArtefactStore`."""
    graphs_digest: str
    """``artefacts.digest`` of the graph splits' artefact directory (the job's input)."""
    force: Force = False
    """Retrain even when the artefact exists (a Unix time: if it was made before then)."""

    @property
    def config(self) -> dict:
        """What the job's key hashes: the GFAE config and the training seed (not the paths)."""
        return {"gfae": self.job.cfg, "seed": self.job.run}

    @property
    def key(self) -> str:
        """The artefact key (``ArtefactStore.key`` of :attr:`config` and the graphs' digest)."""
        return self.entry.name

    @property
    def entry(self) -> Path:
        """The artefact directory (it may not exist yet)."""
        return ArtefactStore(self.store_root).entry(
            ABLATION_KIND, self.config, [self.graphs_digest]
        )

    def cached(self) -> bool:
        """Whether a complete, verified artefact of this job exists."""
        return reusable(self.entry, self.force) and (self.entry / RESULT_FILE).is_file()


def _read_result(cj: CachedJob, entry: Path, cached: bool) -> dict:
    result = json.loads((entry / RESULT_FILE).read_text())
    return result | {"run": cj.run, "seed": cj.job.run, "cached": cached, "artefact": str(entry)}


def run_cached_job(cj: CachedJob, job_fn: Callable[[AblationJob], dict] = run_ablation_job) -> dict:
    """Run one ablation job into its artefact (or reuse it) -> the job's result (the fields of
    ``gfae.run_ablation_job``, ``cpu_seconds``: its CPU time, which unlike its wall ``seconds``
    does not grow when other processes share the cores) with ``run``, ``seed``, ``cached`` and
    ``artefact`` (its directory). ``job_fn`` trains (a picklable stand-in in tests)."""
    computed = []

    def compute(tmp: Path) -> None:
        cpu = time.process_time()
        result = job_fn(replace(cj.job, model_path=str(tmp / MODEL_FILE)))
        result["cpu_seconds"] = time.process_time() - cpu  # this process's CPU time
        (tmp / RESULT_FILE).write_text(json.dumps(result, indent=1, sort_keys=True))
        computed.append(True)

    store = ArtefactStore(cj.store_root)
    entry = store.load_or_compute(ABLATION_KIND, cj.config, [cj.graphs_digest], compute, cj.force)
    return _read_result(cj, entry, cached=not computed)


def ablation_cached_jobs(
    store: ArtefactStore,
    graphs_path: str | Path,
    cfg: GFAEConfig,
    n_runs: int,
    seed: int = 0,
    force: Force = False,
    layers: Sequence[str] = LAYERS,
    poolings: Sequence[str] = POOLINGS,
) -> list[CachedJob]:
    """The jobs of Table II (``gfae.ablation_jobs``: layer x pooling x run) on the graph splits
    at ``graphs_path`` (in their artefact directory, whose digest keys every job)."""
    graphs_digest = digest(Path(graphs_path).parent)
    out = []
    for job in ablation_jobs(graphs_path, cfg, n_runs, layers, poolings):
        training = replace(job, run=run_seed(seed, job.run))
        out.append(CachedJob(training, job.run, str(store.root), graphs_digest, force))
    return out


def run_ablation(
    jobs: Sequence[CachedJob],
    workers: int = 2,
    address: str | None = None,
    progress: bool = True,
    job_fn: Callable[[AblationJob], dict] = run_ablation_job,
) -> list[dict]:
    """Run the ablation ``jobs`` (:func:`ablation_cached_jobs`) -> their results in job order.

    Verified artefacts are read, not recomputed (unless a job has ``force``); the other jobs go
    through ``executor.make_executor(workers, address)`` and each installs its artefact as soon
    as it finishes, so after an interruption (or a failing job) a new call redoes only the
    unfinished ones. ``job_fn`` must be picklable (a module-level function) for process pools.
    """
    fn = partial(run_cached_job, job_fn=job_fn)
    return run_jobs(jobs, fn, workers, address, "GFAE ablation", progress)


def test_mse_per_cell(results: Sequence[dict]) -> dict[str, list[float]]:
    """{"<layer>/<pooling>": [test MSE of run 0, 1, ...]} of ablation results (any order)."""
    cells: dict[str, dict[int, float]] = {}
    for r in results:
        cells.setdefault(f"{r['layer']}/{r['pooling']}", {})[int(r["run"])] = float(r["test_mse"])
    out = {}
    for cell, by_run in cells.items():
        if sorted(by_run) != list(range(len(by_run))):
            raise ValueError(f"results: cell {cell} has runs {sorted(by_run)}, expected 0..n-1")
        out[cell] = [by_run[r] for r in range(len(by_run))]
    return out


def ablation_summary(
    results: Sequence[dict], seconds: float, path: str | Path, provenance: dict | None = None
) -> dict:
    """``gfae_ablation.json`` (to be written at ``path``, ``results.GFAEAblation``):
    ``runs`` ({"<layer>/<pooling>": per-run test MSE}, read by the report), ``seconds``
    (wall time of the stage), ``jobs`` (each job's result without its local path) and
    ``keys`` (the jobs' artefact keys), ``cpu_seconds`` (the jobs' total CPU time; divided by
    the workers it is what the stage takes on otherwise idle cores) and ``provenance`` (e.g. the
    profile, the dataset digest and the graph counts, as given).

    When every job came from the cache and the file at ``path`` already holds the same keys, its
    ``seconds`` (the run that trained them) is kept; ``seconds_this_call`` is this call's."""
    path = Path(path)
    keys = sorted(Path(r["artefact"]).name for r in results)
    this_call = reported = float(seconds)
    previous = None
    if path.is_file():
        try:
            previous = json.loads(path.read_text())
        except ValueError:
            previous = None
    all_cached = all(r["cached"] for r in results)
    if all_cached and isinstance(previous, dict) and previous.get("keys") == keys:
        reported = float(previous.get("seconds", this_call))
    jobs = [{k: v for k, v in r.items() if k != "artefact"} for r in results]
    cpu = [r.get("cpu_seconds") for r in results]
    return {
        "runs": test_mse_per_cell(results),
        "seconds": round(reported, 1),
        "seconds_this_call": round(this_call, 1),
        "jobs_trained": sum(not r["cached"] for r in results),
        "cpu_seconds": None if None in cpu else round(sum(cpu), 1),
        "jobs": jobs,
        "keys": keys,
        "provenance": canonical(provenance or {}, "provenance"),
    }


def export_main_gfae(layout: Layout, results: Sequence[dict]) -> list[Path]:
    """Copy the (TransformerConv, max) checkpoint of each run r to ``layout.gfae(r)``
    (``checkpoints.copy_checkpoint``: both files, verified): the GFAE of every later stage of
    run r. Returns the paths, by run."""
    main = sorted(
        (r for r in results if (r["layer"], r["pooling"]) == (MAIN_LAYER, MAIN_POOLING)),
        key=lambda r: r["run"],
    )
    if not main:
        raise ValueError(f"results: no {MAIN_LAYER}/{MAIN_POOLING} job to export")
    return [copy_checkpoint(Path(r["artefact"]) / MODEL_FILE, layout.gfae(r["run"])) for r in main]


def model_digest(path: str | Path) -> str:
    """Content digest of a safetensors file: SHA-256 over its metadata items and its tensors
    (name, dtype, shape, bytes) in sorted order. Not the file's SHA-256: safetensors writes the
    metadata in no fixed order, so equal models saved twice can differ in their bytes. (It
    reads the tensors without verifying the checkpoint: ``checkpoints`` does that on load.)"""
    from safetensors import safe_open

    h = hashlib.sha256()
    with safe_open(str(path), framework="np") as f:
        h.update(json.dumps(sorted((f.metadata() or {}).items())).encode("utf-8"))
        for name in sorted(f.keys()):
            t = np.ascontiguousarray(f.get_tensor(name))
            h.update(f"{name}|{t.dtype}|{t.shape}|".encode())
            h.update(t.tobytes())
    return "sha256:" + h.hexdigest()


def load_main_gfae(layout: Layout, run: int) -> GFAE:
    """The GFAE of run ``run`` (:func:`export_main_gfae`), in eval mode on the CPU."""
    return load_gfae(layout.gfae(run))[0]


# --- embeddings z_t ----------------------------------------------------------------------------


def embed_records(model: GFAE, records: Sequence[EpisodeRecord], n_max: int) -> list[np.ndarray]:
    """z_t (T_i, d) float32 for every control step of every record (paper Alg. 1 line 7),
    aligned with the records: element i, row j is the embedding of record i at step j."""
    graphs, index = graphs_from_records(records, n_max, stride=1)
    z = embed(model, graphs)  # (sum T_i, d), records one after the other
    lengths = [len(r.t) for r in records]
    if len(index) != sum(lengths):
        raise ValueError(f"records: {len(index)} graphs for {sum(lengths)} steps")
    return np.split(z, np.cumsum(lengths)[:-1]) if records else []


def embed_dataset(
    layout: Layout,
    dataset: Dataset,
    dataset_digest: str,
    run: int,
    force: Force = False,
) -> tuple[Path, bool]:
    """Embeddings of every state of every demonstration with run ``run``'s GFAE, saved with
    ``embedding_store.save_embeddings``; reused when the stored manifest names the same GFAE
    (:func:`model_digest`) and dataset digest. Returns (the ``.npz`` path, whether it was
    reused)."""
    model_path = layout.gfae(run)
    if not model_path.is_file():
        raise FileNotFoundError(f"{model_path}: no GFAE of run {run} (run gfae_ablation first)")
    meta = {"model_digest": model_digest(model_path), "dataset_digest": dataset_digest}
    stored = read_embeddings_manifest(layout, run)
    npz = layout.embeddings(run)[0]
    if not force and stored is not None and all(stored.get(k) == v for k, v in meta.items()):
        try:
            load_embeddings(layout, run, dataset.records)
            return npz, True
        except (OSError, ValueError):
            pass  # damaged: recompute
    zs = embed_records(load_gfae(model_path)[0], dataset.records, dataset_n_max(dataset))
    return save_embeddings(layout, run, zs, meta), False


# --- t-SNE (Fig. 5) ----------------------------------------------------------------------------


TSNE_FORMAT = 2
"""Format of ``tsne.json``: 2 adds the clustering tests (``clustering.clustering_tests``,
field ``tests``); files of format 1 have no ``format`` field."""


@dataclass(frozen=True)
class TSNEConfig:
    """The t-SNE figure and the clustering numbers (our choices; the paper gives none)."""

    n_points: int = 3000
    """States shown: evenly spaced over all steps of all demonstrations, in record order."""
    perplexity: float = 30.0
    """t-SNE perplexity (sklearn's default)."""
    k: int = 5
    """Neighbours of the k-NN scenario classifier (``stats.clustering_scores``)."""
    run: int = 0
    """Run whose GFAE embeds the states."""

    def __post_init__(self) -> None:
        if self.n_points < 10 or self.k < 1 or not self.perplexity > 0:
            raise ValueError(
                f"TSNEConfig: expected n_points >= 10, k >= 1, perplexity > 0, got {self}"
            )


@dataclass(frozen=True)
class TSNEStates:
    """The states of the t-SNE, in both spaces (row p is the same state in each)."""

    index: np.ndarray
    """(P, 2) int64 (record i, step j) of each state."""
    raw: np.ndarray
    """(P, 2 (n_max + 1)) float32 raw padded states (``graphs.raw_states``)."""
    z: np.ndarray
    """(P, d) float32 GFAE embeddings of the same states."""
    scenario: np.ndarray
    """(P,) int scenario (1..4) of each state's demonstration: the colour."""
    n_peds: np.ndarray
    """(P,) int crowd size N of each state's demonstration."""

    @property
    def demo(self) -> np.ndarray:
        """(P,) int the demonstration (record index) of each state."""
        return self.index[:, 0]


def tsne_states(
    records: Sequence[EpisodeRecord], zs: Sequence[np.ndarray], n_points: int, n_max: int
) -> TSNEStates:
    """``n_points`` states evenly spaced (``np.linspace`` over the steps of all records, in
    order) with their raw padded state and z; all states when there are fewer."""
    if len(zs) != len(records) or any(len(z) != len(r.t) for z, r in zip(zs, records, strict=True)):
        raise ValueError("zs: expected one (T_i, d) array per record, T_i its steps")
    graphs, index = graphs_from_records(records, n_max, stride=1)
    total = len(graphs)
    pick = np.unique(np.linspace(0, total - 1, min(n_points, total)).round().astype(np.int64))
    z_all = np.concatenate(zs)  # (sum T_i, d), the same order as the graphs
    scenario = np.array([int(r.scenario) for r in records])[index[pick, 0]]
    n_peds = np.array([int(r.n_peds) for r in records])[index[pick, 0]]
    return TSNEStates(index[pick], raw_states(graphs.subset(pick)), z_all[pick], scenario, n_peds)


def tsne_2d(X: np.ndarray, seed: int, perplexity: float = 30.0) -> np.ndarray:
    """2-D t-SNE coordinates (P, 2) of ``X`` (sklearn, PCA init, automatic learning rate),
    ``random_state`` drawn from the seed stream ``(seed, 'tsne')``."""
    from sklearn.manifold import TSNE

    random_state = int(seed_sequence(seed, "tsne").generate_state(1)[0] >> 1)
    tsne = TSNE(2, perplexity=perplexity, init="pca", random_state=random_state)
    return tsne.fit_transform(np.asarray(X, dtype=np.float64))


def knn_accuracy_by_demo(
    X: np.ndarray, labels: np.ndarray, groups: np.ndarray, k: int = 5, seed: int = 0
) -> float:
    """k-NN scenario accuracy with the cross-validation folds split by demonstration
    (``StratifiedGroupKFold``, up to 5 folds, shuffled with ``seed``): a state's neighbours never
    come from its own demonstration. ``stats.clustering_scores``' folds split states, so the
    near-identical states 0.1 s apart of one demonstration make any space score about 1."""
    from sklearn.model_selection import StratifiedGroupKFold, cross_val_score
    from sklearn.neighbors import KNeighborsClassifier

    X, labels, groups = np.asarray(X, dtype=float), np.asarray(labels), np.asarray(groups)
    if labels.shape != (len(X),) or groups.shape != (len(X),):
        raise ValueError(f"labels / groups: expected shape ({len(X)},)")
    demos_per_label = [len(np.unique(groups[labels == c])) for c in np.unique(labels)]
    n_splits = min(5, min(demos_per_label))
    if n_splits < 2:
        raise ValueError(f"groups: need >= 2 demonstrations per label, got {demos_per_label}")
    cv = StratifiedGroupKFold(n_splits=n_splits, shuffle=True, random_state=seed)
    knn = KNeighborsClassifier(n_neighbors=k)
    return float(cross_val_score(knn, X, labels, groups=groups, cv=cv).mean())


def tsne_analysis(states: TSNEStates, seed: int, cfg: TSNEConfig = TSNEConfig()) -> dict:  # noqa: B008
    """t-SNE of both spaces and how well the scenario labels cluster (the paper's Fig. 5 claim
    made numbers) -> {"scores": JSON for ``tsne.json``, "raw_2d": (P, 2), "gfae_2d": (P, 2)}.

    ``scores`` holds ``raw`` and ``gfae`` (``stats.clustering_scores`` on the full-dimensional
    spaces: raw padded states and z; what the report prints), ``raw_tsne2d`` and
    ``gfae_tsne2d`` (the same scores on the 2-D t-SNE coordinates), and the settings. Each
    space also has ``knn_accuracy_by_demo`` (:func:`knn_accuracy_by_demo`)."""
    labels = states.scenario
    raw_2d = tsne_2d(states.raw, seed, cfg.perplexity)
    gfae_2d = tsne_2d(states.z, seed, cfg.perplexity)
    spaces = {"raw": states.raw, "gfae": states.z, "raw_tsne2d": raw_2d, "gfae_tsne2d": gfae_2d}
    scores = {
        name: clustering_scores(X, labels, k=cfg.k, seed=seed)
        | {"knn_accuracy_by_demo": knn_accuracy_by_demo(X, labels, states.demo, cfg.k, seed)}
        for name, X in spaces.items()
    }
    scores |= {
        "spaces": {
            "raw": f"raw padded states, {states.raw.shape[1]}-D (graphs.raw_states)",
            "gfae": f"GFAE embedding z of run {cfg.run}, {states.z.shape[1]}-D",
            "raw_tsne2d": "2-D t-SNE coordinates of the raw states",
            "gfae_tsne2d": "2-D t-SNE coordinates of z",
        },
        "n_points": int(len(labels)),
        "per_scenario": {str(s): int((labels == s).sum()) for s in np.unique(labels)},
        "perplexity": cfg.perplexity,
        "k": cfg.k,
        "run": cfg.run,
        "seed": seed,
    }
    return {"scores": scores, "raw_2d": raw_2d, "gfae_2d": gfae_2d}
