"""Navigation against crowd size (issue 14; not in the paper, its Sec. V leaves it open) in
``paper_results.md``: way (a), Table I's models in larger crowds (``crowd_scaling.json``), and
way (b), the models retrained with N_max = 30 (``crowd_retraining.json``), each with one table
per metric, GE+CNMP's gap to the best other method per N and the verdict of
:data:`RULE_CROWD`; way (b) also the GFAE's reconstruction MSE against N and the verdict of
:data:`RULE_GFAE_N`. Both rules were written before the study ran.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy.stats import linregress

from socialnav_lib.core.results import CrowdRetraining, CrowdScaling, kind_of
from socialnav_lib.core.stats import paired_ttest, summarise
from socialnav_lib.experiments.crowd_scaling import CROWD_METHODS, DEMONSTRATOR
from socialnav_lib.report.common import (
    SOCIAL,
    argbest,
    field,
    floats,
    not_run,
    num,
    ordered,
    p_text,
    typed,
)
from socialnav_lib.report.format import PaperTable, format_cell, format_table
from socialnav_lib.report.table1 import sim_runs
from socialnav_lib.report.table2 import TABLE_II_POOLINGS
from socialnav_lib.world.scenarios import N_RANGE

CROWD_FILE = CrowdScaling.FILE
"""The results file of way (a), stage ``crowd_scaling`` (``results.CrowdScaling.FILE``)."""
RETRAIN_FILE = CrowdRetraining.FILE
"""The results file of way (b), stage ``crowd_retraining`` (the models retrained with
N_max = 30; ``results.CrowdRetraining.FILE``)."""
CROWD_METRICS = ("success", "collisions", "izic", "pzic", "mdtp")
"""The metrics reported against crowd size (issue 14)."""


def crowd_runs(
    results: Mapping, file: str = CROWD_FILE
) -> dict[str, dict[int, dict[str, np.ndarray]]] | None:
    """The crowd-size results ``file`` (``crowd_scaling.json``, or way (b)'s
    ``crowd_retraining.json``) as {method: {N: {metric: per-run values}}}, the demonstrator
    included (one value); None when not run."""
    obj = typed(results, kind_of(file), file)
    if obj is None:
        return None
    out = {}
    for m, v in obj.methods.items():
        per_n = field(v, "per_n", f"{file}: methods.{m}")
        out[m] = {
            int(n): {k: floats(x, f"{file}: methods.{m}.per_n.{n}.{k}") for k, x in row.items()}
            for n, row in per_n.items()
        }
    demo = field(obj.demonstrator, "per_n", f"{file}: demonstrator")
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


CROWD_ALPHA = 0.05
"""Significance level of the crowd-size rule (paired t-tests over runs, and the trend)."""
PER_PEDESTRIAN = ("izic", "pzic")
"""Counts whose advantage enters the trend per pedestrian (divided by N): entries grow with the
crowd for every method, and the question is whether GE+CNMP's edge grows faster."""
RULE_CROWD = (
    "Per social metric (IZIC, PZIC, MDTP) and crowd size N: the advantage a(N) of GE+CNMP over "
    "the best other Table I method at that N by mean (other − GE+CNMP for IZIC and PZIC, "
    "GE+CNMP − other for MDTP: positive means GE+CNMP is better) and the paired t-test over runs; "
    f"GE+CNMP is *ahead* if a(N) > 0 with p < {CROWD_ALPHA:g}, *behind* if a(N) < 0 with "
    f"p < {CROWD_ALPHA:g}, else *level*. Its standing on the paper's crowds is that on Table I's "
    "episodes (N = 4..7 pooled). The sign: it *holds* if every unseen N (8, 10, 12, 20, 30) has "
    "the standing of the paper's crowds; it *reverses* if ahead and behind both occur; it "
    "*fades* if the paper's standing is ahead or behind and some unseen N is level; it "
    "*emerges* if the paper's standing is level and some unseen N is ahead or behind. The size: "
    "the least-squares slope of a(N) against N over every N (4..7, 8, 10, 12, 20, 30; IZIC and "
    "PZIC per pedestrian, a(N) / N) and its p-value (`scipy.stats.linregress`): the advantage "
    f"*grows* (slope > 0, p < {CROWD_ALPHA:g}), *shrinks* (slope < 0, p < {CROWD_ALPHA:g}) or "
    "shows *no trend*. Verdict: *unchanged* if every metric holds with no trend; *changes in "
    "sign* if any metric reverses, fades or emerges; otherwise *changes in size*."
)
"""The crowd-size rule, written before the study ran."""
CROWD_VERDICTS = ("unchanged", "changes in size", "changes in sign", "not tested yet")
"""The possible crowd-size verdicts."""


