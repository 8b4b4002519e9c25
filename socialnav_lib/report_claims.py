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
    ablation_runs,
    field,
    real_world_runs,
    sim_runs,
)
from socialnav_lib.stats import PaperTable, bold_set, paired_ttest, significantly_better

VERDICTS = ("replicated", "partly replicated", "not replicated", "not tested yet")
"""The possible verdicts, strongest first."""
SOCIAL = ("izic", "pzic", "mdtp")
"""The social metrics of claim 1."""
REAL = ("mdtp", "collisions", "success")
"""The metrics of Table III (claim 5)."""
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
    "Per dataset: (a) GE+CNMP significantly better than BC (better mean, paired t-test "
    "p < 0.05) on each of MDTP, collisions and success; (b) close to Ground Truth on each: MDTP "
    f"at least {1 - MDTP_REL_TOL:.2f} x Ground Truth's, collisions at most Ground Truth's + "
    f"{COLLISION_TOL:g}, success at least Ground Truth's - {SUCCESS_TOL:g} points (the paper's "
    "SCAND numbers meet all three). A dataset replicates with (a) and (b), partly with (a) on "
    "at least one metric or (b) on all three. Over the datasets run: replicated if all "
    "replicate, not replicated if none replicates even partly, else partly replicated."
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


def _claim_5_dataset(runs: Mapping, t: PaperTable, name: str) -> tuple[str, list[str]]:
    """Verdict and evidence of claim 5 on one dataset."""
    ge, bc, gt = runs["GE+CNMP"], runs["BC"], runs["Ground Truth"]
    g = {c: float(np.mean(ge[c])) for c in REAL}
    truth = {c: float(np.mean(gt[c])) for c in REAL}
    sig = {c: significantly_better(ge[c], bc[c], t.higher_is_better[c]) for c in REAL}
    close = {
        "mdtp": g["mdtp"] >= (1 - MDTP_REL_TOL) * truth["mdtp"],
        "collisions": g["collisions"] <= truth["collisions"] + COLLISION_TOL,
        "success": g["success"] >= truth["success"] - SUCCESS_TOL,
    }
    ev = [
        f"{name}, {t.column_names[c]}: GE+CNMP {g[c]:.3f}, BC {np.mean(bc[c]):.3f} "
        f"(p = {_p(paired_ttest(ge[c], bc[c])[1])}, {'significant' if sig[c] else 'not significant'}), "
        f"Ground Truth {truth[c]:.3f} ({'close' if close[c] else 'not close'})"
        for c in REAL
    ]
    if all(sig.values()) and all(close.values()):
        return "replicated", ev
    return (
        "partly replicated" if any(sig.values()) or all(close.values()) else "not replicated"
    ), ev


def claim_5(results: Mapping, t: PaperTable) -> Verdict:
    """Claim 5 by :data:`RULE_5` (``real_world_<dataset>.json``)."""
    verdicts, ev = [], []
    for key, name in DATASETS.items():
        runs = real_world_runs(results, key)
        if runs is None:
            ev.append(f"{name}: real_world_{key}.json not run yet")
            continue
        for m in ("BC", "GE+CNMP", "Ground Truth"):
            field(runs, m, f"real_world_{key}.json: methods")
        v, lines = _claim_5_dataset(runs, t, name)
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
    t1, t3 = paper["table_I"], paper["table_III"]
    return [
        claim_1(results, t1),
        claim_2(results, t1),
        claim_3(results),
        claim_4(results),
        claim_5(results, t3),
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
