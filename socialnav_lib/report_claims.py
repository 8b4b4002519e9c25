"""Verdicts on the paper's five claims (docs/protocol.md, Claims), computed from the results files.

Every claim has an explicit decision rule (the ``RULE_*`` strings, printed in the report) and a
verdict in :data:`VERDICTS`. A claim whose results file is missing is "not tested yet". All
significance tests are paired t-tests over runs (``stats.paired_ttest``), alpha = 0.05.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from socialnav_lib.report_tables import (
    DATASETS,
    LAYERS,
    MAIN_METHODS,
    POOLINGS,
    TABLE_III_METRICS,
    Metric,
    ablation_runs,
    field,
    ground_truth_check,
    real_world_problem,
    real_world_runs,
    sim_runs,
    table_iii_metrics,
)
from socialnav_lib.stats import PaperTable, bold_set, paired_ttest, significantly_better

VERDICTS = ("replicated", "partly replicated", "not replicated", "not tested yet")
"""The possible verdicts, strongest first."""
SOCIAL = ("izic", "pzic", "mdtp")
"""The social metrics (claim 1; claim 5 against the Straight line)."""
REAL = ("mdtp", "collisions", "success")
"""The paper's Table III metrics (claim 5)."""
STRAIGHT_LINE = "Straight line"
"""Claim 5's floor of social behaviour: the row that drives straight to the goal."""
CLAIM_5_ROWS = ("GE+CNMP", "BC", STRAIGHT_LINE, "Ground Truth")
"""The rows of Table III that claim 5 compares."""
MDTP_REL_TOL = 0.15
"""Claim 5 'close to the demonstrations': GE+CNMP's MDTP at least (1 - this) x Ground Truth's."""
COLLISION_TOL = 0.1
"""Claim 5: GE+CNMP's collisions per episode at most Ground Truth's + this."""
SUCCESS_TOL = 10.0
"""Claim 5: GE+CNMP's success rate at least Ground Truth's - this (percentage points)."""

CLAIMS = (
    "GE+CNMP beats BC, Diffusion Policy and GE+BC on the social metrics (IZIC, PZIC, MDTP) in "
    "simulation.",
    "Graph embeddings help: GE+BC beats BC on most metrics.",
    "TransformerConv gives the lowest GFAE reconstruction loss, and the layer matters more than "
    "the pooling.",
    "The GFAE embedding space clusters states by scenario, the raw state space does not.",
    "On real data GE+CNMP beats BC (MDTP, collisions, success) and comes close to the "
    "demonstrations.",
)
"""The claims as docs/protocol.md (Claims) states them."""

RULE_1 = (
    "Among the Table I methods, per metric IZIC, PZIC, MDTP: GE+CNMP is *best* if its mean is the "
    "best (ties count), *bold* if it is best or its paired t-test against the best has p > 0.05 "
    "(`stats.bold_set`). Replicated: best on all three. Partly replicated: best on one or two. "
    "Not replicated: best on none (being bold, i.e. not significantly worse, is not beating)."
)
RULE_2 = (
    "Over the six Table I metrics, GE+BC against BC. Replicated: GE+BC significantly better "
    "(better mean, paired t-test p < 0.05) on at least 4 of 6. Partly replicated: otherwise, "
    "better by mean on at least 4 of 6. Not replicated: otherwise."
)
RULE_3 = (
    "On the 9 cells of Table II (all needed): (a) the TransformerConv row has the lowest mean "
    "loss in every pooling column (ties count); (b) the spread across layers (max - min of the "
    "three row means) exceeds the spread across poolings (max - min of the three column means). "
    "Replicated: (a) and (b). Partly replicated: one of them. Not replicated: neither."
)
RULE_4 = (
    "From the clustering scores of the scenario labels: (a) silhouette of the GFAE space > "
    "silhouette of the raw space; (b) k-NN accuracy of the GFAE space > that of the raw space; "
    "(c) k-NN accuracy of the GFAE space > chance (majority class). Replicated: (a), (b) and (c). "
    "Partly replicated: (a) or (b). Not replicated: neither (a) nor (b)."
)
RULE_5 = (
    "Per dataset, over the runs (folds by scene; paired t-tests, p < 0.05): (a) GE+CNMP beats "
    "BC on a Table III metric (MDTP, collisions, success) only where it is significantly better; "
    "(b) GE+CNMP has shown social behaviour only if it is significantly better than the "
    "Straight line on at least one social metric (MDTP, PZIC, IZIC) and significantly worse on "
    "none; otherwise the verdict says it has not shown that it learnt social behaviour; (c) "
    f"close to the Ground Truth on all three Table III metrics: MDTP at least "
    f"{1 - MDTP_REL_TOL:.2f} x Ground Truth's, collisions at most Ground Truth's + "
    f"{COLLISION_TOL:g}, success at least Ground Truth's - {SUCCESS_TOL:g} points. A dataset "
    "replicates with (a) on all three metrics, (b) and (c); partly with (a) on at least one "
    "metric, or with (b) and (c); otherwise not. Over the datasets run: replicated if all "
    "replicate, not replicated if none replicates even partly, else partly replicated. The "
    "ground-truth check (NavWareSet: compliant vs non-compliant recorded robot) is reported, not "
    "part of the verdict."
)