@dataclass(frozen=True)
class CrowdGap:
    """GE+CNMP against the best other method on one social metric at one crowd size."""

    metric: str
    """Metric key (one of :data:`SOCIAL`)."""
    n: int | None
    """Crowd size; None for the paper's crowds (Table I's episodes, N = 4..7 pooled)."""
    rival: str
    """The best other method by mean there."""
    ge: float
    """GE+CNMP's mean over runs."""
    other: float
    """The rival's mean over runs."""
    advantage: float
    """a: positive where GE+CNMP is better (other - GE+CNMP, or the reverse for MDTP)."""
    p: float
    """Paired t-test over runs of GE+CNMP against the rival (nan: undefined)."""

    @property
    def standing(self) -> str:
        """ahead, behind or level (:data:`RULE_CROWD`)."""
        if not self.p < CROWD_ALPHA:
            return "level"
        return "ahead" if self.advantage > 0 else "behind" if self.advantage < 0 else "level"


def _gap(table: Mapping[str, np.ndarray], metric: str, n: int | None, higher: bool) -> CrowdGap:
    """The :class:`CrowdGap` of {method: per-run values} (GE+CNMP among them)."""
    means = {m: float(np.nanmean(v)) for m, v in table.items()}
    rival = argbest({m: v for m, v in means.items() if m != "GE+CNMP"}, higher)
    if rival is None:
        return CrowdGap(metric, n, "—", means["GE+CNMP"], math.nan, math.nan, math.nan)
    ge, other = means["GE+CNMP"], means[rival]
    _, p = paired_ttest(table["GE+CNMP"], table[rival])
    return CrowdGap(metric, n, rival, ge, other, ge - other if higher else other - ge, p)


def crowd_gaps(results: Mapping, t: PaperTable, file: str = CROWD_FILE) -> list[CrowdGap] | None:
    """Per social metric: the gap on the paper's crowds, then at every N (the results ``file``,
    ``crowd_scaling.json`` or ``crowd_retraining.json``); None when not run or without GE+CNMP
    and another method."""
    runs = crowd_runs(results, file)
    methods = [m for m in CROWD_METHODS if runs is not None and m in runs]
    if "GE+CNMP" not in methods or len(methods) < 2:
        return None
    pooled = typed(results, kind_of(file), file).methods
    out = []
    for c in SOCIAL:
        hib = t.higher_is_better[c]
        paper = {m: floats(pooled[m]["paper_crowds"][c], f"{file}: {m}") for m in methods}
        out.append(_gap(paper, c, None, hib))
        ns = sorted(set.intersection(*(set(runs[m]) for m in methods)))
        out += [_gap({m: runs[m][n][c] for m in methods}, c, n, hib) for n in ns]
    return out


_RELATION = {"ahead": "ahead of", "behind": "behind", "level": "level with"}


def _sign(reference: str, unseen: list[str]) -> str:
    """holds / reverses / fades / emerges (:data:`RULE_CROWD`)."""
    strict = {s for s in [reference, *unseen] if s != "level"}
    if len(strict) == 2:
        return "reverses"
    if all(s == reference for s in unseen):
        return "holds"
    return "fades" if reference != "level" else "emerges"


def _trend(gaps: list[CrowdGap]) -> tuple[str, float, float]:
    """(grows / shrinks / no trend, slope per pedestrian, p) of a(N) against N."""
    pts = [(g.n, g.advantage / (g.n if g.metric in PER_PEDESTRIAN else 1.0)) for g in gaps]
    pts = [(n, round(a, 9)) for n, a in pts if np.isfinite(a)]  # rounding noise is no trend
    if len(pts) < 3 or len({a for _, a in pts}) < 2:
        return "no trend", math.nan, math.nan
    fit = linregress(*zip(*pts, strict=True))
    slope, p = float(fit.slope), float(fit.pvalue)
    word = ("grows" if slope > 0 else "shrinks") if p < CROWD_ALPHA else "no trend"
    return word, slope, p


