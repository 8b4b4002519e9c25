"""Evaluating the trained policies in simulation: one cached closed-loop evaluation per
(method, run).

Stage ``simulation_eval`` (Table I): each (method, run) is rolled out on the same evaluation
configurations (:class:`EvalJob`, :func:`eval_job`), its episode records cached as an artefact
``<cache>/sim_eval/<key>/records.npz`` keyed by the checkpoint's digest (and the GFAE's), the
evaluation protocol and the policy settings. ``methods.policy.make_policy`` builds the policy
of a checkpoint from its info (the method family and crowd state it records), so the
evaluation never looks at a method's name. Table I's Straight line (:func:`straight_line_eval`)
is one more artefact of the same stage, and :func:`planning_latencies` times one planning call
of each checkpoint. The checkpoints are the training jobs' (``experiments.training``).
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from socialnav_lib.core.artefacts import ArtefactStore, Force, digest, reusable
from socialnav_lib.core.executor import one_torch_thread, run_jobs
from socialnav_lib.core.layout import Layout
from socialnav_lib.demos.demonstrator import DemonstratorConfig
from socialnav_lib.demos.reference_policies import STRAIGHT_LINE, StraightLine, demonstrator_speeds
from socialnav_lib.experiments.evaluation import (
    EvalConfig,
    eval_configs,
    evaluate,
    planning_latency,
)
from socialnav_lib.methods.gfae.model import load_gfae
from socialnav_lib.methods.policy import PlanConfigs, make_policy, read_info
from socialnav_lib.methods.registry import family
from socialnav_lib.world.metrics import save_rollout, success
from socialnav_lib.world.records import EpisodeRecord
from socialnav_lib.world.rollout import Policy
from socialnav_lib.world.sim.state import ScenarioConfig
from socialnav_lib.world.sim.world import WorldConfig

EVAL_KIND = "sim_eval"
"""Artefact kind of one (method, run) evaluation."""
TIMES_FILE = "times.json"
"""Wall and CPU seconds of an evaluation, inside its artefact."""


def _roll_out_into(
    tmp: Path,
    policy: Policy,
    world: WorldConfig,
    configs: Sequence[ScenarioConfig],
    time_limit: float,
    progress: bool,
) -> None:
    """Roll ``policy`` out on ``configs`` and write the records and :data:`TIMES_FILE` (wall and
    process CPU seconds of the rollout) into the artefact's temporary folder ``tmp``."""
    start, cpu = time.perf_counter(), time.process_time()
    records = evaluate(policy, world, configs, time_limit=time_limit, progress=progress)
    seconds, cpu = time.perf_counter() - start, time.process_time() - cpu
    save_rollout(tmp, records)
    times = {"seconds": round(seconds, 2), "cpu_seconds": round(cpu, 2)}
    (tmp / TIMES_FILE).write_text(json.dumps(times))  # tmp: installed atomically


def _eval_result(method: str, run: int, entry: Path, computed: bool) -> dict:
    """{method, run, artefact, seconds, cpu_seconds, cached} of an evaluation artefact."""
    info = json.loads((entry / TIMES_FILE).read_text())
    return {
        "method": method,
        "run": run,
        "artefact": str(entry),
        "seconds": info["seconds"],
        "cpu_seconds": info.get("cpu_seconds"),
        "cached": not computed,
    }


@dataclass(frozen=True)
class EvalJob:
    """One (method, run) closed-loop evaluation; picklable."""

    method: str
    """Method name."""
    run: int
    """Run index r."""
    checkpoint: str
    """The training artefact directory."""
    gfae_path: str | None
    """Run r's GFAE (``Layout.gfae``) for the GE methods, else None."""
    eval_cfg: EvalConfig
    """The protocol (configurations, time limit)."""
    world: WorldConfig
    """The simulated world."""
    out_dir: str
    """Project root (the cache is ``data/cache``)."""
    plans: PlanConfigs = PlanConfigs()
    """Planning settings of the wrappers."""
    force: Force = False
    """Re-evaluate even if the artefact exists."""

    @property
    def family(self) -> str:
        """The model family of the checkpoint (from its checkpoint's info)."""
        return read_info(self.checkpoint)["family"]

    @property
    def cost(self) -> int:
        """The family's cost rank (``executor.run_jobs`` submits the costly jobs first)."""
        return family(self.family).cost

    @property
    def inputs(self) -> list[str]:
        """Digests of the checkpoint and (GE methods) of the GFAE."""
        out = [digest(self.checkpoint)]
        return out + ([digest(self.gfae_path)] if self.gfae_path is not None else [])

    @property
    def config(self) -> dict:
        """What the key hashes besides the inputs."""
        return {
            "method": self.method,
            "eval": self.eval_cfg.key_config,
            "world": self.world,
            "plans": self.plans,
        }

    @property
    def entry(self) -> Path:
        """The artefact directory (it may not exist yet)."""
        store = ArtefactStore(Layout(self.out_dir).cache)
        return store.entry(EVAL_KIND, self.config, self.inputs)

    def cached(self) -> bool:
        """Whether a complete, verified artefact of this evaluation exists."""
        return reusable(self.entry, self.force)


