"""Choices the paper leaves open, made on validation episodes by a rule fixed before they run.

The paper does not say how long a demonstration goes on after the robot stops on its goal, how
GE+CNMP's mean trajectory is handed to the controller (plainly, or anchored at the robot), how
many observations condition it, or how often a method re-plans. Each of these is compared here
on **validation configurations** (``scenarios.VALIDATION_SEED_BASE``, 10 per sub-scenario by
default, disjoint from the demonstrations' and from Table I's), on the first runs of each
studied method (:class:`ChoiceStudyConfig`), and the rule :func:`pick` chooses the setting every
run of Table I then uses. Table I's configurations are never used for choosing.

The candidates (:func:`candidates`), per method family:

| family | hold after arrival | other settings |
|:---|:---|:---|
| CNMP (GE+CNMP) | 0, 5, 10 s | anchoring off / on; 1 or 3 context observations; re-planning 0.2 / 0.5 s |
| BC (BC, GE+BC) | 0, 5, 10 s | re-planning 0.2 / 0.5 s |

Methods not studied take the choices of a studied one (:data:`INHERITS`): Diffusion Policy
learns from BC's data (the same observations and actions), so it takes BC's hold time (its own
planning is fixed by its action horizon; training three Diffusion Policies per run for the
study does not fit the CPU budget); the GE+CNMP ablations (lambda = 0, raw states) take every
choice of GE+CNMP, so that they differ from it only in what they ablate.

The rule (:func:`pick`), written before the comparison ran:

1. keep the candidates whose mean success rate over the validation runs is within
   :data:`SUCCESS_MARGIN` percentage points of the best (a policy must first reach its goal);
2. of those, the lowest mean PZIC, then the lowest mean IZIC, then the highest mean MDTP (the
   paper's social metrics);
3. remaining ties go to the paper's own inference (no anchoring, one context observation),
   then the shorter hold, then the longer re-planning period (:func:`preference`).

The order of the candidates never matters: the rule sorts by a key in which every candidate
differs.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from socialnav_lib import metrics, scenarios, training
from socialnav_lib.artefacts import Force, canonical
from socialnav_lib.evaluation import EvalConfig, json_float
from socialnav_lib.families.policy import PlanConfigs
from socialnav_lib.layout import Layout
from socialnav_lib.policies import BCPlanConfig, CNMPPlanConfig
from socialnav_lib.records import RECORDS_FILE, load_records
from socialnav_lib.results import Choices
from socialnav_lib.sim import WorldConfig

HOLD_TIMES = (0.0, 5.0, 10.0)
"""Hold times after the arrival on the goal that the study compares [s] (the demonstrations
are recorded with the longest, ``DemoConfig.hold_time``)."""
REPLAN_PERIODS = (0.2, 0.5)
"""Re-planning periods compared for GE+CNMP and BC / GE+BC [s]."""
N_CONTEXT = (1, 3)
"""Context observations compared for GE+CNMP (1: the paper's inference)."""
ANCHOR = (False, True)
"""Anchoring of GE+CNMP's mean path at the robot (False: the paper's plain mean)."""
SUCCESS_MARGIN = 1.0
"""Candidates within this many percentage points of the best mean success rate count as
reaching their goals equally well (:func:`pick`)."""
STUDIED = {"GE+CNMP": "cnmp", "BC": "bc", "GE+BC": "bc"}
"""Methods whose choices are compared on validation episodes, with their family."""
INHERITS = {
    "Diffusion Policy": ("BC", ("hold",)),
    "GE+CNMP (lambda=0)": ("GE+CNMP", ("hold", "plan")),
    "CNMP (raw states)": ("GE+CNMP", ("hold", "plan")),
}
"""Method -> (the studied method whose choices it takes, which of them: hold, plan)."""
RULE = (
    f"highest mean success rate (candidates within {SUCCESS_MARGIN:g} percentage point of the "
    "best count as equal), then lowest mean PZIC, then lowest mean IZIC, then highest mean MDTP; "
    "remaining ties: the paper's inference (no anchoring, one context observation), the shorter "
    "hold, the longer re-planning period"
)
"""The rule of :func:`pick` in words (for the report)."""


@dataclass(frozen=True)
class ChoiceStudyConfig:
    """Size of the validation study (the ``default`` profile's values)."""

    runs: tuple[int, ...] = (0, 1)
    """Runs of each candidate trained and evaluated (fewer than Table I's 5, for the budget);
    they are Table I's runs 0 and 1 of the picked candidates, whose checkpoints are reused."""
    eval: EvalConfig = EvalConfig(seed_base=scenarios.VALIDATION_SEED_BASE)
    """The validation episodes: 10 per sub-scenario from the validation seed range, 60 s."""
    hold_times: tuple[float, ...] = HOLD_TIMES
    """Hold times compared [s]."""

    def __post_init__(self) -> None:
        if not self.runs or min(self.runs) < 0 or len(set(self.runs)) != len(self.runs):
            raise ValueError(
                f"ChoiceStudyConfig.runs: expected distinct runs >= 0, got {self.runs}"
            )
        if self.eval.seed_base % scenarios.ROOT_STRIDE != scenarios.VALIDATION_SEED_BASE:
            raise ValueError(
                f"ChoiceStudyConfig.eval.seed_base: expected the validation range "
                f"{scenarios.VALIDATION_SEED_BASE}, got {self.eval.seed_base}"
            )
        if not self.hold_times or min(self.hold_times) < 0:
            raise ValueError(
                f"ChoiceStudyConfig.hold_times: expected hold times >= 0 s, got {self.hold_times}"
            )


@dataclass(frozen=True)
class Choice:
    """One candidate setting of one method."""

    method: str
    """Method name (a key of ``families.methods.METHODS``)."""
    hold: float
    """Seconds of each demonstration kept after the arrival on the goal [s]."""
    plan: CNMPPlanConfig | BCPlanConfig | None
    """How the method's policy plans (None: the family's fixed planning, Diffusion Policy)."""

    @property
    def label(self) -> str:
        """A short description, e.g. ``hold 5 s, plain mean, 1 obs, re-plan 0.5 s``."""
        parts = [f"hold {self.hold:g} s"]
        if isinstance(self.plan, CNMPPlanConfig):
            parts += [
                "anchored" if self.plan.anchor else "plain mean",
                f"{self.plan.n_context} obs",
            ]
        if self.plan is not None:
            parts.append(f"re-plan {self.plan.replan_period:g} s")
        return ", ".join(parts)

    def to_json(self) -> dict[str, Any]:
        """Plain JSON (``from_json`` reads it back)."""
        plan = None if self.plan is None else canonical(self.plan)
        return {"method": self.method, "hold": self.hold, "plan": plan, "label": self.label}

    @classmethod
    def from_json(cls, data: Mapping[str, Any], where: str = "choice") -> Choice:
        """The :class:`Choice` of :meth:`to_json`; ValueError naming ``where`` if malformed."""
        try:
            method, hold, plan = data["method"], float(data["hold"]), data["plan"]
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"{where}: expected method, hold and plan ({exc})") from exc
        family = STUDIED.get(method) or STUDIED.get(INHERITS.get(method, ("",))[0])
        if plan is not None:
            cls_ = CNMPPlanConfig if family == "cnmp" else BCPlanConfig
            names = {f.name for f in dataclasses.fields(cls_)}
            if not set(plan) <= names:
                raise ValueError(f"{where}: plan fields {sorted(set(plan) - names)} unknown")
            plan = cls_(**plan)
        return cls(method, hold, plan)


