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
# # The demonstrations (paper Sec. IV-A "Data Collection")
#
# The paper collected 160 demonstrations by human teleoperation: 10 per sub-scenario (4 scenarios
# x 4 to 7 pedestrians), split per sub-scenario into train / validation / test. Here a socially
# compliant receding-horizon planner with foresight of the pedestrian model stands in for the
# teleoperator, with an operator style (preferred speed, comfort distance, passing side) drawn per
# demonstration (`socialnav_lib/demos/demonstrator.py`; docs/protocol.md, Demonstrations). Its quality
# is scored with the metrics of Table I, like a method's ("Demonstrations" row). As a
# teleoperated demonstration, each ends on its goal: inside the success radius the planner drives
# straight onto the goal and stops (within 0.1 m, speed zero), and the recording goes on for a
# hold time with the robot standing there (each method trains on the hold picked for it on
# validation episodes, notebook 05). The metrics score the episode up to the 0.75 m success
# radius, as for every method.
#
# Reuses `data/demonstrations/` under `out_dir` when its manifest was written by the same
# generator config (else, or with `force`, collects anew). Writes
# `data/results/demonstrations_quality.json`, `figures/demonstrations.png` and
# `figures/demonstrations_scenario{1..4}.gif`; `socialnav_lib/stages/demonstrations.py` runs the
# stage.

# %%
from IPython.display import Image, display

from socialnav_lib.notebook import stage_args
from socialnav_lib.report.table1 import quality_table
from socialnav_lib.stages import demonstrations

# %% tags=["parameters"]
profile = "default"  # a name of experiments.profiles.PROFILE_NAMES; it sets the number of demos
seed = 0  # root seed (an int, 0 or more): the configurations come from its demonstration range
out_dir = "."  # folder of data/ and figures/: relative to the repository root, or absolute
force = False  # True: recollect the demonstrations even if a matching dataset is stored
force_since = 0.0  # a Unix time (0: none): with force, keep the artefacts made after it

# %%
args = stage_args(profile, seed, out_dir, force, force_since)
results = demonstrations.run(*args)

# %% [markdown]
# ## Quality of the demonstrations (Table I's metrics)

# %%
print(quality_table(results.to_json()))

# %% [markdown]
# ## Robot paths over the pedestrians' paths
#
# One demonstration per scenario is animated in `figures/demonstrations_scenario{1..4}.gif`.

# %%
display(Image(filename=str(args.layout.figure(demonstrations.FIGURE))))
