"""Figures against crowd size: the simulator's cost (benchmarks/bench_scaling.py), navigation
(issue 14; notebooks/09_crowd_scaling.py) and the GFAE's reconstruction error."""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from socialnav_lib.figures import common

COST_EXPONENT = "k: cost ~ N^k (least-squares fit in log-log)"
"""The legend title of :func:`plot_cost_scaling`: what the exponent k of each line is."""


def plot_cost_scaling(costs: Mapping[str, Mapping], path: str | Path) -> Path:
    """Log-log cost against size, one panel per entry of ``costs`` (as
    ``benchmarks/bench_scaling.py`` writes them): {"title", "size" (x label), "unit" (y label),
    "sizes" (S,), "cost": {implementation: (S,) costs}, "exponent": {implementation: k}}. One
    line per implementation, labelled with its growth exponent k (cost ~ N^k,
    ``stats.growth_exponent``). Saved atomically; returns ``path``."""
    if not costs:
        raise ValueError("costs: expected at least one panel")
    fig = Figure(figsize=(4.6 * len(costs), 4.0), layout="constrained")
    axes = fig.subplots(1, len(costs), squeeze=False)[0]
    for ax, (name, panel) in zip(axes, costs.items(), strict=True):
        sizes = np.asarray(panel["sizes"], dtype=float)
        for impl, values in panel["cost"].items():
            values = np.asarray(values, dtype=float)
            if values.shape != sizes.shape:
                raise ValueError(
                    f"costs[{name!r}]['cost'][{impl!r}]: expected {sizes.size} values (one per "
                    f"size), got {values.size}"
                )
            label = f"{impl} (k = {panel['exponent'][impl]:.2f})"
            ax.plot(sizes, values, marker="o", lw=1.5, label=label)
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
        ax.set_xticks(sizes, [f"{s:g}" for s in sizes])
        ax.set_xlabel(panel["size"])
        ax.set_ylabel(panel["unit"])
        ax.set_title(panel["title"], fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, title=COST_EXPONENT, title_fontsize=8)
    return common.save_figure(fig, path)


# --- Navigation against crowd size (issue 14; notebooks/09_crowd_scaling.py) ------------------

CROWD_PANELS = (
    ("success", "Success rate (%)"),
    ("collisions", "Collisions"),
    ("izic", "IZIC"),
    ("pzic", "PZIC"),
    ("mdtp", "MDTP (m)"),
)
"""Metric key and axis label of each panel of :func:`plot_crowd_scaling`."""
METHOD_COLOURS = {
    "BC": "tab:blue",
    "Diffusion Policy": "tab:orange",
    "GE+BC": "tab:green",
    "GE+CNMP": "tab:red",
}
"""Colour of each Table I method."""


BAND_LABEL = "band: lowest to highest run"
"""Legend entry of the shaded band around each mean line of the crowd-size figures."""


def sizes_label(results: Mapping, trained: Sequence[int]) -> str:
    """Legend entry of the shaded crowd sizes (Table I's, ``results["paper_ns"]``), saying which
    sizes the models were trained on (``trained``)."""
    paper = results["paper_ns"]
    if sorted(trained) == sorted(paper):
        return f"training range (N = {min(paper)}..{max(paper)})"
    return f"Table I's sizes (N = {min(paper)}..{max(paper)}); trained on N = {min(trained)}..{max(trained)}"


def _crowd_legend(ax, source, results: Mapping, trained: Sequence[int], **kwargs) -> None:
    """A legend on ``ax`` of the lines of ``source`` (an axes), the band and the shaded sizes
    (:func:`sizes_label`)."""
    handles, labels = source.get_legend_handles_labels()
    handles += [
        Rectangle((0, 0), 1, 1, color="0.5", alpha=0.3),
        Rectangle((0, 0), 1, 1, color="0.9"),
    ]
    labels += [BAND_LABEL, sizes_label(results, trained)]
    ax.legend(handles, labels, frameon=False, **kwargs)


def _shade_paper_sizes(ax, results: Mapping) -> None:
    paper = results["paper_ns"]
    ax.axvspan(min(paper) - 0.5, max(paper) + 0.5, color="0.9", zorder=0)


