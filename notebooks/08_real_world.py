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
# # The real-world experiment (paper Sec. IV-B "Real-World Dataset Experiments", Table III, Fig. 6)
#
# The paper learns BC and GE+CNMP from 5 s windows of SCAND (a robot teleoperated among people,
# 20 Hz, the nearest 10 humans within 10 m, goal = the window's last robot position) and tests
# them by replaying the recorded people around a simulated robot. SCAND's tracks are not
# obtainable here; two public datasets stand in (docs/protocol.md, Real-world protocol):
#
# - **NavWareSet**: robot clips of 34 scenes (HSR or Jackal, compliant or not). The models learn
#   from the 15 compliant scenes, 5 folds by scene: run r tests on the scenes of fold r, which it
#   never saw. The recorded non-compliant robots of the same scenarios are a reference row.
# - **ETH/UCY**: five scenes, one pedestrian of each window taken as the ego, leave one scene out.
#
# Windows are kept if the recorded ego travels at least 1.5 m; test windows are *interaction
# windows* (a person would enter the personal zone of a robot driving the straight line at the
# recorded speed). The simulated robot gets the limits of the robot that drove the clip; time
# limit 7.5 s; success within 0.75 m of g. Beside BC and GE+CNMP: the **Straight line** (to the
# goal at the recorded speed, ignoring people), **Stand still** (the collisions the replay alone
# causes) and the recorded robots. Each cell: mean ± std over the 5 folds, and a bootstrap 95 %
# interval over the test windows. Choices are documented in
# `socialnav_lib/experiments/real_world.py` and in `socialnav_lib/real_world/` (windows, replay).
#
# Reads the repository's `data/real_world/` (`socialnav_lib.real_world.fetch.DEFAULT_DEST`,
# whatever the working directory; not `out_dir`, so that a run into another folder reads the same
# data), filled by `python -m socialnav_lib.real_world fetch` (`socialnav_lib/real_world/`);
# without it the stage stops before writing anything, naming the folder and the fetch command.
# Every job is cached under `out_dir/data/cache/`.
# `socialnav_lib/stages/real_world.py` runs the stage. Writes
# `data/results/real_world_{navwareset,eth_ucy}.json` and
# `figures/real_world_samples_{navwareset,eth_ucy}.png`.

# %%
from IPython.display import Image, display

from socialnav_lib.notebook import stage_args
from socialnav_lib.report.format import load_paper_reference
from socialnav_lib.report.table3 import table_iii_dataset
from socialnav_lib.stages import real_world

# %% tags=["parameters"]
profile = "default"  # a name of experiments.profiles.PROFILE_NAMES; it sets every size
seed = 0  # root seed (an int, 0 or more): run r (fold r) trains with seed 1000 seed + r
out_dir = "."  # folder of data/ and figures/: relative to the repository root, or absolute
force = False  # True: retrain and re-evaluate even when cached
force_since = 0.0  # a Unix time (0: none): with force, keep the artefacts made after it

# %%
args = stage_args(profile, seed, out_dir, force, force_since)
results = real_world.run(*args)

# %% [markdown]
# ## Table III per dataset (bold: significantly better, paired t-test over folds, p < 0.05)

# %%
paper = load_paper_reference()
for d, r in results.datasets.items():
    print(f"\n{r.dataset_name}: {r.n_test_windows} test windows over {r.n_runs} folds")
    print(table_iii_dataset(r.to_json(), d, paper))

# %% [markdown]
# ## Fig. 6: sample test windows (run 0), chosen by a rule (printed by the stage)

# %%
for d in results.datasets:
    display(Image(filename=str(real_world.figure_path(args.layout, d))))
