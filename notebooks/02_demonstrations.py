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
from pathlib import Path

from IPython.display import Image, display

from socialnav_lib.core.artefacts import force_once
from socialnav_lib.core.layout import Layout
from socialnav_lib.experiments.profiles import get_profile
from socialnav_lib.report.table1 import quality_table
from socialnav_lib.stages import demonstrations

# %% tags=["parameters"]
profile = (
    "default"  # profile name, see socialnav_lib.experiments.profiles (sets the number of demos)
)
seed = 0  # root seed: the demonstrations' configurations come from its seed range
out_dir = "."  # project root where data/ and figures/ are written
force = False  # recollect the demonstrations even if a matching dataset is stored
force_since = 0.0  # with force: keep the artefacts made after this Unix time (0: none)

# %%
results = demonstrations.run(
    get_profile(profile, seed), Layout(Path(out_dir)), seed, force_once(force, force_since)
)

# %% [markdown]
# ## Quality of the demonstrations (Table I's metrics)

# %%
print(quality_table(results.to_json()))

# %% [markdown]
# ## Robot paths over the pedestrians' paths
#
# One demonstration per scenario is animated in `figures/demonstrations_scenario{1..4}.gif`.

# %%
display(Image(filename=str(Layout(Path(out_dir)).figure(demonstrations.FIGURE))))
