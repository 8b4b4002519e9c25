"""Stage simulation_eval (notebook 07): paper Table I and Fig. 3, the open-loop check and the fit.

Every trained method (stage train_policies, with the hold time picked for it in stage
choose_settings) drives the robot in closed loop on the same evaluation configurations, for
every run, planning with the settings picked for it (``choices.table_i_eval_jobs``; GE+CNMP once
more with the other anchoring, as an ablation row). Each (method, run) rollout is an artefact
under the cache keyed by the checkpoint's digest and the protocol, so an interrupted stage
resumes; the episodes are also written to ``Layout.episodes``. The open-loop check
(``open_loop.check_checkpoints``) conditions every run's GE+CNMP on the held-out
demonstrations; the fit measure (``fit.fit_checkpoints``) scores every trained method whose
family forecasts, open loop, against the held-out demonstrations, with the planning settings
picked for it; the figures show one episode per scenario of ``shown_method``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from socialnav_lib.core.artefacts import Force
from socialnav_lib.core.atomic import copy_file
from socialnav_lib.core.executor import shared_pool
from socialnav_lib.core.layout import Layout
from socialnav_lib.core.results import Fit, OpenLoop, SimEval
from socialnav_lib.demos.dataset import load_dataset
from socialnav_lib.demos.reference_policies import STRAIGHT_LINE
from socialnav_lib.experiments import choices, fit, open_loop, training
from socialnav_lib.experiments.evaluation import eval_configs, records_path, sim_eval_summary
from socialnav_lib.experiments.metric_validity import compare
from socialnav_lib.experiments.profiles import Profile
from socialnav_lib.experiments.sim_eval import (
    planning_latencies,
    run_evaluations,
    shown_episodes,
    straight_line_eval,
)
from socialnav_lib.figures.episodes import plot_snapshots, save_episode_gif
from socialnav_lib.methods.table import METHODS
from socialnav_lib.real_world.replay import window_values
from socialnav_lib.world.metrics import success
from socialnav_lib.world.records import RECORDS_FILE, EpisodeRecord, records_by_method_run
from socialnav_lib.world.scenarios import SCENARIOS

SNAPSHOTS_FIGURE = "snapshots_ge_cnmp.png"
"""The figure of the shown episodes, time from left to right (paper Fig. 3)."""
OPEN_LOOP_METHOD = "GE+CNMP"
"""The method whose mean path the open-loop check conditions."""


def gif_figure(scenario: int) -> str:
    """The figure name of the shown episode of ``scenario`` as an animation."""
    return f"ge_cnmp_scenario{int(scenario)}.gif"


def demonstrations_vs_straight_line(
    demonstrations: Sequence[EpisodeRecord], straight: Sequence[EpisodeRecord]
) -> dict:
    """``sim_eval.json``'s ``metric_validity``: every metric's Demonstrations - Straight line
    difference over their episodes (independent samples, ``metric_validity.compare``)."""
    return {
        "demonstrations_vs_straight_line": compare(
            window_values(demonstrations), window_values(straight)
        ),
        "n_demonstrations": len(demonstrations),
        "n_straight_line": len(straight),
    }


@dataclass(frozen=True)
class SimulationEval:
    """The three results files of the stage."""

    sim_eval: SimEval
    """Table I: every method's metrics, parameters, latency and failures."""
    open_loop: OpenLoop
    """The open-loop check of GE+CNMP's mean path."""
    fit: Fit
    """How well each method fits the held-out demonstrations, open loop."""


def run(
    profile: Profile,
    layout: Layout,
    seed: int = 0,
    force: Force = False,
    shown_method: str = "GE+CNMP",
    shown_run: int = 0,
    shown_n_peds: int = 7,
) -> SimulationEval:
    """Evaluate every (method, run) of ``methods.table.METHODS`` on ``profile.eval``'s
    configurations, time one planning call of run 0's checkpoints, check GE+CNMP open loop,
    measure every method's fit to the held-out demonstrations, and draw one episode per
    scenario of ``shown_method``'s run ``shown_run`` with ``shown_n_peds`` pedestrians
    (``sim_eval.shown_episodes``); writes ``sim_eval.json``, ``open_loop.json``, ``fit.json``,
    the episodes and the figures, and returns the three results. One process pool serves
    every job of the stage (``executor.shared_pool``)."""
    with shared_pool(profile.workers):
        return _run(profile, layout, seed, force, shown_method, shown_run, shown_n_peds)


