"""Verdicts on the paper's five claims (docs/protocol.md, Claims), computed from the results files.

Every claim has an explicit decision rule (the ``RULE_*`` strings, printed in the report) and a
verdict in :data:`VERDICTS`. A claim whose results file is missing is "not tested yet". All
significance tests are paired t-tests over runs (``stats.paired_ttest``), alpha = 0.05.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.stats import linregress

from socialnav_lib.core.stats import (
    PaperTable,
    bold_set,
    format_cell,
    format_table,
    interval_sign,
    paired_ttest,
    significantly_better,
    summarise,
)
from socialnav_lib.demos.reference_policies import STRAIGHT_LINE  # claim 5's floor
from socialnav_lib.report.tables import (
    CROWD_FILE,
    CROWD_METRICS,
    MAIN_METHODS,
    RETRAIN_FILE,
    TABLE_II_LAYERS,
    TABLE_II_POOLINGS,
    TABLE_III_DATASETS,
    TABLE_III_METRICS,
    TSNE_ORDERS,
    TSNE_TEST_NAMES,
    TSNE_VIEW_NAMES,
    Metric,
    ablation_runs,
    crowd_metric_table,
    crowd_runs,
    field,
    floats,
    ground_truth_check,
    not_run,
    num,
    real_world_problem,
    real_world_runs,
    sim_runs,
    table_iii_metrics,
    tsne_test_cells,
    tsne_tests_problem,
)

VERDICTS = ("replicated", "partly replicated", "not replicated", "not tested yet")
"""The possible verdicts, strongest first."""
SOCIAL = ("izic", "pzic", "mdtp")
"""The social metrics (claim 1; claim 5 against the Straight line)."""
REAL = ("mdtp", "collisions", "success")
"""The paper's Table III metrics (claim 5)."""
PAPER_N = (4, 5, 6, 7)
"""The crowd sizes of the paper's scenarios (the models' training range)."""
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
    "On the 9 cells of Table II (all needed; runs paired by their index, as Table II's bolding "
    "pairs them), with paired t-tests over runs (`stats.paired_ttest`, p < 0.05; otherwise the "
    "difference counts as none): (a) in every pooling column the TransformerConv loss is "
    "significantly lower than both other layers'; (b) the layer matters more than the pooling: "
    "the spread across layers (per run, max - min of the three layers' means over the poolings) "
    "is significantly larger than the spread across poolings (per run, max - min of the three "
    "poolings' means over the layers). Replicated: (a) and (b). Partly replicated: one of them. "
    "Not replicated: neither."
)
RULE_4 = (
    "From the clustering tests of `tsne.json` (`clustering.clustering_tests`): for each of the "
    "8 tests (cross-N k-NN accuracy and silhouette of the scenario labels; in the full space "
    "and on the 2-D t-SNE map; pedestrian slots as recorded and shuffled per demonstration), "
    "the difference GFAE - raw with its bootstrap 95 % interval (demonstrations resampled, and "
    "the GFAE's runs) is *higher*, *lower* or *no difference* (the interval holds 0; "
    "`stats.interval_sign`). (a) The GFAE space clusters by scenario: in both slot orders the "
    "lower end of the interval of its full-space cross-N k-NN accuracy is above chance "
    "(majority class). (b) The raw space clusters less: the GFAE is higher on at least 5 of "
    "the 8 tests and lower on none. Replicated: (a) and (b). Partly replicated: (a) and the "
    "GFAE higher on at least one test. Not replicated: otherwise. A `tsne.json` without the "
    "tests (format 1) leaves the claim not tested yet."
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


def _lower_word(a: np.ndarray, b: np.ndarray) -> str:
    """How per-run losses ``a`` compare with ``b`` (lower is better), with the p-value."""
    return f"{_versus(a, b, higher_is_better=False)} (p = {_p(paired_ttest(a, b)[1])})"


def claim_3(results: Mapping) -> Verdict:
    """Claim 3 by :data:`RULE_3` (``gfae_ablation.json``)."""
    runs = ablation_runs(results)
    layers = list(TABLE_II_LAYERS.values())
    grid = [(layer, p) for layer in layers for p in TABLE_II_POOLINGS]
    if runs is None or any(k not in runs for k in grid):
        return Verdict(
            3, "not tested yet", RULE_3, ("gfae_ablation.json with all 9 cells not run yet",)
        )
    n_runs = {len(runs[k]) for k in grid}
    if len(n_runs) != 1:
        raise ValueError(f"gfae_ablation.json: runs: the 9 cells hold {sorted(n_runs)} runs")
    ev, lowest = [], True
    for p in TABLE_II_POOLINGS:
        words = {
            other: _versus(runs[("TransformerConv", p)], runs[(other, p)], False)
            for other in layers
            if other != "TransformerConv"
        }
        lowest &= all(w == "significantly better" for w in words.values())
        ev.append(
            f"{p} pooling: TransformerConv {np.mean(runs[('TransformerConv', p)]):.5f} vs "
            + ", ".join(
                f"{o} {np.mean(runs[(o, p)]):.5f}: "
                f"{_lower_word(runs[('TransformerConv', p)], runs[(o, p)])}"
                for o in words
            )
        )
    cube = np.stack([[runs[(layer, p)] for p in TABLE_II_POOLINGS] for layer in layers])
    layer_spread = np.ptp(cube.mean(axis=1), axis=0)  # (runs,) over the layers' means
    pool_spread = np.ptp(cube.mean(axis=0), axis=0)  # (runs,) over the poolings' means
    matters = significantly_better(layer_spread, pool_spread, higher_is_better=True)
    ev.append(
        f"spread across layers {layer_spread.mean():.5f} vs across poolings "
        f"{pool_spread.mean():.5f} (mean over runs; paired t-test p = "
        f"{_p(paired_ttest(layer_spread, pool_spread)[1])}): "
        f"{'significantly larger' if matters else 'not significantly larger'}"
    )
    m = {k: float(np.mean(runs[k])) for k in grid}
    best_cell = min(grid, key=lambda k: m[k])
    ev.append(
        f"lowest cell overall: {best_cell[0]} / {best_cell[1]} (paper: TransformerConv / max)"
    )
    return Verdict(3, VERDICTS[2 - int(lowest) - int(matters)], RULE_3, tuple(ev))


def claim_4(results: Mapping) -> Verdict:
    """Claim 4 by :data:`RULE_4` (``tsne.json``'s ``tests``)."""
    problem = tsne_tests_problem(results)
    if problem is not None:
        return Verdict(4, "not tested yet", RULE_4, (problem.strip(),))
    tests = field(results["tsne.json"], "tests", "tsne.json")
    chance = float(field(tests, "chance", "tsne.json: tests"))
    cells = tsne_test_cells(tests)
    ev, signs = [], []
    for (test, view, order), cell in cells.items():
        sign = interval_sign(cell["difference"]["interval"])
        signs.append(sign)
        ev.append(
            f"{TSNE_TEST_NAMES[test]}, {TSNE_VIEW_NAMES[view]}, slots {order}: GFAE − raw "
            f"{_value(cell['difference'])}: {sign} (GFAE {_value(cell['gfae'])}, raw "
            f"{_value(cell['raw'])})"
        )
    clusters = all(
        float(cells[("cross_n_knn", "full", order)]["gfae"]["interval"][0]) > chance
        for order in TSNE_ORDERS
    )
    n_higher, n_lower = signs.count("higher"), signs.count("lower")
    ev.append(
        f"(a) GFAE full-space cross-N k-NN above chance {chance:.3f} in both slot orders: "
        f"{'yes' if clusters else 'no'}; (b) GFAE higher on {n_higher} of {len(signs)} tests, "
        f"lower on {n_lower}"
    )
    if clusters and n_higher >= 5 and n_lower == 0:
        verdict = "replicated"
    elif clusters and n_higher >= 1:
        verdict = "partly replicated"
    else:
        verdict = "not replicated"
    return Verdict(4, verdict, RULE_4, tuple(ev))


def _value(score: Mapping) -> str:
    """``0.912 [0.890, 0.931]`` of a score of the clustering tests."""
    lo, hi = score["interval"]
    return f"{float(score['value']):.3f} [{float(lo):.3f}, {float(hi):.3f}]"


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
    for key, title in TABLE_III_DATASETS.items():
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


VERDICTS_BEFORE = Path(__file__).with_name("claims_before.json")
"""The verdicts of the results before the current models (``python -m socialnav_lib.report
--save-verdicts``): {"results": what they came from, "verdicts": [{claim, verdict, rule,
evidence}]}; the Claims section says per claim whether its verdict changed since."""


def verdicts_json(verdicts: Sequence[Verdict], results: str) -> dict:
    """``verdicts`` as the JSON of :data:`VERDICTS_BEFORE`, ``results`` naming what they came
    from (e.g. a commit)."""
    return {
        "results": results,
        "verdicts": [
            {"claim": v.claim, "verdict": v.verdict, "rule": v.rule, "evidence": list(v.evidence)}
            for v in verdicts
        ],
    }


def load_verdicts_before(path: str | Path = VERDICTS_BEFORE) -> dict | None:
    """The recorded earlier verdicts (:func:`verdicts_json`), None without the file;
    ValueError naming the file and the field when malformed."""
    path = Path(path)
    if not path.is_file():
        return None
    data = json.loads(path.read_text(encoding="utf-8"))
    try:
        by_claim = {int(v["claim"]): v for v in data["verdicts"]}
        for v in by_claim.values():
            str(v["verdict"]), list(v["evidence"])
        return {"results": str(data["results"]), "verdicts": by_claim}
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(
            f"{path}: expected results and verdicts [{{claim, verdict, evidence}}] ({exc!r})"
        ) from None


def _changed(v: Verdict, before: Mapping | None) -> str | None:
    """One line: whether ``v`` changed since the recorded verdicts, and the evidence it
    followed then and now (the first differing line)."""
    if before is None or v.claim not in before["verdicts"]:
        return None
    old = before["verdicts"][v.claim]
    head = f"Since the results of {before['results']}:"
    if old["verdict"] == v.verdict:
        return f"{head} unchanged ({v.verdict})."
    then = next((e for e in old["evidence"] if e not in v.evidence), None)
    now = next((e for e in v.evidence if e not in old["evidence"]), None)
    why = f" Then: {then} Now: {now}" if then and now else ""
    return f"{head} **changed** from {old['verdict']} to {v.verdict}, {_cause(v, old)}.{why}"


def _cause(v: Verdict, old: Mapping) -> str:
    """Why a verdict changed: its rule (when the recorded verdict names its rule; its evidence
    is then worded otherwise, so it tells nothing of the numbers) or the regenerated results."""
    if old.get("rule") is not None and old["rule"] != v.rule:
        return "under a new rule"
    return "with the results regenerated"


def claims_section(verdicts: list[Verdict], before: Mapping | None = None) -> str:
    """The "Claims" section: a summary table, then each claim's rule and evidence, and with
    ``before`` (:func:`load_verdicts_before`) whether each verdict changed since."""
    out = [
        "## Claims\n\n",
        "A claim that does not replicate is a result: each verdict follows the stated rule.\n\n",
        "| # | Claim (docs/protocol.md, Claims) | Verdict |\n|---:|:---|:---|\n",
    ]
    out += [f"| {v.claim} | {v.text} | **{v.verdict}** |\n" for v in verdicts]
    for v in verdicts:
        out.append(f"\n### Claim {v.claim}: {v.verdict}\n\n{v.text}\n\nRule: {v.rule}\n\n")
        changed = _changed(v, before)
        out += [f"{changed}\n\n"] if changed else []
        out += [f"- {line}\n" for line in v.evidence]
    return "".join(out)


# --- does GE+CNMP's advantage change with the crowd size? (issue 14) ---------------------------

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
    rival = _argbest({m: v for m, v in means.items() if m != "GE+CNMP"}, higher)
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
    methods = [m for m in MAIN_METHODS if runs is not None and m in runs]
    if "GE+CNMP" not in methods or len(methods) < 2:
        return None
    pooled = field(results[file], "methods", file)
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
        unseen = [g for g in by_n if g.n not in PAPER_N]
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
            f"{ref.rival} (a = {ref.advantage:+.3f}, p = {_p(ref.p)}); {at}. Sign: {sign}. "
            f"Size: slope of {of} {slope:+.4f}{unit} per extra pedestrian (p = {_p(p)}): {trend}"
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
    pooled = field(results[CROWD_FILE], "methods", CROWD_FILE)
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
    obj = results[file]
    out = []
    for c in CROWD_METRICS:
        out += [f"\n#### {t.column_names[c]}\n\n", crowd_metric_table(runs, c, t)]
    q = field(obj, "demonstrator", file).get("quality")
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
            f"{g.advantage:+.3f} | {_p(g.p)} | {g.standing} |"
        )
    out += ["\n#### GE+CNMP against the best other method per N\n\n", "\n".join(lines) + "\n"]
    verdict, ev = crowd_verdict(results, t, file)
    out.append(
        f"\n#### Does GE+CNMP's advantage change with N? **{verdict}**\n\nRule: {RULE_CROWD}\n\n"
    )
    out += [f"- {line}\n" for line in ev]
    return out


