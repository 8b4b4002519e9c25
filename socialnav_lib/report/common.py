"""What every section of ``paper_results.md`` shares: reading a results file as its class of
``core.results`` (:func:`typed`; a missing field is a ValueError naming the file and the field
where it is read), the order of the rows, the paper's table beside ours, and the guidelines'
metrics (printed with Table I and Table III).

A section takes the results files (``{file name: Results}``, see
:func:`socialnav_lib.report.build.load_results`; a file's JSON object is read as its class where
it is used); a missing results file gives a "not run yet" line (:func:`not_run`) instead of a
table.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from socialnav_lib.core.results import R
from socialnav_lib.core.stats import summarise
from socialnav_lib.demos.reference_policies import STRAIGHT_LINE
from socialnav_lib.experiments.crowd_scaling import CROWD_METHODS
from socialnav_lib.experiments.fit import REFERENCE_METHODS
from socialnav_lib.report.format import PaperTable, format_cell, format_table
from socialnav_lib.world.metrics import GUIDELINES, MOTION
from socialnav_lib.world.records import Thresholds

GOAL_TOLERANCE = Thresholds().goal_tolerance
"""Success radius [m] named in the failure table (the records' default threshold)."""
EXTRA_METHODS = (
    "GE+CNMP (plain mean)",
    "GE+CNMP (anchored)",
    "GE+CNMP (lambda=0)",
    "CNMP (raw states)",
)
"""Our extra rows (ablations of GE+CNMP, not in the paper): the other anchoring of its mean
path than the one picked on validation, no state loss, raw states."""
REFERENCE_ROWS = (*REFERENCE_METHODS, STRAIGHT_LINE)
"""Reference rows (not methods of the paper): shown in our Table I beside the Demonstrations
row, never bolded and never part of the paired tests or the claims."""
EXTRA_METRIC_NAMES = {
    "path_length": "Path length (m)",
    "personal_zone_time": "Personal zone time (s)",
    "spl": "SPL",
    "timeout": "Timeouts (%)",
    "time_not_moving": "Time not moving (s)",
    "min_ttc": "Min. TTC (s)",
    "robot_on_person": "Robot-on-person PZ intrusions",
    "person_on_robot": "Person-on-robot PZ intrusions",
    "speed_mean": "Speed, mean (m/s)",
    "speed_peak": "Speed, peak (m/s)",
    "acceleration_mean": "Accel., mean (m/s²)",
    "acceleration_peak": "Accel., peak (m/s²)",
    "jerk_mean": "Jerk, mean (m/s³)",
    "jerk_peak": "Jerk, peak (m/s³)",
    "path_irregularity": "Path irregularity (rad/m)",
}
"""Header of our metrics beyond the paper's, and of the guidelines' (``metrics.GUIDELINES``)."""
GUIDELINE_GROUPS = {
    "efficiency and safety": tuple(k for k in GUIDELINES if k not in MOTION),
    "motion": MOTION,
}
"""The guidelines' metrics (``metrics.GUIDELINES``) in two tables."""
GUIDELINE_DIGITS = {"spl": 3, "timeout": 1}
"""Decimals of a guideline metric (default 2)."""
GUIDELINES_NOTE = (
    "The metrics the field's guidelines ask for (Francis et al., \"Principles and Guidelines "
    'for Evaluating Social Robot Navigation Algorithms", ACM THRI 2025; docs/protocol.md, '
    "Metrics), from the same episode records: SPL (success weighted by path length, the "
    "shortest path to the success circle), timeouts, time not moving (< 0.05 m/s), speed, "
    "acceleration and jerk (finite differences of the positions), the minimum constant-velocity "
    "time to collision (capped at 10 s), path irregularity (turning per metre) and the "
    "personal-zone intrusions split by who closed the distance (they sum to PZIC). Not bolded.\n"
)
"""What the guidelines' tables are (printed above them)."""


def not_run(file: str, stage: str | None = None) -> str:
    """The line a section shows when its results file (written by ``stage``) is missing."""
    by = f"stage `{stage}`" if stage else "written by `python -m socialnav_lib.pipeline`"
    return f"*Not run yet*: `data/results/{file}` is missing ({by}).\n"


def typed(results: Mapping, cls: type[R], name: str | None = None) -> R | None:
    """The results file ``name`` (default ``cls.FILE``) of ``results`` as a ``cls``
    (``Results.partial``: a field it lacks is a ValueError where it is read); None when the
    file is missing."""
    name = name or cls.FILE
    return None if name not in results else cls.partial(results[name], name)


def field(obj: Mapping, key: str, where: str):
    """``obj[key]`` of a nested JSON object of a results file; ValueError naming the file and
    the field when it is missing."""
    if not isinstance(obj, Mapping) or key not in obj:
        raise ValueError(f"{where}: missing field {key!r}")
    return obj[key]


def floats(values, where: str) -> np.ndarray:
    """One value per run as a float array (JSON null -> nan); ValueError unless non-empty 1-D."""
    x = np.asarray([math.nan if v is None else v for v in values], dtype=float)
    if x.ndim != 1 or x.size == 0:
        raise ValueError(f"{where}: expected a non-empty list of per-run numbers, got {values!r}")
    return x


def num(value) -> float:
    """A JSON number as a float (null -> nan)."""
    return math.nan if value is None else float(value)


def signed(x: float, digits: int) -> str:
    """``x`` with an explicit sign (``+0.04``); ``-0.00`` prints as ``+0.00``."""
    if math.isnan(x):
        return "n/a"
    text = f"{x:+.{digits}f}"
    return "+" + text[1:] if float(text) == 0 else text


def ordered(
    names, first: Sequence[str] = CROWD_METHODS + EXTRA_METHODS + REFERENCE_ROWS
) -> list[str]:
    """``names`` with those in ``first`` first (in that order), then the rest sorted."""
    names = set(names)
    return [m for m in first if m in names] + sorted(names - set(first))


def summary_cells(runs: Mapping[str, Mapping[str, np.ndarray]], rows, cols) -> dict:
    """{(row, col): (mean, std)} for every cell present in ``runs[row][col]``."""
    return {(r, c): summarise(runs[r][c]) for r in rows for c in cols if c in runs.get(r, {})}


def side_by_side(paper: PaperTable, ours: Mapping, ours_bold, col_label: str = "Metric") -> str:
    """One line per cell of the paper's table: paper | ours | ours - paper (in the paper's digits,
    bold as each is bolded); a cell we do not have prints ``—``."""
    lines = [
        f"| {paper.row_label} | {col_label} | Paper | Ours | Ours − paper |",
        "|:---|:---|---:|---:|---:|",
    ]
    for r in paper.rows:
        for c in paper.columns:
            d, (p_mean, p_std) = paper.digits[c], paper.cells[(r, c)]
            p_text = format_cell(p_mean, p_std, d, (r, c) in paper.bold)
            o_text = diff = "—"
            if (r, c) in ours:
                o_text = format_cell(*ours[(r, c)], d, (r, c) in ours_bold)
                diff = signed(ours[(r, c)][0] - p_mean, d)
            name = f"{paper.row_names[r]} | {paper.column_names[c]}"
            lines.append(f"| {name} | {p_text} | {o_text} | {diff} |")
    return "\n".join(lines) + "\n"


def paper_only(paper: PaperTable, col_label: str = "Metric") -> str:
    """The paper's numbers, with our column empty (a stage not run yet)."""
    return "\nThe paper's numbers:\n\n" + side_by_side(paper, {}, set(), col_label)


def interval_text(interval, digits: int) -> str:
    """`` [lo, hi]`` of a bootstrap interval; empty where it is missing or null."""
    lo, hi = (num(x) for x in interval) if interval else (math.nan, math.nan)
    return "" if math.isnan(lo) or math.isnan(hi) else f" [{lo:.{digits}f}, {hi:.{digits}f}]"


def guideline_tables(
    runs: Mapping[str, Mapping[str, np.ndarray]],
    rows: Sequence[str],
    single: Mapping | None = None,
    stage: str = "simulation_eval",
    intervals: Mapping | None = None,
) -> str:
    """The guidelines' metrics (:data:`GUIDELINE_GROUPS`) of ``rows``: mean ± sample std over
    runs, then the bootstrap interval ``intervals[row][metric]`` where given; ``single``: one
    more row of single values (the Demonstrations). A results file older than the metrics
    gives a line asking to rerun ``stage``."""
    single = dict(single or {})
    keys = {k for g in GUIDELINE_GROUPS.values() for k in g}
    if not any(k in runs[r] for r in rows for k in keys) and not keys & set(single):
        return (
            "*Not in these results*: the results files are older than the guidelines' "
            f"metrics; rerun the stage `{stage}` (it scores the episodes it has cached, "
            "without simulating them again).\n"
        )
    out = [GUIDELINES_NOTE]
    names = list(rows) + (["Demonstrations"] if single else [])
    for group, cols in GUIDELINE_GROUPS.items():
        texts = {}
        for (r, c), cell in summary_cells(runs, rows, cols).items():
            digits = GUIDELINE_DIGITS.get(c, 2)
            bounds = (intervals or {}).get(r, {}).get(c)
            texts[(r, c)] = format_cell(*cell, digits) + interval_text(bounds, digits)
        for c in cols:
            if c in single:
                texts[("Demonstrations", c)] = format_cell(
                    num(single[c]), math.nan, GUIDELINE_DIGITS.get(c, 2)
                )
        out.append(f"\n{group.capitalize()}:\n\n")
        out.append(
            format_table(
                names,
                cols,
                texts,
                row_label="Method",
                column_names={c: EXTRA_METRIC_NAMES[c] for c in cols},
            )
        )
    return "".join(out)


SOCIAL = ("izic", "pzic", "mdtp")
"""The social metrics (claim 1, the crowd-size verdict; claim 5 against the Straight line)."""


def p_text(p: float) -> str:
    """A p-value as the verdicts' evidence prints it (3 significant digits; nan: undefined)."""
    return "undefined (identical runs, one run or nan)" if math.isnan(p) else f"{p:.3g}"


def argbest(means: Mapping[str, float], higher_is_better: bool) -> str | None:
    """The key with the best finite mean (the first of tied ones), None if none is finite."""
    finite = [m for m in means if np.isfinite(means[m])]
    sign = -1.0 if higher_is_better else 1.0
    return min(finite, key=lambda m: sign * means[m]) if finite else None