def plot_crowd_scaling(
    results: Mapping, path: str | Path, trained: Sequence[int] | None = None
) -> Path:
    """Each metric of :data:`CROWD_PANELS` against crowd size N, one line per method (mean over
    runs, band from the lowest to the highest run) and the demonstrator dashed, from the
    ``crowd_scaling.json`` contents ``results`` (``crowd_scaling.crowd_summary``). Table I's crowd
    sizes (``results["paper_ns"]``) are shaded, the legend saying which sizes the models were
    ``trained`` on (default: those). The success axis spans 0..100 %. Saved atomically; returns
    ``path``."""
    methods = results["methods"]
    fig = Figure(figsize=(13, 7.5), layout="constrained")
    axes = fig.subplots(2, 3).ravel()
    trained = results["paper_ns"] if trained is None else trained
    for ax, (metric, label) in zip(axes, CROWD_PANELS, strict=False):
        for name, row in methods.items():
            ns = sorted(int(n) for n in row["per_n"])
            runs = np.array(
                [[np.nan if v is None else v for v in row["per_n"][str(n)][metric]] for n in ns]
            )  # (len(ns), n_runs)
            colour = METHOD_COLOURS.get(name, "tab:gray")
            ax.plot(ns, np.nanmean(runs, axis=1), "o-", ms=3, c=colour, label=name)
            ax.fill_between(
                ns, np.nanmin(runs, axis=1), np.nanmax(runs, axis=1), color=colour, alpha=0.15, lw=0
            )
        demo = results["demonstrator"]["per_n"]
        ns = sorted(int(n) for n in demo)
        values = [np.nan if demo[str(n)][metric] is None else demo[str(n)][metric] for n in ns]
        ax.plot(ns, values, "s--", ms=3, c="black", label="Demonstrator")
        _shade_paper_sizes(ax, results)
        ax.set_xlabel("pedestrians N")
        ax.set_ylabel(label)
        ax.set_xticks(results["ns"])
        ax.tick_params(axis="x", labelsize=8)
        if metric == "success":
            ax.set_ylim(-2, 102)  # the same axis in both crowd figures
    axes[-1].axis("off")
    _crowd_legend(axes[-1], axes[0], results, trained, loc="center")
    view = re.sub(r" \(\w+\(.*\)\)$", "", results["view"])  # no code name in the title
    fig.suptitle(f"Navigation against crowd size: the models seeing {view}")
    return common.save_figure(fig, path)


POOLING_COLOURS = {"mean": "tab:blue", "max": "tab:red", "attention": "tab:green"}
"""Line colour of each GFAE pooling."""


def plot_gfae_mse_by_n(results: Mapping, path: str | Path) -> Path:
    """The test reconstruction MSE of the N_max = 30 GFAEs against crowd size N, one line per
    pooling (mean over runs, band from the lowest to the highest run), from way (b)'s results
    (``crowd_retraining.json``: ``gfae_mse.poolings``; trained on every N shown, Table I's sizes
    shaded). Saved atomically; returns ``path``."""
    fig = Figure(figsize=(6.5, 4.2), layout="constrained")
    ax = fig.subplots()
    for pooling, by_n in results["gfae_mse"]["poolings"].items():
        ns = sorted(int(n) for n in by_n)
        runs = np.array([by_n[str(n)] for n in ns], dtype=float)  # (len(ns), n_runs)
        colour = POOLING_COLOURS.get(pooling, "tab:gray")
        ax.plot(ns, runs.mean(axis=1), "o-", ms=3, c=colour, label=pooling)
        ax.fill_between(ns, runs.min(axis=1), runs.max(axis=1), color=colour, alpha=0.15, lw=0)
    _shade_paper_sizes(ax, results)
    ax.set_xlabel("pedestrians N")
    ax.set_ylabel("test reconstruction MSE (normalised positions)")
    ax.set_xticks(results["ns"])
    ax.set_yscale("log")
    _crowd_legend(ax, ax, results, results["ns"], title="pooling")
    ax.set_title("GFAE with N_max = 30 (TransformerConv), against crowd size")
    return common.save_figure(fig, path)
