"""Stage crowd_retraining (notebook 10): navigation against crowd size, way (b).

The pooling itself is tested at size: Table I's demonstrations plus demonstrations of every
crowd sub-scenario (``crowd_scaling.crowd_demo_jobs``, ``crowd_dataset``) train GFAEs with
N_max = 30 slots (every pooling) and BC, GE+BC and GE+CNMP again (Table I's picked settings,
stage choose_settings), which are evaluated on Table I's configurations and the crowds of stage
crowd_scaling seeing every pedestrian. Everything of way (b) lives in a project root of its own,
``Layout.crowd_retraining`` (dataset, GFAEs, embeddings, checkpoints and their cache), so the
jobs of the paper's pipeline run on it unchanged; the crowd demonstrations and the
demonstrator's rollouts are cached in the main project's store (the same as stage
crowd_scaling's).
"""

from __future__ import annotations

import time
from pathlib import Path

from socialnav_lib.core.artefacts import ArtefactStore, Force
from socialnav_lib.core.executor import shared_pool
from socialnav_lib.core.layout import Layout
from socialnav_lib.core.results import CrowdRetraining
from socialnav_lib.demos.dataset import SPLITS, content_digest, load_dataset, quality
from socialnav_lib.experiments import choices, crowd_scaling, sim_eval, training
from socialnav_lib.experiments import gfae_study as embeddings
from socialnav_lib.experiments.profiles import Profile
from socialnav_lib.figures.crowd import plot_crowd_scaling, plot_gfae_mse_by_n
from socialnav_lib.methods.gfae.layers import POOLINGS
from socialnav_lib.methods.gfae.model import load_gfae
from socialnav_lib.world import scenarios

FIGURE = "crowd_scaling_retrained.png"
"""Every metric against N, per retrained method."""
MSE_FIGURE = "gfae_mse_by_n.png"
"""The GFAEs' test reconstruction MSE against N, per pooling."""


def run(profile: Profile, layout: Layout, seed: int = 0, force: Force = False) -> CrowdRetraining:
    """Record the crowd demonstrations, retrain the GFAEs and ``profile.crowd_scaling.
    retrain_methods`` for ``retrain_runs`` runs in ``layout.crowd_retraining``, evaluate them;
    writes and returns ``crowd_retraining.json`` and writes its two figures."""
    study, methods = profile.crowd_scaling, profile.crowd_scaling.retrain_methods
    root = layout.crowd_retraining
    runs = study.retrain_runs
    picks = choices.load_picks(layout)  # Table I's settings: fail before any work without them
    print(
        f"profile {profile.name}: {runs} runs of {', '.join(methods)} and of the "
        f"GFAE with each pooling, N_max = {scenarios.CROWD_N_MAX}; root {root.root}"
    )
    start = time.perf_counter()

    # the crowd demonstrations, joined with Table I's
    table_i_data = load_dataset(layout.demonstrations)
    with shared_pool(profile.workers):  # one process pool for the stage
        recorded = crowd_scaling.run_demonstrator(
            crowd_scaling.crowd_demo_jobs(profile.demos, layout, force),
            profile.workers,
            "crowd demonstrations",
        )
        crowd = [r for records in crowd_scaling.load_job_records(recorded) for r in records]
        joined = crowd_scaling.crowd_dataset(
            table_i_data, content_digest(layout.demonstrations), crowd, profile.demos
        )
        dataset = crowd_scaling.store_dataset(root.demonstrations, joined)
        dataset_digest = content_digest(root.demonstrations)
        n_demos = {name: len(getattr(dataset, name)) for name in SPLITS}
        print(n_demos, "demonstrations")

        # GFAEs with N_max = 30 (every pooling) and the embeddings of the max-pooled one
        store = ArtefactStore(root.cache)
        stride = study.retrain_gfae_stride
        graphs_path = embeddings.cached_graph_splits(store, dataset, dataset_digest, stride, force)
        gfae_jobs = embeddings.ablation_cached_jobs(
            store, graphs_path, profile.gfae, runs, seed, force, (embeddings.MAIN_LAYER,), POOLINGS
        )
        gfae_results = embeddings.run_ablation(gfae_jobs, workers=profile.workers)
        embeddings.export_main_gfae(root, gfae_results)
        for r in range(runs):
            embeddings.embed_dataset(root, dataset, dataset_digest, r, force)
        by_run = sorted(gfae_results, key=lambda r: r["run"])
        models = {
            p: [
                load_gfae(Path(r["artefact"]) / embeddings.MODEL_FILE)[0]
                for r in by_run
                if r["pooling"] == p
            ]
            for p in POOLINGS
        }
        gfae_mse = crowd_scaling.gfae_mse_by_n(models, dataset, stride)

        # BC, GE+BC and GE+CNMP retrained, then on Table I's configurations and on the crowds
        jobs = choices.picked_jobs(root, picks, runs, profile.models, seed, methods, force)
        trained = training.run_training(jobs, workers=profile.workers)
        plans = {m: choices.plan_configs(picks[m]) for m in methods}
        table_i_jobs = sim_eval.eval_jobs(trained, root, profile.eval, profile.world, plans, force)
        crowd_jobs = [
            job
            for n in crowd_scaling.UNSEEN_NS
            for job in sim_eval.eval_jobs(
                trained, root, *study.protocol(n, profile.eval, nearest=False), plans, force
            )
        ]
        demonstrator = crowd_scaling.run_demonstrator(
            crowd_scaling.demonstrator_jobs(
                study, profile.eval, profile.world, profile.demos, layout
            ),
            profile.workers,
        )
        evals = sim_eval.run_evaluations(table_i_jobs + crowd_jobs, workers=profile.workers)

    done = [*recorded, *gfae_results, *trained, *demonstrator, *evals]
    path = layout.results(CrowdRetraining.FILE)
    summary = crowd_scaling.crowd_summary_from_jobs(
        evals, len(table_i_jobs), demonstrator, profile.demos.ending, crowd_scaling.VIEW_EVERYONE
    )
    results = CrowdRetraining(
        **summary,
        **training.stage_seconds(path, done, time.perf_counter() - start),
        gfae_mse=gfae_mse,
        gfae_stride=stride,
        demonstrations=n_demos,
        crowd_demonstrations_quality=quality(crowd, dataset.ending),
    )
    results.write(layout)
    print(f"wrote {path.resolve()} (stage: {results.seconds / 60:.1f} min)")
    data = results.to_json()
    written = plot_crowd_scaling(data, layout.figure(FIGURE), trained=data["ns"])
    print(f"wrote {written.resolve()}")  # way (b) trained on every crowd size shown
    print(f"wrote {plot_gfae_mse_by_n(data, layout.figure(MSE_FIGURE)).resolve()}")
    return results
