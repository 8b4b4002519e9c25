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
# # Navigation in simulation (paper Table I, Fig. 3)
#
# Every trained method (notebook 06) drives the robot in closed loop among reactive Social Force
# pedestrians, on the same fresh configurations for every method and run: `per_sub_scenario`
# per sub-scenario (10 x 16 = 160 episodes per run at the default profile), drawn from the
# evaluation seed range (disjoint from the demonstrations'), 60 s time limit. The policies plan
# through one interface (`socialnav_lib/methods/`: the CNMP, BC and Diffusion Policy wrappers)
# and the shared carrot controller; the evaluation never looks at a method's name.
# Each method plans with the settings picked for it on validation episodes (notebook 05,
# `data/results/choices.json`); GE+CNMP is evaluated once more with the other anchoring of its
# mean path, as an ablation row.
# Each (method, run) rollout is an artefact under `data/cache/sim_eval/` keyed by the
# checkpoint's digest and the protocol (an interrupted stage resumes);
# `socialnav_lib/stages/simulation_eval.py` runs the stage.
#
# Table I: mean +- sample std over runs; bold per column the best and every method whose paired
# t-test against it has p > 0.05, as in the paper; the Demonstrations row is our demonstrator.
# Writes every episode to `data/episodes/simulation/<method>_run<r>.npz`,
# `data/results/sim_eval.json`, `data/results/open_loop.json` (the open-loop check of GE+CNMP's
# mean path on the held-out demonstrations), `data/results/fit.json` (how well each method fits
# the held-out demonstrations, open loop), `figures/snapshots_ge_cnmp.png` and
# `figures/ge_cnmp_scenario{1..4}.gif`.

# %%
import json

from IPython.display import Image, display

from socialnav_lib.core.results import DemonstrationsQuality, Fit, SimEval
from socialnav_lib.notebook import stage_args
from socialnav_lib.report.format import PAPER_REFERENCE, load_paper_reference
from socialnav_lib.report.studies import fit_section, open_loop_table
from socialnav_lib.report.table1 import table_i_section
from socialnav_lib.stages import simulation_eval

# %% tags=["parameters"]
profile = "default"  # a name of experiments.profiles.PROFILE_NAMES; it sets protocol, runs
seed = 0  # root seed (an int, 0 or more): of the trained runs (as in notebook 06) and the episodes
out_dir = "."  # folder of data/ and figures/: relative to the repository root, or absolute
force = False  # True: re-run every evaluation rollout even if its artefact is cached
force_since = 0.0  # a Unix time (0: none): with force, keep the artefacts made after it
shown_method = "GE+CNMP"  # a method of methods.table.METHODS, shown in snapshots and GIFs
shown_run = 0  # run of the shown episodes: 0 or more
shown_n_peds = 7  # pedestrians in the shown episodes, 1 or more (the largest N if none has it)

# %%
args = stage_args(profile, seed, out_dir, force, force_since)
results = simulation_eval.run(
    *args,
    shown_method,
    shown_run,
    shown_n_peds,
)
print(f"stage: {results.sim_eval.seconds / 60:.1f} min")

# %% [markdown]
# ## Table I, our extra rows and metrics, and the per-scenario breakdown
#
# With the parameter counts and the planning latency (median ms of one planning call for one
# robot, run 0) beside the paper's; the Demonstrations row from
# `data/results/demonstrations_quality.json` (notebook 02).

# %%
paper_params = json.loads(PAPER_REFERENCE.read_text())["param_counts"]["approximate"]
table_i_files = {
    SimEval.FILE: results.sim_eval.to_json(),
    DemonstrationsQuality.FILE: DemonstrationsQuality.read(args.layout).to_json(),
}
print(table_i_section(table_i_files, load_paper_reference(), paper_params))

# %% [markdown]
# ## Open-loop check: where does GE+CNMP's mean path end?
#
# Conditioned on one observation of each held-out (test split) demonstration at 20 %, 50 % and
# 80 % of its way to the goal, the distance of the predicted mean path to the goal at the
# demonstration's end and 10 s later, and its closest approach (every run's GE+CNMP).

# %%
print(open_loop_table(results.open_loop.to_json()))

# %% [markdown]
# ## How well each method fits its demonstrations (open loop)
#
# Conditioned every 1 s of each held-out demonstration (while 3 s remain before it arrives on
# its goal) on what it would see there, the error (m) of the robot position each method
# predicts against the recorded one at that moment, 1 s and 3 s ahead (mean +- std over runs;
# docs/protocol.md, Fit to the demonstrations). The references need no model: the blind mean
# path (the sub-scenario's mean training path by time: it ignores the crowd but uses the
# scenario label, which no method gets), constant velocity and standing still. A learned model
# that fits worse than the blind mean path has not learnt what its data can teach. The section
# as the report shows it:

# %%
print(fit_section({Fit.FILE: results.fit.to_json()}))

# %% [markdown]
# ## Qualitative episodes (paper Fig. 3): one per scenario, time from left to right
#
# Also written as one GIF per scenario, `figures/ge_cnmp_scenario{1..4}.gif`.

# %%
display(Image(filename=str(args.layout.figure(simulation_eval.SNAPSHOTS_FIGURE))))