def _run(profile, layout, seed, force, shown_method, shown_run, shown_n_peds) -> SimulationEval:
    """:func:`run` within its process pool."""
    world = profile.world
    configs = eval_configs(profile.eval, world)
    runs = {m: profile.runs_of(m) for m in METHODS}
    print(f"profile {profile.name}: {len(configs)} episodes x the runs of each method {runs}")
    start = time.perf_counter()
    picks = choices.load_picks(layout)
    jobs = choices.picked_jobs(layout, picks, runs, profile.models, seed)
    trained = training.load_trained(jobs)
    evals = run_evaluations(
        choices.table_i_eval_jobs(trained, picks, layout, profile.eval, world, force),
        workers=profile.workers,
    )
    straight = straight_line_eval(
        layout, profile.eval, world, profile.demos.demonstrator, force=force
    )
    records = records_by_method_run(evals)
    # deterministic: its one evaluation stands for every run (std 0 over runs)
    records[STRAIGHT_LINE] = records_by_method_run([straight])[STRAIGHT_LINE]
    records[STRAIGHT_LINE] *= profile.n_runs
    kept = [*evals, *({**straight, "run": r} for r in range(profile.n_runs))]
    if len({(e["method"], e["run"]) for e in kept}) < len(kept):
        raise ValueError("evaluations: expected one rollout per (method, run)")
    for e in kept:  # each rollout's records file, as it is
        copy_file(
            Path(e["artefact"]) / RECORDS_FILE, records_path(layout.episodes, e["method"], e["run"])
        )
    print(f"{sum(not e['cached'] for e in evals)} rollouts run; episodes in {layout.episodes}")

    run0 = [r for r in trained if r["run"] == 0]
    param_counts = {r["method"]: r["parameter_count"] for r in run0}
    latency_config = next(c for c in configs if c.n_peds == max(x.n_peds for x in configs))
    plans = {m: choices.plan_configs(picks[m]) for m in param_counts}
    latency_ms = planning_latencies(
        run0, layout, world, latency_config, profile.eval.latency_calls, plans
    )
    dataset = load_dataset(layout.demonstrations)
    path = layout.results(SimEval.FILE)
    evals.append(straight)
    sim_eval = SimEval(
        **sim_eval_summary(records, param_counts, latency_ms),
        **training.stage_seconds(path, evals, time.perf_counter() - start),
        rollout_seconds={m: [e["seconds"] for e in evals if e["method"] == m] for m in records},
        metric_validity=demonstrations_vs_straight_line(dataset.records, records[STRAIGHT_LINE][0]),
    )
    sim_eval.write(layout)
    print(f"wrote {path.resolve()} (stage: {sim_eval.seconds / 60:.1f} min)")

    checked = [r for r in trained if r["method"] == OPEN_LOOP_METHOD]
    check = OpenLoop(**open_loop.check_checkpoints(checked, layout, dataset))
    print(f"wrote {check.write(layout).resolve()}")
    fitted = Fit(**fit.fit_checkpoints(trained, layout, dataset, plans, workers=profile.workers))
    print(f"wrote {fitted.write(layout).resolve()} (fit measured in {fitted.seconds:.0f} s)")

    shown = shown_episodes(records[shown_method][shown_run], shown_n_peds)
    for s, rec in shown.items():
        print(f"scenario {s}: seed {rec.seed}, N = {rec.n_peds}, success {success(rec)}")
    written = plot_snapshots(world, shown, layout.figure(SNAPSHOTS_FIGURE))
    print(f"wrote {written.resolve()}")
    for s in SCENARIOS:
        gif = save_episode_gif(world, shown[s], layout.figure(gif_figure(s)))
        print(f"wrote {gif.resolve()} ({gif.stat().st_size / 1e6:.2f} MB)")
    return SimulationEval(sim_eval, check, fitted)
