"""The studies of ``paper_results.md`` that are not in the paper: the choices the paper leaves
open (compared on validation episodes, ``choices.json``), the open-loop check of GE+CNMP's mean
path (``open_loop.json``) and how well each method fits its demonstrations (``fit.json``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from socialnav_lib.core.results import Choices, Fit, OpenLoop
from socialnav_lib.experiments.fit import BLIND_MEAN_PATH, REFERENCES
from socialnav_lib.report.common import field, floats, not_run, num, ordered, typed
from socialnav_lib.report.format import format_table

# --- choices the paper leaves open, and the open-loop check ------------------------------------

CHOICE_METRICS = {
    "success": "Success Rate (%)",
    "pzic": "PZIC",
    "izic": "IZIC",
    "mdtp": "MDTP (m)",
    "collisions": "Collisions",
    "navigation_time": "Navigation Time (s)",
}
"""Columns of the validation table (``choices.json``)."""


def _candidate_label(candidate: Mapping) -> str:
    """A candidate's row: its label, after the training factor that compared it (phase 2;
    phase 1's is ``choices.HOLD_AND_PLANNING``, not imported here: the report imports no
    torch)."""
    where = candidate.get("compared_in", "hold and planning")
    label = candidate["choice"]["label"]
    return label if where == "hold and planning" else f"{where}: {label}"


def choices_table(study: Choices | Mapping) -> str:
    """The validation study (``choice_study.run_study``; ``choices.json`` or its JSON object):
    the picked setting of every method, then every candidate's validation metrics (mean over
    the study's runs), the picked in bold."""
    where = Choices.FILE
    study = Choices.partial(study)
    picked = study.picked
    inherited = study.get("inherited", {})
    lines = ["| Method | Picked setting | Chosen by |", "|:---|:---|:---|"]
    for m in ordered(picked):
        by = f"taken from {inherited[m]}" if m in inherited else "the rule, on validation"
        lines.append(f"| {m} | {field(picked[m], 'label', where)} | {by} |")
    out = ["\n".join(lines) + "\n"]
    candidates = study.candidates
    for m in ordered({c["choice"]["method"] for c in candidates}):
        rows = [c for c in candidates if c["choice"]["method"] == m]
        cells, bold = {}, set()
        for c in rows:
            label = _candidate_label(c)
            for k in CHOICE_METRICS:
                x = floats(c["metrics"][k], f"{where}: candidates {m} {label} {k}")
                cells[(label, k)] = (
                    float(np.nanmean(x)) if np.isfinite(x).any() else math.nan,
                    math.nan,
                )
            if c["choice"]["label"] == picked[m]["label"]:
                bold |= {(label, k) for k in CHOICE_METRICS}
        labels = [_candidate_label(c) for c in rows]
        digits = {k: 2 for k in CHOICE_METRICS}
        out.append(f"\n{m}:\n\n")
        out.append(
            format_table(
                labels,
                list(CHOICE_METRICS),
                cells,
                bold,
                digits,
                row_label="Setting",
                column_names=CHOICE_METRICS,
            )
        )
    return "".join(out)


def choices_section(results: Mapping) -> str:
    """Every choice the paper leaves open, compared on validation episodes (``choices.json``)."""
    head = "## Choices the paper leaves open\n\n"
    if Choices.FILE not in results:
        return head + not_run(Choices.FILE, Choices.STAGE)
    s = typed(results, Choices)
    runs = [str(r) for r in s.runs]
    intro = (
        f"Compared on validation episodes only: run{'s' if len(runs) > 1 else ''} "
        f"{' and '.join(runs)} of each candidate, "
        f"{s.get('episodes_per_run', '?')} closed-loop episodes each, drawn from the validation "
        f"seed range (from {s.get('seed_base', '?')}; disjoint from the demonstrations' and "
        "from Table I's, whose episodes are never used for choosing). The rule, fixed in "
        f"`socialnav_lib/experiments/choices.py` before the comparison ran: {s.rule}."
        " Every run of Table I uses the picked setting. Bold: the picked candidate; values are "
        "means over the study's runs.\n\n"
    )
    return head + intro + choices_table(s)


