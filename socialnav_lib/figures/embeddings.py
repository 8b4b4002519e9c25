"""The embeddings drawn: t-SNE maps of the raw states and of the GFAE embeddings (paper Fig. 5)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from socialnav_lib.figures import common

SCENARIO_COLOURS = {1: "tab:blue", 2: "tab:orange", 3: "tab:green", 4: "tab:red"}
"""Colour of each scenario's states in the t-SNE figure."""


def plot_tsne(
    raw_2d: np.ndarray,
    gfae_2d: np.ndarray,
    scenario: np.ndarray,
    path: str | Path,
    titles: Sequence[str] = ("Raw state space", "Graph embedding space (GFAE)"),
    notes: Sequence[str] | None = None,
) -> Path:
    """Paper Fig. 5: two t-SNE maps side by side, ``raw_2d`` (P, 2) of the raw padded states
    (left) and ``gfae_2d`` (P, 2) of the GFAE embeddings of the same states (right), each point
    coloured by its ``scenario`` (P,). ``notes`` (one line per panel, e.g. clustering scores)
    go under the titles. Saved atomically; returns ``path``."""
    raw_2d, gfae_2d, scenario = np.asarray(raw_2d), np.asarray(gfae_2d), np.asarray(scenario)
    P = len(scenario)
    if raw_2d.shape != (P, 2) or gfae_2d.shape != (P, 2):
        raise ValueError(
            f"raw_2d / gfae_2d: expected shape ({P}, 2), got {raw_2d.shape} / {gfae_2d.shape}"
        )
    fig = Figure(figsize=(11, 5.2), layout="constrained")
    axes = fig.subplots(1, 2)
    order = np.random.default_rng(0).permutation(P)  # fixed draw order: no colour on top
    colours = np.array([SCENARIO_COLOURS.get(int(s), "tab:gray") for s in scenario])
    for i, (ax, xy) in enumerate(zip(axes, (raw_2d, gfae_2d), strict=True)):
        ax.scatter(xy[order, 0], xy[order, 1], c=colours[order], s=4, alpha=0.7, linewidths=0)
        title = titles[i] + (f"\n{notes[i]}" if notes is not None else "")
        ax.set_title(title, fontsize=10)
        ax.set_xticks([])
        ax.set_yticks([])
    handles = [
        Line2D([], [], marker="o", ls="", c=c, label=f"scenario {s}")
        for s, c in SCENARIO_COLOURS.items()
        if (scenario == s).any()
    ]
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), frameon=False)
    return common.save_figure(fig, path)
