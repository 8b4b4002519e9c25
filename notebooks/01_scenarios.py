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
from pathlib import Path

from IPython.display import Image, display

from socialnav_lib.core.artefacts import force_once
from socialnav_lib.core.layout import Layout
from socialnav_lib.experiments.profiles import get_profile
from socialnav_lib.stages import scenarios

# %% tags=["parameters"]
profile = "default"  # profile name, see socialnav_lib.experiments.profiles (this stage is the same in all)
seed = 0  # root seed: the shown configurations are the first of its demonstration range
out_dir = "."  # project root where data/ and figures/ are written
force = False  # unused: this figure is cheap and always redrawn
force_since = 0.0  # with force: keep the artefacts made after this Unix time (0: none)
n_peds = 7  # pedestrians per scenario in the figure (4..7)
duration = 30.0  # simulated seconds of pedestrian paths
robot_speed = 0.0  # m/s of the straight-driving robot in the preview (0: it stands still)

# %%
results = scenarios.run(
    get_profile(profile, seed),
    Layout(Path(out_dir)),
    seed,
    force_once(force, force_since),
    n_peds=n_peds,
    duration=duration,
    robot_speed=robot_speed,
)

# %%
display(Image(filename=str(results.figure)))
