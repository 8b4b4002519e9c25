"""Stage embeddings_tsne (notebook 04): the crowd embeddings z_t and their t-SNE (paper Fig. 5).

Every control step of every demonstration (stage demonstrations) is embedded with each run's
GFAE (``layout.gfae(r)``, stage gfae_ablation) into ``layout.embeddings(r)``: the state
representation z_t of GE+BC and GE+CNMP, reused when its manifest names the same GFAE and
dataset. Then the t-SNE of the raw padded states and of z (run ``TSNEConfig.run``) for the
profile's ``tsne_points`` states, and how well the scenario labels cluster in each space
(``embeddings.tsne_analysis``), then the clustering tests that can fail (cross-N k-NN and
silhouette, slots as recorded and shuffled, every run's GFAE; ``clustering``). Writes
``tsne.json`` and the figure ``tsne_raw_vs_gfae.png``.
"""

from __future__ import annotations

import time

from socialnav_lib.core.artefacts import Force
from socialnav_lib.core.layout import Layout
from socialnav_lib.core.results import TSNE
from socialnav_lib.demos import dataset as demo_data
from socialnav_lib.demos.embedding_store import dataset_n_max, load_embeddings
from socialnav_lib.experiments import clustering
from socialnav_lib.experiments import gfae_study as embeddings
from socialnav_lib.experiments.profiles import Profile
from socialnav_lib.figures.embeddings import plot_tsne

FIGURE = "tsne_raw_vs_gfae.png"
"""File name of Fig. 5 under ``layout.figures``."""


def run(profile: Profile, layout: Layout, seed: int = 0, force: Force = False) -> TSNE:
    """Embed the demonstrations with every run's GFAE, then the t-SNE and clustering scores
    under root ``seed`` (the t-SNE's and the k-NN folds'); writes and returns ``tsne.json``."""
    tsne_cfg = embeddings.TSNEConfig(n_points=profile.tsne_points)
    print(f"profile {profile.name}: {profile.n_runs} runs; {tsne_cfg}")
    dataset_digest = demo_data.content_digest(layout.demonstrations)
    dataset = demo_data.load_dataset(layout.demonstrations)
    for r in range(profile.n_runs):
        path, reused = embeddings.embed_dataset(layout, dataset, dataset_digest, r, force)
        print(f"{'reused' if reused else 'wrote'} {path.resolve()}")

    start = time.perf_counter()
    zs = load_embeddings(layout, tsne_cfg.run, dataset.records)
    n_max = dataset_n_max(dataset)
    states = embeddings.tsne_states(dataset.records, zs, tsne_cfg.n_points, n_max)
    tsne = embeddings.tsne_analysis(states, seed, tsne_cfg)
    models = [embeddings.load_main_gfae(layout, r) for r in range(profile.n_runs)]
    maps = {"raw": tsne["raw_2d"], "gfae": tsne["gfae_2d"]}
    spaces = clustering.clustering_spaces(
        dataset.records, states, models, maps, n_max, seed, tsne_cfg.run, tsne_cfg.perplexity
    )
    tests = clustering.clustering_tests(
        spaces, states.scenario, states.n_peds, states.demo, tsne_cfg.k, seed=seed
    )
    results = TSNE(
        **tsne["scores"],
        seconds=round(time.perf_counter() - start, 1),
        format=embeddings.TSNE_FORMAT,
        tests=tests,
    )
    print(f"{len(states.scenario)} of {sum(len(z) for z in zs)} states, {results.seconds} s")
    path = results.write(layout)
    print(f"wrote {path.resolve()}")

    notes = [
        f"full-dim: silhouette {s['silhouette']:.2f}, {tsne_cfg.k}-NN accuracy "
        f"{s['knn_accuracy']:.2f} (other demos only: {s['knn_accuracy_by_demo']:.2f})"
        for s in (results.raw, results.gfae)
    ]
    written = plot_tsne(
        tsne["raw_2d"], tsne["gfae_2d"], states.scenario, layout.figure(FIGURE), notes=notes
    )
    print(f"wrote {written.resolve()}")
    return results