def eval_job_for(
    result: Mapping[str, Any],
    layout: Layout,
    eval_cfg: EvalConfig,
    world: WorldConfig,
    plans: PlanConfigs = PlanConfigs(),  # noqa: B008
    force: Force = False,
    name: str | None = None,
) -> EvalJob:
    """The :class:`EvalJob` of one training result (``training.run_training``) with ``plans``,
    named ``name`` (default: the trained method's; another name makes an evaluation-only
    variant of the same checkpoint, e.g. another way of planning)."""
    run = result["run"]
    gfae = str(layout.gfae(run)) if result["crowd"] == "gfae" else None
    return EvalJob(
        name or result["method"],
        run,
        result["artefact"],
        gfae,
        eval_cfg,
        world,
        str(layout.root),
        plans,
        force,
    )


def eval_jobs(
    train_results: Sequence[dict],
    layout: Layout,
    eval_cfg: EvalConfig,
    world: WorldConfig,
    plans: PlanConfigs | Mapping[str, PlanConfigs] = PlanConfigs(),  # noqa: B008
    force: Force = False,
) -> list[EvalJob]:
    """One :class:`EvalJob` per training result (``training.run_training``), in that order, with
    ``plans`` (one for all, or one per method name)."""
    return [
        eval_job_for(
            r,
            layout,
            eval_cfg,
            world,
            plans if isinstance(plans, PlanConfigs) else plans[r["method"]],
            force,
        )
        for r in train_results
    ]


def eval_job(job: EvalJob, progress: bool = False) -> dict:
    """Roll out one (method, run) on ``eval_configs(job.eval_cfg, job.world)`` into its
    artefact, or reuse it -> {method, run, artefact, seconds, cpu_seconds, cached} (wall and
    process CPU seconds of the rollout). One torch thread."""
    computed = []
    with one_torch_thread():

        def compute(tmp: Path) -> None:
            gfae = None if job.gfae_path is None else load_gfae(job.gfae_path)[0]
            policy = make_policy(job.checkpoint, gfae, job.plans, job.method, job.eval_cfg.nearest)
            configs = eval_configs(job.eval_cfg, job.world)
            _roll_out_into(tmp, policy, job.world, configs, job.eval_cfg.time_limit, progress)
            computed.append(True)

        store = ArtefactStore(Layout(job.out_dir).cache)
        entry = store.load_or_compute(EVAL_KIND, job.config, job.inputs, compute, job.force)
    return _eval_result(job.method, job.run, entry, bool(computed))


def run_evaluations(
    jobs: Sequence[EvalJob], workers: int = 2, address: str | None = None, progress: bool = True
) -> list[dict]:
    """:func:`eval_job` of every job, in job order (``executor.run_jobs``)."""
    return run_jobs(jobs, eval_job, workers, address, "evaluate policies", progress)


def planning_latencies(
    train_results: Sequence[dict],
    layout: Layout,
    world: WorldConfig,
    config: ScenarioConfig,
    n_calls: int,
    plans: PlanConfigs | Mapping[str, PlanConfigs] = PlanConfigs(),  # noqa: B008
) -> dict[str, float]:
    """{method: median ms of one planning call for one robot} (``evaluation.planning_latency``
    on ``config``) of the checkpoints ``train_results`` (one per method, e.g. run 0) with
    ``plans`` (one for all, or one per method), on one torch thread as in the evaluation
    jobs."""
    with one_torch_thread():
        out = {}
        for r in train_results:
            path = layout.gfae(r["run"]) if r["crowd"] == "gfae" else None
            gfae = load_gfae(path)[0] if path is not None else None
            plan = plans if isinstance(plans, PlanConfigs) else plans[r["method"]]
            policy = make_policy(r["artefact"], gfae, plan)
            out[r["method"]] = planning_latency(policy, world, config, n_calls=n_calls)
        return out


def shown_episodes(records: Sequence[EpisodeRecord], n_peds: int) -> dict[int, EpisodeRecord]:
    """One episode per scenario for figures: of those with ``n_peds`` pedestrians (else the
    largest N of that scenario), the first successful one, else the first."""
    out = {}
    for s in sorted({int(r.scenario) for r in records}):
        in_s = [r for r in records if r.scenario == s]
        n = n_peds if any(r.n_peds == n_peds for r in in_s) else max(r.n_peds for r in in_s)
        candidates = [r for r in in_s if r.n_peds == n]
        out[s] = next((r for r in candidates if success(r)), candidates[0])
    return out


def straight_line_eval(
    layout: Layout,
    eval_cfg: EvalConfig,
    world: WorldConfig,
    demonstrator: DemonstratorConfig,
    force: Force = False,
    progress: bool = True,
) -> dict:
    """Roll out Table I's Straight line (``reference_policies.StraightLine`` at the speed the
    demonstrator ``demonstrator`` would drive each configuration,
    ``reference_policies.demonstrator_speeds``) on ``eval_configs(eval_cfg, world)`` into its
    artefact, or reuse it -> the :func:`eval_job` result of run 0 (the policy is
    deterministic: one evaluation serves every run)."""
    configs = eval_configs(eval_cfg, world)
    computed = []

    def compute(tmp: Path) -> None:
        policy = StraightLine(demonstrator_speeds(configs, demonstrator), name=STRAIGHT_LINE)
        _roll_out_into(tmp, policy, world, configs, eval_cfg.time_limit, progress)
        computed.append(True)

    config = {
        "method": STRAIGHT_LINE,
        "eval": eval_cfg.key_config,
        "world": world,
        "demonstrator": demonstrator,
    }
    entry = ArtefactStore(layout.cache).load_or_compute(EVAL_KIND, config, [], compute, force)
    return _eval_result(STRAIGHT_LINE, 0, entry, bool(computed))