OPEN_LOOP_COLUMNS = {
    "end": "Mean path's end to goal (m)",
    "after": "10 s later (m)",
    "closest": "Closest approach (m)",
    "within": "Ends within 0.75 m (%)",
}
"""Columns of the open-loop table (``open_loop.json``)."""


def open_loop_table(check: OpenLoop | Mapping) -> str:
    """``open_loop.check_checkpoints``' summary (``open_loop.json`` or its JSON object): one row
    per scenario and conditioning fraction."""
    per = OpenLoop.partial(check).per_scenario
    rows = [(s, f) for s in sorted(per, key=int) for f in sorted(per[s], key=float)]
    cells = {((s, f), k): (num(per[s][f][k]), math.nan) for s, f in rows for k in OPEN_LOOP_COLUMNS}
    names = {(s, f): f"{s} / {100 * float(f):.0f} %" for s, f in rows}
    return format_table(
        rows,
        list(OPEN_LOOP_COLUMNS),
        cells,
        digits={"end": 2, "after": 2, "closest": 2, "within": 1},
        row_label="Scenario / conditioned at",
        row_names=names,
        column_names=OPEN_LOOP_COLUMNS,
    )


def open_loop_section(results: Mapping) -> str:
    """The open-loop check of GE+CNMP's mean path (``open_loop.json``)."""
    head = "## Open-loop check: where GE+CNMP's mean path ends (not in the paper)\n\n"
    if OpenLoop.FILE not in results:
        return head + not_run(OpenLoop.FILE, OpenLoop.STAGE)
    c = typed(results, OpenLoop)
    intro = (
        f"{c.get('method', 'GE+CNMP')} of each of {c.get('n_runs', '?')} runs, conditioned on one "
        f"observation of each of the {c.get('n_demos', '?')} held-out (test split) "
        "demonstrations at 20 %, 50 % and 80 % of its way to the goal: the distance of the "
        "predicted mean path to the goal at the demonstration's end (its arrival plus the hold "
        f"it was trained with) and {num(c.get('after_seconds')):g} s later, and its closest "
        "approach (means over runs and demonstrations). A model whose mean path does not end on "
        "the goal cannot reach it in closed loop either.\n\n"
    )
    return head + intro + open_loop_table(c)


# --- how well each method fits its demonstrations (open loop) -------------------------------


def _fit_cell(cell, where: str) -> tuple[float, float] | None:
    """(mean, std) of a ``fit.json`` cell (std nan for one run); None where undefined."""
    if cell is None:
        return None
    std = field(cell, "std", where)
    return num(field(cell, "mean", where)), math.nan if std is None else float(std)


def _fit_rows(methods: Mapping) -> tuple[list[str], dict[str, str]]:
    """(the methods in the order shown: learned ones, then the references; their names, the
    references marked)."""
    refs = [m for m, v in methods.items() if field(v, "reference", f"{Fit.FILE}: methods.{m}")]
    rows = ordered(set(methods) - set(refs)) + ordered(refs, REFERENCES)
    return rows, {m: f"*{m}* (reference)" if m in refs else m for m in rows}


def _ahead(offset: str) -> str:
    """A column name of the fit tables: the conditioning time or tau seconds ahead."""
    return "At the observed time" if float(offset) == 0 else f"{offset} s ahead"


