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
# obtainable here: NavWareSet scene 13 (a real robot among 5 people) and ETH/UCY `students003`
# (one pedestrian taken as the ego) stand in (docs/protocol.md, Real-world protocol;
# `socialnav_lib/real_world.py`).
#
# For each dataset and run r (seed `seed + r`): a GFAE on the train windows' crowd graphs,
# GE+CNMP and BC trained on the train windows (validation windows for model selection), and a
# replay episode per test window: the robot starts at the ego's start with its initial heading,
# the policy drives it through the shared carrot controller, the recorded people are replayed,
# time limit 5 s + 5 s, success within 0.75 m of g. The Ground Truth row scores the recorded ego.
# Choices (window frame, scale 10 m, 10 Hz model step, time limit) are documented in
# `socialnav_lib/real_world_experiment.py`.
#
# Needs `data/real_world/` (relative to the working directory, the project root under the
# pipeline), filled by `python -m socialnav_lib.real_world fetch --from ../shared/data`; without
# it the stage stops before writing anything. Every job is cached under `out_dir/data/cache/`.
# Writes `data/results/real_world_{navwareset,eth_ucy}.json` and
# `figures/real_world_samples_{navwareset,eth_ucy}.png`.

# %%
import time
from pathlib import Path

from IPython.display import Image, display

from socialnav_lib import plots
from socialnav_lib import real_world_experiment as rwe
from socialnav_lib.profiles import get_profile
from socialnav_lib.report_tables import DATASETS as DATASET_NAMES

# %% tags=["parameters"]
profile = "default"  # profile name, see socialnav_lib.profiles (sets every size)
seed = 0  # root seed: run r trains with seed + r
out_dir = "."  # project root where data/ and figures/ are written
force = False  # retrain and re-evaluate even when cached
data_dir = "data/real_world"  # fetched real-world data (relative to the working directory)

# %%
prof = get_profile(profile)
cfg = prof.real_world
out = Path(out_dir)
rwe.require_data(data_dir, cfg.datasets)  # stops here, naming the fetch command, without data
figure_paths = {d: out / "figures" / f"real_world_samples_{d}.png" for d in cfg.datasets}
print(
    f"profile {profile}: {prof.n_runs} runs x {len(rwe.METHODS)} methods x "
    f"{len(cfg.datasets)} datasets, {cfg.windows.n_test} test windows each, "
    f"time limit {cfg.time_limit:g} s, {prof.workers} workers"
)

# %%
start = time.perf_counter()
outcomes = rwe.run_experiment(
    cfg, out, data_dir, n_runs=prof.n_runs, seed=seed, workers=prof.workers, force=force
)
seconds = time.perf_counter() - start
results = {d: rwe.results_json(o, cfg, seconds) for d, o in outcomes.items()}
n_computed = sum(bool(j["computed"]) for o in outcomes.values() for j in o.jobs)
print(f"real-world stage in {seconds / 60:.1f} min ({n_computed} jobs computed, others cached)")

# %% [markdown]
# ## Table III per dataset (bold: significantly better, paired t-test over runs, p < 0.05)

# %%
for path in rwe.write_results(out, results):
    print(f"wrote {path.resolve()}")
for d, r in results.items():
    print(f"\n{DATASET_NAMES[d]}: {r['n_test_windows']} test windows, {r['n_runs']} runs")
    print(rwe.table_iii(r))

# %% [markdown]
# ## Fig. 6: sample test windows (run 0), BC and GE+CNMP against the demonstration

# %%
for d, o in outcomes.items():
    windows, records = rwe.samples(o, cfg.n_samples)
    written = plots.plot_real_world_samples(
        windows, records, figure_paths[d], title=f"{DATASET_NAMES[d]}: sample test windows"
    )
    print(f"wrote {written.resolve()}")
    display(Image(filename=str(written)))
