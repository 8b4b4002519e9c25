"""Closed-loop evaluation in simulation (paper Table I; docs/protocol.md, Evaluation protocol).

Every method is evaluated on the SAME fresh scenario configurations (drawn from the seed range
``EVAL_SEED_BASE``, disjoint from the demonstrations'), for every run, so that the runs of two
methods can be compared by paired t-tests. A policy is reached only through the
:class:`~socialnav_lib.world.rollout.Policy` interface: nothing here depends on which method it is.

Typical use (one method, one run)::

    configs = eval_configs(EvalConfig(), world)
    records = evaluate(policy, world, configs)
    save_records(records_path(layout.episodes, policy.name, run), records)
    ...
    results = sim_eval_summary({name: [records_run0, ...]}, param_counts, latency_ms)

``sim_eval_summary`` gives the ``sim_eval.json`` structure read by the report.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from socialnav_lib.core import seeding
from socialnav_lib.core.artefacts import canonical
from socialnav_lib.world import metrics, scenarios
from socialnav_lib.world.records import EpisodeRecord
from socialnav_lib.world.rollout import Policy, observe, rollout
from socialnav_lib.world.sim.controller import CarrotController
from socialnav_lib.world.sim.simulator import Simulator
from socialnav_lib.world.sim.state import ScenarioConfig
from socialnav_lib.world.sim.world import WorldConfig

__all__ = [
    "EvalConfig",
    "eval_configs",
    "evaluate",
    "json_float",
    "per_scenario_metrics",
    "planning_latency",
    "records_path",
    "run_metrics",
    "sim_eval_summary",
]


CROWD_OPTIONS = ("crowd_size", "nearest")
"""The :class:`EvalConfig` fields of the crowd-size study (issue 14), left out of the artefact
keys while they are off (:attr:`EvalConfig.key_config`)."""


@dataclass(frozen=True)
class EvalConfig:
    """The simulation protocol of Table I (docs/protocol.md, Evaluation protocol); the smoke
    profile shrinks it."""

    per_sub_scenario: int = 10
    """Fresh configurations per sub-scenario (paper: 10 x 16 sub-scenarios = 160 episodes per
    run)."""
    seed_base: int = seeding.EVAL_SEED_BASE
    """First seed of the evaluation configurations; disjoint from ``DEMO_SEED_BASE``'s range
    (``scenarios.config_seed``)."""
    time_limit: float = 60.0
    """Episode time limit [s] (docs/protocol.md, Evaluation protocol); an episode that has not
    arrived by then fails."""
    latency_calls: int = 20
    """Timed ``plan()`` calls for the planning latency (after warm-up calls)."""
    crowd_size: int = 0
    """0: the paper's 16 sub-scenarios. N in ``scenarios.CROWD_N + DENSE_N``: instead, the four
    scenarios' crowds of N pedestrians, which no model was trained on (issue 14; seeds
    ``scenarios.crowd_config_seed``, so ``seed_base`` must be one of ``CROWD_SEED_BASES``:
    ``CROWD_SEED_BASE`` for evaluation, ``CROWD_DEMO_SEED_BASE`` for the crowd demonstrations);
    the world needs at least N pedestrian slots."""
    nearest: bool = False
    """The policies see the nearest N_max pedestrians of a crowd larger than the N_max they
    were trained with (``encoder.CrowdEncoder(nearest=True)``); False: such a crowd is an
    error."""

    def __post_init__(self) -> None:
        if not 1 <= self.per_sub_scenario <= seeding.SEEDS_PER_SUB_SCENARIO:
            raise ValueError(
                f"EvalConfig.per_sub_scenario: expected 1..{seeding.SEEDS_PER_SUB_SCENARIO}, "
                f"got {self.per_sub_scenario}"
            )
        if not self.time_limit > 0:
            raise ValueError(f"EvalConfig.time_limit: expected > 0 s, got {self.time_limit}")
        if self.latency_calls < 1:
            raise ValueError(f"EvalConfig.latency_calls: expected >= 1, got {self.latency_calls}")
        sizes = scenarios.CROWD_N + scenarios.DENSE_N
        if self.crowd_size and self.crowd_size not in sizes:
            raise ValueError(
                f"EvalConfig.crowd_size: expected 0 or one of {sizes}, got {self.crowd_size}"
            )
        in_range = self.seed_base % seeding.ROOT_STRIDE in seeding.CROWD_SEED_BASES
        if self.crowd_size and not in_range:
            raise ValueError(
                f"EvalConfig.seed_base: the crowds are drawn from one of CROWD_SEED_BASES = "
                f"{seeding.CROWD_SEED_BASES} (of a root seed: + k ROOT_STRIDE), got "
                f"{self.seed_base}"
            )

    @property
    def sub_scenarios(self) -> tuple[tuple[int, int], ...]:
        """The (scenario, N) pairs evaluated: the paper's 16, or the four of ``crowd_size``."""
        if self.crowd_size:
            return tuple((s, self.crowd_size) for s in scenarios.SCENARIOS)
        return tuple(scenarios.SUB_SCENARIOS)

    @property
    def episodes_per_run(self) -> int:
        """Episodes per run: per_sub_scenario x the number of sub-scenarios."""
        return self.per_sub_scenario * len(self.sub_scenarios)

    @property
    def key_config(self) -> dict:
        """What an evaluation's artefact key hashes of this protocol: every field, but the crowd
        options (``crowd_size``, ``nearest``) only when they are set, so that Table I's and the
        validation study's evaluations keep the keys they had before the options existed."""
        data = canonical(self)
        return {k: v for k, v in data.items() if k not in CROWD_OPTIONS or v}


