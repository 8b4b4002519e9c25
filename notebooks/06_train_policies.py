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
# # Training the navigation methods (paper Alg. 1 stage 2, Sec. IV-B "Baselines")
#
# Every method learns from the train split of the demonstrations, with validation-based model
# selection on the validation split (the weights of lowest validation loss are kept):
#
# | method | model | state |
# |:---|:---|:---|
# | BC | 5-layer MLP -> p_{t+1} - p_t | [raw padded state, g] |
# | Diffusion Policy | conditional 1D U-Net with FiLM, DDPM / DDIM | the BC state, T_o = 2 |
# | GE+BC | 5-layer MLP -> p_{t+1} - p_t | [z_t, p_t, g] |
# | GE+CNMP | CNMP: 5-layer MLP encoder and heads, L_traj + lambda L_state, lambda = 1 | (t, p_t, z_t, g) |
# | GE+CNMP (lambda=0) | the same without the state loss (our ablation) | (t, p_t, z_t, g) |
# | CNMP (raw states) | the same on raw padded states instead of z (our ablation) | (t, p_t, raw, g) |
#
# Each method learns from the demonstrations cut at the hold time picked for it on validation
# episodes (notebook 05, `data/results/choices.json`): the seconds recorded after the robot has
# stopped on its goal. z_t is the embedding of run r's GFAE (`data/embeddings/run{r}.npz`,
# notebook 04). Each
# (method, run) is one job through the profile's worker processes, seeded with 1000 seed + r, and an
# artefact under `data/cache/policies/` keyed by its config, seed and the digests of the dataset
# and the embeddings (an interrupted stage resumes). Sizes come from the profile
# (`socialnav_lib/experiments/profiles.py`); `socialnav_lib/stages/train_policies.py` runs the
# stage and `socialnav_lib/experiments/` builds the data. Writes `data/results/training.json`.

# %%
from socialnav_lib.notebook import stage_args
from socialnav_lib.report.table1 import training_table
from socialnav_lib.stages import train_policies

# %% tags=["parameters"]
profile = "default"  # a name of experiments.profiles.PROFILE_NAMES; it sets sizes, runs
seed = 0  # root seed (an int, 0 or more): run r trains with seed 1000 seed + r (docs/protocol.md)
out_dir = "."  # folder of data/ and figures/: relative to the repository root, or absolute
force = False  # True: retrain every job even if its artefact is cached
force_since = 0.0  # a Unix time (0: none): with force, keep the artefacts made after it

# %%
args = stage_args(profile, seed, out_dir, force, force_since)
results = train_policies.run(*args)
print(f"stage: {results.seconds / 60:.1f} min")

# %% [markdown]
# ## Parameter counts, training time and the selected validation loss
#
# Validation losses are each family's own: Gaussian NLL + lambda MSE (CNMP; can be negative),
# MSE of standardised displacements (BC), denoising MSE (Diffusion Policy).

# %%
print(training_table(results.to_json()))
