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
# demonstration (`socialnav_lib/demonstrator.py`; docs/protocol.md, Demonstrations). Its quality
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
# `figures/demonstrations_scenario{1..4}.gif`.

# %%
from pathlib import Path

from IPython.display import Image, display

from socialnav_lib import dataset as demo_data
from socialnav_lib import plots
from socialnav_lib.artefacts import force_once, write_json
from socialnav_lib.profiles import get_profile
from socialnav_lib.scenarios import SCENARIOS

# %% tags=["parameters"]
profile = "default"  # profile name, see socialnav_lib.profiles (sets the number of demos)
seed = 0  # root seed: the demonstrations' configurations come from its seed range
out_dir = "."  # project root where data/ and figures/ are written
force = False  # recollect the demonstrations even if a matching dataset is stored
force_since = 0.0  # with force: keep the artefacts made after this Unix time (0: none)

# %%
force = force_once(force, force_since)  # pipeline --force: each artefact once per call
prof = get_profile(profile, seed)
cfg, world = prof.demos, prof.world
out = Path(out_dir)
data_dir = out / "data" / "demonstrations"
quality_path = out / "data" / "results" / "demonstrations_quality.json"
figure_path = out / "figures" / "demonstrations.png"
gif_paths = {s: out / "figures" / f"demonstrations_scenario{s}.gif" for s in SCENARIOS}
generator = demo_data.generator_config(cfg, world)
stored = demo_data.read_manifest(data_dir)
reuse = not force and stored is not None and stored.get("generator") == generator
print(
    f"profile {profile}: {cfg.per_sub_scenario} demonstrations per sub-scenario, split {cfg.split}"
)
print(f"{'reusing' if reuse else 'collecting'} {data_dir}")

# %%
if reuse:
    dataset = demo_data.load_dataset(data_dir)
else:
    dataset = demo_data.collect_demonstrations(cfg, world)
    demo_data.save_dataset(data_dir, dataset)
print(f"{len(dataset.records)} demonstrations, collected in {dataset.collection_seconds} s")
print({name: len(getattr(dataset, name)) for name in demo_data.SPLITS})

# %% [markdown]
# ## Quality of the demonstrations (Table I's metrics)

# %%
quality = demo_data.quality(list(dataset.records), dataset.ending)
quality["collection_seconds"] = dataset.collection_seconds
write_json(quality_path, quality)
print(demo_data.quality_table(quality))
print(f"wrote {quality_path.resolve()}")

# %% [markdown]
# ## Robot paths over the pedestrians' paths, and one demonstration per scenario animated

# %%
written = plots.plot_demonstrations(world, dataset.records, figure_path)
print(f"wrote {written.resolve()}")
display(Image(filename=str(written)))

# %%
for s, gif in gif_paths.items():
    shown = next(r for r in dataset.records if r.scenario == s and r.n_peds == 7)
    plots.save_episode_gif(world, shown, gif)
    print(f"wrote {gif.resolve()} (seed {shown.seed}, {gif.stat().st_size / 1e6:.2f} MB)")