def candidates(method: str, hold_times: Sequence[float] = HOLD_TIMES) -> list[Choice]:
    """Every candidate setting of a studied method (:data:`STUDIED`), in a fixed order."""
    if method not in STUDIED:
        raise ValueError(f"method: expected one of {list(STUDIED)}, got {method!r}")
    if STUDIED[method] == "cnmp":
        plans = [
            CNMPPlanConfig(replan_period=r, n_context=n, anchor=a)
            for a in ANCHOR
            for n in N_CONTEXT
            for r in REPLAN_PERIODS
        ]
    else:
        plans = [BCPlanConfig(replan_period=r) for r in REPLAN_PERIODS]
    return [Choice(method, float(h), p) for h in hold_times for p in plans]


def preference(choice: Choice) -> tuple:
    """The last tie-break of :func:`pick` (smaller first): the paper's inference (no anchoring,
    one context observation), the shorter hold, the longer re-planning period."""
    plan = choice.plan
    anchor = int(getattr(plan, "anchor", False))
    n_context = int(getattr(plan, "n_context", 1))
    replan = -float(getattr(plan, "replan_period", 0.0))
    return (anchor, n_context, choice.hold, replan)


def _mean(values: Sequence[float | None]) -> float:
    x = np.asarray([math.nan if v is None else v for v in values], dtype=float)
    return float(np.nanmean(x)) if np.isfinite(x).any() else math.nan


