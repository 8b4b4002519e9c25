"""The validation study that makes the choices of ``experiments.choices``: it trains and
evaluates every candidate on validation episodes and lets the rule pick.

The candidates are compared on **validation configurations** (``seeding.VALIDATION_SEED_BASE``,
10 per sub-scenario by default, disjoint from the demonstrations' and from Table I's), on the
first runs of each studied method (:class:`ChoiceStudyConfig`); Table I's configurations are
never used for choosing. :func:`run_study` goes through the two phases (``choices.candidates``,
then ``choices.training_candidates`` one factor at a time), each picked by ``choices.pick``, and
gives the methods not studied their inherited choices (``choices.inherited``). Every training
and evaluation is a cached job (``training.train_job``, ``sim_eval.eval_job``), so an
interrupted study resumes, and the picked checkpoints are those Table I's runs reuse.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from socialnav_lib.core import seeding
from socialnav_lib.core.artefacts import Force
from socialnav_lib.core.layout import Layout
from socialnav_lib.experiments import sim_eval, training
from socialnav_lib.experiments.choices import (
    HOLD_AND_PLANNING,
    HOLD_TIMES,
    INHERITS,
    RULE,
    STUDIED,
    TRAINING_FACTORS,
    Choice,
    candidates,
    inherited,
    pick,
    plan_configs,
    training_candidates,
)
from socialnav_lib.experiments.evaluation import EvalConfig, json_float
from socialnav_lib.world import metrics
from socialnav_lib.world.sim import WorldConfig

STUDY_METRICS = ("success", "pzic", "izic", "mdtp", "collisions", "navigation_time")
"""Metrics recorded per candidate and validation run."""


@dataclass(frozen=True)
class ChoiceStudyConfig:
    """Size of the validation study (the ``default`` profile's values)."""

    runs: tuple[int, ...] = (0,)
    """Runs of each candidate trained and evaluated (fewer than Table I's 5, for the budget);
    they are Table I's runs of the picked candidates, whose checkpoints are reused. One run:
    with runs 0 and 1 the whole replication took 65 minutes on the 2-core machine, and the
    study's second run was the largest cut that keeps every table's runs and every family's
    candidates (about 11 CPU minutes of trainings and evaluations, the same for every family)."""
    eval: EvalConfig = EvalConfig(seed_base=seeding.VALIDATION_SEED_BASE)
    """The validation episodes: 10 per sub-scenario from the validation seed range, 60 s."""
    hold_times: tuple[float, ...] = HOLD_TIMES
    """Hold times compared [s]."""

    def __post_init__(self) -> None:
        if not self.runs or min(self.runs) < 0 or len(set(self.runs)) != len(self.runs):
            raise ValueError(
                f"ChoiceStudyConfig.runs: expected distinct runs >= 0, got {self.runs}"
            )
        if self.eval.seed_base % seeding.ROOT_STRIDE != seeding.VALIDATION_SEED_BASE:
            raise ValueError(
                f"ChoiceStudyConfig.eval.seed_base: expected the validation range "
                f"{seeding.VALIDATION_SEED_BASE}, got {self.eval.seed_base}"
            )
        if not self.hold_times or min(self.hold_times) < 0:
            raise ValueError(
                f"ChoiceStudyConfig.hold_times: expected hold times >= 0 s, got {self.hold_times}"
            )


def variant_name(choice: Choice) -> str:
    """The name of one candidate's evaluation (its records' method): ``method [label]``."""
    return f"{choice.method} [{choice.label}]"


def _jobs(
    layout: Layout,
    study: ChoiceStudyConfig,
    models: Mapping[str, Any],
    seed: int,
    force: Force,
    cands: Sequence[Choice],
) -> dict[tuple, training.TrainJob]:
    """{(method, hold, training, run): its training job} of ``cands`` on the study's runs
    (candidates that differ only in planning share a checkpoint)."""
    jobs: dict[tuple, training.TrainJob] = {}
    for c in cands:
        if (c.method, c.hold, c.training, study.runs[0]) in jobs:
            continue
        for job in training.training_jobs(
            layout,
            study.runs,
            models,
            seed,
            (c.method,),
            force,
            {c.method: (c.hold,)},
            {c.method: c.overrides},
        ):
            jobs[(c.method, c.hold, c.training, job.run)] = job
    return jobs


def _evaluate(
    layout: Layout,
    study: ChoiceStudyConfig,
    models: Mapping[str, Any],
    world: WorldConfig,
    seed: int,
    workers: int,
    force: Force,
    cands: Sequence[Choice],
) -> tuple[dict[Choice, dict[str, list]], list[dict], set[int]]:
    """Train (or find) and evaluate ``cands`` on the study's runs -> ({candidate: {metric:
    value per run}}, every job result, the episode counts seen)."""
    jobs = _jobs(layout, study, models, seed, force, cands)
    trained = dict(zip(jobs, training.run_training(list(jobs.values()), workers), strict=True))
    evals, index = [], []
    for c in cands:
        for run in study.runs:
            r = trained[(c.method, c.hold, c.training, run)]
            evals.append(
                sim_eval.eval_job_for(
                    r, layout, study.eval, world, plan_configs(c), force, variant_name(c)
                )
            )
            index.append((c, run))
    done = sim_eval.run_evaluations(evals, workers=workers)
    table: dict[Choice, dict[str, dict[int, float | None]]] = {}
    n_episodes = set()
    for (c, run), e in zip(index, done, strict=True):
        rows = metrics.rollout_rows(e["artefact"])
        n_episodes.add(len(rows))
        values = metrics.aggregate_rows(rows)
        row = table.setdefault(c, {k: {} for k in STUDY_METRICS})
        for k in STUDY_METRICS:
            row[k][run] = json_float(values[k])
    rows = {c: {k: [m[k][r] for r in study.runs] for k in STUDY_METRICS} for c, m in table.items()}
    return rows, [*trained.values(), *done], n_episodes


def run_study(
    layout: Layout,
    study: ChoiceStudyConfig,
    models: Mapping[str, Any],
    world: WorldConfig,
    seed: int = 0,
    workers: int = 2,
    force: Force = False,
) -> tuple[dict, list[dict]]:
    """The study (module doc) on ``study.runs``: phase 1 trains every studied method
    (:data:`STUDIED`) with every hold time and evaluates every hold-and-planning candidate
    (:func:`candidates`) on the validation episodes, and :func:`pick` picks; phase 2 goes
    through the training factors (:data:`TRAINING_FACTORS`) one at a time in their fixed
    order, each comparing the current pick with its factor's alternatives
    (:func:`training_candidates`) and keeping the pick of :func:`pick`; then the methods not
    studied inherit (:func:`inherited`). Returns the ``choices.json`` contents (without the
    stage's wall time): ``candidates`` (choice, the phase or factor that compared it, and its
    per-run metrics), ``picked`` (every method's choice), ``inherited``, ``rule``,
    ``factors``, ``runs``, ``episodes_per_run``; and the results of every training and
    evaluation job (for ``training.stage_seconds``). Jobs are cached artefacts, so an
    interrupted study resumes, and the picked checkpoints are those Table I's runs reuse."""
    first = [c for m in STUDIED for c in candidates(m, study.hold_times)]
    rows, jobs, n_episodes = _evaluate(layout, study, models, world, seed, workers, force, first)
    compared = [(c, HOLD_AND_PLANNING) for c in first]
    picks = {m: pick([(c, rows[c]) for c in first if c.method == m]) for m in STUDIED}
    n_factors = max((len(f) for f in TRAINING_FACTORS.values()), default=0)
    for factor in range(n_factors):
        step = {m: training_candidates(picks[m], factor) for m in STUDIED}
        new = [c for cs in step.values() for c in cs if c not in rows]
        more, more_jobs, more_n = _evaluate(layout, study, models, world, seed, workers, force, new)
        rows |= more
        jobs += more_jobs
        n_episodes |= more_n
        for m, cs in step.items():
            if cs:
                name = TRAINING_FACTORS[STUDIED[m]][factor][0]
                compared += [(c, name) for c in cs[1:]]
                picks[m] = pick([(c, rows[c]) for c in cs])
    picks |= inherited(picks)
    summary = {
        "rule": RULE,
        "runs": list(study.runs),
        "episodes_per_run": n_episodes.pop() if len(n_episodes) == 1 else sorted(n_episodes),
        "seed_base": study.eval.seed_base,
        "factors": {
            fam: [{"name": n, "levels": [dict(level) for level in levels]} for n, levels in fs]
            for fam, fs in TRAINING_FACTORS.items()
        },
        "candidates": [
            {"choice": c.to_json(), "compared_in": where, "metrics": rows[c]}
            for c, where in compared
        ],
        "picked": {m: c.to_json() for m, c in picks.items()},
        "inherited": {m: src for m, (src, _) in INHERITS.items() if m in picks},
        "n_jobs": {
            "trainings": sum("model_config" in j for j in jobs),
            "evaluations": sum("model_config" not in j for j in jobs),
        },
    }
    return summary, jobs