@dataclass(frozen=True)
class Verdict:
    """The verdict on one claim."""

    claim: int
    """Claim number (1..5, docs/protocol.md, Claims)."""
    verdict: str
    """One of :data:`VERDICTS`."""
    rule: str
    """The decision rule, in words."""
    evidence: tuple[str, ...]
    """Lines computed from the results that the verdict follows from."""

    @property
    def text(self) -> str:
        """The claim as docs/protocol.md (Claims) states it."""
        return CLAIMS[self.claim - 1]


def _p(p: float) -> str:
    return "undefined (identical runs, one run or nan)" if math.isnan(p) else f"{p:.3g}"


def _argbest(means: Mapping[str, float], higher_is_better: bool) -> str | None:
    """The key with the best finite mean (the first of tied ones), None if none is finite."""
    finite = [m for m in means if np.isfinite(means[m])]
    sign = -1.0 if higher_is_better else 1.0
    return min(finite, key=lambda m: sign * means[m]) if finite else None


def claim_1(results: Mapping, t: PaperTable) -> Verdict:
    """Claim 1 by :data:`RULE_1` (``sim_eval.json``)."""
    runs = sim_runs(results)
    methods = [m for m in MAIN_METHODS if runs is not None and m in runs]
    if "GE+CNMP" not in methods or len(methods) < 2:
        return Verdict(
            1, "not tested yet", RULE_1, ("sim_eval.json with GE+CNMP and a baseline not run yet",)
        )
    ev, n_best = [f"methods compared: {', '.join(methods)}"], 0
    for c in SOCIAL:
        table = {m: runs[m][c] for m in methods if c in runs[m]}
        means = {m: float(np.mean(v)) for m, v in table.items()}
        leader = _argbest(means, t.higher_is_better[c])
        rival = _argbest({m: v for m, v in means.items() if m != "GE+CNMP"}, t.higher_is_better[c])
        if leader is None or rival is None:
            ev.append(f"{t.column_names[c]}: no finite means to compare")
            continue
        is_best = means["GE+CNMP"] == means[leader]
        is_bold = "GE+CNMP" in bold_set(table, t.higher_is_better[c])
        n_best += is_best
        _, p = paired_ttest(table["GE+CNMP"], table[rival])
        status = (
            "best"
            if is_best
            else ("bold but worse by mean" if is_bold else f"significantly worse than {leader}")
        )
        ev.append(
            f"{t.column_names[c]}: GE+CNMP {means['GE+CNMP']:.3f}, best other {rival} "
            f"{means[rival]:.3f} (p = {_p(p)}): GE+CNMP {status}"
        )
    verdict = "replicated" if n_best == 3 else "partly replicated" if n_best else "not replicated"
    return Verdict(1, verdict, RULE_1, tuple(ev))


def claim_2(results: Mapping, t: PaperTable) -> Verdict:
    """Claim 2 by :data:`RULE_2` (``sim_eval.json``)."""
    runs = sim_runs(results)
    if runs is None or "GE+BC" not in runs or "BC" not in runs:
        return Verdict(
            2, "not tested yet", RULE_2, ("sim_eval.json with BC and GE+BC not run yet",)
        )
    ev, n_sig, n_mean = [], 0, 0
    metrics = [c for c in t.columns if c in runs["BC"] and c in runs["GE+BC"]]
    for c in metrics:
        a, b, hib = runs["GE+BC"][c], runs["BC"][c], t.higher_is_better[c]
        sig = significantly_better(a, b, hib)
        better = bool(hib and np.mean(a) > np.mean(b) or not hib and np.mean(a) < np.mean(b))
        n_sig, n_mean = n_sig + sig, n_mean + better
        word = (
            "significantly better"
            if sig
            else "better, not significantly"
            if better
            else "not better"
        )
        ev.append(
            f"{t.column_names[c]}: GE+BC {np.mean(a):.3f} vs BC {np.mean(b):.3f} "
            f"(p = {_p(paired_ttest(a, b)[1])}): {word}"
        )
    n = len(metrics)
    ev.append(f"significantly better on {n_sig} of {n}, better by mean on {n_mean} of {n}")
    verdict = (
        "replicated" if n_sig >= 4 else "partly replicated" if n_mean >= 4 else "not replicated"
    )
    return Verdict(2, verdict, RULE_2, tuple(ev))