def pick(rows: Sequence[tuple[Choice, Mapping[str, Sequence[float | None]]]]) -> Choice:
    """The candidate the rule (module doc, :data:`RULE`) chooses from ``rows`` of
    (candidate, {metric: value per validation run}) of one method; the order of ``rows`` does
    not matter. ValueError if ``rows`` is empty, mixes methods or repeats a candidate."""
    if not rows:
        raise ValueError("rows: expected at least one (choice, metrics) row, got none")
    if len({c.method for c, _ in rows}) != 1:
        raise ValueError(f"rows: expected one method, got {sorted({c.method for c, _ in rows})}")
    if len({preference(c) for c, _ in rows}) != len(rows):
        raise ValueError("rows: a candidate appears twice")
    means = [(c, {k: _mean(m[k]) for k in ("success", "pzic", "izic", "mdtp")}) for c, m in rows]
    best = max(m["success"] for _, m in means)
    kept = [(c, m) for c, m in means if m["success"] >= best - SUCCESS_MARGIN]
    nan_last = lambda x: math.inf if math.isnan(x) else x  # noqa: E731
    return min(
        kept,
        key=lambda cm: (
            nan_last(cm[1]["pzic"]),
            nan_last(cm[1]["izic"]),
            nan_last(-cm[1]["mdtp"]),
            preference(cm[0]),
        ),
    )[0]


def inherited(picks: Mapping[str, Choice]) -> dict[str, Choice]:
    """The choices of the methods not studied (:data:`INHERITS`) from the studied ``picks``."""
    out = {}
    for method, (source, what) in INHERITS.items():
        if source in picks:
            src = picks[source]
            plan = src.plan if "plan" in what else None
            out[method] = Choice(method, src.hold if "hold" in what else 0.0, plan)
    return out


# --- the study -----------------------------------------------------------------------------

STUDY_METRICS = ("success", "pzic", "izic", "mdtp", "collisions", "navigation_time")
"""Metrics recorded per candidate and validation run."""


def plan_configs(choice: Choice) -> PlanConfigs:
    """The wrappers' settings of ``choice`` (the family's default where it sets none)."""
    if isinstance(choice.plan, CNMPPlanConfig):
        return PlanConfigs(cnmp=choice.plan)
    if isinstance(choice.plan, BCPlanConfig):
        return PlanConfigs(bc=choice.plan)
    return PlanConfigs()


def variant_name(choice: Choice) -> str:
    """The name of one candidate's evaluation (its records' method): ``method [label]``."""
    return f"{choice.method} [{choice.label}]"


