"""The real-world experiment: BC and GE+CNMP learnt from 5 s windows of real data and tested by
replay on scenes they never saw, beside two policies that ignore people and the recorded robots
(paper Sec. IV-B "Real-World Dataset Experiments", Table III and Fig. 6).

The windows, their sources and their frame are ``real_world.store`` (and the source modules);
the replay and the rows that learn nothing ``real_world.replay``; the results file and Fig. 6's
samples ``experiments.real_world_results``; the stage ``stages.real_world``. The stage's sizes
(``RealWorldConfig``) and the models' view of a window, with the choices the paper leaves open,
are ``experiments.real_world_setup``. This module holds the jobs and :func:`run_experiment`.

Run r is fold r, so the runs' spread includes test-set variation and paired t-tests pair folds.
Per run r and learnt method, one job (:class:`RealWorldJob`, :func:`run_job`) of cached
artefacts: the GFAE of run r on the train windows' crowd graphs (GE+CNMP only), the model
(GE+CNMP on (t, p_t, z_t, g); BC on [raw padded state, g]) trained on the train windows with model
selection on the validation windows, and its replay evaluation on the test windows. Jobs go
through ``executor.run_jobs``; an interrupted stage resumes from the finished artefacts. The rows
that learn nothing are scored in the stage itself (``real_world.replay.reference_records``).
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from socialnav_lib.core import executor
from socialnav_lib.core.artefacts import (
    ArtefactStore,
    Force,
    canonical,
    digest,
    reusable,
)
from socialnav_lib.core.checkpoints import save_checkpoint
from socialnav_lib.core.executor import one_torch_thread
from socialnav_lib.core.layout import Layout
from socialnav_lib.core.seeding import run_seed
from socialnav_lib.experiments.real_world_setup import (
    RealWorldConfig,
    window_graphs,
    window_trajectories,
)
from socialnav_lib.methods.gfae.model import load_gfae, save_gfae, train_gfae
from socialnav_lib.methods.learning import parameter_count
from socialnav_lib.methods.policy import MODEL_FILE, make_policy, read_info
from socialnav_lib.methods.registry import family
from socialnav_lib.methods.table import METHODS as METHOD_SPECS
from socialnav_lib.methods.table import model_config
from socialnav_lib.real_world.replay import (
    GROUND_TRUTH,
    STAND_STILL,
    STRAIGHT_LINE,
    evaluate_policy,
    reference_records,
)
from socialnav_lib.real_world.store import (
    WindowSource,
    cached_windows,
    load_windows,
    require_data,
)
from socialnav_lib.world.records import RECORDS_FILE, load_records, save_records
from socialnav_lib.world.sim.world import WorldConfig

LEARNT_METHODS = ("BC", "GE+CNMP")
"""The learnt methods of Table III (paper order); their specs are in ``methods.table``."""
GFAE_KIND = "real_world_gfae"
"""Artefact kind of one run's GFAE on one dataset (checkpoint ``gfae.safetensors`` +
``gfae.json``, and :data:`INFO_FILE` with how its training went)."""
TRAIN_KIND = "real_world_policies"
"""Artefact kind of one trained model (checkpoint ``methods.policy.MODEL_FILE``, its info
what ``methods.policy.make_policy`` reads)."""
EVAL_KIND = "real_world_eval"
"""Artefact kind of one replay evaluation (``records.npz`` + :data:`INFO_FILE`)."""
GFAE_FILE = "gfae.safetensors"
"""The GFAE inside its artefact (``gfae.save_gfae``: a checkpoint)."""
INFO_FILE = "info.json"
"""Seconds and sizes of a GFAE training or a replay evaluation, inside its artefact."""


# --- jobs ----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RealWorldJob:
    """One (dataset, method, run): GFAE (GE methods), training and replay evaluation on fold r,
    each a cached artefact; picklable (for worker processes)."""

    dataset: str
    """A name of ``real_world.store.SOURCES``."""
    method: str
    """A name of :data:`LEARNT_METHODS` (its spec in ``table.METHODS``)."""
    run: int
    """Run index r = the test fold."""
    seed: int
    """Training seed of run r (``seeding.run_seed``: 1000 x root seed + r)."""
    cfg: RealWorldConfig
    """The stage's sizes."""
    windows_path: str
    """The dataset's ``windows.npz`` (``real_world.store.cached_windows``)."""
    store_root: str
    """Root of the artefact store (``Layout.cache``)."""
    force: Force = False
    """Recompute every artefact of the job even when cached (a Unix time: those made before)."""

    @property
    def source(self) -> WindowSource:
        """The dataset's window source."""
        return self.cfg.source(self.dataset)

    @property
    def cost(self) -> int:
        """The method family's cost rank (``executor.run_jobs`` submits the costly first)."""
        return family(METHOD_SPECS[self.method].family).cost

    def cached(self) -> bool:
        """Whether every artefact of the job exists, verifies and is kept under ``force``
        (:func:`artefacts.reusable`; then :func:`run_job` only reads)."""
        store = ArtefactStore(self.store_root)
        try:
            inputs = [digest(Path(self.windows_path).parent)]
            if METHOD_SPECS[self.method].crowd == "gfae":
                g = store.entry(GFAE_KIND, self.gfae_config, inputs)
                if not reusable(g, self.force):
                    return False
                inputs.append(digest(g))
            t = store.entry(TRAIN_KIND, self.train_config, inputs)
            if not reusable(t, self.force):
                return False
            e = store.entry(EVAL_KIND, self.eval_config, [digest(t)] + inputs[1:])
            return reusable(e, self.force)
        except (FileNotFoundError, ValueError):
            return False

    @property
    def frame(self) -> dict:
        """How positions enter the models (part of every key)."""
        c = self.cfg
        return {"n_max": c.n_crowd, "scale": self.source.scale, "step_stride": c.step_stride}

    @property
    def gfae_config(self) -> dict:
        """What the GFAE artefact's key hashes (with the windows' digest)."""
        c = self.cfg
        return {
            "dataset": self.dataset,
            "source": self.source,
            "fold": self.run,
            "seed": self.seed,
            "gfae": c.gfae,
            "max_graphs": c.gfae_max_graphs,
            "frame": self.frame,
        }

    @property
    def train_config(self) -> dict:
        """What the model artefact's key hashes (with the windows' and GFAE's digests)."""
        spec = METHOD_SPECS[self.method]
        model = model_config(spec, self.cfg.models)
        return {
            "dataset": self.dataset,
            "source": self.source,
            "fold": self.run,
            "method": dataclasses.asdict(spec),
            "seed": self.seed,
            "model": model,
            "frame": self.frame,
        }

    @property
    def eval_config(self) -> dict:
        """What the evaluation artefact's key hashes (with the model's and GFAE's digests)."""
        return {
            "dataset": self.dataset,
            "source": self.source,
            "fold": self.run,
            "method": self.method,
            "time_limit": self.source.time_limit,
            "n_crowd": self.cfg.n_crowd,
            "plans": self.cfg.plans(),
        }


