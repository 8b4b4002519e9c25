"""Clustering tests that can fail: do crowd states cluster by scenario in the GFAE space more
than in the raw state space (claim 4, paper Fig. 5; docs/protocol.md, Statistics)?

The plain scores of ``stats.clustering_scores`` saturate on our data: the sub-scenario layouts
are nearly fixed and the pedestrian slots keep their roles across crowd sizes N, so both spaces
separate the scenarios perfectly. These tests ask more, on the t-SNE stage's states:

- **cross-N k-NN accuracy** (:func:`cross_n_correct`): a state's k nearest neighbours come only
  from demonstrations of another crowd size, so a space must carry the scenario across N;
- **silhouette** (:func:`silhouette_per_state`) of the scenario labels;
- each in the full space and on the 2-D t-SNE map, and for two slot orders: as recorded, and
  with the pedestrian slots shuffled once per demonstration (:func:`shuffled_slots`, what a
  tracker's ids would give), the GFAE fed that order too;
- with bootstrap intervals over demonstrations and, for the GFAE, over its runs
  (``stats.group_bootstrap``), and the GFAE − raw difference with its interval
  (:func:`clustering_tests`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace

import numpy as np

from socialnav_lib.core.seeding import rng
from socialnav_lib.core.stats import BOOTSTRAP_RESAMPLES, group_bootstrap, percentile_interval
from socialnav_lib.demos.graphs import CrowdGraphs, graphs_from_records, raw_states
from socialnav_lib.experiments.gfae_study import TSNEStates, tsne_2d
from socialnav_lib.methods.gfae.model import GFAE, embed
from socialnav_lib.world.records import EpisodeRecord

TESTS = ("cross_n_knn", "silhouette")
"""The per-state scores: cross-N k-NN correctness (0 / 1) and the silhouette value."""
VIEWS = ("full", "tsne2d")
"""The full-dimensional space and its 2-D t-SNE map."""
ORDERS = ("recorded", "shuffled")
"""The pedestrian slots as recorded, and shuffled once per demonstration."""
SPACES = ("raw", "gfae")
"""Raw padded states and the GFAE embedding z."""
LEVEL = 0.95
"""Level of every interval."""


def shuffled_slots(records: Sequence[EpisodeRecord], seed: int) -> list[EpisodeRecord]:
    """Each record with its N pedestrians in a random order, one permutation per record (stream
    ``(seed, "slot order", i)`` for record i) applied to all its steps: slot k no longer keeps
    its role from one demonstration to the next, as with a tracker's ids. Padding stays last."""
    out = []
    for i, rec in enumerate(records):
        perm = rng(seed, "slot order", i).permutation(int(rec.n_peds))
        out.append(
            replace(
                rec,
                ped_pos=rec.ped_pos[:, perm],
                ped_vel=rec.ped_vel[:, perm],
                ped_present=rec.ped_present[:, perm],
                ped_kind=rec.ped_kind[perm],
            )
        )
    return out


def graphs_at(records: Sequence[EpisodeRecord], index: np.ndarray, n_max: int) -> CrowdGraphs:
    """The crowd graphs of the states ``index`` (P, 2) = (record i, step j), in that order."""
    graphs, _ = graphs_from_records(records, n_max)
    offsets = np.concatenate([[0], np.cumsum([len(r.t) for r in records])[:-1]]).astype(int)
    index = np.asarray(index, dtype=np.int64)
    return graphs.subset(offsets[index[:, 0]] + index[:, 1])


def cross_n_correct(X: np.ndarray, labels: np.ndarray, n_peds: np.ndarray, k: int) -> np.ndarray:
    """(P,) 1.0 where the k-NN vote (sklearn, Euclidean) of a state's ``k`` nearest states of
    *another* crowd size N (so of other demonstrations) gives its label, else 0.0. ValueError
    with fewer than two crowd sizes."""
    from sklearn.neighbors import KNeighborsClassifier

    X, labels, n_peds = np.asarray(X, dtype=float), np.asarray(labels), np.asarray(n_peds)
    if labels.shape != (len(X),) or n_peds.shape != (len(X),):
        raise ValueError(f"labels / n_peds: expected shape ({len(X)},)")
    sizes = np.unique(n_peds)
    if sizes.size < 2:
        raise ValueError(f"n_peds: cross-N k-NN needs two crowd sizes or more, got {sizes}")
    correct = np.zeros(len(X))
    for n in sizes:
        own = n_peds == n
        knn = KNeighborsClassifier(n_neighbors=min(k, int((~own).sum())))
        knn.fit(X[~own], labels[~own])
        correct[own] = knn.predict(X[own]) == labels[own]
    return correct


