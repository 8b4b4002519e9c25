"""The report's section "Which metrics tell a social robot from one that ignores people"
(issue 22; docs/protocol.md, Which metrics tell good from bad), from ``sim_eval.json``'s and
``real_world_navwareset.json``'s ``metric_validity`` (``metric_validity.compare``); a file
without that field says "not run yet" for its part."""

from __future__ import annotations

from collections.abc import Mapping

from socialnav_lib.core.results import RealWorld, SimEval
from socialnav_lib.core.stats import BOOTSTRAP_RESAMPLES
from socialnav_lib.report.common import EXTRA_METRIC_NAMES, typed
from socialnav_lib.report.studies import CHOICE_METRICS
from socialnav_lib.world.metrics import METRIC_KEYS

NOT_RUN = "Not run yet (the results file has no `metric_validity`; stage {stage}).\n"
"""The line of a part whose results file lacks the field."""
NAMES = {**CHOICE_METRICS, **EXTRA_METRIC_NAMES}
"""Metric key -> name printed."""
NAVWARESET = RealWorld.file_of("navwareset")
"""The results file of the NavWareSet part."""
COMPARISONS = {
    "compliant_vs_non_compliant": "compliant − non-compliant recorded robot (other windows)",
    "compliant_vs_straight_line": "compliant recorded robot − Straight line (the same windows)",
}
"""NavWareSet's comparisons -> what their difference is."""


def _num(x: float | None, digits: int = 2) -> str:
    return "–" if x is None else f"{x:+.{digits}f}"


def difference_cell(cell: Mapping) -> str:
    """ "+d [lo, hi]", bold where the interval excludes 0 (``separates``)."""
    lo, hi = cell["interval"]
    text = f"{_num(cell['difference'])} [{_num(lo)}, {_num(hi)}]"
    return f"**{text}**" if cell["separates"] else text


def separates_count(table: Mapping[str, Mapping]) -> str:
    """ "k of n metrics separate them: names"."""
    names = [NAMES.get(k, k) for k, c in table.items() if c["separates"]]
    return f"{len(names)} of {len(table)} metrics separate them" + (
        f": {', '.join(names)}" if names else ""
    )


def _keys(table: Mapping) -> list[str]:
    return [k for k in METRIC_KEYS if k in table]


def simulation_part(sim: SimEval | Mapping | None) -> str:
    """Demonstrations vs Straight line per metric (means, difference, interval, separates), of
    ``sim_eval.json`` (the file or its JSON object)."""
    v = None if sim is None else SimEval.partial(sim).get("metric_validity")
    if not v:
        return NOT_RUN.format(stage="simulation_eval")
    table = v["demonstrations_vs_straight_line"]
    lines = [
        f"Our demonstrator's {v['n_demonstrations']} demonstrations against the Straight line's "
        f"{v['n_straight_line']} episodes on Table I's configurations (independent samples). "
        f"{separates_count(table)}.\n\n",
        "| Metric | Demonstrations | Straight line | Difference [95 %] | Separates |\n",
        "|---|---|---|---|---|\n",
    ]
    for k in _keys(table):
        c = table[k]
        a, b = (("–" if x is None else f"{x:.2f}") for x in (c["a"], c["b"]))
        sep = "yes" if c["separates"] else "no"
        lines.append(f"| {NAMES.get(k, k)} | {a} | {b} | {difference_cell(c)} | {sep} |\n")
    return "".join(lines)


def navwareset_part(real: RealWorld | Mapping | None) -> str:
    """Per comparison, per metric the difference and interval for each robot and pooled, of
    ``real_world_navwareset.json`` (the file or its JSON object)."""
    validity = None if real is None else RealWorld.partial(real, NAVWARESET).get("metric_validity")
    if not validity:
        return NOT_RUN.format(stage="real_world")
    out = []
    for name, title in COMPARISONS.items():
        groups = validity[name]
        order = [g for g in sorted(groups) if g != "pooled"] + ["pooled"] * ("pooled" in groups)
        out += [
            f"**{title}**. ",
            "; ".join(f"{g}: {separates_count(groups[g])}" for g in order) + ".\n\n",
            "| Metric | " + " | ".join(order) + " |\n",
            "|---" * (len(order) + 1) + "|\n",
        ]
        for k in _keys(groups[order[-1]]):
            cells = [difference_cell(groups[g][k]) if k in groups[g] else "–" for g in order]
            out.append(f"| {NAMES.get(k, k)} | " + " | ".join(cells) + " |\n")
        out.append("\n")
    return "".join(out)


def metric_validity_section(results: Mapping) -> str:
    """The section: the rule, the simulation part and the NavWareSet part."""
    return "".join(
        [
            "## Which metrics tell a social robot from one that ignores people\n\n",
            "A metric is worth reading only if it tells a robot that behaves socially from one "
            "that does not. For each metric: the difference of the means with its bootstrap "
            f"95 % interval ({BOOTSTRAP_RESAMPLES} resamples of the episodes or windows; paired "
            "windows resample their differences), in bold where it separates the two (the interval excludes 0); "
            "a difference inside its interval separates nothing (docs/protocol.md, Which "
            "metrics tell good from bad). The Straight line drives to the goal at the "
            "demonstrator's speed (simulation) or the recorded robot's (NavWareSet), ignoring "
            "people.\n\n",
            "### Simulation: Demonstrations against the Straight line\n\n",
            simulation_part(typed(results, SimEval)),
            "\n### NavWareSet: the compliant recorded robot against the non-compliant one and "
            "the Straight line\n\n",
            navwareset_part(typed(results, RealWorld, NAVWARESET)),
        ]
    )