def _episodes(obj: Mapping, file: str) -> str:
    episodes = field(obj, "episodes", file)
    return ", ".join(f"{n}: {episodes[n]}" for n in sorted(episodes, key=int))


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
        out.append(not_run(CROWD_FILE, "crowd_scaling"))
    else:
        obj = results[CROWD_FILE]
        out.append(
            f"Table I's models as they are (trained on N ≤ 7), seeing {obj.get('view', '?')}, "
            "in crowds no model saw (N = 8, 10, 12 and dense 20, 30; seeds disjoint from the "
            "demonstrations', Table I's and the validation ones); N = 4..7 are Table I's "
            f"episodes. Mean ± sample std over {obj.get('n_runs', '?')} runs; episodes per run "
            f"by N: {_episodes(obj, CROWD_FILE)}. The Demonstrator row is our demonstrator on "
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


def gfae_mse_verdict(obj: Mapping, file: str = RETRAIN_FILE) -> tuple[str, tuple[str, ...]]:
    """(verdict, evidence lines) of :data:`RULE_GFAE_N` on way (b)'s ``gfae_mse`` field."""
    poolings = field(field(obj, "gfae_mse", file), "poolings", f"{file}: gfae_mse")
    if "max" not in poolings:
        return "not tested yet", (f"{file}: no max-pooled GFAE",)
    ev, slopes = [], {}
    for p, by_n in poolings.items():
        pts = [(int(n), v) for n, vs in by_n.items() for v in floats(vs, f"{file}: {p}")]
        fit = linregress(*zip(*pts, strict=True))
        slopes[p] = (float(fit.slope), float(fit.pvalue))
        ev.append(f"{p}: slope {fit.slope:+.2e} per pedestrian (p = {_p(fit.pvalue)})")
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
            f"{others[best]:.2e}, paired t-test p = {_p(p)}"
        )
    if grows and worse:
        return "loses the crowd", tuple(ev)
    return ("degrades as the others do" if grows else "does not lose the crowd"), tuple(ev)


def gfae_mse_table(obj: Mapping, file: str = RETRAIN_FILE) -> str:
    """The GFAE's test reconstruction MSE per pooling (rows) and N (columns), mean ± sample std
    over runs, 5 decimals (as Table II)."""
    mse = field(obj, "gfae_mse", file)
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
        return out[0] + not_run(RETRAIN_FILE, "crowd_retraining")
    obj = results[RETRAIN_FILE]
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
        f"per run by N: {_episodes(obj, RETRAIN_FILE)}. Figures: "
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