def _train_gfae(job: RealWorldJob, split: dict, tmp: Path, progress: bool) -> None:
    cfg, scale = job.cfg, job.source.scale
    train = window_graphs(split["train"], cfg, scale, cfg.gfae_max_graphs)
    val = window_graphs(split["val"], cfg, scale, cfg.gfae_max_graphs)
    start = time.perf_counter()
    model, hist = train_gfae(cfg.gfae, train, val, job.seed, progress=progress)
    save_gfae(tmp / GFAE_FILE, model, cfg.gfae)
    info = {
        "seconds": round(time.perf_counter() - start, 2),
        "best_val_loss": hist["best_val_loss"],
        "n_epochs": hist["n_epochs"],
        "n_graphs": len(train),
        "parameter_count": parameter_count(model),
    }
    (tmp / INFO_FILE).write_text(json.dumps(info, indent=1, sort_keys=True))


def _train_model(
    job: RealWorldJob, split: dict, gfae_entry: Path | None, tmp: Path, progress: bool
) -> None:
    """Train the job's model on the train windows (validation windows for selection) and
    write the checkpoint with the info that ``methods.policy.make_policy`` reads (and
    ``gfae_artefact``, the GFAE's folder relative to the store root, for GE methods)."""
    gfae = None if gfae_entry is None else load_gfae(Path(gfae_entry) / GFAE_FILE)[0]
    cfg, spec, scale = job.cfg, METHOD_SPECS[job.method], job.source.scale
    crowd = gfae if spec.crowd == "gfae" else None
    train = window_trajectories(split["train"], cfg, scale, crowd)
    val = window_trajectories(split["val"], cfg, scale, crowd)
    model_cfg = model_config(spec, cfg.models)
    start = time.perf_counter()
    fam = family(spec.family)
    model, hist, extra = fam.train(model_cfg, train, val, spec.include_p, job.seed, progress)
    info = {
        "method": job.method,
        "family": spec.family,
        "crowd": spec.crowd,
        "dataset": job.dataset,
        "run": job.run,
        "fold": job.run,
        "seed": job.seed,
        "model_config": canonical(model_cfg),
        "n_max": cfg.n_crowd,
        "centre": [0.0, 0.0],
        "scale": scale,
        "step_dt": cfg.step_dt,
        "n_train_windows": len(split["train"]),
        "n_val_windows": len(split["val"]),
        "parameter_count": parameter_count(model),
        "seconds": round(time.perf_counter() - start, 2),
        "best_val_loss": hist.best_val_loss,
        "best_step": hist.best_step,
        "history": dataclasses.asdict(hist),
        "gfae_artefact": None if gfae_entry is None else f"{GFAE_KIND}/{Path(gfae_entry).name}",
    } | extra
    save_checkpoint(tmp / MODEL_FILE, model.state_dict(), info)


