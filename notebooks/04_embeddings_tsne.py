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
# # Crowd embeddings z_t and their t-SNE (paper Fig. 5)
#
# Every control step of every demonstration is embedded with each run's GFAE (the
# TransformerConv / max model of the ablation, `data/models/gfae_run{r}.safetensors`): the state
# representation z_t of GE+BC and GE+CNMP. They are saved, with a manifest naming the GFAE and
# the dataset, to `data/embeddings/run{r}.npz` (`socialnav_lib.demos.embedding_store.load_embeddings`).
#
# The paper shows t-SNE maps of the raw state space and of the graph-embedding space, coloured
# by scenario, and says the states cluster by scenario only in the latter. Here: the same states
# (the profile's `tsne_points`, evenly spaced over all steps of all demonstrations) in both
# spaces, z from run 0's GFAE, and the claim made numbers: silhouette score and 5-NN scenario
# accuracy, on the full-dimensional spaces (`raw`, `gfae`: what the report prints) and on the
# 2-D t-SNE coordinates (`raw_tsne2d`, `gfae_tsne2d`). States 0.1 s apart are near-duplicates,
# so the 5-NN accuracy with folds over states is close to 1 in any space;
# `knn_accuracy_by_demo` keeps a state's own demonstration out of its neighbours. Writes
# `data/results/tsne.json` and `figures/tsne_raw_vs_gfae.png`;
# `socialnav_lib/stages/embeddings_tsne.py` runs the stage.

# %%
from IPython.display import Image, display

from socialnav_lib.notebook import stage_args
from socialnav_lib.report.tsne import tsne_table, tsne_tests_table
from socialnav_lib.stages import embeddings_tsne

# %% tags=["parameters"]
profile = "default"  # a name of experiments.profiles.PROFILE_NAMES; it sets the number of runs
seed = 0  # root seed (an int, 0 or more): of the t-SNE and of the k-NN cross-validation folds
out_dir = "."  # folder of data/ and figures/: relative to the repository root, or absolute
force = False  # True: recompute the embeddings even if stored ones match GFAE and dataset
force_since = 0.0  # a Unix time (0: none): with force, keep the artefacts made after it

# %%
args = stage_args(profile, seed, out_dir, force, force_since)
results = embeddings_tsne.run(*args)

# %%
print(tsne_table(results.to_json()))

# %% [markdown]
# The clustering tests that can fail (claim 4): cross-N k-NN accuracy and silhouette, with the
# slots as recorded and shuffled per demonstration, each with its bootstrap interval over
# demonstrations (docs/protocol.md, Statistics).

# %%
print(tsne_tests_table(results.tests))

# %%
display(Image(filename=str(args.layout.figure(embeddings_tsne.FIGURE))))
