"""Tables I-III and the t-SNE numbers of ``paper_results.md``: ours, and ours beside the paper's.

Each ``*_section`` function takes the parsed results files (``{file name: JSON object}``, see
:func:`socialnav_lib.report.build.load_results`) and the paper's tables
(:func:`socialnav_lib.core.stats.load_paper_reference`) and returns one markdown section. A missing
results file gives a "not run yet" line instead of a table; a real-world file older than
:data:`RESULTS_FORMAT` gives a line asking to rerun the stage. The accessors (:func:`sim_runs`,
:func:`ablation_runs`, :func:`real_world_runs`) are shared with the claim verdicts.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from socialnav_lib.core.stats import (
    PaperTable,
    bold_if_significant,
    bold_set,
    format_cell,
    format_table,
    interval_sign,
    paired_ttest,
    summarise,
)
from socialnav_lib.experiments.fit import BLIND_MEAN_PATH, REFERENCES
from socialnav_lib.world.metrics import GUIDELINES, MOTION, NEAR_MISS
from socialnav_lib.world.records import Thresholds

GOAL_TOLERANCE = Thresholds().goal_tolerance
"""Success radius [m] named in the failure table (the records' default threshold)."""
MAIN_METHODS = ("BC", "Diffusion Policy", "GE+BC", "GE+CNMP")
"""Table I's methods, in the paper's order; only these take part in the bolding."""
EXTRA_METHODS = (
    "GE+CNMP (plain mean)",
    "GE+CNMP (anchored)",
    "GE+CNMP (lambda=0)",
    "CNMP (raw states)",
)
"""Our extra rows (ablations of GE+CNMP, not in the paper): the other anchoring of its mean
path than the one picked on validation, no state loss, raw states."""
REFERENCE_METHODS = ("Kernel regression", "Straight line")
"""Reference rows (not methods of the paper): shown in our Table I beside the Demonstrations
row, never bolded and never part of the paired tests or the claims."""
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
REFERENCE_NOTES = {"Kernel regression": REFERENCE_NOTE, "Straight line": STRAIGHT_LINE_NOTE}
"""Reference row -> its note under Table I."""
TABLE_II_LAYERS = {"gcn": "GCNConv", "gatv2": "GATv2Conv", "transformer": "TransformerConv"}
"""Layer key in ``gfae_ablation.json`` -> Table II row."""
TABLE_II_POOLINGS = ("mean", "max", "attention")
"""Pooling keys, Table II's columns."""
TABLE_III_DATASETS = {
    "navwareset": "NavWareSet (15 compliant scenes, 5 folds by scene)",
    "eth_ucy": "ETH/UCY (5 scenes, leave one scene out)",
}
"""Real-world dataset key (``real_world_<key>.json``) -> name printed (Table III)."""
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


def field(obj: Mapping, key: str, where: str):
    """``obj[key]``; ValueError naming the file/field when it is missing."""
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
    names, first: Sequence[str] = MAIN_METHODS + EXTRA_METHODS + REFERENCE_METHODS
) -> list[str]:
    """``names`` with those in ``first`` first (in that order), then the rest sorted."""
    names = set(names)
    return [m for m in first if m in names] + sorted(names - set(first))


def _cells(runs: Mapping[str, Mapping[str, np.ndarray]], rows, cols) -> dict:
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


def _paper_only(paper: PaperTable, col_label: str = "Metric") -> str:
    """The paper's numbers, with our column empty (a stage not run yet)."""
    return "\nThe paper's numbers:\n\n" + side_by_side(paper, {}, set(), col_label)


# --- Table I ---------------------------------------------------------------------------------


def sim_runs(results: Mapping) -> dict[str, dict[str, np.ndarray]] | None:
    """``sim_eval.json`` methods as {method: {metric: per-run values}}; None when not run."""
    if "sim_eval.json" not in results:
        return None
    methods = field(results["sim_eval.json"], "methods", "sim_eval.json")
    return {
        m: {k: floats(v, f"sim_eval.json: methods.{m}.{k}") for k, v in metrics.items()}
        for m, metrics in methods.items()
    }


def _demo_row(results: Mapping) -> dict[str, float]:
    """The Demonstrations row (one value per metric, no std) from demonstrations_quality.json."""
    q = results.get("demonstrations_quality.json")
    return {} if q is None else dict(field(q, "overall", "demonstrations_quality.json"))


def _demo_note(q: Mapping | None) -> str:
    """What the Demonstrations row is, and the demonstrator's quality check (docs/protocol.md,
    Demonstrations)."""
    if q is None:
        return not_run("demonstrations_quality.json", "demonstrations")
    o = field(q, "overall", "demonstrations_quality.json")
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
    rows = ordered(set(runs) & set(MAIN_METHODS))
    references = ordered(set(runs) & set(REFERENCE_METHODS))
    cells = _cells(runs, rows + references, paper.columns)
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


def _params_latency(sim: Mapping, paper_params: Mapping[str, int]) -> str:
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


def _per_scenario(sim: Mapping, demo_q: Mapping | None, paper: PaperTable) -> str:
    per = {m: dict(v) for m, v in sim.get("per_scenario", {}).items()}
    if demo_q is not None and "per_scenario" in demo_q:
        per["Demonstrations"] = dict(demo_q["per_scenario"])
    methods = ordered(per, MAIN_METHODS + EXTRA_METHODS + REFERENCE_METHODS + ("Demonstrations",))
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


