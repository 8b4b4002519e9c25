"""Table I (navigation in simulation) of ``paper_results.md``: ours as the paper formats it,
beside the paper's, with the reference rows (Kernel regression, Straight line), the
Demonstrations row, the extra rows and metrics, the guidelines' metrics, the per-scenario and
the failure tables; and the training of its policies (``training.json``).

:func:`sim_runs` is shared with the claim verdicts.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from socialnav_lib.core.results import DemonstrationsQuality, SimEval, Training
from socialnav_lib.core.stats import bold_set
from socialnav_lib.experiments.crowd_scaling import CROWD_METHODS
from socialnav_lib.report.common import (
    EXTRA_METHODS,
    EXTRA_METRIC_NAMES,
    GOAL_TOLERANCE,
    GUIDELINE_GROUPS,
    REFERENCE_ROWS,
    floats,
    guideline_tables,
    not_run,
    num,
    ordered,
    paper_only,
    side_by_side,
    summary_cells,
    typed,
)
from socialnav_lib.report.format import PaperTable, format_table
from socialnav_lib.world.metrics import NEAR_MISS

REFERENCE_NOTE = (
    "The Kernel regression row is a reference, not a method of the paper (docs/protocol.md, "
    "Kernel regression): the kernel-weighted mean of the training demonstrations' future robot "
    "positions given the time, the robot position and the crowd, with bandwidths picked on "
    "validation episodes; shown, not bolded, and not part of the paired tests. It knows what a "
    "deployable policy would not: it carries the whole training set (its parameter count is 0, "
    "it stores the demonstrations instead) and compares crowds slot by slot, which needs the "
    "same N and pedestrians whose slot identities are consistent with the demonstrations'.\n"
)
"""What the Kernel regression row is (printed under Table I when it is there)."""
STRAIGHT_LINE_NOTE = (
    "The Straight line row is a reference that ignores people (docs/protocol.md, Which metrics "
    "tell good from bad): it drives to the goal on the straight line at the speed the "
    "demonstrator would drive that configuration, as Table III's Straight line does at the "
    "recorded robot's. It is deterministic: one evaluation stands for every run (std 0); shown, "
    "not bolded, and not part of the paired tests or the claims.\n"
)
"""What the Straight line row is (printed under Table I when it is there)."""
REFERENCE_NOTES = dict(zip(REFERENCE_ROWS, (REFERENCE_NOTE, STRAIGHT_LINE_NOTE), strict=True))
"""Reference row -> its note under Table I."""


def sim_runs(results: Mapping) -> dict[str, dict[str, np.ndarray]] | None:
    """``sim_eval.json`` methods as {method: {metric: per-run values}}; None when not run."""
    if SimEval.FILE not in results:
        return None
    methods = typed(results, SimEval).methods
    return {
        m: {k: floats(v, f"sim_eval.json: methods.{m}.{k}") for k, v in metrics.items()}
        for m, metrics in methods.items()
    }


def _demo_row(results: Mapping) -> dict[str, float]:
    """The Demonstrations row (one value per metric, no std) from demonstrations_quality.json."""
    q = typed(results, DemonstrationsQuality)
    return {} if q is None else dict(q.overall)


def _demo_note(q: DemonstrationsQuality | None) -> str:
    """What the Demonstrations row is, and the demonstrator's quality check (docs/protocol.md,
    Demonstrations)."""
    if q is None:
        return not_run(DemonstrationsQuality.FILE, DemonstrationsQuality.STAGE)
    o = q.overall
    n, sec = q.get("n_demos", "?"), num(q.get("collection_seconds"))
    check = ", ".join(f"{k} {num(o[k]):.2f}" for k in ("success", "collisions", "izic") if k in o)
    stop = q.get("stop")
    ends = ""
    if stop:
        ends = (
            f" {stop['arrived']} of {n} end standing within {num(stop['radius']):g} m of their goal"
            f" (after {num(stop['mean_stop_time']):.1f} s on average; the largest final distance "
            f"is {num(stop['max_final_distance']):.2f} m) and are recorded on for "
            f"{num(stop['hold_time']):g} s with the robot standing there; each method trains on "
            'the hold picked for it ("Choices the paper leaves open"). The metrics score every '
            "episode up to the 0.75 m success radius."
        )
    return (
        f"The Demonstrations row: our demonstrator's {n} demonstrations, collected in {sec:.0f} s "
        "(one value per metric, not bolded). docs/protocol.md (Demonstrations) asks it to reach "
        f"every goal, never collide and rarely enter intimate zones: {check}.{ends}\n"
    )


def _table_i_ours(runs, demo: Mapping, paper: PaperTable) -> tuple[str, set]:
    """Our Table I (four methods, the reference rows and the Demonstrations row) and its bold
    cells (of the four methods only)."""
    rows = ordered(set(runs) & set(CROWD_METHODS))
    references = ordered(set(runs) & set(REFERENCE_ROWS))
    cells = summary_cells(runs, rows + references, paper.columns)
    bold = set()
    for c in paper.columns:
        table = {m: runs[m][c] for m in rows if c in runs[m]}
        bold |= {(m, c) for m in bold_set(table, paper.higher_is_better[c])}
    cells |= {("Demonstrations", c): (num(demo[c]), math.nan) for c in paper.columns if c in demo}
    return format_table(
        rows + references + (["Demonstrations"] if demo else []),
        paper.columns,
        cells,
        bold,
        paper.digits,
        row_label=paper.row_label,
        row_names=paper.row_names,
        column_names=paper.column_names,
    ), bold


def _approx(n: float) -> str:
    """A parameter count as the paper writes it: ``67M``, ``800K``."""
    return f"{n / 1e6:g}M" if n >= 1e6 else f"{n / 1e3:g}K"


def _params_latency(sim: SimEval, paper_params: Mapping[str, int]) -> str:
    counts, latency = sim.get("param_counts", {}), sim.get("latency_ms", {})
    lines = [
        "| Method | Parameters (ours) | Parameters (paper, approx.) | Planning latency (ms) |",
        "|:---|---:|---:|---:|",
    ]
    for m in ordered(set(counts) | set(latency)):
        n = f"{int(counts[m]):,}" if m in counts else "—"
        p = _approx(paper_params[m]) if m in paper_params else "—"
        ms = f"{float(latency[m]):.2f}" if m in latency else "—"
        lines.append(f"| {m} | {n} | {p} | {ms} |")
    return "\n".join(lines) + "\n"


def _per_scenario(sim: SimEval, demo_q: DemonstrationsQuality | None, paper: PaperTable) -> str:
    per = {m: dict(v) for m, v in sim.get("per_scenario", {}).items()}
    if demo_q is not None and demo_q.get("per_scenario") is not None:
        per["Demonstrations"] = dict(demo_q.per_scenario)
    methods = ordered(per, CROWD_METHODS + EXTRA_METHODS + REFERENCE_ROWS + ("Demonstrations",))
    scenarios = sorted({s for m in methods for s in per[m]}, key=int)
    rows = [(s, m) for s in scenarios for m in methods if s in per[m]]
    cells = {
        ((s, m), c): (num(per[m][s][c]), math.nan)
        for s, m in rows
        for c in paper.columns
        if c in per[m][s]
    }
    names = {(s, m): f"{s} / {m}" for s, m in rows}
    return format_table(
        rows,
        paper.columns,
        cells,
        digits=paper.digits,
        row_label="Scenario / method",
        row_names=names,
        column_names=paper.column_names,
    )


def _fewer_runs(runs: Mapping[str, Mapping[str, np.ndarray]]) -> str:
    """ " (k for A, B)": the methods evaluated on fewer runs than the most (the ablations,
    ``Profile.ablation_runs``), grouped by their number of runs; "" when every method has as
    many."""
    counts = {m: max(len(v) for v in metrics.values()) for m, metrics in runs.items()}
    most = max(counts.values(), default=0)
    fewer = sorted({n for n in counts.values() if n < most})
    parts = [f"{n} for {', '.join(m for m, k in counts.items() if k == n)}" for n in fewer]
    return f" ({'; '.join(parts)})" if parts else ""


def table_i_section(results: Mapping, paper: Mapping[str, PaperTable], paper_params) -> str:
    """Table I: ours as the paper formats it, side by side, parameters, extra rows, scenarios."""
    t = paper["table_I"]
    head = "## Table I: navigation in simulation\n\n"
    runs = sim_runs(results)
    if runs is None:
        return head + not_run(SimEval.FILE, SimEval.STAGE) + paper_only(t)
    sim = typed(results, SimEval)
    demo = _demo_row(results)
    ours, bold = _table_i_ours(runs, demo, t)
    n_runs, n_eps = sim.get("n_runs", "?"), sim.get("episodes_per_run", "?")
    out = [
        head,
        f"Ours: mean ± sample std over {n_runs} runs{_fewer_runs(runs)} of {n_eps} closed-loop "
        "episodes each. "
        "Bold per column: the best of the four methods and every method whose paired t-test "
        "against it has p > 0.05 (`stats.bold_set`), as in the paper.\n\n",
        ours,
        "\n" + _demo_note(typed(results, DemonstrationsQuality)),
    ]
    out += ["\n" + note for m, note in REFERENCE_NOTES.items() if m in runs]
    cells = summary_cells(runs, t.rows, t.columns)
    out += ["\n### Paper vs ours\n\n", side_by_side(t, cells, bold)]
    out += ["\n### Parameters and planning latency\n\n", _params_latency(sim, paper_params)]
    extra = ordered(set(runs) - set(CROWD_METHODS) - set(REFERENCE_ROWS))
    if extra:
        rows = (["GE+CNMP"] if "GE+CNMP" in runs else []) + extra
        out.append("\n### Extra rows (not in the paper; not bolded)\n\n")
        out.append(
            format_table(
                rows,
                t.columns,
                summary_cells(runs, rows, t.columns),
                digits=t.digits,
                row_label="Method",
                column_names=t.column_names,
            )
        )
    guidelines = {k for g in GUIDELINE_GROUPS.values() for k in g}
    more = sorted({k for m in runs.values() for k in m} - set(t.columns) - guidelines)
    if more:
        rows = ordered(runs)
        names = {k: EXTRA_METRIC_NAMES.get(k, k) for k in more}
        cells = summary_cells(runs, rows, more)
        cells |= {("Demonstrations", c): (num(demo[c]), math.nan) for c in more if c in demo}
        rows += ["Demonstrations"] if demo else []
        out.append("\n### Extra metrics (not in the paper)\n\n")
        out.append(
            format_table(rows, more, cells, digits=2, row_label="Method", column_names=names)
        )
    out += ["\n### The guidelines' metrics (not in the paper)\n\n"]
    out.append(guideline_tables(runs, ordered(runs), demo, "simulation_eval"))
    if sim.get("per_scenario"):
        out.append("\n### Per scenario (mean over runs)\n\n")
        out.append(_per_scenario(sim, typed(results, DemonstrationsQuality), t))
    if sim.get("failures"):
        out.append("\n### How the episodes failed (not in the paper)\n\n")
        out.append(_failures(sim.failures))
    return "".join(out)


def _failures(failures: Mapping[str, Mapping]) -> str:
    """Table of ``evaluation.failure_analysis`` per method (over all runs' episodes)."""
    scenarios = sorted({s for f in failures.values() for s in f["per_scenario"]}, key=int)
    lines = [
        "Unsuccessful episodes over all runs: how many, in which scenario, the median of their"
        f" closest approach to the goal, and the near misses (closest approach below {NEAR_MISS:g}"
        f" m: the robot came near the goal but never within the {GOAL_TOLERANCE:g} m success"
        " radius).\n",
        "| Method | Failures | "
        + " | ".join(f"Scenario {s}" for s in scenarios)
        + " | Closest approach to the goal (median, m) | Near misses |",
        "|:---|---:|" + "---:|" * len(scenarios) + "---:|---:|",
    ]
    for name in ordered(failures):
        f = failures[name]
        closest = f["closest_goal_approach_median"]
        cells = [
            f"{f['n_failures']} of {f['n_episodes']}",
            *(str(f["per_scenario"].get(s, 0)) for s in scenarios),
            "—" if closest is None else f"{closest:.2f}",
            str(f["near_misses"]),
        ]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def training_table(summary: Training | Mapping) -> str:
    """Markdown table of ``training.training_summary`` (``training.json`` or its JSON object):
    the hold time of the demonstrations, parameters, mean seconds and validation loss (— for a
    model without one, Kernel regression), the mean best step against the steps trained, and
    how many runs kept their last check (a sign that longer training would still lower the
    validation loss)."""
    lines = [
        "| Method | Hold (s) | Parameters | Train time per run (s) | Best validation loss (mean "
        "over runs) | Best step / steps (mean) | Runs best at the last check |",
        "|:---|---:|---:|---:|---:|---:|---:|",
    ]
    for name, m in Training.partial(summary).methods.items():
        loss = np.mean([np.nan if v is None else v for v in m["best_val_loss"]])
        steps = m.get("steps") or [None] * len(m["best_step"])
        if any(s is None for s in steps):
            best, last = f"{np.mean(m['best_step']):.0f} / —", "—"
        else:
            best = f"{np.mean(m['best_step']):.0f} / {np.mean(steps):.0f}"
            at_last = sum(b == s for b, s in zip(m["best_step"], steps, strict=True))
            last = f"{at_last} of {len(steps)}"
        holds = sorted({h for h in m.get("hold", []) if h is not None})
        hold = ", ".join(f"{h:g}" for h in holds) or "—"
        lines.append(
            f"| {name} | {hold} | {int(m['parameter_count'][0]):,} | {np.mean(m['seconds']):.1f}"
            f" | {'—' if np.isnan(loss) else f'{loss:.4f}'} | {best} | {last} |"
        )
    return "\n".join(lines) + "\n"


def training_section(results: Mapping) -> str:
    """How the policies of Table I were trained (``training.json``): :func:`training_table`."""
    head = "## Training of the Table I policies\n\n"
    if Training.FILE not in results:
        return head + not_run(Training.FILE, Training.STAGE)
    intro = (
        "Per method, over its runs: the model selected is the one of lowest validation loss"
        " (checked every epoch, or every `eval_every` CNMP iterations); where it is the last"
        " check, longer training would likely still have helped.\n\n"
    )
    return head + intro + training_table(results[Training.FILE])


QUALITY_KEYS = ("izic", "pzic", "mdtp", "collisions", "navigation_time", "success")
"""The six metrics of the paper's Table I, in its column order (:func:`quality_table`)."""


def quality_table(q: DemonstrationsQuality | Mapping) -> str:
    """Markdown table of ``demonstrations_quality.json`` (``dataset.quality``; the file or its
    JSON object): Table I's six metrics, one row per scenario and one overall (single values:
    the demonstrations are one run)."""
    q = DemonstrationsQuality.partial(q)
    rows = {f"scenario {s}": row for s, row in q.per_scenario.items()} | {"all": q.overall}
    cells = {(r, k): (row[k], float("nan")) for r, row in rows.items() for k in QUALITY_KEYS}
    names = {"izic": "IZIC", "pzic": "PZIC", "mdtp": "MDTP (m)", "collisions": "Collisions"}
    names |= {"navigation_time": "Navigation Time (s)", "success": "Success Rate (%)"}
    return format_table(list(rows), QUALITY_KEYS, cells, row_label=q.method, column_names=names)
