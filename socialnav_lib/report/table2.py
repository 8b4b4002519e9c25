"""Table II (the GFAE ablation: test reconstruction MSE per graph layer and pooling) of
``paper_results.md``, ours beside the paper's. :func:`table_ii_runs` is shared with claim 3."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from socialnav_lib.core.results import GFAEAblation
from socialnav_lib.core.stats import bold_set, summarise
from socialnav_lib.report.common import floats, not_run, paper_only, side_by_side, typed
from socialnav_lib.report.format import PaperTable, format_table

TABLE_II_LAYERS = {"gcn": "GCNConv", "gatv2": "GATv2Conv", "transformer": "TransformerConv"}
"""Layer key in ``gfae_ablation.json`` -> Table II row."""
TABLE_II_POOLINGS = ("mean", "max", "attention")
"""Pooling keys, Table II's columns."""


def table_ii_runs(results: Mapping) -> dict[tuple[str, str], np.ndarray] | None:
    """``gfae_ablation.json`` as {(Table II row, pooling): per-run test MSE}; None when not run."""
    if GFAEAblation.FILE not in results:
        return None
    out = {}
    for key, values in typed(results, GFAEAblation).runs.items():
        layer, _, pooling = key.partition("/")
        if layer not in TABLE_II_LAYERS or pooling not in TABLE_II_POOLINGS:
            raise ValueError(
                f"gfae_ablation.json: runs.{key}: expected '<layer>/<pooling>' with layer in "
                f"{', '.join(TABLE_II_LAYERS)} and pooling in {', '.join(TABLE_II_POOLINGS)}"
            )
        out[(TABLE_II_LAYERS[layer], pooling)] = floats(values, f"gfae_ablation.json: runs.{key}")
    return out


def table_ii(summary: GFAEAblation | Mapping, digits: int = 5) -> str:
    """Table II of ``gfae_ablation.json``'s ``summary`` (the file or its JSON object) as
    markdown, mean ± sample std over runs with ``digits`` decimals (:func:`table_ii_section`
    prints the paper's 3, too few for MSEs of about 1e-3), bold over all 9 cells by
    ``stats.bold_set`` (the lowest and every cell whose paired t-test against it has p > 0.05),
    as the paper."""
    runs = table_ii_runs({GFAEAblation.FILE: summary})  # {(row, pooling): MSEs}
    cells = {k: summarise(v) for k, v in runs.items()}
    return format_table(
        list(TABLE_II_LAYERS.values()),
        TABLE_II_POOLINGS,
        cells,
        bold_set(runs, higher_is_better=False),
        digits,
        row_label="Graph Layer",
        column_names={c: c.capitalize() for c in TABLE_II_POOLINGS},
    )


def table_ii_section(results: Mapping, paper: Mapping[str, PaperTable]) -> str:
    """Table II: the GFAE ablation, bold over the 9 cells (best and p > 0.05), side by side."""
    t = paper["table_II"]
    head = "## Table II: GFAE ablation (test reconstruction MSE)\n\n"
    runs = table_ii_runs(results)
    if runs is None:
        return head + not_run(GFAEAblation.FILE, GFAEAblation.STAGE) + paper_only(t, "Pooling")
    bold = bold_set(runs, higher_is_better=False)
    cells = {k: summarise(v) for k, v in runs.items()}
    seconds = typed(results, GFAEAblation).get("seconds")
    took = f" The ablation took {float(seconds):.0f} s." if seconds is not None else ""
    table = format_table(
        t.rows, t.columns, cells, bold, t.digits, row_label=t.row_label, column_names=t.column_names
    )
    return (
        f"{head}Ours: mean ± sample std over runs; bold over all 9 cells: the lowest and every "
        f"configuration whose paired t-test against it has p > 0.05, as in the paper.{took}\n\n"
        f"{table}\n### Paper vs ours\n\n{side_by_side(t, cells, bold, 'Pooling')}"
    )
