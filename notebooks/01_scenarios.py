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
# # The four social scenarios (paper Fig. 2)
#
# One configuration of each scenario with `n_peds` pedestrians, drawn from the demonstration
# seed range, and the pedestrians' paths over `duration` seconds in the simulator while the
# robot stands at its start (or drives straight at `robot_speed`). Layouts, timing and the
# kinds per sub-scenario are documented in `socialnav_lib/world/scenarios.py`;
# `socialnav_lib/stages/scenarios.py` runs the stage.
# Writes `figures/scenarios.png` under `out_dir`.

# %%
from IPython.display import Image, display

from socialnav_lib.notebook import stage_args
from socialnav_lib.stages import scenarios

# %% tags=["parameters"]
profile = "default"  # a name of experiments.profiles.PROFILE_NAMES (the figure is the same in all)
seed = 0  # root seed (an int, 0 or more): the shown configurations are the first of its demo range
out_dir = "."  # folder of data/ and figures/: relative to the repository root, or absolute
n_peds = 7  # pedestrians per scenario in the figure: 4..7
duration = 30.0  # simulated seconds of pedestrian paths: > 0
robot_speed = 0.0  # m/s of the straight-driving robot in the preview, 0 or more (0: it stands)

# %%
results = scenarios.run(
    *stage_args(profile, seed, out_dir),
    n_peds=n_peds,
    duration=duration,
    robot_speed=robot_speed,
)

# %%
display(Image(filename=str(results.figure)))
