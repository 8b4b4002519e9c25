"""Stage crowd_scaling (notebook 09): navigation against crowd size, way (a).

Table I's models as they are (stage train_policies, with the settings picked in stage
choose_settings) drive in crowds no model saw (N = 8, 10, 12, 20, 30; seeing the nearest
N_max = 7 pedestrians, ``CrowdScalingConfig.protocol``), and on Table I's own configurations
(N = 4..7: the cached evaluations of stage simulation_eval); the demonstrator drives the same
configurations as a reference row. Every rollout is a cached artefact (``crowd_scaling``
holds the protocol).
"""

from __future__ import annotations

import time

from socialnav_lib.core.artefacts import Force
from socialnav_lib.core.executor import shared_pool
from socialnav_lib.core.layout import Layout
from socialnav_lib.core.results import CrowdScaling
from socialnav_lib.experiments import choices, crowd_scaling, sim_eval, training
from socialnav_lib.experiments.profiles import Profile
from socialnav_lib.figures.crowd import plot_crowd_scaling

FIGURE = "crowd_scaling.png"
"""Every metric against N, per method."""


def run(profile: Profile, layout: Layout, seed: int = 0, force: Force = False) -> CrowdScaling:
    """Evaluate every run of ``profile.crowd_scaling.methods`` and the demonstrator on Table
    I's configurations and on the crowds of every unseen N; writes and returns
    ``crowd_scaling.json`` and writes its figure."""
    study, world, table_i_cfg = profile.crowd_scaling, profile.world, profile.eval
    print(
        f"profile {profile.name}: {profile.n_runs} runs x {len(study.methods)} methods; "
        f"{study.per_sub_scenario} configurations per crowd sub-scenario, N = {crowd_scaling.NS}"
    )
    start = time.perf_counter()
    picks = choices.load_picks(layout)
    jobs = choices.picked_jobs(layout, picks, profile.n_runs, profile.models, seed, study.methods)
    trained = training.load_trained(jobs)
    plans = {m: choices.plan_configs(picks[m]) for m in study.methods}
    table_i = sim_eval.eval_jobs(trained, layout, table_i_cfg, world, plans)
    crowds = [
        job
        for n in crowd_scaling.UNSEEN_NS
        for job in sim_eval.eval_jobs(
            trained, layout, *study.protocol(n, table_i_cfg), plans, force
        )
    ]
    with shared_pool(profile.workers):  # one process pool for the stage
        demo_jobs = crowd_scaling.demonstrator_jobs(
            study, table_i_cfg, world, profile.demos, layout, force
        )
        demos = crowd_scaling.run_demonstrator(demo_jobs, profile.workers)
        evals = sim_eval.run_evaluations(table_i + crowds, workers=profile.workers)
    done = [*demos, *evals]
    print(f"{sum(not r['cached'] for r in done)} of {len(done)} rollouts run")

    path = layout.results(CrowdScaling.FILE)
    results = CrowdScaling(
        **crowd_scaling.crowd_summary_from_jobs(evals, len(table_i), demos, profile.demos.ending),
        **training.stage_seconds(path, done, time.perf_counter() - start),
    )
    results.write(layout)
    print(f"wrote {path.resolve()} (stage: {results.seconds / 60:.1f} min)")
    written = plot_crowd_scaling(results.to_json(), layout.figure(FIGURE))
    print(f"wrote {written.resolve()}")
    return results