def eval_configs(cfg: EvalConfig, world: WorldConfig | None = None) -> list[ScenarioConfig]:
    """The evaluation configurations, in the order of ``cfg.sub_scenarios`` (then index).

    A pure function of ``cfg`` and ``world``: every method and run gets the same list.
    """
    if cfg.crowd_size:
        sizes = (cfg.crowd_size,)
        return scenarios.generate_crowds(cfg.per_sub_scenario, world, sizes, cfg.seed_base)
    return scenarios.generate(cfg.seed_base, cfg.per_sub_scenario, world)


def evaluate(
    policy: Policy,
    world: WorldConfig,
    configs: Sequence[ScenarioConfig],
    *,
    time_limit: float = EvalConfig.time_limit,
    progress: bool = True,
    desc: str | None = None,
) -> list[EpisodeRecord]:
    """One closed-loop episode per config, all stepped together in one batched rollout.

    Pedestrians are reactive (Social Force); an episode ends at its first arrival within
    0.75 m of the goal or at ``time_limit``. Returns one record per config, in order.
    """
    if not isinstance(policy, Policy):
        raise TypeError(f"policy: expected a rollout.Policy, got {type(policy).__name__}")
    if len(configs) == 0:
        raise ValueError("configs: expected at least one ScenarioConfig, got none")
    return rollout(
        world,
        configs,
        policy,
        time_limit=time_limit,
        progress=progress,
        desc=desc or f"evaluate {policy.name}",
    )


def run_metrics(records: Sequence[EpisodeRecord]) -> dict[str, float]:
    """One run's Table I values: ``metrics.aggregate`` (means; success in %; navigation time
    over successful episodes)."""
    return metrics.aggregate(records)


def per_scenario_metrics(records: Sequence[EpisodeRecord]) -> dict[int, dict[str, float]]:
    """One run's values per scenario 1..4: ``metrics.aggregate_by(records, 'scenario')``."""
    return metrics.aggregate_by(records, "scenario")


def planning_latency(
    policy: Policy,
    world: WorldConfig,
    config: ScenarioConfig,
    *,
    n_calls: int = EvalConfig.latency_calls,
    warmup: int = 3,
) -> float:
    """Median wall time [ms] of one ``plan()`` call for one robot (a batch of one env).

    The episode of ``config`` is driven as in :func:`rollout` (controller between plans), so a
    policy with a history sees the times it would; the first ``warmup`` calls are not timed.
    A call that returns the very ReferencePath object of the previous call did not plan (a
    policy called every step that re-plans every few calls, e.g. Diffusion Policy's action
    horizon) and is not timed: the median is over ``n_calls`` calls that planned.
    The policy is reset afterwards by whoever uses it next (``rollout`` resets it).
    """
    if n_calls < 1 or warmup < 0:
        raise ValueError(f"n_calls, warmup: expected >= 1 and >= 0, got {n_calls}, {warmup}")
    sim = Simulator(world, [config])
    ctrl = CarrotController(world)
    replan = max(1, round(policy.replan_period / world.dt))
    active = np.ones(1, dtype=bool)
    policy.reset([config], world)
    state = sim.reset()
    ms: list[float] = []
    ref = None
    for i in range(100 * (warmup + n_calls)):  # bounded, for a policy that never re-plans
        obs = observe(state, active)
        start = time.perf_counter()
        new = policy.plan(obs)
        elapsed = 1e3 * (time.perf_counter() - start)
        if i >= warmup and new is not ref:
            ms.append(elapsed)
        ref = new
        if len(ms) == n_calls:
            break
        for _ in range(replan):
            state = sim.step(state, ctrl.command(state, ref))
    return float(np.median(ms)) if ms else float("nan")


def records_path(folder: str | Path, method: str, run: int) -> Path:
    """Where the episode records of ``method``'s run ``run`` are kept in ``folder`` (Table I's:
    ``Layout.episodes``): ``folder/<method slug>_run<run>.npz`` (slug: lower case,
    non-alphanumerics -> '-')."""
    slug = re.sub(r"[^a-z0-9]+", "-", method.lower()).strip("-")
    if not slug:
        raise ValueError(f"method: expected a name with a letter or digit, got {method!r}")
    return Path(folder) / f"{slug}_run{int(run)}.npz"


