# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Crowd size, way (b): the models retrained with N_max = 30 (not in the paper)
#
# Notebook 09 drives Table I's models (trained on N <= 7) in larger crowds through the nearest 7
# pedestrians. Here the pooling itself is tested at size: a GFAE with N_max = 30 slots (each
# pooling: mean, max, attention), GE+CNMP, GE+BC and BC are retrained on Table I's
# demonstrations plus as many demonstrations of every crowd sub-scenario (N = 8, 10, 12, 20,
# 30; seeds disjoint from the crowds evaluated), split as Table I's, and evaluated on Table I's
# configurations and the crowds of notebook 09, seeing every pedestrian. `retrain_runs` runs
# (3 by default, instead of 5, for the CPU budget), Table I's picked settings (notebook 05).
#
# Everything of way (b) lives in a project root of its own, `data/crowd_nmax30/` (dataset,
# GFAEs, embeddings, checkpoints and their cache), so the paper pipeline's stage functions run on
# it unchanged; an interrupted stage resumes from its artefacts.
#
# Writes `data/results/crowd_retraining.json` (as `crowd_scaling.json`, plus the GFAE
# reconstruction MSE per pooling per N), `figures/crowd_scaling_retrained.png` and
# `figures/gfae_mse_by_n.png`.

# %%
import time
from pathlib import Path

from IPython.display import Image, display

from socialnav_lib import choices, crowd_scaling, embeddings, plots, training
from socialnav_lib import dataset as demo_data
from socialnav_lib.artefacts import ArtefactStore, digest, force_once, write_json
from socialnav_lib.executor import run_jobs
from socialnav_lib.gfae import load_gfae
from socialnav_lib.graph_layers import POOLINGS
from socialnav_lib.profiles import get_profile
from socialnav_lib.report_claims import crowd_retraining_section
from socialnav_lib.stats import load_paper_reference

# %% tags=["parameters"]
profile = "default"  # profile name, see socialnav_lib.profiles (runs, sizes, workers)
seed = 0  # root seed: run r trains with seed 1000 seed + r (as notebooks 03 and 06)
out_dir = "."  # project root where data/ and figures/ are written
force = False  # recompute every artefact of way (b) even if it is cached
force_since = 0.0  # with force: keep the artefacts made after this Unix time (0: none)

# %%
force = force_once(force, force_since)  # pipeline --force: each artefact once per call
cfg = get_profile(profile, seed)
study = cfg.crowd_scaling
out = Path(out_dir)
root = crowd_scaling.retrain_root(out)
results_path = out / "data" / "results" / crowd_scaling.RETRAIN_RESULTS_FILE
figure_path = out / "figures" / "crowd_scaling_retrained.png"
mse_figure_path = out / "figures" / "gfae_mse_by_n.png"
runs = study.retrain_runs
print(
    f"profile {profile}: {runs} runs of {', '.join(study.retrain_methods)} and of the GFAE with "
    f"each pooling, N_max = {crowd_scaling.scenarios.CROWD_N_MAX}; root {root}"
)

# %% [markdown]
# ## The crowd demonstrations, joined with Table I's

# %%
start = time.perf_counter()
table_i_dir = out / "data" / "demonstrations"
table_i = demo_data.load_dataset(table_i_dir)
demo_jobs = crowd_scaling.crowd_demo_jobs(cfg.demos, out, force)
recorded = run_jobs(
    demo_jobs, crowd_scaling.demonstrator_job, cfg.workers, None, "crowd demonstrations", True
)
crowd = [r for records in crowd_scaling.load_job_records(recorded) for r in records]
data_dir = root / "data" / "demonstrations"
dataset = crowd_scaling.store_dataset(
    data_dir, crowd_scaling.crowd_dataset(table_i, digest(table_i_dir), crowd, cfg.demos)
)
dataset_digest = digest(data_dir)
print({name: len(getattr(dataset, name)) for name in demo_data.SPLITS}, "demonstrations")
crowd_quality = demo_data.quality(crowd, dataset.ending)
print(demo_data.quality_table(crowd_quality))

