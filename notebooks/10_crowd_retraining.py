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
# `socialnav_lib/stages/crowd_retraining.py` runs the stage.
#
# Writes `data/results/crowd_retraining.json` (as `crowd_scaling.json`, plus the GFAE
# reconstruction MSE per pooling per N), `figures/crowd_scaling_retrained.png` and
# `figures/gfae_mse_by_n.png`.

# %%
from IPython.display import Image, display

from socialnav_lib.core.results import CrowdRetraining
from socialnav_lib.notebook import stage_args
from socialnav_lib.report.crowd import crowd_retraining_section
from socialnav_lib.report.format import load_paper_reference
from socialnav_lib.report.table1 import quality_table
from socialnav_lib.stages import crowd_retraining

# %% tags=["parameters"]
profile = "default"  # a name of experiments.profiles.PROFILE_NAMES; it sets runs, sizes
seed = 0  # root seed (an int, 0 or more): run r trains with seed 1000 seed + r (as 03, 06)
out_dir = "."  # folder of data/ and figures/: relative to the repository root, or absolute
force = False  # True: recompute every artefact of way (b) even if it is cached
force_since = 0.0  # a Unix time (0: none): with force, keep the artefacts made after it

# %%
args = stage_args(profile, seed, out_dir, force, force_since)
results = crowd_retraining.run(*args)
print(f"stage: {results.seconds / 60:.1f} min")

# %% [markdown]
# ## The crowd demonstrations, scored as the Demonstrations row is

# %%
print(quality_table(results.crowd_demonstrations_quality))

# %% [markdown]
# ## Every metric against N, the GFAE's reconstruction against N, and the verdict

# %%
print(crowd_retraining_section({CrowdRetraining.FILE: results.to_json()}, load_paper_reference()))

# %%
for name in (crowd_retraining.FIGURE, crowd_retraining.MSE_FIGURE):
    display(Image(filename=str(args.layout.figure(name))))
