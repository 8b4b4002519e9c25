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
# # GFAE ablation: graph layer x global pooling (paper Table II)
#
# The Graph Feature Autoencoder (GFAE) encodes the crowd graph at one instant into a crowd
# embedding z and reconstructs every node's position from [z, one-hot node index]. The paper
# compares three graph layers (GCNConv, GATv2Conv, TransformerConv) and three global poolings
# (mean, max, attention) by the test reconstruction loss over 5 runs; TransformerConv with max
# pooling is lowest and is the GFAE of every later stage.
#
# Here: the crowd graphs of every `gfae_stride`-th control step of the train / val / test
# demonstrations (the profile's stride; 0.1 s apart the crowd barely moves), 9 configurations x
# `n_runs` trainings through the profile's worker processes, each an artefact under
# `data/cache/gfae_ablation/` keyed by its config, seed and the graphs' digest (an interrupted
# stage resumes). The metric is the MSE of the reconstructed normalised positions on the test
# graphs (`socialnav_lib/methods/gfae/model.py`); `socialnav_lib/stages/gfae_ablation.py` runs the stage.
# Writes `data/results/gfae_ablation.json` and the (TransformerConv, max) model of run r to
# `data/models/gfae_run{r}.safetensors`.

# %%
from socialnav_lib.notebook import stage_args
from socialnav_lib.report.format import load_paper_reference
from socialnav_lib.report.table2 import table_ii, table_ii_section
from socialnav_lib.stages import gfae_ablation

# %% tags=["parameters"]
profile = "default"  # a name of experiments.profiles.PROFILE_NAMES; it sets GFAE size, runs
seed = 0  # root seed (an int, 0 or more): run r trains with seed 1000 seed + r (docs/protocol.md)
out_dir = "."  # folder of data/ and figures/: relative to the repository root, or absolute
force = False  # True: retrain every ablation job even if its artefact is cached
force_since = 0.0  # a Unix time (0: none): with force, keep the artefacts made after it

# %%
args = stage_args(profile, seed, out_dir, force, force_since)
results = gfae_ablation.run(*args)

# %% [markdown]
# ## Table II: ours with 5 decimals (the MSEs are about 1e-3), then beside the paper's

# %%
print(table_ii(results.to_json()))
print(table_ii_section({results.FILE: results.to_json()}, load_paper_reference()))