def fit_tables(obj: Fit | Mapping) -> str:
    """``fit.json``'s two tables (of the file or its JSON object): per method the error at each
    offset (mean ± std over runs; the range over runs at the largest offset), and per method
    and scenario the mean errors at every offset."""
    obj = Fit.partial(obj)
    methods = obj.methods
    offsets = [f"{float(o):g}" for o in obj.offsets]
    rows, names = _fit_rows(methods)
    last = offsets[-1]
    cells = {}
    for m in rows:
        overall = field(methods[m], "overall", f"{Fit.FILE}: methods.{m}")
        for o in offsets:
            where = f"{Fit.FILE}: methods.{m}.overall.{o}"
            cell = _fit_cell(overall.get(o), where)
            cells[(m, o)] = "—" if cell is None else cell
        c = overall.get(last)
        if c is not None:
            lo, hi = num(c["min"]), num(c["max"])
            cells[(m, "range")] = f"{lo:.2f} – {hi:.2f}"
    columns = {o: f"{_ahead(o)} (m)" for o in offsets}
    columns["range"] = f"{last} s ahead, range over runs (m)"
    overall = format_table(
        rows, [*offsets, "range"], cells, row_label="Method", row_names=names, column_names=columns
    )
    per = {m: field(methods[m], "per_scenario", f"{Fit.FILE}: methods.{m}") for m in rows}
    scenarios = sorted({s for m in rows for s in per[m]}, key=int)
    text = {}
    for m in rows:
        for s in scenarios:
            values = [
                _fit_cell(per[m].get(s, {}).get(o), f"{Fit.FILE}: {m}.{s}.{o}") for o in offsets
            ]
            text[(m, s)] = " / ".join("—" if v is None else f"{v[0]:.2f}" for v in values)
    by_scenario = format_table(
        rows,
        scenarios,
        text,
        row_label="Method",
        row_names=names,
        column_names={s: f"Scenario {s}" for s in scenarios},
    )
    head = " / ".join(_ahead(o).lower() for o in offsets)
    return overall + f"\nPer scenario, mean error over runs (m): {head}.\n\n" + by_scenario


def _fit_verdict(obj: Fit) -> str:
    """The sentence naming the learned methods that fit worse than the blind mean path at the
    largest offset (empty without that reference)."""
    methods = obj.methods
    last = f"{float(obj.offsets[-1]):g}"
    blind = (methods.get(BLIND_MEAN_PATH) or {}).get("overall", {}).get(last)
    if blind is None:
        return ""
    rows, _ = _fit_rows(methods)
    learned = [m for m in rows if not methods[m]["reference"]]
    worse = [
        m
        for m in learned
        if (methods[m]["overall"].get(last) or {}).get("mean", -math.inf) > num(blind["mean"])
    ]
    if not learned:
        return ""
    who = ", ".join(worse) if worse else "no learned method"
    return (
        f"At {last} s ahead the blind mean path is {num(blind['mean']):.2f} m off; "
        f"{who} {'fits' if len(worse) == 1 else 'fit'} worse than it.\n\n"
    )


def fit_section(results: Mapping) -> str:
    """How well each method fits its demonstrations, open loop (``fit.json``)."""
    head = "## How well each method fits its demonstrations (open loop; not in the paper)\n\n"
    if Fit.FILE not in results:
        return head + not_run(Fit.FILE, Fit.STAGE)
    obj = typed(results, Fit)
    offsets = [float(o) for o in obj.offsets]
    ahead = " and ".join(f"{o:g} s" for o in offsets if o > 0)
    intro = (
        f"Every trained method of each of {obj.get('n_runs', '?')} runs is conditioned, open loop, "
        f"every {num(obj.get('every')):g} s of each of the {obj.get('n_demos', '?')} held-out "
        f"(test split) demonstrations ({obj.get('n_starts', '?')} moments, each at least "
        f"{max(offsets):g} s before the demonstration arrives on its goal) on what it would see "
        "at that moment: a CNMP the observations its policy holds then, BC and Diffusion Policy "
        "the recorded state they roll forward from, against the recorded crowd. Each cell is the "
        "Euclidean error (m, world frame) of the robot position it predicts against the "
        f"demonstration's recorded one at that moment and {ahead} ahead: the mean over "
        "demonstrations and moments per run, then mean ± sample std over runs (— where a method "
        "does not predict the current position: BC and Diffusion Policy predict displacements). "
        "The references need no model: the *blind mean path* is the mean training path of the "
        "same sub-scenario followed by time (it ignores the crowd, but it uses the scenario "
        "label, which no method gets), *constant velocity* extrapolates the recorded velocity, "
        "*stand still* stays put. A learned model that fits worse than the blind mean path has "
        "not learnt what its data can teach. docs/protocol.md, Fit to the demonstrations, "
        f"defines the measure; it took {num(obj.get('seconds')):.0f} s.\n\n"
    )
    tables = fit_tables(obj)  # first: it names a missing field of the file
    return head + intro + _fit_verdict(obj) + tables