def crowd_verdict(
    results: Mapping, t: PaperTable, file: str = CROWD_FILE
) -> tuple[str, tuple[str, ...]]:
    """(verdict in :data:`CROWD_VERDICTS`, evidence lines) by :data:`RULE_CROWD` on the results
    ``file`` (way a's ``crowd_scaling.json`` or way b's ``crowd_retraining.json``)."""
    gaps = crowd_gaps(results, t, file)
    if gaps is None:
        return "not tested yet", (f"{file} with GE+CNMP and a baseline not run yet",)
    ev, signs, trends = [], [], []
    for c in SOCIAL:
        ref = next(g for g in gaps if g.metric == c and g.n is None)
        by_n = [g for g in gaps if g.metric == c and g.n is not None]
        unseen = [g for g in by_n if g.n not in N_RANGE]
        sign = _sign(ref.standing, [g.standing for g in unseen])
        trend, slope, p = _trend(by_n)
        signs.append(sign)
        trends.append(trend)
        at = "; ".join(
            f"N = {g.n}: {g.standing} ({g.rival}, a = {g.advantage:+.3f})" for g in unseen
        )
        of = "a(N) / N" if c in PER_PEDESTRIAN else "a(N)"
        unit = "" if c in PER_PEDESTRIAN else " m"
        ev.append(
            f"{t.column_names[c]}: on the paper's crowds GE+CNMP is {_RELATION[ref.standing]} "
            f"{ref.rival} (a = {ref.advantage:+.3f}, p = {p_text(ref.p)}); {at}. Sign: {sign}. "
            f"Size: slope of {of} {slope:+.4f}{unit} per extra pedestrian (p = {p_text(p)}): {trend}"
        )
    if any(s != "holds" for s in signs):
        verdict = "changes in sign"
    else:
        verdict = "unchanged" if all(w == "no trend" for w in trends) else "changes in size"
    runs = crowd_runs(results, file)
    low = {
        m: min((float(np.mean(v["success"])), n) for n, v in runs[m].items() if "success" in v)
        for m in runs
    }
    ev.append(
        "lowest success rate over N (the social metrics of an episode that does not arrive "
        "count its steps up to the time limit): "
        + ", ".join(f"{m} {s:.1f} % at N = {n}" for m, (s, n) in low.items())
    )
    return verdict, tuple(ev)


def _same_as_table_i(results: Mapping) -> str:
    """Whether the crowd study's N = 4..7 (pooled) equal Table I's numbers in ``sim_eval.json``
    for every method and metric both hold: they do when both stages ran on the same checkpoints."""
    runs = sim_runs(results)
    pooled = typed(results, CrowdScaling).methods
    if runs is None:
        return ""
    pairs = [
        (m, c)
        for m in pooled
        for c in pooled[m]["paper_crowds"]
        if m in runs and c in runs[m] and c != "n_mdtp_undefined"
    ]
    differ = [
        f"{m} {c}"
        for m, c in pairs
        if not np.allclose(
            floats(pooled[m]["paper_crowds"][c], CROWD_FILE), runs[m][c], equal_nan=True
        )
    ]
    if not differ:
        return "\nN = 4..7 pooled equal Table I's numbers (`sim_eval.json`) for every method.\n"
    return (
        f"\n*Not Table I's checkpoints*: N = 4..7 pooled differ from `sim_eval.json` ({len(differ)} "
        f"of {len(pairs)} method-metric values, e.g. {differ[0]}): the two results files come "
        "from different trainings; rerun stages `simulation_eval` and `crowd_scaling` together.\n"
    )


def _crowd_body(results: Mapping, t: PaperTable, file: str) -> list[str]:
    """The tables per metric, the demonstrator's quality, GE+CNMP's gap per N and the verdict
    of one crowd-size results ``file`` (its runs must exist)."""
    runs = crowd_runs(results, file)
    obj = typed(results, kind_of(file), file)
    out = []
    for c in CROWD_METRICS:
        out += [f"\n#### {t.column_names[c]}\n\n", crowd_metric_table(runs, c, t)]
    q = obj.demonstrator.get("quality")
    if q is not None:
        o = q["overall"]
        out.append(
            f"\nThe demonstrator on the {q['n_demos']} crowd episodes, scored as the "
            "Demonstrations row: "
            + ", ".join(f"{t.column_names[k]} {num(o[k]):.2f}" for k in t.columns if k in o)
            + ".\n"
        )
    gaps = crowd_gaps(results, t, file) or []
    lines = [
        "| Metric | N | GE+CNMP | best other | other's mean | a (GE+CNMP better > 0) | p | "
        "standing |",
        "|:---|---:|---:|:---|---:|---:|---:|:---|",
    ]
    for g in gaps:
        n = "4..7 (Table I)" if g.n is None else str(g.n)
        lines.append(
            f"| {t.column_names[g.metric]} | {n} | {g.ge:.3f} | {g.rival} | {g.other:.3f} | "
            f"{g.advantage:+.3f} | {p_text(g.p)} | {g.standing} |"
        )
    out += ["\n#### GE+CNMP against the best other method per N\n\n", "\n".join(lines) + "\n"]
    verdict, ev = crowd_verdict(results, t, file)
    out.append(
        f"\n#### Does GE+CNMP's advantage change with N? **{verdict}**\n\nRule: {RULE_CROWD}\n\n"
    )
    out += [f"- {line}\n" for line in ev]
    return out


