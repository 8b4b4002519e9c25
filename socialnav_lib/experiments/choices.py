"""Choices the paper leaves open, made on validation episodes by a rule fixed before they run.

The paper does not say how long a demonstration goes on after the robot stops on its goal, how
GE+CNMP's mean trajectory is handed to the controller (plainly, or anchored at the robot), how
many observations condition it, or how often a method re-plans. This module holds what is
compared (the candidates), the rule :func:`pick` that chooses the setting every run of Table I
then uses, and the use of the picks by the later stages (:func:`load_picks`,
:func:`picked_jobs`, :func:`table_i_eval_jobs`); the study that compares the candidates on
validation episodes is ``experiments.choice_study``.

The study has two phases. **Phase 1** (:func:`candidates`) compares the hold time and the
planning settings, every method trained with the profile's config:

| family | hold after arrival | other settings |
|:---|:---|:---|
| CNMP (GE+CNMP) | 0, 5 s | anchoring off / on; 1 or 3 context observations; re-planning 0.2 / 0.5 s |
| BC (BC, GE+BC) | 0, 5 s | re-planning 0.2 / 0.5 s |
| kernel (Kernel regression) | 0, 5 s | the bandwidths of ``kernel.BANDWIDTH_CANDIDATES`` |

(10 s, the third hold time of the first study, was never picked and is left out to keep the
whole replication within an hour; ``choice_study.ChoiceStudyConfig.hold_times`` puts it back.)

**Phase 2** (:func:`training_candidates`) compares the training choices the paper leaves open,
one factor at a time in the fixed order of :data:`TRAINING_FACTORS`: at each factor the current
pick (phase 1's, then the last factor's) is compared with the same setting changed to each of
the factor's alternative levels, with the current hold and planning, and the rule keeps one.
Every studied learned family gets five alternatives in all:

| family | factors, in order (alternative levels) |
|:---|:---|
| CNMP | loss (the beta-NLL of Seitzer et al. 2022, beta = 0.5, instead of the Gaussian NLL); target times (within 3 s after the latest observation instead of over the whole demonstration); observations per training sample (1 to 3 instead of 1 to 10); model selection (validation MSE of the mean over the 3 s after the latest observation instead of the validation NLL); size and length (width 256, about 800K parameters, the paper's, stopping after 8 validation rounds without improvement within the profile's cap of steps) |
| BC | width (64; 256); length (15 epochs; 60; up to 150, stopping after 10 epochs without improvement) |

Methods not studied take the choices of a studied one (:data:`INHERITS`): Diffusion Policy
learns from BC's data (the same observations and actions), so it takes BC's hold time (its own
planning is fixed by its action horizon, and its training choices are not studied: five
alternatives, about four minutes a training each, do not fit the CPU budget); the
GE+CNMP ablations (lambda = 0, raw states) take every choice of GE+CNMP, its training choices
included, so that they differ from it only in what they ablate.

The rule (:func:`pick`), written before the comparison ran, the same in both phases:

1. keep the candidates whose mean success rate over the validation runs is within
   :data:`SUCCESS_MARGIN` percentage points of the best (a policy must first reach its goal);
2. of those, the lowest mean PZIC, then the lowest mean IZIC, then the highest mean MDTP (the
   paper's social metrics);
3. remaining ties go to the paper's own inference (no anchoring, one context observation),
   then the fewest training changes, the shorter hold, the longer re-planning period
   (:func:`preference`).

The order of the candidates never matters: the rule sorts by a key in which every candidate
differs.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from socialnav_lib.core.artefacts import Force, canonical
from socialnav_lib.core.layout import Layout
from socialnav_lib.core.results import Choices
from socialnav_lib.experiments import sim_eval, training
from socialnav_lib.experiments.evaluation import EvalConfig
from socialnav_lib.methods.bc.policy import BCPlanConfig
from socialnav_lib.methods.cnmp.policy import CNMPPlanConfig
from socialnav_lib.methods.kernel.model import BANDWIDTH_CANDIDATES, KernelPlanConfig
from socialnav_lib.methods.policy import PlanConfigs
from socialnav_lib.methods.registry import family
from socialnav_lib.methods.table import METHODS
from socialnav_lib.world.sim import WorldConfig

HOLD_TIMES = (0.0, 5.0)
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
STUDIED = {"GE+CNMP": "cnmp", "BC": "bc", "GE+BC": "bc", "Kernel regression": "kernel"}
"""Methods whose choices are compared on validation episodes, with their family."""
INHERITS = {
    "Diffusion Policy": ("BC", ("hold",)),
    "GE+CNMP (lambda=0)": ("GE+CNMP", ("hold", "plan", "training")),
    "CNMP (raw states)": ("GE+CNMP", ("hold", "plan", "training")),
}
"""Method -> (the studied method whose choices it takes, which of them: hold, plan,
training)."""
HOLD_AND_PLANNING = "hold and planning"
"""What phase 1 of the study compares (the ``compared_in`` of its candidates)."""
TRAINING_FACTORS: dict[str, tuple[tuple[str, tuple[dict[str, Any], ...]], ...]] = {
    "cnmp": (
        ("loss", ({"beta": 0.5},)),
        ("target times", ({"targets": "ahead"},)),
        ("observations per training sample", ({"n_max_obs": 3},)),
        ("model selection", ({"select": "mse_ahead"},)),
        ("size and length", ({"hidden": 256, "patience": 8},)),
    ),
    "bc": (
        ("width", ({"hidden": 64}, {"hidden": 256})),
        ("length", ({"epochs": 15}, {"epochs": 60}, {"epochs": 150, "patience": 10})),
    ),
}
"""Phase 2: per family, the training factors in the order they are compared, each a name and
its alternative levels (overrides of the family's model config; the current pick is the
other level). Every learned family that is studied gets the same number of alternatives."""
RULE = (
    f"highest mean success rate (candidates within {SUCCESS_MARGIN:g} percentage point of the "
    "best count as equal), then lowest mean PZIC, then lowest mean IZIC, then highest mean MDTP; "
    "remaining ties: the paper's inference (no anchoring, one context observation), the fewest "
    "training changes, the shorter hold, the longer re-planning period; the training choices "
    "one factor at a time, in a fixed order, each against the current pick"
)
"""The rule of :func:`pick` in words (for the report)."""


@dataclass(frozen=True)
class Choice:
    """One candidate setting of one method."""

    method: str
    """Method name (a key of ``table.METHODS``)."""
    hold: float
    """Seconds of each demonstration kept after the arrival on the goal [s]."""
    plan: Any
    """How the method's policy plans: an instance of its family's plan config class
    (``Family.plan``); None: the family's fixed planning (Diffusion Policy)."""
    training: tuple[tuple[str, Any], ...] = ()
    """The training choices: (field, value) overrides of the method's model config, sorted by
    field (``Family.configure``); (): the profile's config as it is."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "training", tuple(sorted(tuple(kv) for kv in self.training)))

    @property
    def label(self) -> str:
        """A short description, e.g. ``hold 5 s, plain mean, 1 obs, re-plan 0.5 s``, then the
        training overrides (``frame=relative``)."""
        parts = [f"hold {self.hold:g} s"]
        if isinstance(self.plan, CNMPPlanConfig):
            parts += [
                "anchored" if self.plan.anchor else "plain mean",
                f"{self.plan.n_context} obs",
            ]
        elif isinstance(self.plan, KernelPlanConfig):
            parts.append(self.plan.label)
        if self.plan is not None:
            parts.append(f"re-plan {self.plan.replan_period:g} s")
        parts += [f"{k}={_short(v)}" for k, v in self.training]
        return ", ".join(parts)

    @property
    def overrides(self) -> dict[str, Any]:
        """The training overrides as a dict (``training.training_jobs``' ``training``)."""
        return dict(self.training)

    def to_json(self) -> dict[str, Any]:
        """Plain JSON (``from_json`` reads it back)."""
        plan = None if self.plan is None else canonical(self.plan)
        return {
            "method": self.method,
            "hold": self.hold,
            "plan": plan,
            "training": self.overrides,
            "label": self.label,
        }

    @classmethod
    def from_json(cls, data: Mapping[str, Any], where: str = "choice") -> Choice:
        """The :class:`Choice` of :meth:`to_json`; ValueError naming ``where`` if malformed."""
        try:
            method, hold, plan = data["method"], float(data["hold"]), data["plan"]
            training = dict(data.get("training", {}))
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"{where}: expected method, hold and plan ({exc})") from exc
        if method not in METHODS:
            raise ValueError(f"{where}: method {method!r} unknown; expected one of {list(METHODS)}")
        fam = family(METHODS[method].family)
        if plan is not None:
            names = {f.name for f in dataclasses.fields(fam.plan)}
            if not set(plan) <= names:
                raise ValueError(f"{where}: plan fields {sorted(set(plan) - names)} unknown")
            plan = fam.plan(**plan)
        names = {f.name for f in dataclasses.fields(fam.config)}
        if not set(training) <= names:
            raise ValueError(f"{where}: training fields {sorted(set(training) - names)} unknown")
        return cls(method, hold, plan, tuple(training.items()))

    def with_training(self, overrides: Mapping[str, Any]) -> Choice:
        """This choice with ``overrides`` set on top of its training overrides."""
        return dataclasses.replace(self, training=tuple((self.overrides | dict(overrides)).items()))


