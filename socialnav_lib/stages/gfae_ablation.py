"""Stage gfae_ablation (notebook 03): graph layer x global pooling of the GFAE (paper Table II).

The crowd graphs of every ``profile.gfae_stride``-th control step of the train / val / test
demonstrations (stage demonstrations, ``layout.demonstrations``), 9 configurations x
``profile.n_runs`` trainings through the profile's worker processes, each an artefact under
``layout.cache`` keyed by its config, seed and the graphs' digest, so an interrupted stage
resumes (``socialnav_lib.experiments.gfae_study``). Writes ``gfae_ablation.json`` and the
(TransformerConv, max) model of run r to ``layout.gfae(r)``.
"""

from __future__ import annotations

import time

from socialnav_lib.core.artefacts import ArtefactStore, Force
from socialnav_lib.core.layout import Layout
from socialnav_lib.core.results import GFAEAblation
from socialnav_lib.demos import dataset as demo_data
from socialnav_lib.demos.graphs import load_graph_splits
from socialnav_lib.experiments import gfae_study as embeddings
from socialnav_lib.experiments.profiles import Profile


def run(profile: Profile, layout: Layout, seed: int = 0, force: Force = False) -> GFAEAblation:
    """Train the 9 GFAE configurations for ``profile.n_runs`` runs (run r with seed
    ``seeding.run_seed(seed, r)``), export the main GFAE of each run; writes and returns
    ``gfae_ablation.json``."""
    store = ArtefactStore(layout.cache)
    path = layout.results(GFAEAblation.FILE)
    print(
        f"profile {profile.name}: {profile.n_runs} runs, {profile.workers} workers, "
        f"stride {profile.gfae_stride}"
    )
    print(profile.gfae)
    start = time.perf_counter()
    dataset_digest = demo_data.content_digest(layout.demonstrations)
    dataset = demo_data.load_dataset(layout.demonstrations)
    graphs_path = embeddings.cached_graph_splits(
        store, dataset, dataset_digest, profile.gfae_stride, force=force
    )
    splits = load_graph_splits(graphs_path)
    graphs = {name: len(g) for name, g in splits.items()}
    print(graphs, "graphs in", graphs_path)
    jobs = embeddings.ablation_cached_jobs(
        store, graphs_path, profile.gfae, profile.n_runs, seed, force
    )
    print(f"{len(jobs)} jobs, {sum(j.cached() for j in jobs)} cached")
    trained = embeddings.run_ablation(jobs, workers=profile.workers)
    seconds = time.perf_counter() - start
    provenance = {
        "profile": profile.name,
        "gfae": profile.gfae,
        "gfae_stride": profile.gfae_stride,
        "dataset_digest": dataset_digest,
        "graphs": graphs,
    }
    results = GFAEAblation(**embeddings.ablation_summary(trained, seconds, path, provenance))
    results.write(layout)
    models = embeddings.export_main_gfae(layout, trained)
    print(f"{results.jobs_trained} jobs trained, this call took {seconds:.0f} s")
    print(f"wrote {path.resolve()}")
    for model in models:
        print(f"wrote {model.resolve()}")
    return results
