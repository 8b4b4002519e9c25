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
# # Choices the paper leaves open, made on validation episodes
#
# The paper does not say how long a demonstration goes on after the robot has stopped on its
# goal, whether GE+CNMP's mean trajectory is handed to the controller as it is (the paper's
# wording) or anchored at the robot, how many observations condition it, how often each method
# re-plans, nor most of how its networks are trained. Each candidate is trained (run 0 at the
# default profile) and driven in closed loop on **validation configurations**: 10 per
# sub-scenario from a seed range disjoint from the demonstrations' and from Table I's.
#
# Phase 1 compares the hold time and the planning settings (and the Kernel regression
# reference's bandwidths); phase 2 the training choices, one factor at a time in a fixed order
# (`choices.TRAINING_FACTORS`: for the CNMP the loss, the target times, the observations per
# training sample, the model selection, the width; for BC and GE+BC as many alternatives of
# width and length), each against the current pick. The rule that picks was written in
# `socialnav_lib/experiments/choices.py` before this comparison ran: the highest success rate (within one
# percentage point counts as equal), then the lowest PZIC, IZIC, the highest MDTP; remaining
# ties go to the paper's own inference, the fewest training changes, the shorter hold, the
# longer re-planning period. Diffusion Policy takes BC's hold time; the GE+CNMP ablations take
# every choice of GE+CNMP.
#
# Training and evaluation jobs are cached artefacts (the picked checkpoints are the ones Table
# I's run 0 reuses). `socialnav_lib/stages/choose_settings.py` runs the stage. Writes
# `data/results/choices.json`.

# %%
from socialnav_lib.notebook import stage_args
from socialnav_lib.report.studies import choices_table
from socialnav_lib.stages import choose_settings

# %% tags=["parameters"]
profile = "default"  # a name of experiments.profiles.PROFILE_NAMES; it sets runs, episodes
seed = 0  # root seed (an int, 0 or more): run r trains with seed 1000 seed + r (as in notebook 06)
out_dir = "."  # folder of data/ and figures/: relative to the repository root, or absolute
force = False  # True: retrain and re-evaluate every candidate even if cached
force_since = 0.0  # a Unix time (0: none): with force, keep the artefacts made after it

# %%
args = stage_args(profile, seed, out_dir, force, force_since)
results = choose_settings.run(*args)
print(f"stage: {results.seconds / 60:.1f} min")

# %% [markdown]
# ## The candidates on the validation episodes, and the picked settings

# %%
print(choices_table(results.to_json()))