def silhouette_per_state(X: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """(P,) silhouette value of each state for the ``labels`` (sklearn, Euclidean, against all
    states); their mean is the silhouette score."""
    from sklearn.metrics import silhouette_samples

    return silhouette_samples(np.asarray(X, dtype=float), np.asarray(labels))


def state_scores(X: np.ndarray, labels: np.ndarray, n_peds: np.ndarray, k: int) -> dict:
    """{test: (P,) per-state scores} of :data:`TESTS` in the space ``X``."""
    return {
        "cross_n_knn": cross_n_correct(X, labels, n_peds, k),
        "silhouette": silhouette_per_state(X, labels),
    }


def _summary(values: np.ndarray, draws: np.ndarray) -> dict:
    """{value: mean over runs and states, interval: bootstrap 95 %} of (R, P) ``values``."""
    return {"value": float(values.mean()), "interval": list(percentile_interval(draws, LEVEL))}


def clustering_tests(
    spaces: Mapping[tuple[str, str], Mapping[str, Sequence[np.ndarray]]],
    labels: np.ndarray,
    n_peds: np.ndarray,
    demos: np.ndarray,
    k: int = 5,
    n_resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = 0,
) -> dict:
    """Every test of :data:`TESTS` in every (view, order) of ``spaces`` -> the JSON of
    ``tsne.json``'s ``tests``.

    ``spaces[(view, order)]`` = {"raw": [X], "gfae": [X of run 0, run 1, ...]}, the same P
    states (row p the same state) in every array; ``labels`` (P,) scenario, ``n_peds`` (P,)
    crowd size and ``demos`` (P,) demonstration of each state. Per (test, view, order): the raw
    and the GFAE score (mean over states, the GFAE's also over its runs, with ``runs``: one
    score per run), each with its bootstrap 95 % interval over demonstrations (and the GFAE's
    runs; ``stats.group_bootstrap``, the same demonstrations drawn for both), and the
    difference GFAE − raw with its interval. Layout: ``scores[test][view][order]``; also
    ``chance`` (majority-class share of the states), ``n_states``, ``n_demos``, ``level``,
    ``resamples`` and ``runs`` ({view: GFAE runs used}).
    """
    out: dict = {t: {v: {} for v in VIEWS} for t in TESTS}
    runs = {}
    for (view, order), space in spaces.items():
        if view not in VIEWS or order not in ORDERS or set(space) != set(SPACES):
            raise ValueError(
                f"spaces[{(view, order)!r}]: expected a view of {VIEWS}, an order of {ORDERS} "
                f"and the spaces {SPACES}, got {sorted(space)}"
            )
        runs[view] = len(space["gfae"])
        raw = state_scores(space["raw"][0], labels, n_peds, k)
        gfae = [state_scores(X, labels, n_peds, k) for X in space["gfae"]]
        for test in TESTS:
            r = raw[test][None]  # (1, P)
            g = np.stack([s[test] for s in gfae])  # (R, P)
            draw_r, draw_g = group_bootstrap([r, g], demos, n_resamples, seed)
            out[test][view][order] = {
                "raw": _summary(r, draw_r),
                "gfae": _summary(g, draw_g) | {"runs": [float(x) for x in g.mean(axis=1)]},
                "difference": {
                    "value": float(g.mean() - r.mean()),
                    "interval": list(percentile_interval(draw_g - draw_r, LEVEL)),
                },
            }
    _, counts = np.unique(labels, return_counts=True)
    return {
        "scores": out,
        "chance": float(counts.max() / counts.sum()),
        "n_states": int(len(labels)),
        "n_demos": int(len(np.unique(demos))),
        "level": LEVEL,
        "resamples": int(n_resamples),
        "runs": runs,
        "k": int(k),
    }


def clustering_spaces(
    records: Sequence[EpisodeRecord],
    states: TSNEStates,
    models: Sequence[GFAE],
    maps: Mapping[str, np.ndarray],
    n_max: int,
    seed: int,
    map_run: int = 0,
    perplexity: float = 30.0,
) -> dict:
    """The ``spaces`` of :func:`clustering_tests` for the t-SNE stage's ``states``: raw padded
    states and z of every run's GFAE (``models``), with the slots as recorded and shuffled
    (:func:`shuffled_slots` with ``seed``), in the full space; on the 2-D t-SNE map (seed
    ``seed``) the raw states and z of run ``map_run`` only (a t-SNE of 3000 states takes tens
    of seconds; ``maps`` = {"raw", "gfae"}: the recorded order's maps, already made)."""
    out = {}
    for order, recs in (("recorded", records), ("shuffled", shuffled_slots(records, seed))):
        graphs = graphs_at(recs, states.index, n_max)
        raw, zs = raw_states(graphs), [embed(m, graphs) for m in models]
        out[("full", order)] = {"raw": [raw], "gfae": zs}
        if order == "recorded":
            out[("tsne2d", order)] = {"raw": [maps["raw"]], "gfae": [maps["gfae"]]}
        else:
            out[("tsne2d", order)] = {
                "raw": [tsne_2d(raw, seed, perplexity)],
                "gfae": [tsne_2d(zs[map_run], seed, perplexity)],
            }
    return out