def claim_3(results: Mapping) -> Verdict:
    """Claim 3 by :data:`RULE_3` (``gfae_ablation.json``)."""
    runs = ablation_runs(results)
    grid = [(layer, p) for layer in LAYERS.values() for p in POOLINGS]
    if runs is None or any(k not in runs for k in grid):
        return Verdict(
            3, "not tested yet", RULE_3, ("gfae_ablation.json with all 9 cells not run yet",)
        )
    m = {k: float(np.mean(runs[k])) for k in grid}
    ev, lowest = [], True
    for p in POOLINGS:
        col = {layer: m[(layer, p)] for layer in LAYERS.values()}
        best = min(col, key=lambda layer: (col[layer], layer != "TransformerConv"))
        lowest &= best == "TransformerConv"
        ev.append(f"{p} pooling: lowest {best} ({col[best]:.4f})")
    rows = [np.mean([m[(layer, p)] for p in POOLINGS]) for layer in LAYERS.values()]
    cols = [np.mean([m[(layer, p)] for layer in LAYERS.values()]) for p in POOLINGS]
    layer_spread, pool_spread = float(np.ptp(rows)), float(np.ptp(cols))
    ev.append(f"spread across layers {layer_spread:.4f} vs across poolings {pool_spread:.4f}")
    best_cell = min(grid, key=lambda k: m[k])
    ev.append(
        f"lowest cell overall: {best_cell[0]} / {best_cell[1]} (paper: TransformerConv / max)"
    )
    n = int(lowest) + int(layer_spread > pool_spread)
    return Verdict(3, VERDICTS[2 - n], RULE_3, tuple(ev))


def claim_4(results: Mapping) -> Verdict:
    """Claim 4 by :data:`RULE_4` (``tsne.json``)."""
    if "tsne.json" not in results:
        return Verdict(4, "not tested yet", RULE_4, ("tsne.json not run yet",))
    r = results["tsne.json"]
    raw, gfae = field(r, "raw", "tsne.json"), field(r, "gfae", "tsne.json")
    sil = float(gfae["silhouette"]) > float(raw["silhouette"])
    knn = float(gfae["knn_accuracy"]) > float(raw["knn_accuracy"])
    above = float(gfae["knn_accuracy"]) > float(gfae["chance"])
    ev = (
        f"silhouette: GFAE {float(gfae['silhouette']):.3f} vs raw {float(raw['silhouette']):.3f}",
        f"k-NN accuracy: GFAE {float(gfae['knn_accuracy']):.3f} vs raw "
        f"{float(raw['knn_accuracy']):.3f}, chance {float(gfae['chance']):.3f}",
    )
    verdict = (
        "replicated"
        if sil and knn and above
        else "partly replicated"
        if sil or knn
        else "not replicated"
    )
    return Verdict(4, verdict, RULE_4, ev)


def _versus(a: np.ndarray, b: np.ndarray, higher_is_better: bool) -> str:
    """How per-run values ``a`` compare with ``b``: significantly better / worse, or neither."""
    if significantly_better(a, b, higher_is_better):
        return "significantly better"
    if significantly_better(b, a, higher_is_better):
        return "significantly worse"
    return "not significantly different"