def _short(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def plan_candidates(method: str) -> list[Any]:
    """The planning settings compared for a studied method (:data:`STUDIED`), in a fixed
    order: GE+CNMP's anchoring x context observations x re-planning period, BC's re-planning
    period, the kernel's bandwidths."""
    if method not in STUDIED:
        raise ValueError(f"method: expected one of {list(STUDIED)}, got {method!r}")
    if STUDIED[method] == "kernel":
        return list(BANDWIDTH_CANDIDATES)
    if STUDIED[method] == "cnmp":
        return [
            CNMPPlanConfig(replan_period=r, n_context=n, anchor=a)
            for a in ANCHOR
            for n in N_CONTEXT
            for r in REPLAN_PERIODS
        ]
    return [BCPlanConfig(replan_period=r) for r in REPLAN_PERIODS]


def candidates(method: str, hold_times: Sequence[float] = HOLD_TIMES) -> list[Choice]:
    """Every hold-and-planning candidate of a studied method (:data:`STUDIED`; phase 1 of the
    study), in a fixed order, with the profile's training config."""
    return [Choice(method, float(h), p) for h in hold_times for p in plan_candidates(method)]


def training_candidates(current: Choice, factor: int) -> list[Choice]:
    """Phase 2, step ``factor``: ``current`` and, for each alternative level of its family's
    factor number ``factor`` (:data:`TRAINING_FACTORS`), ``current`` with that level's
    overrides; [] when the family has no such factor."""
    factors = TRAINING_FACTORS.get(STUDIED[current.method], ())
    if factor >= len(factors):
        return []
    _, levels = factors[factor]
    return [current] + [current.with_training(level) for level in levels]


def preference(choice: Choice) -> tuple:
    """The last tie-break of :func:`pick` (smaller first): the paper's inference (no anchoring,
    one context observation), the fewest training changes from the profile's config, the
    shorter hold, the longer re-planning period; then the plan's and the training's settings
    in a fixed order (so that every candidate has its own key)."""
    plan = choice.plan
    anchor = int(getattr(plan, "anchor", False))
    n_context = int(getattr(plan, "n_context", 1))
    replan = -float(getattr(plan, "replan_period", 0.0))
    settings = repr(sorted(canonical(plan).items())) if plan is not None else ""
    return (
        anchor,
        n_context,
        len(choice.training),
        choice.hold,
        replan,
        settings,
        repr(choice.training),
    )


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
            out[method] = Choice(
                method,
                src.hold if "hold" in what else 0.0,
                src.plan if "plan" in what else None,
                src.training if "training" in what else (),
            )
    return out


# --- the picks -----------------------------------------------------------------------------


def plan_configs(choice: Choice) -> PlanConfigs:
    """The wrappers' settings of ``choice`` (the family's default where it sets none)."""
    if choice.plan is None:
        return PlanConfigs()
    return PlanConfigs(**{METHODS[choice.method].family: choice.plan})


def load_picks(layout: Layout) -> dict[str, Choice]:
    """{method: the picked :class:`Choice`} from ``choices.json`` (``results.Choices``, read
    and checked field by field); FileNotFoundError naming the stage to run first
    (choose_settings), ValueError naming the file and the field."""
    path = layout.results(Choices.FILE)
    picked = Choices.read(layout).picked
    return {m: Choice.from_json(c, f"{path}: picked.{m}") for m, c in picked.items()}


def picked_jobs(
    layout: Layout,
    picks: Mapping[str, Choice],
    n_runs: int | Mapping[str, int],
    models: Mapping[str, Any],
    seed: int = 0,
    methods: Sequence[str] = tuple(METHODS),
    force: Force = False,
) -> list[training.TrainJob]:
    """The training jobs (``training.training_jobs``) of ``methods`` with each one's picked
    hold time and training choices, on runs 0..n-1 with n ``n_runs`` for every method or
    ``n_runs[method]`` (``Profile.runs_of``): what trains (or finds) the picked checkpoints."""
    runs = {m: n_runs if isinstance(n_runs, int) else n_runs[m] for m in methods}
    jobs = training.training_jobs(
        layout,
        max(runs.values(), default=0),
        models,
        seed,
        methods,
        force,
        holds={m: (picks[m].hold,) for m in methods},
        training={m: picks[m].overrides for m in methods},
    )
    return [j for j in jobs if j.run < runs[j.method]]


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
) -> list[sim_eval.EvalJob]:
    """Table I's evaluation jobs: every trained checkpoint with its method's picked planning,
    then GE+CNMP's checkpoints once more with the other anchoring (the ablation row of
    :func:`ablation_of_anchoring`)."""
    plans = {r["method"]: plan_configs(picks[r["method"]]) for r in trained}
    jobs = sim_eval.eval_jobs(trained, layout, eval_cfg, world, plans, force)
    if "GE+CNMP" in picks:
        name, flipped = ablation_of_anchoring(picks["GE+CNMP"])
        jobs += [
            sim_eval.eval_job_for(r, layout, eval_cfg, world, flipped, force, name)
            for r in trained
            if r["method"] == "GE+CNMP"
        ]
    return jobs
