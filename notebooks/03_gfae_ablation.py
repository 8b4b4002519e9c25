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
# graphs (`socialnav_lib/gfae.py`). Writes `data/results/gfae_ablation.json` and the
# (TransformerConv, max) model of run r to `data/models/gfae_run{r}.safetensors`.

# %%
import time
from pathlib import Path

from socialnav_lib import dataset as demo_data
from socialnav_lib import embeddings
from socialnav_lib.artefacts import ArtefactStore, digest, force_once
from socialnav_lib.graphs import load_graph_splits
from socialnav_lib.profiles import get_profile
from socialnav_lib.report_tables import table_ii_section
from socialnav_lib.stats import load_paper_reference

# %% tags=["parameters"]
profile = "default"  # profile name, see socialnav_lib.profiles (GFAE size, stride, runs, workers)
seed = 0  # root seed: run r trains with seed 1000 seed + r (docs/protocol.md, Evaluation protocol)
out_dir = "."  # project root where data/ and figures/ are written
force = False  # retrain every ablation job even if its artefact is cached
force_since = 0.0  # with force: keep the artefacts made after this Unix time (0: none)

# %%
force = force_once(force, force_since)  # pipeline --force: each artefact once per call
cfg = get_profile(profile, seed)
out = Path(out_dir)
data_dir = out / "data" / "demonstrations"
store = ArtefactStore(out / "data" / "cache")
results_path = out / "data" / "results" / "gfae_ablation.json"
print(f"profile {profile}: {cfg.n_runs} runs, {cfg.workers} workers, stride {cfg.gfae_stride}")
print(cfg.gfae)

# %%
start = time.perf_counter()
dataset_digest = digest(data_dir)
dataset = demo_data.load_dataset(data_dir)
graphs_path = embeddings.cached_graph_splits(
    store, dataset, dataset_digest, cfg.gfae_stride, force=force
)
splits = load_graph_splits(graphs_path)
print({name: len(g) for name, g in splits.items()}, "graphs in", graphs_path)

# %%
jobs = embeddings.ablation_cached_jobs(store, graphs_path, cfg.gfae, cfg.n_runs, seed, force)
print(f"{len(jobs)} jobs, {sum(j.cached() for j in jobs)} cached")
results = embeddings.run_ablation(jobs, workers=cfg.workers)
seconds = time.perf_counter() - start

# %%
provenance = {
    "profile": profile,
    "gfae": cfg.gfae,
    "gfae_stride": cfg.gfae_stride,
    "dataset_digest": dataset_digest,
    "graphs": {name: len(g) for name, g in splits.items()},
}
summary = embeddings.write_ablation_results(results_path, results, seconds, provenance)
models = embeddings.export_main_gfae(out, results)
print(f"{summary['jobs_trained']} jobs trained, this call took {seconds:.0f} s")
print(f"wrote {results_path.resolve()}")
for path in models:
    print(f"wrote {path.resolve()}")

# %% [markdown]
# ## Table II: ours with 5 decimals (the MSEs are about 1e-3), then beside the paper's

# %%
print(embeddings.table_ii(summary))
print(table_ii_section({"gfae_ablation.json": summary}, load_paper_reference()))
