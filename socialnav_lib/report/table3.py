"""Table III (real-world data) of ``paper_results.md``, per dataset: the protocol, the folds
by scene, our Table III with its bootstrap intervals, the paper's SCAND numbers beside it, the
guidelines' metrics and the ground-truth check. A ``real_world_<dataset>.json`` of format 1
(older than :data:`~socialnav_lib.experiments.real_world_results.RESULTS_FORMAT`, the folds by
scene) gives a line asking to rerun the stage; intervals of another statistic than the mean
over runs (``interval_of`` other than ``real_world_results.INTERVAL_OF``) are left out.
:func:`real_world_problem`, :func:`real_world_runs`, :func:`table_iii_metrics` and
:func:`ground_truth_lines` are shared with claim 5.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from socialnav_lib.core.results import RealWorld
from socialnav_lib.core.stats import bold_if_significant
from socialnav_lib.demos.reference_policies import STRAIGHT_LINE
from socialnav_lib.experiments.real_world_results import (
    GROUND_TRUTH_CHECK,
    INTERVAL_OF,
    RESULTS_FORMAT,
)
from socialnav_lib.report.common import (
    EXTRA_METRIC_NAMES,
    GOAL_TOLERANCE,
    field,
    floats,
    guideline_tables,
    interval_text,
    not_run,
    num,
    paper_only,
    side_by_side,
    signed,
    summary_cells,
    typed,
)
from socialnav_lib.report.format import PaperTable, format_cell, format_table

TABLE_III_DATASETS = {
    "navwareset": "NavWareSet (15 compliant scenes, 5 folds by scene)",
    "eth_ucy": "ETH/UCY (5 scenes, leave one scene out)",
}
"""Real-world dataset key (``real_world_<key>.json``) -> name printed (Table III)."""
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
    STRAIGHT_LINE: "drives the straight line to the goal at the recorded robot's mean speed, "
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
    name = RealWorld.file_of(dataset)
    if name not in results:
        return not_run(name, RealWorld.STAGE)
    fmt = typed(results, RealWorld, name).get("format", 1)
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
    name = RealWorld.file_of(dataset)
    if name not in results:
        return None
    methods = typed(results, RealWorld, name).methods
    return {
        m: {k: floats(v, f"{name}: methods.{m}.{k}") for k, v in metrics.items()}
        for m, metrics in methods.items()
    }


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
    cells = summary_cells(runs, rows, metrics)
    intervals = intervals or {}
    texts = {
        (r, c): format_cell(*cell, metrics[c].digits, (r, c) in bold)
        + interval_text(intervals.get(r, {}).get(c), metrics[c].digits)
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


def _protocol(obj: RealWorld, name: str) -> str:
    """The paragraph of a format-2 file's protocol: its ``rules`` and ``robots``."""
    rules = obj.rules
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
        for robot, v in sorted(obj.robots.items())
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


def _folds_table(obj: RealWorld, name: str) -> str:
    """Table of a format-2 file's ``folds``: run, test scenes, window counts (reference windows
    only where some fold has them)."""
    folds, where = obj.folds, f"{name}: folds"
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


def _scenes_table(obj: RealWorld, name: str) -> str:
    """Table of a format-2 file's ``scenes``: per scene its robot, scenario and behaviour (where
    the data have them), its kept windows and the interaction windows among them."""
    scenes, where = obj.scenes, f"{name}: scenes"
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


def ground_truth_lines(
    obj: RealWorld | Mapping, metrics: Mapping[str, Metric], name: str
) -> list[str]:
    """Sentences of a format-2 file's ``ground_truth_check`` (NavWareSet): per metric (MDTP,
    PZIC) the compliant and the non-compliant Ground Truth, their difference with its bootstrap
    95 % interval and whether the compliant one scores better (``better``: the interval wholly
    on the good side), then whether the metrics tell the two apart (``obj``: the file or its
    JSON object)."""
    check = RealWorld.partial(obj, name).require("ground_truth_check")
    lines, apart = [], []
    for k in GROUND_TRUTH_CHECK:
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


def table_iii_dataset(
    obj: RealWorld | Mapping, dataset: str, paper: Mapping[str, PaperTable]
) -> str:
    """One dataset's part of the Table III section from its format-2 results ``obj`` (the file
    or its JSON object): protocol,
    folds, Table III with intervals, the paper's SCAND numbers beside, the ground-truth check.
    Intervals of another statistic than the mean over runs (a file without
    ``interval_of`` = :data:`INTERVAL_OF`) are left out, with a line asking to rerun the stage."""
    name, t = RealWorld.file_of(dataset), paper["table_III"]
    obj = RealWorld.partial(obj, name)
    rows = [str(r) for r in obj.rows]
    runs = real_world_runs({name: obj}, dataset)
    for r in rows:
        field(runs, r, f"{name}: methods")
    metrics = table_iii_metrics(paper)
    intervals = obj.intervals if obj.get("interval_of") == INTERVAL_OF else None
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
    if obj.ground_truth_check is not None:
        out.append(
            "\nGround-truth check: does the compliant Ground Truth score better than the "
            "non-compliant one on MDTP and PZIC? Difference compliant − non-compliant with its "
            "bootstrap 95 % interval; better: the interval wholly on the good side (MDTP above "
            "0, PZIC below 0).\n\n"
        )
        out += [f"- {line}\n" for line in ground_truth_lines(obj, metrics, name)]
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
            out.append(table_iii_dataset(results[RealWorld.file_of(key)], key, paper))
        else:
            out += [problem, paper_only(t)]
    return "".join(out)