def _evaluate(job: RealWorldJob, split: dict, train_entry: Path, gfae, tmp: Path) -> None:
    policy = make_policy(train_entry, gfae, job.cfg.plans())
    start = time.perf_counter()
    records = evaluate_policy(
        lambda ws: policy, split["test"], job.source.time_limit, job.cfg.n_crowd
    )
    save_records(tmp / RECORDS_FILE, records)
    seconds = round(time.perf_counter() - start, 2)
    (tmp / INFO_FILE).write_text(json.dumps({"seconds": seconds, "episodes": len(records)}))


def run_job(job: RealWorldJob, progress: bool = False) -> dict:
    """Run (or reuse) the job's artefacts: GFAE (GE methods) -> model -> replay evaluation.

    Returns {dataset, method, run, seed, train_artefact, eval_artefact, gfae_artefact,
    parameter_count, train_seconds, eval_seconds, computed (the stages done now)}. One torch
    thread (jobs run in parallel processes, one core each)."""
    store = ArtefactStore(job.store_root)
    spec = METHOD_SPECS[job.method]
    cache: dict = {}
    computed: list[str] = []

    def split() -> dict:
        if "split" not in cache:
            cache["split"] = job.source.split(load_windows(job.windows_path), job.run)
        return cache["split"]

    with one_torch_thread():
        inputs = [digest(Path(job.windows_path).parent)]
        gfae, gfae_entry = None, None
        if spec.crowd == "gfae":

            def compute_gfae(tmp: Path) -> None:
                _train_gfae(job, split(), tmp, progress)
                computed.append("gfae")

            gfae_entry = store.load_or_compute(
                GFAE_KIND, job.gfae_config, inputs, compute_gfae, job.force
            )
            gfae = load_gfae(gfae_entry / GFAE_FILE)[0]
            inputs = inputs + [digest(gfae_entry)]

        def compute_model(tmp: Path) -> None:
            _train_model(job, split(), gfae_entry, tmp, progress)
            computed.append("train")

        train_entry = store.load_or_compute(
            TRAIN_KIND, job.train_config, inputs, compute_model, job.force
        )
        eval_inputs = [digest(train_entry)] + inputs[1:]

        def compute_eval(tmp: Path) -> None:
            _evaluate(job, split(), train_entry, gfae, tmp)
            computed.append("eval")

        eval_entry = store.load_or_compute(
            EVAL_KIND, job.eval_config, eval_inputs, compute_eval, job.force
        )
    info = read_info(train_entry)
    eval_info = json.loads((eval_entry / INFO_FILE).read_text())
    return {
        "dataset": job.dataset,
        "method": job.method,
        "run": job.run,
        "seed": job.seed,
        "gfae_artefact": None if gfae_entry is None else str(gfae_entry),
        "train_artefact": str(train_entry),
        "eval_artefact": str(eval_entry),
        "parameter_count": info["parameter_count"],
        "train_seconds": info["seconds"],
        "eval_seconds": eval_info["seconds"],
        "computed": computed,
    }


