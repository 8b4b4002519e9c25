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
# N = 20, 30 (`socialnav_lib/world/scenarios.py`, seeds disjoint from the demonstrations', Table I's
# and the validation ones), each model seeing the nearest 7 pedestrians to the robot
# (`CrowdEncoder(nearest=True)`); the metrics count everybody. N = 4..7 are Table I's own
# episodes (notebook 07's cached evaluations). Our demonstrator drives the same configurations
# as a reference row, and its quality on the crowds is scored as the Demonstrations row is.
# Every rollout is an artefact under `data/cache/sim_eval/` or `data/cache/crowd_demonstrator/`
# (an interrupted stage resumes); `socialnav_lib/experiments/crowd_scaling.py` holds the protocol and
# `socialnav_lib/stages/crowd_scaling.py` runs the stage.
#
# Writes `data/results/crowd_scaling.json` (per method per N per metric, every run) and
# `figures/crowd_scaling.png`; the report's section tests every method against GE+CNMP per N
# and says by a rule written before the study ran whether GE+CNMP's advantage changes with N.

# %%
from IPython.display import Image, display

from socialnav_lib.core.results import CrowdScaling
from socialnav_lib.notebook import stage_args
from socialnav_lib.report.crowd import crowd_scaling_section
from socialnav_lib.report.format import load_paper_reference
from socialnav_lib.stages import crowd_scaling

# %% tags=["parameters"]
profile = "default"  # a name of experiments.profiles.PROFILE_NAMES; it sets crowds, runs
seed = 0  # root seed (an int, 0 or more): of the trained runs (as in notebook 06) and of the crowds
out_dir = "."  # folder of data/ and figures/: relative to the repository root, or absolute
force = False  # True: re-run every crowd rollout even if its artefact is cached
force_since = 0.0  # a Unix time (0: none): with force, keep the artefacts made after it

# %%
args = stage_args(profile, seed, out_dir, force, force_since)
results = crowd_scaling.run(*args)
print(f"stage: {results.seconds / 60:.1f} min")

# %% [markdown]
# ## Every metric against N, GE+CNMP's gap to the best other method, and the verdict

# %%
print(crowd_scaling_section({CrowdScaling.FILE: results.to_json()}, load_paper_reference()))

# %%
display(Image(filename=str(args.layout.figure(crowd_scaling.FIGURE))))
