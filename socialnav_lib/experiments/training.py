"""Training every navigation method: one cached training job per (method, run).

Stage ``train_policies`` (paper Alg. 1 stage 2 and Sec. IV-B "Baselines"): for each run r and
each method of ``methods.table.METHODS``, one training job (:class:`TrainJob`,
:func:`train_job`) on the train split with validation-based model selection
(``learning.fit``), seeded with ``seeding.run_seed(seed, r)`` and, for the GE methods,
on the embeddings z_t of run r's GFAE (``embedding_store.load_embeddings``). Each job is an
artefact ``<cache>/policies/<key>/`` (the checkpoint ``model.safetensors`` + ``model.json``,
``checkpoints.save_checkpoint``, whose info says what the model is and how its training went)
keyed by the method, its model config, the seed and the digests of its inputs (the dataset, and
the embeddings of run r), so an interrupted stage resumes. Loading reads weights only, never
unpickles, and verifies the checkpoint's checksum. The trained checkpoints are evaluated in
simulation by ``experiments.sim_eval``.

The training data of every method come from the same demonstrations, in one normalised frame
(``graphs.SIM_CENTRE`` / ``SIM_SCALE``, the GFAE's graph normalisation):
p_t and g are the normalised robot position and goal, z_t is the GFAE embedding of run r (GE
methods) or the raw padded state ``graphs.raw_states`` (BC, Diffusion Policy, CNMP on raw states;
``embedding_store.crowd_states``).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from socialnav_lib.core.artefacts import (
    ArtefactStore,
    Force,
    canonical,
    digest,
    reusable,
    verify,
)
from socialnav_lib.core.checkpoints import save_checkpoint
from socialnav_lib.core.executor import one_torch_thread, run_jobs
from socialnav_lib.core.layout import Layout
from socialnav_lib.core.seeding import run_seed
from socialnav_lib.demos.dataset import Dataset, content_digest, load_dataset
from socialnav_lib.demos.embedding_store import crowd_states, dataset_n_max
from socialnav_lib.demos.graphs import SIM_CENTRE, SIM_SCALE
from socialnav_lib.methods.learning import Trajectories, parameter_count
from socialnav_lib.methods.policy import MODEL_FILE, read_info
from socialnav_lib.methods.registry import family
from socialnav_lib.methods.table import METHODS, MethodSpec, model_config
from socialnav_lib.world.records import EpisodeRecord

TRAIN_KIND = "policies"
"""Artefact kind of one training job."""


# --- training data -----------------------------------------------------------------------------


def normalise(xy: np.ndarray, centre: Sequence[float] = SIM_CENTRE, scale: float = SIM_SCALE):
    """World positions [m] -> the models' frame (p - centre) / scale (the graphs' normalisation)."""
    return (np.asarray(xy, dtype=np.float64) - np.asarray(centre, dtype=np.float64)) / scale


def demo_trajectories(records: Sequence[EpisodeRecord], zs: Sequence[np.ndarray]) -> Trajectories:
    """:class:`~socialnav_lib.methods.learning.Trajectories` of ``records``: t, normalised p_t
    and g, and crowd states ``zs`` (one (T_i, d) array per record, e.g. z_t or raw states)."""
    if len(zs) != len(records):
        raise ValueError(f"zs: expected one array per record ({len(records)}), got {len(zs)}")
    return Trajectories(
        t=tuple(np.asarray(r.t) for r in records),
        p=tuple(normalise(r.robot_pose[:, :2]) for r in records),
        z=tuple(zs),
        g=np.stack([normalise(r.robot_goal) for r in records]) if records else np.zeros((0, 2)),
    )


def step_dt(records: Sequence[EpisodeRecord]) -> float:
    """The demonstrations' step [s] (one BC / Diffusion action); ValueError unless uniform."""
    steps = np.concatenate([np.diff(r.t) for r in records])
    if steps.size == 0 or np.ptp(steps) > 1e-9:
        raise ValueError("records: expected a uniform time step in every demonstration")
    return float(steps[0])


# --- training jobs -----------------------------------------------------------------------------