def table_i_section(results: Mapping, paper: Mapping[str, PaperTable], paper_params) -> str:
    """Table I: ours as the paper formats it, side by side, parameters, extra rows, scenarios."""
    t = paper["table_I"]
    head = "## Table I: navigation in simulation\n\n"
    runs = sim_runs(results)
    if runs is None:
        return head + not_run("sim_eval.json", "simulation_eval") + _paper_only(t)
    sim = results["sim_eval.json"]
    demo = _demo_row(results)
    ours, bold = _table_i_ours(runs, demo, t)
    n_runs, n_eps = sim.get("n_runs", "?"), sim.get("episodes_per_run", "?")
    out = [
        head,
        f"Ours: mean ± sample std over {n_runs} runs of {n_eps} closed-loop episodes each. "
        "Bold per column: the best of the four methods and every method whose paired t-test "
        "against it has p > 0.05 (`stats.bold_set`), as in the paper.\n\n",
        ours,
        "\n" + _demo_note(results.get("demonstrations_quality.json")),
    ]
    out += ["\n" + note for m, note in REFERENCE_NOTES.items() if m in runs]
    cells = _cells(runs, t.rows, t.columns)
    out += ["\n### Paper vs ours\n\n", side_by_side(t, cells, bold)]
    out += ["\n### Parameters and planning latency\n\n", _params_latency(sim, paper_params)]
    extra = ordered(set(runs) - set(MAIN_METHODS) - set(REFERENCE_METHODS))
    if extra:
        rows = (["GE+CNMP"] if "GE+CNMP" in runs else []) + extra
        out.append("\n### Extra rows (not in the paper; not bolded)\n\n")
        out.append(
            format_table(
                rows,
                t.columns,
                _cells(runs, rows, t.columns),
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
        cells = _cells(runs, rows, more)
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
        out.append(_per_scenario(sim, results.get("demonstrations_quality.json"), t))
    if sim.get("failures"):
        out.append("\n### How the episodes failed (not in the paper)\n\n")
        out.append(_failures(sim["failures"]))
    return "".join(out)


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
        for (r, c), cell in _cells(runs, rows, cols).items():
            digits = GUIDELINE_DIGITS.get(c, 2)
            bounds = (intervals or {}).get(r, {}).get(c)
            texts[(r, c)] = format_cell(*cell, digits) + _interval(bounds, digits)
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


# --- Table II --------------------------------------------------------------------------------


def ablation_runs(results: Mapping) -> dict[tuple[str, str], np.ndarray] | None:
    """``gfae_ablation.json`` as {(Table II row, pooling): per-run test MSE}; None when not run."""
    if "gfae_ablation.json" not in results:
        return None
    out = {}
    for key, values in field(results["gfae_ablation.json"], "runs", "gfae_ablation.json").items():
        layer, _, pooling = key.partition("/")
        if layer not in TABLE_II_LAYERS or pooling not in TABLE_II_POOLINGS:
            raise ValueError(
                f"gfae_ablation.json: runs.{key}: expected '<layer>/<pooling>' with layer in "
                f"{', '.join(TABLE_II_LAYERS)} and pooling in {', '.join(TABLE_II_POOLINGS)}"
            )
        out[(TABLE_II_LAYERS[layer], pooling)] = floats(values, f"gfae_ablation.json: runs.{key}")
    return out


def training_table(summary: Mapping) -> str:
    """Markdown table of ``training.training_summary``: the hold time of the demonstrations,
    parameters, mean seconds and validation loss (— for a model without one, Kernel
    regression), the mean best step against the steps trained,
    and how many runs kept their last check (a sign that longer training would still lower the
    validation loss)."""
    lines = [
        "| Method | Hold (s) | Parameters | Train time per run (s) | Best validation loss (mean "
        "over runs) | Best step / steps (mean) | Runs best at the last check |",
        "|:---|---:|---:|---:|---:|---:|---:|",
    ]
    for name, m in summary["methods"].items():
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
    if "training.json" not in results:
        return head + not_run("training.json", "train_policies")
    intro = (
        "Per method, over its runs: the model selected is the one of lowest validation loss"
        " (checked every epoch, or every `eval_every` CNMP iterations); where it is the last"
        " check, longer training would likely still have helped.\n\n"
    )
    return head + intro + training_table(results["training.json"])


def table_ii(summary: Mapping, digits: int = 5) -> str:
    """Table II of ``gfae_ablation.json``'s ``summary`` as markdown, mean ± sample std over
    runs with ``digits`` decimals (:func:`table_ii_section` prints the paper's 3, too few for
    MSEs of about 1e-3), bold over all 9 cells by ``stats.bold_set`` (the lowest and every cell
    whose paired t-test against it has p > 0.05), as the paper."""
    runs = ablation_runs({"gfae_ablation.json": summary})  # {(row, pooling): MSEs}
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
    runs = ablation_runs(results)
    if runs is None:
        return head + not_run("gfae_ablation.json", "gfae_ablation") + _paper_only(t, "Pooling")
    bold = bold_set(runs, higher_is_better=False)
    cells = {k: summarise(v) for k, v in runs.items()}
    seconds = results["gfae_ablation.json"].get("seconds")
    took = f" The ablation took {float(seconds):.0f} s." if seconds is not None else ""
    table = format_table(
        t.rows, t.columns, cells, bold, t.digits, row_label=t.row_label, column_names=t.column_names
    )
    return (
        f"{head}Ours: mean ± sample std over runs; bold over all 9 cells: the lowest and every "
        f"configuration whose paired t-test against it has p > 0.05, as in the paper.{took}\n\n"
        f"{table}\n### Paper vs ours\n\n{side_by_side(t, cells, bold, 'Pooling')}"
    )


# --- t-SNE -----------------------------------------------------------------------------------


def tsne_section(results: Mapping) -> str:
    """Fig. 5 made numbers: silhouette and k-NN scenario accuracy in the raw and GFAE spaces,
    then the clustering tests that can fail (:func:`tsne_tests_table`) that claim 4 follows."""
    head = "## t-SNE (Fig. 5)\n\n"
    if "tsne.json" not in results:
        return head + not_run("tsne.json", "embeddings_tsne")
    r = results["tsne.json"]
    lines = [
        "The paper shows this only as a picture (states cluster by scenario in the GFAE space, "
        "not in the raw space). Scores of the scenario labels in each space (not of the 2-D "
        "t-SNE map):\n",
        "| Space | Silhouette | k-NN scenario accuracy | Chance (majority class) |",
        "|:---|---:|---:|---:|",
    ]
    for key, name in (("raw", "Raw padded states"), ("gfae", "GFAE embedding z")):
        s = field(r, key, "tsne.json")
        vals = [float(field(s, k, f"tsne.json: {key}")) for k in ("silhouette", "knn_accuracy")]
        chance = float(field(s, "chance", f"tsne.json: {key}"))
        lines.append(f"| {name} | {vals[0]:.3f} | {vals[1]:.3f} | {chance:.3f} |")
    out = [head + "\n".join(lines) + "\n", "\n### Clustering tests that can fail (claim 4)\n\n"]
    problem = tsne_tests_problem(results)
    if problem is not None:
        return "".join(out) + problem
    tests = r["tests"]
    out.append(
        "Both scores above saturate: the sub-scenario layouts are nearly fixed and the "
        "pedestrian slots keep their roles across crowd sizes. Here a state's k nearest "
        f"neighbours (k = {tests.get('k', '?')}) come only from demonstrations of another "
        "crowd size N (cross-N k-NN accuracy), and the pedestrian slots are also shuffled once "
        "per demonstration (what a tracker's ids would give; the GFAE is fed that order). "
        f"{tests.get('n_states', '?')} states of {tests.get('n_demos', '?')} demonstrations; "
        "a score is the mean over the states (the GFAE's also over its runs: "
        f"{tests.get('runs', {}).get('full', '?')} in the full space, "
        f"{tests.get('runs', {}).get('tsne2d', '?')} on the 2-D map, whose t-SNE takes tens "
        "of seconds); [bootstrap 95 % interval] resampling whole demonstrations (and the "
        "GFAE's runs), the same demonstrations for both spaces. Chance (majority class): "
        f"{num(tests.get('chance')):.3f}. Difference: `stats.interval_sign` of GFAE − raw "
        "(no difference where the interval holds 0).\n\n"
    )
    out.append(tsne_tests_table(tests))
    return "".join(out)


TSNE_TEST_NAMES = {"cross_n_knn": "Cross-N k-NN accuracy", "silhouette": "Silhouette"}
"""The clustering tests of ``tsne.json`` (``clustering.TESTS``) as printed."""
TSNE_VIEW_NAMES = {"full": "full space", "tsne2d": "2-D t-SNE map"}
"""The views of the tests (``clustering.VIEWS``) as printed."""
TSNE_ORDERS = ("recorded", "shuffled")
"""The slot orders of the tests (``clustering.ORDERS``)."""
TSNE_FORMAT = 2
"""The format of ``tsne.json`` with the clustering tests (``embeddings.TSNE_FORMAT``)."""


def tsne_tests_problem(results: Mapping) -> str | None:
    """Why ``tsne.json`` has no clustering tests, as a markdown line (missing, or format 1,
    older than the tests); None when it has them. ValueError for an unknown format."""
    if "tsne.json" not in results:
        return not_run("tsne.json", "embeddings_tsne")
    obj = results["tsne.json"]
    fmt = obj.get("format", 1)
    if fmt == TSNE_FORMAT:
        field(obj, "tests", "tsne.json")
        return None
    if fmt == 1:
        return (
            "*Not run yet*: `data/results/tsne.json` is format 1, older than the clustering "
            f"tests (format {TSNE_FORMAT}); rerun the stage `embeddings_tsne`.\n"
        )
    raise ValueError(f"tsne.json: format: expected 1 or {TSNE_FORMAT}, got {fmt!r}")


def tsne_test_cells(tests: Mapping) -> dict[tuple[str, str, str], dict]:
    """{(test, view, order): cell} of ``tsne.json``'s ``tests.scores``, every test, view and
    order present, each cell with ``raw``, ``gfae`` and ``difference``, each with a ``value``
    and a two-number ``interval``; ValueError naming the missing field."""
    scores = field(tests, "scores", "tsne.json: tests")
    out = {}
    for test in TSNE_TEST_NAMES:
        for view in TSNE_VIEW_NAMES:
            for order in TSNE_ORDERS:
                where = f"tsne.json: tests.scores.{test}.{view}"
                cell = field(field(field(scores, test, where), view, where), order, where)
                for part in ("raw", "gfae", "difference"):
                    score = field(cell, part, f"{where}.{order}")
                    field(score, "value", f"{where}.{order}.{part}")
                    if len(field(score, "interval", f"{where}.{order}.{part}")) != 2:
                        raise ValueError(f"{where}.{order}.{part}.interval: expected [lo, hi]")
                out[(test, view, order)] = cell
    return out


def _with_interval(score: Mapping) -> str:
    return f"{num(score['value']):.3f}{_interval(score['interval'], 3)}"


def tsne_tests_table(tests: Mapping) -> str:
    """Markdown table of the clustering tests (``clustering.clustering_tests``): per test,
    view and slot order, the raw and the GFAE score and GFAE − raw, each with its bootstrap
    interval, the GFAE's per-run scores, and ``stats.interval_sign`` of the difference."""
    lines = [
        "| Test | View | Slots | Raw | GFAE | GFAE per run | GFAE − raw | Difference |",
        "|:---|:---|:---|---:|---:|:---|---:|:---|",
    ]
    for (test, view, order), cell in tsne_test_cells(tests).items():
        runs = ", ".join(f"{num(x):.3f}" for x in cell["gfae"].get("runs", []))
        diff = cell["difference"]
        lo, hi = (signed(num(x), 3) for x in diff["interval"])
        sign = interval_sign(diff["interval"])
        lines.append(
            f"| {TSNE_TEST_NAMES[test]} | {TSNE_VIEW_NAMES[view]} | {order} | "
            f"{_with_interval(cell['raw'])} | {_with_interval(cell['gfae'])} | {runs} | "
            f"{signed(num(diff['value']), 3)} [{lo}, {hi}] | "
            f"{sign if sign == 'no difference' else 'GFAE ' + sign} |"
        )
    return "\n".join(lines) + "\n"


TSNE_SPACES = {
    "raw": "Raw padded states (full-dim)",
    "gfae": "GFAE z (full-dim)",
    "raw_tsne2d": "Raw states, 2-D t-SNE",
    "gfae_tsne2d": "GFAE z, 2-D t-SNE",
}
"""The spaces of ``tsne.json`` (``embeddings.tsne_analysis``) and their names in
:func:`tsne_table`."""


def tsne_table(scores: Mapping) -> str:
    """Markdown table of ``tsne.json`` (``embeddings.tsne_analysis``'s scores): silhouette,
    k-NN scenario accuracy (with folds over states and over demonstrations) and chance, in the
    full-dimensional and the 2-D t-SNE spaces; ``n/a`` for a NaN score."""
    lines = [
        "| Space | Silhouette | k-NN scenario accuracy | k-NN, other demos only | Chance |",
        "|:---|---:|---:|---:|---:|",
    ]
    for key, name in TSNE_SPACES.items():
        s = field(scores, key, "tsne.json")
        cells = [s["silhouette"], s["knn_accuracy"], s["knn_accuracy_by_demo"], s["chance"]]
        lines.append(f"| {name} | " + " | ".join(_score(c) for c in cells) + " |")
    return "\n".join(lines) + "\n"


def _score(x: float) -> str:
    return "n/a" if math.isnan(x) else f"{x:.3f}"


# --- the demonstrations' quality -------------------------------------------------------------

QUALITY_KEYS = ("izic", "pzic", "mdtp", "collisions", "navigation_time", "success")
"""The six metrics of the paper's Table I, in its column order (:func:`quality_table`)."""


def quality_table(q: Mapping) -> str:
    """Markdown table of ``demonstrations_quality.json`` (``dataset.quality``): Table I's six
    metrics, one row per scenario and one overall (single values: the demonstrations are one
    run)."""
    rows = {f"scenario {s}": row for s, row in q["per_scenario"].items()} | {"all": q["overall"]}
    cells = {(r, k): (row[k], float("nan")) for r, row in rows.items() for k in QUALITY_KEYS}
    names = {"izic": "IZIC", "pzic": "PZIC", "mdtp": "MDTP (m)", "collisions": "Collisions"}
    names |= {"navigation_time": "Navigation Time (s)", "success": "Success Rate (%)"}
    return format_table(list(rows), QUALITY_KEYS, cells, row_label=q["method"], column_names=names)


# --- Table III -------------------------------------------------------------------------------

RESULTS_FORMAT = 2
"""Format of ``real_world_<dataset>.json`` that Table III reads: runs are folds by scene
(issue 12). Format 1 (runs with random seeds on one scene) has no ``format`` field."""
INTERVAL_OF = "mean over runs"
"""``interval_of`` of a ``real_world_<dataset>.json`` whose ``intervals`` are those of the mean
over runs (``real_world_results.INTERVAL_OF``); older files' intervals are of the pooled windows'
mean, another statistic than the cell's, and are not shown."""
TABLE_III_METRICS = (
    "mdtp",
    "collisions",
    "success",
    "pzic",
    "izic",
    "navigation_time",
    "path_length",
)
"""Our Table III's columns: the paper's three, then Table I's other metrics and the path length."""
ROW_NOTES = {
    "BC": "trained on each run's training scenes",
    "GE+CNMP": "trained on each run's training scenes",
    "Straight line": "drives the straight line to the goal at the recorded robot's mean speed, "
    "ignoring the people",
    "Stand still": "stays at its start: the floor of collisions that the replayed people, who "
    "do not react, cause on their own",
    "Ground Truth": "the recorded (compliant) robot",
    "Ground Truth, non-compliant": "the recorded non-compliant robot in the same scenarios "
    "(NavWareSet only)",
}
"""What each row of Table III is (printed under the section's heading)."""


@dataclass(frozen=True)
class Metric:
    """One column of our Table III."""

    name: str
    """Header, with unit."""
    higher_is_better: bool | None
    """The paper's arrow; None where the paper gives none (never bold)."""
    digits: int
    """Decimals printed."""


def table_iii_metrics(paper: Mapping[str, PaperTable]) -> dict[str, Metric]:
    """Our Table III's columns (:data:`TABLE_III_METRICS`): header, direction and digits from the
    paper's Table III, else its Table I; the path length, in neither, has no direction."""
    out = {}
    for k in TABLE_III_METRICS:
        t = next((t for t in (paper["table_III"], paper["table_I"]) if k in t.columns), None)
        out[k] = (
            Metric(EXTRA_METRIC_NAMES[k], None, 2)
            if t is None
            else Metric(t.column_names[k], t.higher_is_better[k], t.digits[k])
        )
    return out


def real_world_problem(results: Mapping, dataset: str) -> str | None:
    """Why ``real_world_<dataset>.json`` gives no Table III, as a markdown line: the file is
    missing, or it is format 1 (older than the folds by scene); None for a format-2 file.
    ValueError naming the file and field for any other format."""
    name = f"real_world_{dataset}.json"
    if name not in results:
        return not_run(name, "real_world")
    fmt = results[name].get("format", 1)
    if fmt == RESULTS_FORMAT:
        return None
    if fmt == 1:
        return (
            f"*Old results*: `data/results/{name}` is format 1 (runs with random seeds on one "
            f"scene); Table III needs format {RESULTS_FORMAT} (folds by scene): rerun the "
            "stage `real_world` (`python -m socialnav_lib.pipeline --only real_world`).\n"
        )
    raise ValueError(f"{name}: format: expected 1 or {RESULTS_FORMAT}, got {fmt!r}")


def real_world_runs(results: Mapping, dataset: str) -> dict[str, dict[str, np.ndarray]] | None:
    """``real_world_<dataset>.json`` methods as {row: {metric: per-run}}; None when not run."""
    name = f"real_world_{dataset}.json"
    if name not in results:
        return None
    methods = field(results[name], "methods", name)
    return {
        m: {k: floats(v, f"{name}: methods.{m}.{k}") for k, v in metrics.items()}
        for m, metrics in methods.items()
    }


def _interval(interval, digits: int) -> str:
    """`` [lo, hi]`` of a bootstrap interval; empty where it is missing or null."""
    lo, hi = (num(x) for x in interval) if interval else (math.nan, math.nan)
    return "" if math.isnan(lo) or math.isnan(hi) else f" [{lo:.{digits}f}, {hi:.{digits}f}]"


def table_iii_markdown(
    runs: Mapping,
    t: PaperTable,
    rows: Sequence[str] | None = None,
    metrics: Mapping[str, Metric] | None = None,
    intervals: Mapping | None = None,
) -> tuple[str, dict, set]:
    """One dataset's Table III from per-run values ``runs[row][metric]``: the markdown, the
    (mean, std) cells and the bold set. A cell is mean ± sample std over runs, then the bootstrap
    95 % interval ``intervals[row][metric]`` where given; bold only where the better of BC and
    GE+CNMP (``t.compared_rows``) is significantly better (paired t-test over runs, p < 0.05;
    ``stats.bold_if_significant``), on a metric with a direction. ``rows`` default to the
    paper's rows, ``metrics`` to its columns."""
    rows = list(t.rows if rows is None else rows)
    if metrics is None:
        metrics = {
            c: Metric(t.column_names[c], t.higher_is_better[c], t.digits[c]) for c in t.columns
        }
    bold = set()
    for c, m in metrics.items():
        if m.higher_is_better is not None:
            table = {r: runs[r][c] for r in t.compared_rows if r in runs and c in runs[r]}
            bold |= {(r, c) for r in bold_if_significant(table, m.higher_is_better)}
    cells = _cells(runs, rows, metrics)
    intervals = intervals or {}
    texts = {
        (r, c): format_cell(*cell, metrics[c].digits, (r, c) in bold)
        + _interval(intervals.get(r, {}).get(c), metrics[c].digits)
        for (r, c), cell in cells.items()
    }
    text = format_table(
        rows,
        list(metrics),
        texts,
        row_label=t.row_label,
        row_names=t.row_names,
        column_names={c: m.name for c, m in metrics.items()},
    )
    return text, cells, bold


def _protocol(obj: Mapping, name: str) -> str:
    """The paragraph of a format-2 file's protocol: its ``rules`` and ``robots``."""
    rules = field(obj, "rules", name)
    r = {
        k: num(field(rules, k, f"{name}: rules"))
        for k in (
            "window_length",
            "rate",
            "stride",
            "min_travel",
            "personal_zone",
            "time_limit",
            "n_crowd",
            "crowd_radius",
        )
    }
    limits = "; ".join(
        f"{robot} v_max {num(field(v, 'v_max', f'{name}: robots.{robot}')):.2f} m/s, a_max "
        f"{num(field(v, 'a_max', f'{name}: robots.{robot}')):.2f} m/s²"
        for robot, v in sorted(field(obj, "robots", name).items())
    )
    folds = str(field(rules, "folds", f"{name}: rules")).rstrip(".")
    return (
        f"Protocol: windows of {r['window_length']:g} s at {r['rate']:g} Hz, starting "
        f"{r['stride']:g} s apart, with the nearest {r['n_crowd']:g} people within "
        f"{r['crowd_radius']:g} m as the crowd; kept where the recorded ego's start-goal distance "
        f"is at least {r['min_travel']:g} m. Test windows are interaction windows only: someone "
        f"enters the personal zone (d < {r['personal_zone']:g} m) of a robot driving the "
        "straight line to the goal at the recorded ego's mean speed. A replay ends on the goal "
        f"(within {GOAL_TOLERANCE:g} m) or after {r['time_limit']:g} s. The simulated robot has "
        f"the limits of the one that drove the window: {limits}. Folds: {folds}.\n"
    )


def _folds_table(obj: Mapping, name: str) -> str:
    """Table of a format-2 file's ``folds``: run, test scenes, window counts (reference windows
    only where some fold has them)."""
    folds, where = field(obj, "folds", name), f"{name}: folds"
    keys = ["n_train", "n_val", "n_test", "n_reference"]
    if not any(int(field(f, "n_reference", where)) for f in folds):
        keys.pop()
    heads = ["Train", "Val", "Test", "Reference (Ground Truth, non-compliant)"][: len(keys)]
    lines = [
        "| Run | Test scenes | " + " | ".join(heads) + " |",
        "|---:|:---|" + "---:|" * len(keys),
    ]
    for f in folds:
        scenes = ", ".join(str(s) for s in field(f, "test_scenes", where))
        counts = " | ".join(str(int(field(f, k, where))) for k in keys)
        lines.append(f"| {field(f, 'run', where)} | {scenes} | {counts} |")
    return "\n".join(lines) + "\n"


def _scenes_table(obj: Mapping, name: str) -> str:
    """Table of a format-2 file's ``scenes``: per scene its robot, scenario and behaviour (where
    the data have them), its kept windows and the interaction windows among them."""
    scenes, where = field(obj, "scenes", name), f"{name}: scenes"
    lines = [
        "| Scene | Robot | Scenario | Compliant | Kept windows | Interaction windows |",
        "|:---|:---|:---|:---|---:|---:|",
    ]
    for scene, s in scenes.items():
        compliant = {True: "yes", False: "no", None: "-"}[s.get("compliant")]
        lines.append(
            f"| {scene} | {field(s, 'robot', where)} | {s.get('scenario') or '-'} | {compliant} "
            f"| {int(field(s, 'kept', where))} | {int(field(s, 'interaction', where))} |"
        )
    return "\n".join(lines) + "\n"


def ground_truth_check(obj: Mapping, metrics: Mapping[str, Metric], name: str) -> list[str]:
    """Sentences of a format-2 file's ``ground_truth_check`` (NavWareSet): per metric (MDTP,
    PZIC) the compliant and the non-compliant Ground Truth, their difference with its bootstrap
    95 % interval and whether the compliant one scores better (``better``: the interval wholly
    on the good side), then whether the metrics tell the two apart."""
    check, lines, apart = field(obj, "ground_truth_check", name), [], []
    for k in ("mdtp", "pzic"):
        c, m = field(check, k, f"{name}: ground_truth_check"), metrics[k]
        where = f"{name}: ground_truth_check.{k}"
        lo, hi = (num(x) for x in field(c, "interval", where))
        sign = 1.0 if m.higher_is_better else -1.0
        if field(c, "better", where):
            verdict = "the compliant robot scores better"
            apart.append(m.name)
        elif max(sign * lo, sign * hi) < 0:
            verdict = "the compliant robot scores worse (the interval wholly on the wrong side)"
        else:
            verdict = "not told apart (the interval reaches 0)"
        d = m.digits
        lines.append(
            f"{m.name}: compliant {num(field(c, 'compliant', where)):.{d}f}, non-compliant "
            f"{num(field(c, 'non_compliant', where)):.{d}f}, difference "
            f"{signed(num(field(c, 'difference', where)), d)} [{signed(lo, d)}, {signed(hi, d)}]:"
            f" {verdict}"
        )
    told = (
        f"on {' and '.join(apart)}"
        if len(apart) == 2
        else f"on {apart[0]} only"
        if apart
        else "on neither MDTP nor PZIC"
    )
    return lines + [f"the metrics tell the compliant robot from the non-compliant one {told}"]


def table_iii_dataset(obj: Mapping, dataset: str, paper: Mapping[str, PaperTable]) -> str:
    """One dataset's part of the Table III section from its format-2 results ``obj``: protocol,
    folds, Table III with intervals, the paper's SCAND numbers beside, the ground-truth check.
    Intervals of another statistic than the mean over runs (a file without
    ``interval_of`` = :data:`INTERVAL_OF`) are left out, with a line asking to rerun the stage."""
    name, t = f"real_world_{dataset}.json", paper["table_III"]
    rows = [str(r) for r in field(obj, "rows", name)]
    runs = real_world_runs({name: obj}, dataset)
    for r in rows:
        field(runs, r, f"{name}: methods")
    metrics = table_iii_metrics(paper)
    intervals = field(obj, "intervals", name) if obj.get("interval_of") == INTERVAL_OF else None
    text, cells, bold = table_iii_markdown(runs, t, rows, metrics, intervals)
    n_runs, n = obj.get("n_runs", "?"), obj.get("n_test_windows", "?")
    brackets = (
        "[bootstrap 95 % interval of the mean over runs, each run's test windows resampled "
        "within the run]"
        if intervals is not None
        else "(*old intervals left out*: this file's intervals are of the pooled test windows' "
        "mean, not of the mean over runs; rerun the stage `real_world`, "
        "`python -m socialnav_lib.pipeline --only real_world`; it reuses its cached models and "
        "replays)"
    )
    out = [
        _protocol(obj, name),
        "\nFolds (windows per split):\n\n",
        _folds_table(obj, name),
        "\n<details><summary>Windows per scene (kept, and interaction windows among them)"
        "</summary>\n\n",
        _scenes_table(obj, name),
        "\n</details>\n",
        f"\nTable III: {n} test windows over {n_runs} runs; mean ± std over runs {brackets}.\n\n",
        text,
        "\nPaper (SCAND) vs ours:\n\n",
        side_by_side(t, cells, bold),
        f"\nThe guidelines' metrics (mean ± std over runs {brackets}):\n\n",
        guideline_tables(runs, rows, None, "real_world", intervals),
    ]
    if "ground_truth_check" in obj:
        out.append(
            "\nGround-truth check: does the compliant Ground Truth score better than the "
            "non-compliant one on MDTP and PZIC? Difference compliant − non-compliant with its "
            "bootstrap 95 % interval; better: the interval wholly on the good side (MDTP above "
            "0, PZIC below 0).\n\n"
        )
        out += [f"- {line}\n" for line in ground_truth_check(obj, metrics, name)]
    return "".join(out)


def table_iii_section(results: Mapping, paper: Mapping[str, PaperTable]) -> str:
    """Table III per dataset (format-2 results, :func:`table_iii_dataset`); a missing or
    format-1 file gives its line (:func:`real_world_problem`) and the paper's numbers."""
    t = paper["table_III"]
    rows = "".join(f"- {r}: {note}.\n" for r, note in ROW_NOTES.items())
    out = [
        "## Table III: real-world data\n\n",
        "Runs are folds by scene: run r trains and validates on some scenes and tests on unseen "
        "ones. A run's value is the mean over its test windows, replayed with the recorded "
        "people (who do not react to the simulated robot); a cell is mean ± sample std over "
        "runs, then, in brackets, the bootstrap 95 % interval of that same mean over runs: each "
        "of the 2000 resamples resamples every run's test windows with replacement, within the "
        "run (each scored by its own run's model), takes each run's mean (over the windows that "
        "define the metric, as the run's value is: the navigation time over successful windows) "
        "and then the mean over runs, every run weighing the same however many test windows it "
        "has; a resample in which a run has no window defining the metric is left out. The "
        "interval shows the spread from the test windows drawn, not from the runs' training; the "
        "± std shows the spread over runs. Bold: the better of BC and GE+CNMP, only where it is significantly better (paired t-test over runs, p < 0.05; "
        "`stats.bold_if_significant`), as in the paper's caption; the path length has no "
        "direction and is never bold. The rows:\n\n",
        rows,
        "\nOnly BC and GE+CNMP are compared. The paper's numbers are on SCAND, ours on other "
        "data (see Deviations).\n",
    ]
    for key, title in TABLE_III_DATASETS.items():
        out.append(f"\n### {title}\n\n")
        problem = real_world_problem(results, key)
        if problem is None:
            out.append(table_iii_dataset(results[f"real_world_{key}.json"], key, paper))
        else:
            out += [problem, _paper_only(t)]
    return "".join(out)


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


def choices_table(study: Mapping) -> str:
    """The validation study (``choices.run_study``): the picked setting of every method, then
    every candidate's validation metrics (mean over the study's runs), the picked in bold."""
    where = "choices.json"
    picked = field(study, "picked", where)
    inherited = study.get("inherited", {})
    lines = ["| Method | Picked setting | Chosen by |", "|:---|:---|:---|"]
    for m in ordered(picked):
        by = f"taken from {inherited[m]}" if m in inherited else "the rule, on validation"
        lines.append(f"| {m} | {field(picked[m], 'label', where)} | {by} |")
    out = ["\n".join(lines) + "\n"]
    candidates = field(study, "candidates", where)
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
    if "choices.json" not in results:
        return head + not_run("choices.json", "choose_settings")
    s = results["choices.json"]
    runs = [str(r) for r in field(s, "runs", "choices.json")]
    intro = (
        f"Compared on validation episodes only: run{'s' if len(runs) > 1 else ''} "
        f"{' and '.join(runs)} of each candidate, "
        f"{s.get('episodes_per_run', '?')} closed-loop episodes each, drawn from the validation "
        f"seed range (from {s.get('seed_base', '?')}; disjoint from the demonstrations' and "
        "from Table I's, whose episodes are never used for choosing). The rule, fixed in "
        f"`socialnav_lib/experiments/choices.py` before the comparison ran: {field(s, 'rule', 'choices.json')}."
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


def open_loop_table(check: Mapping) -> str:
    """``open_loop.check_checkpoints``' summary: one row per scenario and conditioning
    fraction."""
    per = field(check, "per_scenario", "open_loop.json")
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
    if "open_loop.json" not in results:
        return head + not_run("open_loop.json", "simulation_eval")
    c = results["open_loop.json"]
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

FIT_FILE = "fit.json"
"""The results file of the fit measure (stage ``simulation_eval``)."""


def _fit_cell(cell, where: str) -> tuple[float, float] | None:
    """(mean, std) of a ``fit.json`` cell (std nan for one run); None where undefined."""
    if cell is None:
        return None
    std = field(cell, "std", where)
    return num(field(cell, "mean", where)), math.nan if std is None else float(std)


def _fit_rows(methods: Mapping) -> tuple[list[str], dict[str, str]]:
    """(the methods in the order shown: learned ones, then the references; their names, the
    references marked)."""
    refs = [m for m, v in methods.items() if field(v, "reference", f"{FIT_FILE}: methods.{m}")]
    rows = ordered(set(methods) - set(refs)) + ordered(refs, REFERENCES)
    return rows, {m: f"*{m}* (reference)" if m in refs else m for m in rows}


def _ahead(offset: str) -> str:
    """A column name of the fit tables: the conditioning time or tau seconds ahead."""
    return "At the observed time" if float(offset) == 0 else f"{offset} s ahead"


def fit_tables(obj: Mapping) -> str:
    """``fit.json``'s two tables: per method the error at each offset (mean ± std over runs;
    the range over runs at the largest offset), and per method and scenario the mean errors
    at every offset."""
    methods = field(obj, "methods", FIT_FILE)
    offsets = [f"{float(o):g}" for o in field(obj, "offsets", FIT_FILE)]
    rows, names = _fit_rows(methods)
    last = offsets[-1]
    cells = {}
    for m in rows:
        overall = field(methods[m], "overall", f"{FIT_FILE}: methods.{m}")
        for o in offsets:
            where = f"{FIT_FILE}: methods.{m}.overall.{o}"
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
    per = {m: field(methods[m], "per_scenario", f"{FIT_FILE}: methods.{m}") for m in rows}
    scenarios = sorted({s for m in rows for s in per[m]}, key=int)
    text = {}
    for m in rows:
        for s in scenarios:
            values = [
                _fit_cell(per[m].get(s, {}).get(o), f"{FIT_FILE}: {m}.{s}.{o}") for o in offsets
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


def _fit_verdict(obj: Mapping) -> str:
    """The sentence naming the learned methods that fit worse than the blind mean path at the
    largest offset (empty without that reference)."""
    methods = obj["methods"]
    last = f"{float(obj['offsets'][-1]):g}"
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
    if FIT_FILE not in results:
        return head + not_run(FIT_FILE, "simulation_eval")
    obj = results[FIT_FILE]
    offsets = [float(o) for o in field(obj, "offsets", FIT_FILE)]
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


# --- navigation quality against crowd size (issue 14) -----------------------------------------

CROWD_FILE = "crowd_scaling.json"
"""The results file of stage ``crowd_scaling``."""
RETRAIN_FILE = "crowd_retraining.json"
"""The results file of stage ``crowd_retraining`` (way b: the models retrained with N_max = 30)."""
CROWD_METRICS = ("success", "collisions", "izic", "pzic", "mdtp")
"""The metrics reported against crowd size (issue 14)."""
DEMONSTRATOR = "Demonstrator"
"""The demonstrator's row of the crowd-size tables (one deterministic run)."""


def crowd_runs(
    results: Mapping, file: str = CROWD_FILE
) -> dict[str, dict[int, dict[str, np.ndarray]]] | None:
    """The crowd-size results ``file`` (``crowd_scaling.json``, or way (b)'s
    ``crowd_retraining.json``) as {method: {N: {metric: per-run values}}}, the demonstrator
    included (one value); None when not run."""
    if file not in results:
        return None
    obj = results[file]
    out = {}
    for m, v in field(obj, "methods", file).items():
        per_n = field(v, "per_n", f"{file}: methods.{m}")
        out[m] = {
            int(n): {k: floats(x, f"{file}: methods.{m}.per_n.{n}.{k}") for k, x in row.items()}
            for n, row in per_n.items()
        }
    demo = field(field(obj, "demonstrator", file), "per_n", f"{file}: demonstrator")
    out[DEMONSTRATOR] = {
        int(n): {k: np.array([num(x)]) for k, x in row.items()} for n, row in demo.items()
    }
    return out


def crowd_metric_table(
    runs: Mapping[str, Mapping[int, Mapping[str, np.ndarray]]],
    metric: str,
    t: PaperTable,
    reference: str = "GE+CNMP",
) -> str:
    """One metric against crowd size: a row per method (then the demonstrator), a column per N,
    mean ± std over runs; † where the paired t-test of the method against ``reference`` at that
    N has p < 0.05 (``stats.paired_ttest``)."""
    rows = ordered(set(runs) - {DEMONSTRATOR}) + ([DEMONSTRATOR] if DEMONSTRATOR in runs else [])
    ns = sorted({n for m in rows for n in runs[m]})
    digits = t.digits.get(metric, 2)
    cells = {}
    for m in rows:
        for n in ns:
            x = runs[m].get(n, {}).get(metric)
            if x is None:
                continue
            text = format_cell(*summarise(x), digits)
            ref = runs.get(reference, {}).get(n, {}).get(metric)
            if m not in (reference, DEMONSTRATOR) and ref is not None:
                text += " †" if paired_ttest(x, ref)[1] < 0.05 else ""
            cells[(m, n)] = text
    return format_table(
        rows,
        ns,
        cells,
        row_label=t.column_names.get(metric, metric),
        row_names=t.row_names,
        column_names={n: f"N = {n}" for n in ns},
    )