def make_jobs(
    cfg: RealWorldConfig,
    windows_paths: Mapping[str, str | Path],
    store_root: str | Path,
    n_runs: int,
    seed: int = 0,
    force: Force = False,
) -> list[RealWorldJob]:
    """Every (dataset, method, run) job, GE+CNMP first (the longest), then dataset, run;
    ValueError if ``n_runs`` exceeds a source's folds."""
    for s in cfg.sources:
        if not 1 <= n_runs <= s.n_folds:
            raise ValueError(
                f"n_runs: expected 1..{s.n_folds} (the folds of {s.name}), got {n_runs}"
            )
    order = sorted(LEARNT_METHODS, key=lambda m: -family(METHOD_SPECS[m].family).cost)
    return [
        RealWorldJob(d, m, r, run_seed(seed, r), cfg, str(windows_paths[d]), str(store_root), force)
        for m in order
        for d in cfg.datasets
        for r in range(n_runs)
    ]


def run_jobs(
    jobs: Sequence[RealWorldJob],
    workers: int = 2,
    address: str | None = None,
    progress: bool = True,
) -> list[dict]:
    """:func:`run_job` of every job in job order (``executor.run_jobs``: fully cached jobs are
    read here, the others install each artefact as it is done, so an interrupted stage
    resumes)."""
    return executor.run_jobs(jobs, run_job, workers, address, "real-world jobs", progress)


# --- the experiment ------------------------------------------------------------------------------


@dataclass(frozen=True)
class DatasetOutcome:
    """What the stage produced for one dataset."""

    dataset: str
    """A name of ``real_world.store.SOURCES``."""
    source: WindowSource
    """Its window source."""
    parts: dict
    """{part: its kept windows}, in their window frames."""
    splits: list
    """Per run r, ``source.split(parts, r)``."""
    records: dict
    """{row: [episode records of run 0, run 1, ...]}, one record per test (or reference) window
    of that run."""
    jobs: list
    """The :func:`run_job` results of this dataset."""

    @property
    def rows(self) -> list[str]:
        """Table III's rows present, in order."""
        order = [*LEARNT_METHODS, STRAIGHT_LINE, STAND_STILL, GROUND_TRUTH, self.source.reference]
        return [r for r in order if r in self.records]


def run_experiment(
    cfg: RealWorldConfig,
    layout: Layout,
    data_dir: str | Path,
    n_runs: int = 5,
    seed: int = 0,
    workers: int = 2,
    address: str | None = None,
    force: Force = False,
    progress: bool = True,
) -> dict[str, DatasetOutcome]:
    """The whole experiment except writing results: windows (read from the fetched data in
    ``data_dir``), jobs of every dataset together (so the workers stay busy), the
    rows that learn nothing. Writes only into the artefact cache ``layout.cache``;
    FileNotFoundError naming the fetch command first if the data are missing."""
    require_data(data_dir, cfg.sources)
    if abs(cfg.step_dt - WorldConfig().dt) > 1e-9:
        raise ValueError(
            f"RealWorldConfig.step_stride: a model step of {cfg.step_dt} s must equal the "
            f"control step dt = {WorldConfig().dt} s"
        )
    store = ArtefactStore(layout.cache)
    paths = {s.name: cached_windows(store, s, data_dir, force, progress) for s in cfg.sources}
    jobs = make_jobs(cfg, paths, store.root, n_runs, seed, force)
    done = run_jobs(jobs, workers, address, progress)
    out = {}
    for source in cfg.sources:
        d = source.name
        parts = load_windows(paths[d])
        splits = [source.split(parts, r) for r in range(n_runs)]
        mine = sorted((r for r in done if r["dataset"] == d), key=lambda r: (r["method"], r["run"]))
        records: dict[str, list] = {}
        for r in mine:
            records.setdefault(r["method"], []).append(
                load_records(Path(r["eval_artefact"]) / RECORDS_FILE)
            )
        for split in splits:
            for row, recs in reference_records(
                split, source.time_limit, source.reference, cfg.n_crowd
            ).items():
                records.setdefault(row, []).append(recs)
        out[d] = DatasetOutcome(d, source, parts, splits, records, mine)
    return out