@dataclass(frozen=True)
class TrainJob:
    """One (method, run) training; picklable (for worker processes)."""

    method: str
    """A key of ``methods.table.METHODS``."""
    run: int
    """Run index r: the GE methods use run r's GFAE embeddings."""
    seed: int
    """Training seed (``seeding.run_seed(root seed, run)``)."""
    model_cfg: Any
    """The model's config (the family's, with the method's overrides:
    ``table.model_config``)."""
    out_dir: str
    """Project root (a :class:`~socialnav_lib.core.layout.Layout`'s): its demonstrations, embeddings
    and artefact store."""
    n_max: int
    """Pedestrian slots of the demonstrations' world."""
    inputs: tuple[str, ...]
    """Digests of the inputs: the dataset directory, and (GE methods) run r's embeddings."""
    hold: float = 0.0
    """Seconds of each demonstration kept after its arrival on the goal (``Dataset.with_hold``;
    a choice made on validation episodes, ``choices``)."""
    force: Force = False
    """Retrain even if the artefact exists (a Unix time: if it was made before then)."""

    @property
    def spec(self) -> MethodSpec:
        """The method's :class:`MethodSpec`."""
        return METHODS[self.method]

    @property
    def family(self) -> str:
        """The model family trained."""
        return self.spec.family

    @property
    def cost(self) -> int:
        """The family's cost rank (``executor.run_jobs`` submits the costly jobs first)."""
        return family(self.family).cost

    @property
    def config(self) -> dict:
        """What the key hashes (everything that determines the checkpoint, no paths)."""
        return {
            "method": dataclasses.asdict(self.spec),
            "seed": self.seed,
            "model": self.model_cfg,
            "frame": {"n_max": self.n_max, "centre": SIM_CENTRE, "scale": SIM_SCALE},
            "hold": self.hold,
        }

    @property
    def entry(self) -> Path:
        """The artefact directory (it may not exist yet)."""
        store = ArtefactStore(Layout(self.out_dir).cache)
        return store.entry(TRAIN_KIND, self.config, list(self.inputs))

    def cached(self) -> bool:
        """Whether a complete, verified artefact of this job exists."""
        return reusable(self.entry, self.force)


@functools.lru_cache(maxsize=8)
def _n_max(data_dir: str, dataset_digest: str) -> int:
    """The pedestrian slots of the dataset in ``data_dir`` whose records digest to
    ``dataset_digest`` (read once: a study asks for jobs a dozen times)."""
    return dataset_n_max(load_dataset(data_dir))


def training_jobs(
    layout: Layout,
    n_runs: int | Sequence[int],
    models: Mapping[str, Any],
    seed: int = 0,
    methods: Sequence[str] = tuple(METHODS),
    force: Force = False,
    holds: Mapping[str, Sequence[float]] | None = None,
    training: Mapping[str, Mapping[str, Any]] | None = None,
) -> list[TrainJob]:
    """The jobs of every run (``range(n_runs)``, or the runs listed), method and hold time
    (run-major, methods in ``methods`` order, then ``holds[method]``, default ``(0.0,)``), with
    the model configs ``models`` (one per family: ``table.model_config``) and, per
    method, the training overrides ``training[method]`` on top (a training choice of
    ``choices``; default none). Reads the dataset's manifest (n_max) and digests the dataset
    and each run's embeddings (GE methods)."""
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        raise ValueError(f"methods: unknown {unknown}; expected names of {list(METHODS)}")
    holds, training = holds or {}, training or {}
    data_dir = layout.demonstrations
    dataset_digest = content_digest(data_dir)
    n_max = _n_max(str(data_dir), dataset_digest)
    jobs = []
    for run in range(n_runs) if isinstance(n_runs, int) else n_runs:
        emb_digest = None
        for name in methods:
            spec = METHODS[name]
            inputs = [dataset_digest]
            if spec.crowd == "gfae":
                if emb_digest is None:
                    path = layout.embeddings(run)[0]
                    if not path.is_file():
                        raise FileNotFoundError(
                            f"{path}: no embeddings of run {run} (run stage embeddings_tsne first)"
                        )
                    emb_digest = digest(path)
                inputs.append(emb_digest)
            cfg = family(spec.family).configure(model_config(spec, models), training.get(name, {}))
            train_seed = run_seed(seed, run)
            jobs += [
                TrainJob(
                    name, run, train_seed, cfg, str(layout.root), n_max, tuple(inputs), h, force
                )
                for h in holds.get(name, (0.0,))
            ]
    return jobs


def _train(job: TrainJob, dataset: Dataset, zs: Sequence[np.ndarray], progress: bool):
    """(model, TrainHistory, extra info) of one job on the train / val splits, each
    demonstration cut ``job.hold`` seconds after its arrival on the goal."""
    spec, cfg = job.spec, job.model_cfg
    records = dataset.with_hold(job.hold)
    trajs = {
        split: demo_trajectories(
            [records[i] for i in dataset.split[split]],
            [zs[i][: len(records[i].t)] for i in dataset.split[split]],
        )
        for split in ("train", "val")
    }
    train, val = trajs["train"], trajs["val"]
    return family(spec.family).train(cfg, train, val, spec.include_p, job.seed, progress)


