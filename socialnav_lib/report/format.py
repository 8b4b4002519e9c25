"""The report's formatting: markdown cells and tables, and the paper's own tables
(``paper_reference.json``, hand-typed once) as :class:`PaperTable`.

Pure text: nothing here computes a statistic (``socialnav_lib.core.stats`` does) or reads a
results file. Imports only the standard library.
"""

from __future__ import annotations

import json
import math
from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

PAPER_REFERENCE = Path(__file__).resolve().with_name("paper_reference.json")
"""The paper's Tables I-III and parameter counts, as printed (:func:`load_paper_reference`)."""


def format_cell(mean: float, std: float, digits: int, bold: bool = False) -> str:
    """``"mean ± std"`` with ``digits`` decimals (``**...**`` if bold); a nan std is left out,
    a nan mean prints ``n/a``."""
    if math.isnan(mean):
        text = "n/a"
    elif math.isnan(std):
        text = f"{mean:.{digits}f}"
    else:
        text = f"{mean:.{digits}f} ± {std:.{digits}f}"
    return f"**{text}**" if bold else text


def format_table(
    rows: Sequence[Hashable],
    columns: Sequence[Hashable],
    cells: Mapping[tuple, tuple[float, float] | str],
    bold: set | frozenset = frozenset(),
    digits: int | Mapping[Hashable, int] = 2,
    *,
    row_label: str = "",
    row_names: Mapping[Hashable, str] | None = None,
    column_names: Mapping[Hashable, str] | None = None,
) -> str:
    """A GitHub markdown table: one line per row, cells ``"mean ± std"`` from
    ``cells[(row, col)]`` (missing: ``—``; a string is printed as it is), ``**bold**`` where
    ``(row, col)`` is in ``bold``. ``digits`` is one int or one per column; names default to
    ``str`` of the keys."""
    rname = {r: str(r) for r in rows} | dict(row_names or {})
    cname = {c: str(c) for c in columns} | dict(column_names or {})
    lines = [
        "| " + " | ".join([row_label] + [cname[c] for c in columns]) + " |",
        "|:---|" + "---:|" * len(columns),
    ]
    for r in rows:
        out = [rname[r]]
        for c in columns:
            d = digits if isinstance(digits, int) else digits[c]
            cell = cells.get((r, c))
            if cell is None or isinstance(cell, str):
                out.append(cell or "—")
            else:
                out.append(format_cell(*cell, d, (r, c) in bold))
        lines.append("| " + " | ".join(out) + " |")
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class PaperTable:
    """One of the paper's tables as printed (from ``paper_reference.json``)."""

    name: str
    """Key in the JSON file, e.g. ``"table_I"``."""
    title: str
    """Short description with the paper's table number and LaTeX label."""
    row_label: str
    """Header of the first column (``"Method"``, ``"Graph Layer"``)."""
    rows: tuple[str, ...]
    """Row keys in printed order (methods, graph layers)."""
    columns: tuple[str, ...]
    """Column keys in printed order (metric keys of ``metrics.episode_metrics``, or poolings)."""
    row_names: dict[str, str]
    """Row key -> name as printed (``"GE+CNMP (ours)"``)."""
    column_names: dict[str, str]
    """Column key -> header as printed, with unit (``"MDTP (m)"``)."""
    higher_is_better: dict[str, bool]
    """Column key -> whether a higher value is better (the paper's arrows)."""
    digits: dict[str, int]
    """Column key -> decimals printed."""
    cells: dict[tuple[str, str], tuple[float, float]]
    """(row, column) -> (mean, std) over the paper's runs."""
    bold: frozenset[tuple[str, str]]
    """(row, column) cells printed in bold."""
    bold_rule: str
    """``"best_and_not_different"`` (p > alpha; Tables I, II) or ``"best_if_significant"``
    (p < alpha; Table III)."""
    bold_scope: str
    """``"column"`` (compare methods per metric) or ``"table"`` (all cells, Table II)."""
    compared_rows: tuple[str, ...]
    """Rows that take part in the bolding (Table III leaves out Ground Truth)."""
    runs: int
    """Number of runs the paper reports (5)."""


def _need(obj: Mapping, field: str, kind: type | tuple, where: str):
    """``obj[field]``, which must be of ``kind``; ValueError names where it is missing/wrong."""
    if field not in obj:
        raise ValueError(f"{where}: missing field {field!r}")
    value = obj[field]
    if not isinstance(value, kind) or (
        kind in (int, float, (int, float)) and isinstance(value, bool)
    ):
        raise ValueError(f"{where}.{field}: expected {kind}, got {value!r}")
    return value


def load_paper_reference(path: str | Path = PAPER_REFERENCE) -> dict[str, PaperTable]:
    """The paper's Tables I-III (hand-typed once), validated: every row x column cell has a
    finite mean, a std >= 0 and a bold flag. ValueError names the table, row and column."""
    raw = json.loads(Path(path).read_text())
    tables = {}
    for name, t in _need(raw, "tables", dict, str(path)).items():
        where = f"{path}: tables.{name}"
        rows = [_need(r, "key", str, f"{where}.rows") for r in _need(t, "rows", list, where)]
        cols = _need(t, "columns", list, where)
        keys = [_need(c, "key", str, f"{where}.columns") for c in cols]
        cells, bold = {}, set()
        for r in rows:
            for c in keys:
                cw = f"{where}.cells.{r}.{c}"
                cell = _need(_need(_need(t, "cells", dict, where), r, dict, where), c, dict, cw)
                mean = float(_need(cell, "mean", (int, float), cw))
                std = float(_need(cell, "std", (int, float), cw))
                if not (math.isfinite(mean) and math.isfinite(std) and std >= 0):
                    raise ValueError(f"{cw}: need a finite mean and std >= 0, got {mean}, {std}")
                cells[(r, c)] = (mean, std)
                if _need(cell, "bold", bool, cw):
                    bold.add((r, c))
        rule = _need(t, "bold_rule", str, where)
        scope = _need(t, "bold_scope", str, where)
        if rule not in ("best_and_not_different", "best_if_significant"):
            raise ValueError(f"{where}.bold_rule: unknown rule {rule!r}")
        if scope not in ("column", "table"):
            raise ValueError(f"{where}.bold_scope: expected 'column' or 'table', got {scope!r}")
        tables[name] = PaperTable(
            name=name,
            title=_need(t, "title", str, where),
            row_label=_need(t, "row_label", str, where),
            rows=tuple(rows),
            columns=tuple(keys),
            row_names={r["key"]: _need(r, "printed", str, f"{where}.rows") for r in t["rows"]},
            column_names={c["key"]: _need(c, "printed", str, f"{where}.columns") for c in cols},
            higher_is_better={c["key"]: _need(c, "higher_is_better", bool, where) for c in cols},
            digits={c["key"]: _need(c, "digits", int, f"{where}.columns") for c in cols},
            cells=cells,
            bold=frozenset(bold),
            bold_rule=rule,
            bold_scope=scope,
            compared_rows=tuple(r["key"] for r in t["rows"] if r.get("compared", True)),
            runs=_need(t, "runs", int, where),
        )
    return tables