# %% [markdown]
# ## GFAEs with N_max = 30 (every pooling) and the embeddings of the max-pooled one

# %%
store = ArtefactStore(root / "data" / "cache")
stride = study.retrain_gfae_stride
graphs_path = embeddings.cached_graph_splits(store, dataset, dataset_digest, stride, force)
gfae_jobs = embeddings.ablation_cached_jobs(
    store, graphs_path, cfg.gfae, runs, seed, force, (embeddings.MAIN_LAYER,), POOLINGS
)
gfae_results = embeddings.run_ablation(gfae_jobs, workers=cfg.workers)
embeddings.export_main_gfae(root, gfae_results)
for run in range(runs):
    embeddings.embed_dataset(root, dataset, dataset_digest, run, force)
models = {
    p: [
        load_gfae(Path(r["artefact"]) / embeddings.MODEL_FILE)[0]
        for r in sorted(gfae_results, key=lambda r: r["run"])
        if r["pooling"] == p
    ]
    for p in POOLINGS
}
gfae_mse = crowd_scaling.gfae_mse_by_n(models, dataset, stride)
print({p: {n: sum(v) / len(v) for n, v in row.items()} for p, row in gfae_mse["poolings"].items()})

# %% [markdown]
# ## BC, GE+BC and GE+CNMP retrained, then on Table I's configurations and on the crowds

# %%
picks = choices.load_picks(out)
holds = {m: (picks[m].hold,) for m in study.retrain_methods}
jobs = training.training_jobs(root, runs, cfg.models, seed, study.retrain_methods, force, holds)
trained = training.run_training(jobs, workers=cfg.workers)
plans = {m: choices.plan_configs(picks[m]) for m in study.retrain_methods}
table_i_jobs = training.eval_jobs(trained, root, cfg.eval, cfg.world, plans, force)
crowd_jobs = [
    job
    for n in crowd_scaling.UNSEEN_NS
    for job in training.eval_jobs(
        trained, root, *study.protocol(n, cfg.eval, nearest=False), plans, force
    )
]
demonstrator = run_jobs(
    crowd_scaling.demonstrator_jobs(study, cfg.eval, cfg.world, cfg.demos, out),
    crowd_scaling.demonstrator_job,
    cfg.workers,
    None,
    "demonstrator",
    True,
)
evals = training.run_evaluations(table_i_jobs + crowd_jobs, workers=cfg.workers)

# %%
view = f"every pedestrian (N_max = {crowd_scaling.scenarios.CROWD_N_MAX} slots, retrained)"
summary = crowd_scaling.summarise_jobs(
    evals, len(table_i_jobs), demonstrator, cfg.demos.ending, view
)
summary |= {
    "gfae_mse": gfae_mse,
    "gfae_stride": stride,
    "demonstrations": {name: len(getattr(dataset, name)) for name in demo_data.SPLITS},
    "crowd_demonstrations_quality": crowd_quality,
}
done = [*recorded, *gfae_results, *trained, *demonstrator, *evals]
summary |= training.stage_seconds(results_path, done, time.perf_counter() - start)
write_json(results_path, summary)
print(f"wrote {results_path.resolve()} (stage: {summary['seconds'] / 60:.1f} min)")

# %% [markdown]
# ## Every metric against N, the GFAE's reconstruction against N, and the verdict

# %%
print(
    crowd_retraining_section({crowd_scaling.RETRAIN_RESULTS_FILE: summary}, load_paper_reference())
)

# %%
for written in (
    plots.plot_crowd_scaling(summary, figure_path),
    plots.plot_gfae_mse_by_n(summary, mse_figure_path),
):
    print(f"wrote {written.resolve()}")
    display(Image(filename=str(written)))
