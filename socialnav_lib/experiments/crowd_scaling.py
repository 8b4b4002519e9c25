"""Navigation quality against crowd size: the question the paper's Sec. V leaves open (issue 14).

The paper ends: "the graph embeddings are constructed via pooling over individual node
representations, and the scalability of this aggregation operation to highly crowded settings
should be verified". Here Table I's models, as they are (trained on N <= 7 with N_max = 7 slots),
drive in crowds no model saw: the crowd sub-scenarios of ``scenarios`` (N = 8, 10, 12 of each
scenario, dense variants at N = 20 and 30; seeds from ``CROWD_SEED_BASE``, disjoint from the
demonstrations', Table I's and the validation configurations'). A model sees the nearest
N_max = 7 pedestrians to the robot (``encoder.CrowdEncoder(nearest=True)``, how the real-world
protocol keeps the nearest 10); the metrics count every pedestrian of the crowd.

- **Methods**: every Table I method with its picked settings (``choices``), every run (not
  the Kernel regression reference, :data:`CROWD_METHODS`); the evaluation jobs are Table I's
  (``choices.table_i_eval_jobs``) with the crowd protocol (:meth:`CrowdScalingConfig.protocol`),
  cached artefacts like Table I's.
- **N = 4..7**: Table I's own episodes (the same checkpoints, settings and configurations; where
  every pedestrian fits the nearest view is the plain one, so nothing would change).
- **Worlds**: one per crowd size, with exactly N pedestrian slots (the simulator computes every
  slot, padded or not, so a 30-slot world would make N = 8 as slow as N = 30).
- **The Demonstrator row**: our demonstrator (the planner, ending and time limit of the
  demonstrations, ``DemoConfig``) on the same configurations, N = 4..7 on Table I's; its quality
  on the crowds is scored as the Demonstrations row is (``dataset.quality``). It is deterministic:
  one run.

Results (:func:`crowd_summary`, ``results.CrowdScaling``): per method per N per metric the
value of every run; the report (``report.crowd.crowd_scaling_section``) tests every method
against GE+CNMP per N and says by a rule written there whether GE+CNMP's advantage changes with N.

**Way (b)**, stage ``crowd_retraining``: GFAE, GE+CNMP, GE+BC and BC retrained with N_max = 30
slots (:data:`scenarios.CROWD_N_MAX`) on demonstrations that include the larger crowds, so that
the pooling itself is tested at size.

- **Data** (:func:`crowd_dataset`): Table I's demonstrations plus ``DemoConfig.per_sub_scenario``
  demonstrations (10) of every crowd sub-scenario, recorded by the same demonstrator with the same
  ending (:func:`crowd_demo_jobs`; seeds from ``CROWD_DEMO_SEED_BASE``, disjoint from the crowds
  evaluated here), split per sub-scenario as Table I's (7 / 1 / 2). It lives in a project root of
  its own, ``Layout.crowd_retraining`` (a :class:`~socialnav_lib.core.layout.Layout` of its own),
  so that every stage function of the paper's pipeline (graphs, GFAE trainings, embeddings,
  policy trainings, evaluations) runs on it unchanged, with its own cache.
- **GFAE**: TransformerConv with each pooling (mean, max, attention), :attr:`CrowdScalingConfig.
  retrain_runs` runs, on every ``retrain_gfae_stride``-th step; the max-pooled one is the GFAE of
  the retrained GE methods (the paper's choice). Its reconstruction MSE on the test
  demonstrations per N (:func:`gfae_mse_by_n`) answers whether max pooling loses the crowd as N
  grows.
- **Policies**: BC, GE+BC, GE+CNMP with Table I's picked settings (hold, planning), evaluated on
  Table I's configurations and on the crowds of every unseen N, seeing every pedestrian.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from socialnav_lib.core import seeding
from socialnav_lib.core.artefacts import ArtefactStore, Force, canonical, reusable
from socialnav_lib.core.executor import one_torch_thread, run_jobs
from socialnav_lib.core.layout import Layout
from socialnav_lib.demos.dataset import (
    Dataset,
    DemoConfig,
    load_dataset,
    quality,
    read_manifest,
    save_dataset,
    split_indices,
)
from socialnav_lib.demos.demonstrator import Demonstrator
from socialnav_lib.demos.graphs import graphs_from_records
from socialnav_lib.experiments.evaluation import EvalConfig, eval_configs, json_float
from socialnav_lib.methods.gfae.model import GFAE, reconstruction_mse
from socialnav_lib.world import metrics, scenarios
from socialnav_lib.world.records import (
    RECORDS_FILE,
    EpisodeRecord,
    load_records,
)
from socialnav_lib.world.rollout import rollout
from socialnav_lib.world.sim.world import WorldConfig

PAPER_NS = scenarios.N_RANGE
"""The crowd sizes of Table I (the models' training range)."""
UNSEEN_NS = scenarios.CROWD_N + scenarios.DENSE_N
"""The crowd sizes no model was trained on."""
NS = PAPER_NS + UNSEEN_NS
"""Every crowd size reported, in order."""
CROWD_METHODS = ("BC", "Diffusion Policy", "GE+BC", "GE+CNMP")
"""Table I's methods, in the paper's order (not the Kernel regression reference: it compares
crowds slot by slot with demonstrations of the same N, and none has more than 7 pedestrians)."""
DEMONSTRATOR = "Demonstrator"
"""The row of the demonstrator."""
VIEW_NEAREST = "the nearest N_max = 7 pedestrians to the robot (CrowdEncoder(nearest=True))"
"""How way (a)'s models see a crowd (the ``view`` of its results)."""
VIEW_EVERYONE = f"every pedestrian (N_max = {scenarios.CROWD_N_MAX} slots, retrained)"
"""How way (b)'s models see a crowd (the ``view`` of its results)."""
KIND = "crowd_demonstrator"
"""Artefact kind of one demonstrator rollout."""
FORMAT = 1
"""``format`` of the results file (the artefacts' keys carry their kind's code version,
``code_versions``)."""
RETRAIN_METHODS = ("BC", "GE+BC", "GE+CNMP")
"""The methods retrained with N_max = 30 (way b; Diffusion Policy is left out, as the issue
asks, for the CPU budget; the Kernel regression reference too: way (b) tests whether the
pooling of the graph embedding scales, and the kernel has none)."""


@dataclass(frozen=True)
class CrowdScalingConfig:
    """Size of the crowd-size study (the ``default`` profile's values)."""

    per_sub_scenario: int = 4
    """Configurations per crowd sub-scenario (scenario, N): 4 x 4 scenarios x 5 sizes = 80
    episodes per run beside Table I's 160 (fewer than Table I's 10 per sub-scenario: a study
    beyond the paper, sized to the hour the whole replication may take; it was 5 until a
    measured 65-minute run)."""
    methods: tuple[str, ...] = CROWD_METHODS
    """Methods evaluated (names of ``table.METHODS``)."""
    retrain_runs: int = 3
    """Way (b): runs of every retrained GFAE and policy (3 instead of 5, for the CPU budget)."""
    retrain_gfae_stride: int = 16
    """Way (b): every ``retrain_gfae_stride``-th step of a demonstration is a GFAE graph (Table
    I's GFAE: every 4th; graphs of 31 slots cost about 3 times as much, and the 9 trainings of
    way (b) must fit the budget)."""
    retrain_methods: tuple[str, ...] = RETRAIN_METHODS
    """Way (b): the methods retrained with N_max = 30."""

    def __post_init__(self) -> None:
        if not 1 <= self.per_sub_scenario <= seeding.SEEDS_PER_SUB_SCENARIO:
            raise ValueError(
                f"CrowdScalingConfig.per_sub_scenario: expected 1..{seeding.SEEDS_PER_SUB_SCENARIO},"
                f" got {self.per_sub_scenario}"
            )
        for name in ("methods", "retrain_methods"):
            if "GE+CNMP" not in getattr(self, name):
                raise ValueError(
                    f"CrowdScalingConfig.{name}: expected GE+CNMP among them, got "
                    f"{getattr(self, name)}"
                )
        for name in ("retrain_runs", "retrain_gfae_stride"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(
                    f"CrowdScalingConfig.{name}: expected an integer >= 1, got {value!r}"
                )

    def protocol(
        self, n_peds: int, table_i: EvalConfig, nearest: bool = True
    ) -> tuple[EvalConfig, WorldConfig]:
        """The evaluation protocol of crowd size ``n_peds`` (one of :data:`UNSEEN_NS`): Table
        I's (time limit, latency calls) on this study's crowds of that size, in a world of
        exactly ``n_peds`` slots, the policies seeing the nearest N_max if ``nearest`` (way a;
        False for the models retrained with N_max = 30, which see everybody)."""
        if n_peds not in UNSEEN_NS:
            raise ValueError(f"n_peds: expected one of {UNSEEN_NS}, got {n_peds!r}")
        cfg = dataclasses.replace(
            table_i,
            per_sub_scenario=self.per_sub_scenario,
            seed_base=seeding.seed_range(
                seeding.CROWD_SEED_BASE, seeding.root_of(table_i.seed_base)
            ),
            crowd_size=n_peds,
            nearest=nearest,
        )
        return cfg, WorldConfig(n_max=n_peds)


# --- the demonstrator ------------------------------------------------------------------------


@dataclass(frozen=True)
class DemonstratorJob:
    """The demonstrator on one protocol's configurations; picklable (for worker processes)."""

    eval_cfg: EvalConfig
    """The configurations (``evaluation.eval_configs``)."""
    world: WorldConfig
    """The simulated world."""
    demos: DemoConfig
    """The demonstrator's constants, ending and time limit (those of the demonstrations)."""
    out_dir: str
    """Project root (a :class:`~socialnav_lib.core.layout.Layout`'s: its artefact store)."""
    force: Force = False
    """Recompute even if the artefact exists."""

    @property
    def cost(self) -> int:
        """The cost rank for ``executor.run_jobs``: 4 (above every method family's: it plans with
        foresight) plus the pedestrians summed over its episodes, so that the longest rollouts
        start first and do not end up last on one worker."""
        return 4 + sum(c.n_peds for c in eval_configs(self.eval_cfg, self.world))

    @property
    def config(self) -> dict:
        """What the key hashes."""
        return {
            "eval": self.eval_cfg.key_config,
            "world": self.world,
            "demonstrator": self.demos.demonstrator,
            "ending": self.demos.ending,
            "time_limit": self.demos.time_limit,
        }

    @property
    def entry(self) -> Path:
        """The artefact directory (it may not exist yet)."""
        return ArtefactStore(Layout(self.out_dir).cache).entry(KIND, self.config)

    def cached(self) -> bool:
        """Whether a complete, verified artefact of this job exists."""
        return reusable(self.entry, self.force)


def demonstrator_job(job: DemonstratorJob, progress: bool = False) -> dict:
    """Roll the demonstrator out on ``eval_configs(job.eval_cfg, job.world)`` into its artefact,
    or reuse it -> {method, run (0), artefact, seconds, cached}. One torch thread."""
    computed = []
    with one_torch_thread():

        def compute(tmp: Path) -> None:
            start = time.perf_counter()
            records = rollout(
                job.world,
                eval_configs(job.eval_cfg, job.world),
                Demonstrator(job.demos.demonstrator),
                time_limit=job.demos.time_limit,
                progress=progress,
                desc="demonstrator",
                ending=job.demos.ending,
            )
            metrics.save_rollout(tmp, records)
            seconds = {"seconds": round(time.perf_counter() - start, 2)}
            (tmp / "info.json").write_text(json.dumps(seconds))  # tmp: installed atomically
            computed.append(True)

        store = ArtefactStore(Layout(job.out_dir).cache)
        entry = store.load_or_compute(KIND, job.config, [], compute, job.force)
    info = json.loads((entry / "info.json").read_text())
    return {
        "method": DEMONSTRATOR,
        "run": 0,
        "artefact": str(entry),
        "seconds": info["seconds"],
        "cached": not computed,
    }


def demonstrator_jobs(
    cfg: CrowdScalingConfig,
    table_i: EvalConfig,
    world: WorldConfig,
    demos: DemoConfig,
    layout: Layout,
    force: Force = False,
) -> list[DemonstratorJob]:
    """The demonstrator on Table I's configurations (``table_i`` in ``world``), then on the
    crowds of every unseen size (:meth:`CrowdScalingConfig.protocol`); cached in ``layout``'s
    store."""
    protocols = [(table_i, world)] + [cfg.protocol(n, table_i) for n in UNSEEN_NS]
    return [DemonstratorJob(e, w, demos, str(layout.root), force) for e, w in protocols]


def run_demonstrator(
    jobs: Sequence[DemonstratorJob], workers: int = 2, desc: str = "demonstrator"
) -> list[dict]:
    """:func:`demonstrator_job` of every job, in job order (``executor.run_jobs``, with a
    progress bar named ``desc``)."""
    return run_jobs(jobs, demonstrator_job, workers, None, desc, True)


# --- results ---------------------------------------------------------------------------------


Rows = Sequence[Mapping[str, float]]
"""The episode rows of one run (``metrics.episode_row``; a rollout artefact keeps them)."""


def _per_n(rows: Rows) -> dict[str, dict[str, float | None]]:
    """{N: {metric: value}} of one run's episodes (``metrics.aggregate_rows_by`` on ``n_peds``)."""
    by_n = metrics.aggregate_rows_by(rows, "n_peds")
    return {str(n): {k: json_float(v[k]) for k in metrics.METRIC_KEYS} for n, v in by_n.items()}


def _values(rows: Rows) -> dict[str, float | None]:
    return {k: json_float(v) for k, v in metrics.aggregate_rows(rows).items() if k != "n_episodes"}


def crowd_summary(
    table_i: Mapping[str, Sequence[Rows]],
    crowds: Mapping[str, Sequence[Rows]],
    demonstrator_table_i: Rows,
    demonstrator_crowds: Rows,
    crowd_quality: Mapping | None,
    view: str = VIEW_NEAREST,
) -> dict:
    """The ``crowd_scaling.json`` contents.

    ``table_i`` / ``crowds``: {method: [episode rows of run 0, run 1, ...]} on Table I's
    configurations / on the crowds of every unseen size (any order); the demonstrator's rows
    on both, and ``crowd_quality``, the quality of its crowd episodes (``dataset.quality``).
    Returns ``{"ns", "paper_ns",
    "unseen_ns", "n_runs", "episodes": {N: episodes per run}, "methods": {name: {"per_n": {N:
    {metric: [value per run]}}, "paper_crowds": {metric: [value per run]}}}, "demonstrator":
    {"per_n": {N: {metric: value}}, "paper_crowds": {metric: value}, "quality": quality of the
    crowds}}``; "paper_crowds" pools N = 4..7 (Table I's numbers). ValueError unless every
    method has the same runs on both."""
    methods = {}
    n_runs = {len(runs) for runs in (*table_i.values(), *crowds.values())}
    if set(table_i) != set(crowds) or len(n_runs) != 1:
        raise ValueError(
            f"table_i, crowds: expected the same methods with the same number of runs, got "
            f"{sorted(table_i)} and {sorted(crowds)} with runs {sorted(n_runs)}"
        )
    for name in table_i:
        runs = [[*a, *b] for a, b in zip(table_i[name], crowds[name], strict=True)]
        by_run = [_per_n(rows) for rows in runs]
        per_n = {
            n: {k: [run[n][k] for run in by_run] for k in metrics.METRIC_KEYS} for n in by_run[0]
        }
        pooled = [_values(rows) for rows in table_i[name]]
        methods[name] = {
            "per_n": per_n,
            "paper_crowds": {k: [run[k] for run in pooled] for k in pooled[0]},
        }
    demo = [*demonstrator_table_i, *demonstrator_crowds]
    episodes = metrics.aggregate_rows_by(demo, "n_peds")
    return {
        "ns": list(NS),
        "paper_ns": list(PAPER_NS),
        "unseen_ns": list(UNSEEN_NS),
        "n_runs": n_runs.pop(),
        "episodes": {str(n): int(v["n_episodes"]) for n, v in episodes.items()},
        "methods": methods,
        "demonstrator": {
            "per_n": _per_n(demo),
            "paper_crowds": _values(demonstrator_table_i),
            "quality": crowd_quality,
        },
        "view": view,
        "format": FORMAT,
    }


def load_job_records(results: Sequence[Mapping]) -> list[list[EpisodeRecord]]:
    """The records of demonstrator job results (:func:`demonstrator_job`), in order."""
    return [load_records(Path(r["artefact"]) / RECORDS_FILE) for r in results]


def crowd_summary_from_jobs(
    evals: Sequence[Mapping],
    n_table_i: int,
    demonstrator: Sequence[Mapping],
    ending,
    view: str = VIEW_NEAREST,
) -> dict:
    """:func:`crowd_summary` of job results: ``evals``, the evaluation jobs' (Table I's first
    ``n_table_i``, then the crowds'), and ``demonstrator``, the demonstrator jobs'
    (:func:`demonstrator_jobs`: Table I's first), recorded with ``ending``. Reads the episode
    rows each rollout artefact keeps (``metrics.rollout_rows``); only the demonstrator's crowd
    episodes are loaded, for their quality."""
    crowd_records = [r for records in load_job_records(demonstrator[1:]) for r in records]
    demo_rows = [metrics.rollout_rows(r["artefact"]) for r in demonstrator]
    return crowd_summary(
        metrics.rows_by_method_run(evals[:n_table_i]),
        metrics.rows_by_method_run(evals[n_table_i:]),
        demo_rows[0],
        [row for rows in demo_rows[1:] for row in rows],
        quality(crowd_records, ending),
        view,
    )


# --- way (b): retrained with N_max = 30 --------------------------------------------------------


def crowd_demo_jobs(
    demos: DemoConfig, layout: Layout, force: Force = False
) -> list[DemonstratorJob]:
    """The demonstrator recording ``demos.per_sub_scenario`` demonstrations of every crowd
    sub-scenario (one job per N, in a world of exactly N slots; seeds ``CROWD_DEMO_SEED_BASE``),
    with the demonstrations' constants, ending and time limit; cached in ``layout``'s store."""
    jobs = []
    base = seeding.seed_range(seeding.CROWD_DEMO_SEED_BASE, seeding.root_of(demos.seed_base))
    for n in UNSEEN_NS:
        configs = EvalConfig(per_sub_scenario=demos.per_sub_scenario, seed_base=base, crowd_size=n)
        jobs.append(DemonstratorJob(configs, WorldConfig(n_max=n), demos, str(layout.root), force))
    return jobs


def crowd_dataset(
    table_i: Dataset, table_i_digest: str, crowd: Sequence[EpisodeRecord], demos: DemoConfig
) -> Dataset:
    """Table I's demonstrations (``table_i``, whose directory digest is ``table_i_digest``) and
    the crowd demonstrations ``crowd`` (:func:`crowd_demo_jobs`) as one dataset of
    ``CROWD_N_MAX`` pedestrian slots, split per sub-scenario by ``demos.split`` (Table I's
    demonstrations keep their split). Its generator names both sources, so an equal one means
    equal records."""
    if any(r.n_peds not in UNSEEN_NS for r in crowd):
        raise ValueError(f"crowd: expected records of crowd sizes {UNSEEN_NS}")
    records = [*table_i.records, *crowd]
    world = dict(table_i.generator["world"]) | {"n_max": scenarios.CROWD_N_MAX}
    generator = table_i.generator | {
        "world": world,
        "crowd_demos": {
            "table_i_digest": table_i_digest,
            "sizes": list(UNSEEN_NS),
            "per_sub_scenario": demos.per_sub_scenario,
            "seed_base": seeding.seed_range(
                seeding.CROWD_DEMO_SEED_BASE, seeding.root_of(demos.seed_base)
            ),
            "seeds": sorted(int(r.seed) for r in crowd),
        },
    }
    split = split_indices(records, demos.split)
    return Dataset(records, split, canonical(generator, "generator"), table_i.collection_seconds)


def store_dataset(directory: str | Path, dataset: Dataset) -> Dataset:
    """``dataset`` saved in ``directory`` unless the stored one has the same generator (then
    that one is returned untouched, so its digest, which keys every later artefact, stays)."""
    stored = read_manifest(directory)
    if stored is not None and stored.get("generator") == dataset.generator:
        try:
            return load_dataset(directory)
        except ValueError:
            pass  # damaged: rewrite
    save_dataset(directory, dataset)
    return dataset


def gfae_mse_by_n(models: Mapping[str, Sequence[GFAE]], dataset: Dataset, stride: int) -> dict:
    """The test-split reconstruction MSE per crowd size of the GFAEs of way (b): ``models`` is
    {pooling: [GFAE of run 0, 1, ...]}. Returns {"poolings": {pooling: {N: [MSE per run]}},
    "graphs": {N: test graphs}} over every ``stride``-th step of the test demonstrations of each
    N (the MSE of the normalised positions over real nodes, ``gfae.reconstruction_mse``, so
    comparable across N)."""
    by_n = {}
    for n in NS:
        records = [r for r in dataset.test if r.n_peds == n]
        if records:
            by_n[n] = graphs_from_records(records, scenarios.CROWD_N_MAX, stride=stride)[0]
    poolings = {
        pooling: {str(n): [reconstruction_mse(m, g) for m in runs] for n, g in by_n.items()}
        for pooling, runs in models.items()
    }
    return {"poolings": poolings, "graphs": {str(n): len(g) for n, g in by_n.items()}}