def _claim_5_dataset(
    runs: Mapping, metrics: Mapping[str, Metric], name: str
) -> tuple[str, list[str]]:
    """Verdict and evidence of claim 5 on one dataset (:data:`RULE_5` (a)-(c))."""
    ge, bc, line = runs["GE+CNMP"], runs["BC"], runs[STRAIGHT_LINE]
    mean = {m: {c: float(np.mean(runs[m][c])) for c in REAL + SOCIAL} for m in CLAIM_5_ROWS}
    ev, beats = [], {}
    for c in REAL:
        beats[c] = significantly_better(ge[c], bc[c], metrics[c].higher_is_better)
        ev.append(
            f"{name}, {metrics[c].name}, GE+CNMP vs BC: {mean['GE+CNMP'][c]:.3f} vs "
            f"{mean['BC'][c]:.3f} (p = {_p(paired_ttest(ge[c], bc[c])[1])}): "
            f"{'significant' if beats[c] else 'not significant'}"
        )
    social = {}
    for c in sorted(SOCIAL, key=TABLE_III_METRICS.index):  # Table III's order: MDTP, PZIC, IZIC
        social[c] = _versus(ge[c], line[c], metrics[c].higher_is_better)
        ev.append(
            f"{name}, {metrics[c].name}, GE+CNMP vs {STRAIGHT_LINE}: {mean['GE+CNMP'][c]:.3f} vs "
            f"{mean[STRAIGHT_LINE][c]:.3f} (p = {_p(paired_ttest(ge[c], line[c])[1])}): "
            f"{social[c]}"
        )
    truth = mean["Ground Truth"]
    close = {
        "mdtp": mean["GE+CNMP"]["mdtp"] >= (1 - MDTP_REL_TOL) * truth["mdtp"],
        "collisions": mean["GE+CNMP"]["collisions"] <= truth["collisions"] + COLLISION_TOL,
        "success": mean["GE+CNMP"]["success"] >= truth["success"] - SUCCESS_TOL,
    }
    ev += [
        f"{name}, {metrics[c].name}, GE+CNMP vs Ground Truth: {mean['GE+CNMP'][c]:.3f} vs "
        f"{truth[c]:.3f}: {'close' if close[c] else 'not close'}"
        for c in REAL
    ]
    better = [metrics[c].name for c in social if social[c] == "significantly better"]
    worse = [metrics[c].name for c in social if social[c] == "significantly worse"]
    shown = bool(better) and not worse
    has = "shown social behaviour" if shown else "not shown that it learnt social behaviour"
    ev.append(
        f"{name}: GE+CNMP has {has} (significantly better than the {STRAIGHT_LINE} on "
        f"{', '.join(better) or 'no social metric'}, significantly worse on "
        f"{', '.join(worse) or 'none'})"
    )
    if all(beats.values()) and shown and all(close.values()):
        return "replicated", ev
    partly = any(beats.values()) or (shown and all(close.values()))
    return ("partly replicated" if partly else "not replicated"), ev


def claim_5(results: Mapping, paper: Mapping[str, PaperTable]) -> Verdict:
    """Claim 5 by :data:`RULE_5` (format-2 ``real_world_<dataset>.json``); a missing or
    format-1 file leaves its dataset out, with the reason in the evidence."""
    metrics = table_iii_metrics(paper)
    verdicts, ev = [], []
    for key, title in DATASETS.items():
        name = title.split(" (")[0]  # the printed name without the protocol in brackets
        problem = real_world_problem(results, key)
        if problem is not None:
            ev.append(f"{name}: {problem.strip()}")
            continue
        runs = real_world_runs(results, key)
        where = f"real_world_{key}.json: methods"
        for m in CLAIM_5_ROWS:
            for c in REAL + SOCIAL:
                field(field(runs, m, where), c, f"{where}.{m}")
        v, lines = _claim_5_dataset(runs, metrics, name)
        obj = results[f"real_world_{key}.json"]
        if "ground_truth_check" in obj:
            check = ground_truth_check(obj, metrics, f"real_world_{key}.json")
            lines += [f"{name}, ground-truth check (not part of the verdict): {s}" for s in check]
        verdicts.append(v)
        ev += lines + [f"{name}: {v}"]
    if not verdicts:
        verdict = "not tested yet"
    elif all(v == "replicated" for v in verdicts):
        verdict = "replicated"
    elif all(v == "not replicated" for v in verdicts):
        verdict = "not replicated"
    else:
        verdict = "partly replicated"
    return Verdict(5, verdict, RULE_5, tuple(ev))


def evaluate_claims(results: Mapping, paper: Mapping[str, PaperTable]) -> list[Verdict]:
    """The verdicts on claims 1-5 from the parsed results files and the paper's tables."""
    t1 = paper["table_I"]
    return [
        claim_1(results, t1),
        claim_2(results, t1),
        claim_3(results),
        claim_4(results),
        claim_5(results, paper),
    ]


def claims_section(verdicts: list[Verdict]) -> str:
    """The "Claims" section: a summary table, then each claim's rule and evidence."""
    out = [
        "## Claims\n\n",
        "A claim that does not replicate is a result: each verdict follows the stated rule.\n\n",
        "| # | Claim (docs/protocol.md, Claims) | Verdict |\n|---:|:---|:---|\n",
    ]
    out += [f"| {v.claim} | {v.text} | **{v.verdict}** |\n" for v in verdicts]
    for v in verdicts:
        out.append(f"\n### Claim {v.claim}: {v.verdict}\n\n{v.text}\n\nRule: {v.rule}\n\n")
        out += [f"- {line}\n" for line in v.evidence]
    return "".join(out)