def run_study(
    layout: Layout,
    study: ChoiceStudyConfig,
    models: Mapping[str, Any],
    world: WorldConfig,
    seed: int = 0,
    workers: int = 2,
    force: Force = False,
) -> tuple[dict, list[dict]]:
    """Train every studied method (:data:`STUDIED`) with every hold time on ``study.runs``,
    evaluate every candidate (:func:`candidates`) on the validation episodes, and pick
    (:func:`pick`, then :func:`inherited`). Returns the ``choices.json`` contents (without the
    stage's wall time): ``candidates`` (choice and per-run metrics), ``picked`` (every
    method's choice), ``inherited``, ``rule``, ``runs``, ``episodes_per_run``; and the results
    of every training and evaluation job (for ``training.stage_seconds``). Jobs are cached
    artefacts, so an interrupted study resumes, and the picked checkpoints are those Table I's
    runs reuse."""
    holds = {m: study.hold_times for m in STUDIED}
    jobs = training.training_jobs(layout, study.runs, models, seed, tuple(STUDIED), force, holds)
    trained = training.run_training(jobs, workers=workers)
    evals, index = [], []
    for r in trained:
        for c in candidates(r["method"], [r["hold"]]):
            job = training.eval_job_for(
                r, layout, study.eval, world, plan_configs(c), force, variant_name(c)
            )
            evals.append(job)
            index.append((c, int(r["run"])))
    done = training.run_evaluations(evals, workers=workers)
    table: dict[Choice, dict[str, dict[int, float | None]]] = {}
    n_episodes = set()
    for (c, run), e in zip(index, done, strict=True):
        records = load_records(Path(e["artefact"]) / RECORDS_FILE)
        n_episodes.add(len(records))
        values = metrics.aggregate(records)
        row = table.setdefault(c, {k: {} for k in STUDY_METRICS})
        for k in STUDY_METRICS:
            row[k][run] = json_float(values[k])
    rows = [
        (c, {k: [m[k][r] for r in study.runs] for k in STUDY_METRICS}) for c, m in table.items()
    ]
    picks = {m: pick([row for row in rows if row[0].method == m]) for m in STUDIED}
    picks |= inherited(picks)
    summary = {
        "rule": RULE,
        "runs": list(study.runs),
        "episodes_per_run": n_episodes.pop() if len(n_episodes) == 1 else sorted(n_episodes),
        "seed_base": study.eval.seed_base,
        "candidates": [{"choice": c.to_json(), "metrics": m} for c, m in rows],
        "picked": {m: c.to_json() for m, c in picks.items()},
        "inherited": {m: src for m, (src, _) in INHERITS.items() if m in picks},
        "n_jobs": {"trainings": len(trained), "evaluations": len(done)},
    }
    return summary, [*trained, *done]


def load_picks(layout: Layout) -> dict[str, Choice]:
    """{method: the picked :class:`Choice`} from ``choices.json`` (``results.Choices``, read
    and checked field by field); FileNotFoundError naming the stage to run first
    (choose_settings), ValueError naming the file and the field."""
    path = layout.results(Choices.FILE)
    picked = Choices.read(layout).picked
    return {m: Choice.from_json(c, f"{path}: picked.{m}") for m, c in picked.items()}


def picked_holds(picks: Mapping[str, Choice], methods: Sequence[str]) -> dict[str, tuple[float]]:
    """{method: (its picked hold time,)} for ``methods``: the ``holds`` of
    ``training.training_jobs`` that trains (or finds) each method's picked checkpoints."""
    return {m: (picks[m].hold,) for m in methods}


def ablation_of_anchoring(pick_: Choice) -> tuple[str, PlanConfigs]:
    """The evaluation-only variant of GE+CNMP with the other anchoring than the picked one:
    its Table I row name and its planning settings."""
    if not isinstance(pick_.plan, CNMPPlanConfig):
        raise ValueError(f"pick_: expected a CNMP choice, got {pick_.label!r}")
    flipped = dataclasses.replace(pick_.plan, anchor=not pick_.plan.anchor)
    name = f"{pick_.method} ({'anchored' if flipped.anchor else 'plain mean'})"
    return name, PlanConfigs(cnmp=flipped)


def table_i_eval_jobs(
    trained: Sequence[Mapping],
    picks: Mapping[str, Choice],
    layout: Layout,
    eval_cfg: EvalConfig,
    world: WorldConfig,
    force: Force = False,
) -> list[training.EvalJob]:
    """Table I's evaluation jobs: every trained checkpoint with its method's picked planning,
    then GE+CNMP's checkpoints once more with the other anchoring (the ablation row of
    :func:`ablation_of_anchoring`)."""
    plans = {r["method"]: plan_configs(picks[r["method"]]) for r in trained}
    jobs = training.eval_jobs(trained, layout, eval_cfg, world, plans, force)
    if "GE+CNMP" in picks:
        name, flipped = ablation_of_anchoring(picks["GE+CNMP"])
        jobs += [
            training.eval_job_for(r, layout, eval_cfg, world, flipped, force, name)
            for r in trained
            if r["method"] == "GE+CNMP"
        ]
    return jobs
