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
# the dataset, to `data/embeddings/run{r}.npz` (`socialnav_lib.embedding_store.load_embeddings`).
#
# The paper shows t-SNE maps of the raw state space and of the graph-embedding space, coloured
# by scenario, and says the states cluster by scenario only in the latter. Here: the same states
# (the profile's `tsne_points`, evenly spaced over all steps of all demonstrations) in both
# spaces, z from run 0's GFAE, and the claim made numbers: silhouette score and 5-NN scenario
# accuracy, on the full-dimensional spaces (`raw`, `gfae`: what the report prints) and on the
# 2-D t-SNE coordinates (`raw_tsne2d`, `gfae_tsne2d`). States 0.1 s apart are near-duplicates,
# so the 5-NN accuracy with folds over states is close to 1 in any space;
# `knn_accuracy_by_demo` keeps a state's own demonstration out of its neighbours. Writes
# `data/results/tsne.json` and `figures/tsne_raw_vs_gfae.png`.

# %%
import time
from pathlib import Path

from IPython.display import Image, display

from socialnav_lib import dataset as demo_data
from socialnav_lib import embeddings, plots
from socialnav_lib.artefacts import digest, force_once, write_json
from socialnav_lib.embedding_store import dataset_n_max, load_embeddings
from socialnav_lib.profiles import get_profile

# %% tags=["parameters"]
profile = "default"  # profile name, see socialnav_lib.profiles (sets the number of runs)
seed = 0  # root seed of the t-SNE and of the k-NN cross-validation folds
out_dir = "."  # project root where data/ and figures/ are written
force = False  # recompute the embeddings even if stored ones match their GFAE and dataset
force_since = 0.0  # with force: keep the artefacts made after this Unix time (0: none)

# %%
force = force_once(force, force_since)  # pipeline --force: each artefact once per call
cfg = get_profile(profile, seed)
tsne_cfg = embeddings.TSNEConfig(n_points=cfg.tsne_points)
out = Path(out_dir)
data_dir = out / "data" / "demonstrations"
tsne_path = out / "data" / "results" / "tsne.json"
figure_path = out / "figures" / "tsne_raw_vs_gfae.png"
print(f"profile {profile}: {cfg.n_runs} runs; {tsne_cfg}")

# %%
dataset_digest = digest(data_dir)
dataset = demo_data.load_dataset(data_dir)
for run in range(cfg.n_runs):
    path, reused = embeddings.embed_dataset(out, dataset, dataset_digest, run, force)
    print(f"{'reused' if reused else 'wrote'} {path.resolve()}")

# %%
start = time.perf_counter()
zs = load_embeddings(out, tsne_cfg.run, dataset.records)
states = embeddings.tsne_states(dataset.records, zs, tsne_cfg.n_points, dataset_n_max(dataset))
tsne = embeddings.tsne_analysis(states, seed, tsne_cfg)
tsne["scores"]["seconds"] = round(time.perf_counter() - start, 1)
print(f"{len(states.scenario)} of {sum(len(z) for z in zs)} states, {tsne['scores']['seconds']} s")

# %%
write_json(tsne_path, tsne["scores"])
print(embeddings.tsne_table(tsne["scores"]))
print(f"wrote {tsne_path.resolve()}")

# %%
notes = [
    f"full-dim: silhouette {tsne['scores'][k]['silhouette']:.2f}, {tsne_cfg.k}-NN accuracy "
    f"{tsne['scores'][k]['knn_accuracy']:.2f} (other demos only: "
    f"{tsne['scores'][k]['knn_accuracy_by_demo']:.2f})"
    for k in ("raw", "gfae")
]
written = plots.plot_tsne(
    tsne["raw_2d"], tsne["gfae_2d"], states.scenario, figure_path, notes=notes
)
print(f"wrote {written.resolve()}")
display(Image(filename=str(written)))
