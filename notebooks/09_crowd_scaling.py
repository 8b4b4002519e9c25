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
# # Navigation against crowd size (not in the paper; its Sec. V leaves it open)
#
# The paper ends by asking whether pooling node representations into one graph embedding scales
# to highly crowded settings. Here Table I's models, as they are (trained on N <= 7 with
# N_max = 7 slots, notebook 06, with the settings picked in notebook 05), drive in crowds no
# model saw: `per_sub_scenario` configurations of each scenario at N = 8, 10, 12 and dense
# N = 20, 30 (`socialnav_lib/scenarios.py`, seeds disjoint from the demonstrations', Table I's
# and the validation ones), each model seeing the nearest 7 pedestrians to the robot
# (`CrowdEncoder(nearest=True)`); the metrics count everybody. N = 4..7 are Table I's own
# episodes (notebook 07's cached evaluations). Our demonstrator drives the same configurations
# as a reference row, and its quality on the crowds is scored as the Demonstrations row is.
# Every rollout is an artefact under `data/cache/sim_eval/` or `data/cache/crowd_demonstrator/`
# (an interrupted stage resumes); `socialnav_lib/crowd_scaling.py` holds the protocol.
#
# Writes `data/results/crowd_scaling.json` (per method per N per metric, every run) and
# `figures/crowd_scaling.png`; the report's section tests every method against GE+CNMP per N
# and says by a rule written before the study ran whether GE+CNMP's advantage changes with N.

# %%
import time
from pathlib import Path

from IPython.display import Image, display

from socialnav_lib import choices, crowd_scaling, plots, training
from socialnav_lib.artefacts import force_once, write_json
from socialnav_lib.executor import run_jobs
from socialnav_lib.profiles import get_profile
from socialnav_lib.report_claims import crowd_scaling_section
from socialnav_lib.stats import load_paper_reference

# %% tags=["parameters"]
profile = "default"  # profile name, see socialnav_lib.profiles (crowd configurations, runs)
seed = 0  # root seed of the trained runs (as in notebook 06) and of the crowds
out_dir = "."  # project root where data/ and figures/ are written
force = False  # re-run every crowd rollout even if its artefact is cached
force_since = 0.0  # with force: keep the artefacts made after this Unix time (0: none)

# %%
force = force_once(force, force_since)  # pipeline --force: each artefact once per call
cfg = get_profile(profile, seed)
study = cfg.crowd_scaling
world = cfg.world
out = Path(out_dir)
results_path = out / "data" / "results" / crowd_scaling.RESULTS_FILE
figure_path = out / "figures" / "crowd_scaling.png"
print(
    f"profile {profile}: {cfg.n_runs} runs x {len(study.methods)} methods; "
    f"{study.per_sub_scenario} configurations per crowd sub-scenario, N = {crowd_scaling.NS}"
)

# %% [markdown]
# ## Table I's checkpoints with their picked settings, on Table I's and on the crowds

# %%
start = time.perf_counter()
picks = choices.load_picks(out)
holds = {m: (picks[m].hold,) for m in study.methods}
jobs = training.training_jobs(out, cfg.n_runs, cfg.models, seed, study.methods, holds=holds)
trained = training.load_trained(jobs)
plans = {m: choices.plan_configs(picks[m]) for m in study.methods}
table_i = training.eval_jobs(trained, out, cfg.eval, world, plans)
crowds = [
    job
    for n in crowd_scaling.UNSEEN_NS
    for job in training.eval_jobs(trained, out, *study.protocol(n, cfg.eval), plans, force)
]
demo_jobs = crowd_scaling.demonstrator_jobs(study, cfg.eval, world, cfg.demos, out, force)
demos = run_jobs(demo_jobs, crowd_scaling.demonstrator_job, cfg.workers, None, "demonstrator", True)
evals = training.run_evaluations(table_i + crowds, workers=cfg.workers)
done = [*demos, *evals]
print(f"{sum(not r['cached'] for r in done)} of {len(done)} rollouts run")

# %%
summary = crowd_scaling.summarise_jobs(evals, len(table_i), demos, cfg.demos.ending)
summary |= training.stage_seconds(results_path, done, time.perf_counter() - start)
write_json(results_path, summary)
print(f"wrote {results_path.resolve()} (stage: {summary['seconds'] / 60:.1f} min)")

# %% [markdown]
# ## Every metric against N, GE+CNMP's gap to the best other method, and the verdict

# %%
print(crowd_scaling_section({crowd_scaling.RESULTS_FILE: summary}, load_paper_reference()))

# %%
written = plots.plot_crowd_scaling(summary, figure_path)
print(f"wrote {written.resolve()}")
display(Image(filename=str(written)))