def json_float(x: float) -> float | None:
    """A float for JSON: nan and inf -> None (JSON null)."""
    x = float(x)
    return x if math.isfinite(x) else None


def _episode_keys(records: Sequence[EpisodeRecord]) -> list[tuple[int, int, int]]:
    """(scenario, N, seed) of every episode, in order: what pairs two runs."""
    return [(int(r.scenario), int(r.n_peds), int(r.seed)) for r in records]


def _mean_over_runs(values: Sequence[float]) -> float | None:
    """Mean of one value per run, skipping nan runs; None if every run is nan."""
    x = np.asarray(values, dtype=float)
    return None if np.all(np.isnan(x)) else json_float(np.nanmean(x))


def _check_paired(records_by_method_run: Mapping[str, Sequence[Sequence[EpisodeRecord]]]):
    """(the most runs of a method, episodes_per_run); ValueError unless every run of every
    method holds the same episodes in the same order (methods may have different numbers of
    runs, 0..k-1 each: an ablation has fewer, ``Profile.runs_of``; paired tests pair runs by
    index)."""
    if not records_by_method_run:
        raise ValueError("records_by_method_run: expected at least one method, got none")
    first = next(iter(records_by_method_run))
    keys0 = None
    for name, runs in records_by_method_run.items():
        if len(runs) == 0:
            raise ValueError(f"records_by_method_run[{name!r}]: expected >= 1 run, got none")
        keys0 = _episode_keys(runs[0]) if keys0 is None else keys0
        for r, records in enumerate(runs):
            if _episode_keys(records) != keys0:
                raise ValueError(
                    f"records_by_method_run[{name!r}][{r}]: expected the {len(keys0)} episodes "
                    f"(scenario, N, seed, in order) of {first!r} run 0, got {len(records)} "
                    "that differ"
                )
    return max(len(runs) for runs in records_by_method_run.values()), len(keys0)


def failure_analysis(runs: Sequence[Sequence[EpisodeRecord]]) -> dict:
    """How one method's unsuccessful episodes (over all its runs) failed: how many
    (``n_failures`` of ``n_episodes``), per scenario, the median closest approach to the goal
    (``metrics.closest_goal_approach``; None without failures) and how many were near misses
    (closest approach below ``metrics.NEAR_MISS``)."""
    failed = [r for records in runs for r in records if not metrics.success(r)]
    closest = [metrics.closest_goal_approach(r) for r in failed]
    scenarios = sorted({int(r.scenario) for records in runs for r in records})
    return {
        "n_episodes": sum(len(records) for records in runs),
        "n_failures": len(failed),
        "per_scenario": {str(s): sum(int(r.scenario) == s for r in failed) for s in scenarios},
        "closest_goal_approach_median": json_float(np.median(closest)) if closest else None,
        "near_misses": sum(c < metrics.NEAR_MISS for c in closest),
    }


def sim_eval_summary(
    records_by_method_run: Mapping[str, Sequence[Sequence[EpisodeRecord]]],
    param_counts: Mapping[str, int],
    latency_ms: Mapping[str, float],
) -> dict:
    """The ``sim_eval.json`` contents from every method's per-run episode records.

    Returns ``{"methods": {name: {metric: [value per run]}}, "param_counts": {name: int},
    "latency_ms": {name: float}, "per_scenario": {name: {"1": {metric: mean over runs}}},
    "failures": {name: failure_analysis(runs)}, "n_runs": int (the most runs of a method),
    "episodes_per_run": int}``,
    JSON-serialisable (nan and inf -> None). Metric
    values are :func:`run_metrics` over ``metrics.METRIC_KEYS`` (``n_episodes`` goes into
    ``episodes_per_run``); a per-scenario mean over runs skips nan runs (e.g. the navigation
    time of a run without a success in that scenario). Every run of every method must hold the
    same episodes (scenario, N, seed, in order), as paired tests need (a method may have fewer
    runs); ValueError naming the method and run otherwise. ``param_counts`` / ``latency_ms``
    are copied as given.
    """
    n_runs, n_episodes = _check_paired(records_by_method_run)
    methods, per_scenario = {}, {}
    for name, runs in records_by_method_run.items():
        per_run = [run_metrics(records) for records in runs]
        methods[name] = {k: [json_float(m[k]) for m in per_run] for k in metrics.METRIC_KEYS}
        by_run = [per_scenario_metrics(records) for records in runs]  # [run][scenario][metric]
        per_scenario[name] = {
            str(s): {k: _mean_over_runs([run[s][k] for run in by_run]) for k in metrics.METRIC_KEYS}
            for s in sorted(by_run[0])
        }
    return {
        "methods": methods,
        "param_counts": {m: int(n) for m, n in param_counts.items()},
        "latency_ms": {m: json_float(ms) for m, ms in latency_ms.items()},
        "per_scenario": per_scenario,
        "failures": {name: failure_analysis(runs) for name, runs in records_by_method_run.items()},
        "n_runs": n_runs,
        "episodes_per_run": n_episodes,
    }