def train_job(job: TrainJob, progress: bool = False) -> dict:
    """Train one job into its artefact, or reuse it -> its checkpoint's info plus
    ``artefact`` (the directory) and ``cached`` (True when nothing was trained). Runs on one
    torch thread (jobs run in parallel processes, one core each)."""
    computed = []
    with one_torch_thread():

        def compute(tmp: Path) -> None:
            layout = Layout(job.out_dir)
            dataset = load_dataset(layout.demonstrations)
            zs = crowd_states(job.spec.crowd, layout, job.run, dataset, job.n_max)
            start, cpu = time.perf_counter(), time.process_time()
            model, hist, extra = _train(job, dataset, zs, progress)
            seconds, cpu = time.perf_counter() - start, time.process_time() - cpu
            model.requires_grad_(True)  # the EMA copy of Diffusion Policy is frozen: count it
            info = {
                "method": job.method,
                "family": job.spec.family,
                "crowd": job.spec.crowd,
                "hold": job.hold,
                "run": job.run,
                "seed": job.seed,
                "model_config": canonical(job.model_cfg),
                "n_max": job.n_max,
                "centre": list(SIM_CENTRE),
                "scale": SIM_SCALE,
                "step_dt": step_dt(dataset.train),
                "parameter_count": parameter_count(model),
                "seconds": round(seconds, 2),
                "cpu_seconds": round(cpu, 2),
                "best_val_loss": hist.best_val_loss,
                "best_step": hist.best_step,
                "history": dataclasses.asdict(hist),
                "inputs": list(job.inputs),
            } | extra
            save_checkpoint(tmp / MODEL_FILE, model.state_dict(), info)
            computed.append(True)

        store = ArtefactStore(Layout(job.out_dir).cache)
        entry = store.load_or_compute(TRAIN_KIND, job.config, list(job.inputs), compute, job.force)
    return read_info(entry) | {"artefact": str(entry), "cached": not computed}


def run_training(
    jobs: Sequence[TrainJob], workers: int = 2, address: str | None = None, progress: bool = True
) -> list[dict]:
    """:func:`train_job` of every job, in job order (``executor.run_jobs``)."""
    return run_jobs(jobs, train_job, workers, address, "train policies", progress)


def load_trained(jobs: Sequence[TrainJob]) -> list[dict]:
    """The results of ``jobs`` from their artefacts, without training; FileNotFoundError naming
    the first job that has none (run stage ``train_policies`` first)."""
    missing = [j for j in jobs if verify(j.entry) is None]
    if missing:
        j = missing[0]
        raise FileNotFoundError(
            f"{j.entry}: no trained {j.method} of run {j.run} ({len(missing)} of {len(jobs)} "
            "jobs missing; run stage train_policies with the same profile and seed first)"
        )
    return [train_job(dataclasses.replace(j, force=False)) for j in jobs]  # reads, never trains


def stage_seconds(
    path: str | Path, results: Sequence[dict], seconds: float
) -> dict[str, float | list[str]]:
    """``seconds`` (the stage's wall time), ``seconds_this_call`` and ``keys`` (the artefacts of
    ``results``) for a results file. When every result came from the cache and the file at
    ``path`` already names the same artefacts, its ``seconds`` (of the call that computed them)
    is kept, so a resumed or repeated stage still reports what the computation took."""
    keys = sorted(Path(r["artefact"]).name for r in results)
    reported = this_call = round(float(seconds), 1)
    try:
        previous = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        previous = None
    if all(r["cached"] for r in results) and isinstance(previous, dict):
        if previous.get("keys") == keys and previous.get("seconds") is not None:
            reported = previous["seconds"]
    return {"seconds": reported, "seconds_this_call": this_call, "keys": keys}


def training_summary(results: Sequence[dict], seconds: float, path: str | Path) -> dict:
    """``training.json`` (to be written at ``path``): per method and run the training seconds
    (wall and process CPU), best validation loss, parameter count, best step and the number of
    optimiser steps; the stage's wall time (:func:`stage_seconds`) and how many jobs were
    trained."""
    fields = ("seconds", "cpu_seconds", "best_val_loss", "parameter_count", "best_step", "hold")
    methods: dict[str, dict[str, list]] = {}
    for r in sorted(results, key=lambda r: (r["method"], r["run"])):
        m = methods.setdefault(r["method"], {k: [] for k in (*fields, "steps")})
        for k in fields:
            m[k].append(r.get(k))
        m["steps"].append(r["history"]["step"][-1] if r.get("history") else None)
    return {
        "methods": methods,
        "jobs": len(results),
        "jobs_trained": sum(not r["cached"] for r in results),
    } | stage_seconds(path, results, seconds)