def _episodes(obj: CrowdScaling) -> str:
    return ", ".join(f"{n}: {obj.episodes[n]}" for n in sorted(obj.episodes, key=int))


def crowd_scaling_section(results: Mapping, paper: Mapping[str, PaperTable]) -> str:
    """The section of ``paper_results.md`` on navigation quality against crowd size: way (a),
    Table I's models seeing the nearest 7, then way (b), the models retrained with N_max = 30
    (:func:`crowd_retraining_section`). Each: one table per metric (†: paired t-test against
    GE+CNMP at that N has p < 0.05), the gap of GE+CNMP to the best other method per N, and the
    verdict by :data:`RULE_CROWD`."""
    t = paper["table_I"]
    head = "## Navigation against crowd size (not in the paper; its Sec. V leaves it open)\n\n"
    out = [head, "### Way (a): Table I's models, seeing the nearest 7\n\n"]
    if crowd_runs(results) is None:
        out.append(not_run(CROWD_FILE, CrowdScaling.STAGE))
    else:
        obj = typed(results, CrowdScaling)
        out.append(
            f"Table I's models as they are (trained on N ≤ 7), seeing {obj.get('view', '?')}, "
            "in crowds no model saw (N = 8, 10, 12 and dense 20, 30; seeds disjoint from the "
            "demonstrations', Table I's and the validation ones); N = 4..7 are Table I's "
            f"episodes. Mean ± sample std over {obj.get('n_runs', '?')} runs; episodes per run "
            f"by N: {_episodes(obj)}. The Demonstrator row is our demonstrator on "
            "the same configurations (one run). †: paired t-test against GE+CNMP at that N has "
            "p < 0.05. Figure: `figures/crowd_scaling.png`. The Kernel regression reference of "
            "Table I is not in it: it compares crowds slot by slot with demonstrations of the "
            "same N, and no demonstration has more than 7 pedestrians.\n"
        )
        out.append(_same_as_table_i(results))
        out += _crowd_body(results, t, CROWD_FILE)
    out.append("\n" + crowd_retraining_section(results, paper))
    return "".join(out)


GFAE_ALPHA = 0.05
"""Significance level of the GFAE reconstruction rule."""
RULE_GFAE_N = (
    "Per pooling: the least-squares slope of the test reconstruction MSE against N over every N "
    "and run (`scipy.stats.linregress`) and its p-value. Max pooling *loses the crowd* if its "
    f"MSE grows with N (slope > 0, p < {GFAE_ALPHA:g}) and at N = 30 it is higher than that of "
    f"the best other pooling (paired t-test over runs, p < {GFAE_ALPHA:g}); *degrades as the "
    "others do* if its MSE grows but not significantly more at N = 30 than the best other's; "
    "else *does not lose the crowd*."
)
"""The rule on the GFAE reconstruction against crowd size, written before the study ran."""


def gfae_mse_verdict(
    obj: CrowdRetraining | Mapping, file: str = RETRAIN_FILE
) -> tuple[str, tuple[str, ...]]:
    """(verdict, evidence lines) of :data:`RULE_GFAE_N` on way (b)'s ``gfae_mse`` field (of
    ``obj``, the results ``file`` or its JSON object)."""
    mse = CrowdRetraining.partial(obj, file).require("gfae_mse")
    poolings = field(mse, "poolings", f"{file}: gfae_mse")
    if "max" not in poolings:
        return "not tested yet", (f"{file}: no max-pooled GFAE",)
    ev, slopes = [], {}
    for p, by_n in poolings.items():
        pts = [(int(n), v) for n, vs in by_n.items() for v in floats(vs, f"{file}: {p}")]
        fit = linregress(*zip(*pts, strict=True))
        slopes[p] = (float(fit.slope), float(fit.pvalue))
        ev.append(f"{p}: slope {fit.slope:+.2e} per pedestrian (p = {p_text(fit.pvalue)})")
    top = str(max(int(n) for n in poolings["max"]))
    at_top = {p: floats(v[top], f"{file}: {p}") for p, v in poolings.items() if top in v}
    others = {p: float(np.mean(v)) for p, v in at_top.items() if p != "max"}
    grows = slopes["max"][0] > 0 and slopes["max"][1] < GFAE_ALPHA
    worse = False
    if others:
        best = min(others, key=others.get)
        _, p = paired_ttest(at_top["max"], at_top[best])
        worse = float(np.mean(at_top["max"])) > others[best] and p < GFAE_ALPHA
        ev.append(
            f"N = {top}: max {np.mean(at_top['max']):.2e}, best other ({best}) "
            f"{others[best]:.2e}, paired t-test p = {p_text(p)}"
        )
    if grows and worse:
        return "loses the crowd", tuple(ev)
    return ("degrades as the others do" if grows else "does not lose the crowd"), tuple(ev)


def gfae_mse_table(obj: CrowdRetraining | Mapping, file: str = RETRAIN_FILE) -> str:
    """The GFAE's test reconstruction MSE per pooling (rows) and N (columns), mean ± sample std
    over runs, 5 decimals (as Table II), of ``obj`` (the results ``file`` or its JSON
    object)."""
    mse = CrowdRetraining.partial(obj, file).require("gfae_mse")
    poolings = field(mse, "poolings", f"{file}: gfae_mse")
    ns = sorted({int(n) for row in poolings.values() for n in row})
    cells = {
        (p, n): format_cell(*summarise(floats(row[str(n)], f"{file}: {p}")), 5)
        for p, row in poolings.items()
        for n in ns
        if str(n) in row
    }
    graphs = mse.get("graphs", {})
    return format_table(
        [p for p in TABLE_II_POOLINGS if p in poolings],
        ns,
        cells,
        row_label="Pooling",
        column_names={n: f"N = {n} ({graphs.get(str(n), '?')})" for n in ns},
    )


def crowd_retraining_section(results: Mapping, paper: Mapping[str, PaperTable]) -> str:
    """Way (b) of the crowd-size study (``crowd_retraining.json``): the GFAE's reconstruction
    MSE per pooling against N with its verdict (:data:`RULE_GFAE_N`), then navigation against
    N as in way (a)."""
    t = paper["table_I"]
    out = ["### Way (b): retrained with N_max = 30 on demonstrations with the larger crowds\n\n"]
    if crowd_runs(results, RETRAIN_FILE) is None:
        return out[0] + not_run(RETRAIN_FILE, CrowdRetraining.STAGE)
    obj = typed(results, CrowdRetraining)
    demos = obj.get("demonstrations", {})
    out += [
        "A GFAE with N_max = 30 slots (TransformerConv with each pooling), and BC, GE+BC and "
        "GE+CNMP with Table I's picked settings, retrained on Table I's demonstrations plus as "
        "many of every crowd sub-scenario (N = 8, 10, 12, 20, 30; seeds disjoint from the "
        f"crowds evaluated; {demos.get('train', '?')} / {demos.get('val', '?')} / "
        f"{demos.get('test', '?')} train / val / test demonstrations), then driven on Table I's "
        f"configurations and the crowds of way (a), seeing {obj.get('view', '?')}. "
        f"{obj.get('n_runs', '?')} runs (not 5: the CPU budget); the GE methods use run r's "
        f"max-pooled GFAE. The Kernel regression reference is not retrained: way (b) tests "
        "whether the pooling of the graph embedding scales, and the kernel has none. Episodes "
        f"per run by N: {_episodes(obj)}. Figures: "
        "`figures/crowd_scaling_retrained.png`, `figures/gfae_mse_by_n.png`.\n\n"
        f"#### GFAE reconstruction MSE against N (test demonstrations, every "
        f"{obj.get('gfae_stride', '?')}th step; graphs per N in brackets)\n\n",
        gfae_mse_table(obj),
    ]
    verdict, ev = gfae_mse_verdict(obj)
    out.append(
        f"\nDoes max pooling lose the crowd as N grows? **{verdict}**\n\nRule: {RULE_GFAE_N}\n\n"
    )
    out += [f"- {line}\n" for line in ev]
    out += _crowd_body(results, t, RETRAIN_FILE)
    return "".join(out)
