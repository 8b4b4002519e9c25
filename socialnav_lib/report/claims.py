"""Verdicts on the paper's five claims (docs/protocol.md, Claims), computed from the results files.

Every claim has an explicit decision rule (the ``RULE_*`` strings, printed in the report) and a
verdict in :data:`VERDICTS`. A claim whose results file is missing is "not tested yet". All
significance tests are paired t-tests over runs (``stats.paired_ttest``), alpha = 0.05. The
verdicts on the crowd-size study are in :mod:`socialnav_lib.report.crowd`.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from socialnav_lib.core.results import TSNE, RealWorld
from socialnav_lib.core.stats import (
    bold_set,
    interval_sign,
    paired_ttest,
    significantly_better,
)
from socialnav_lib.demos.reference_policies import STRAIGHT_LINE  # claim 5's floor
from socialnav_lib.experiments.clustering import ORDERS
from socialnav_lib.experiments.crowd_scaling import CROWD_METHODS
from socialnav_lib.report.common import SOCIAL, argbest, field, p_text, typed
from socialnav_lib.report.format import PaperTable
from socialnav_lib.report.table1 import sim_runs
from socialnav_lib.report.table2 import TABLE_II_LAYERS, TABLE_II_POOLINGS, table_ii_runs
from socialnav_lib.report.table3 import (
    TABLE_III_DATASETS,
    TABLE_III_METRICS,
    Metric,
    ground_truth_lines,
    real_world_problem,
    real_world_runs,
    table_iii_metrics,
)
from socialnav_lib.report.tsne import (
    TSNE_TEST_NAMES,
    TSNE_VIEW_NAMES,
    tsne_test_cells,
    tsne_tests_problem,
)

VERDICTS = ("replicated", "partly replicated", "not replicated", "not tested yet")
"""The possible verdicts, strongest first."""
REAL = ("mdtp", "collisions", "success")
"""The paper's Table III metrics (claim 5)."""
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
    "Among the Table I methods, per metric IZIC, PZIC, MDTP: GE+CNMP *beats* the others if it "
    "is significantly better than each of them (better mean and paired t-test p < 0.05, "
    "`stats.significantly_better`); a difference with p >= 0.05 is no difference. Replicated: "
    "GE+CNMP beats the others on all three. Partly replicated: on one or two. Not replicated: "
    "on none (being bold, i.e. not significantly worse, is not beating)."
)
RULE_2 = (
    "Over the six Table I metrics, GE+BC against BC, by paired t-tests over runs (p < 0.05; "
    "otherwise the difference counts as none). Replicated: GE+BC significantly better (better "
    "mean and p < 0.05) on at least 4 of 6. Partly replicated: significantly better on 1 to 3. "
    "Not replicated: on none."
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


def claim_1(results: Mapping, t: PaperTable) -> Verdict:
    """Claim 1 by :data:`RULE_1` (``sim_eval.json``)."""
    runs = sim_runs(results)
    methods = [m for m in CROWD_METHODS if runs is not None and m in runs]
    if "GE+CNMP" not in methods or len(methods) < 2:
        return Verdict(
            1, "not tested yet", RULE_1, ("sim_eval.json with GE+CNMP and a baseline not run yet",)
        )
    ev, n_beats = [f"methods compared: {', '.join(methods)}"], 0
    for c in SOCIAL:
        hib = t.higher_is_better[c]
        table = {m: runs[m][c] for m in methods if c in runs[m]}
        means = {m: float(np.mean(v)) for m, v in table.items()}
        leader = argbest(means, hib)
        rival = argbest({m: v for m, v in means.items() if m != "GE+CNMP"}, hib)
        if leader is None or rival is None or "GE+CNMP" not in table:
            ev.append(f"{t.column_names[c]}: no finite means to compare")
            continue
        others = [m for m in table if m != "GE+CNMP"]
        beaten = [m for m in others if significantly_better(table["GE+CNMP"], table[m], hib)]
        beats = len(beaten) == len(others)
        n_beats += beats
        _, p = paired_ttest(table["GE+CNMP"], table[rival])
        if beats:
            status = "beats every other method significantly"
        elif means["GE+CNMP"] == means[leader]:
            status = f"best by mean, not significantly better than {rival}"
        elif "GE+CNMP" in bold_set(table, hib):
            status = "worse by mean, not significantly"
        else:
            status = f"significantly worse than {leader}"
        ev.append(
            f"{t.column_names[c]}: GE+CNMP {means['GE+CNMP']:.3f}, best other {rival} "
            f"{means[rival]:.3f} (p = {p_text(p)}): GE+CNMP {status}"
        )
    verdict = "replicated" if n_beats == 3 else "partly replicated" if n_beats else "not replicated"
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
            f"(p = {p_text(paired_ttest(a, b)[1])}): {word}"
        )
    n = len(metrics)
    ev.append(f"significantly better on {n_sig} of {n}, better by mean on {n_mean} of {n}")
    verdict = "replicated" if n_sig >= 4 else "partly replicated" if n_sig else "not replicated"
    return Verdict(2, verdict, RULE_2, tuple(ev))


def _lower_word(a: np.ndarray, b: np.ndarray) -> str:
    """How per-run losses ``a`` compare with ``b`` (lower is better), with the p-value."""
    return f"{_versus(a, b, higher_is_better=False)} (p = {p_text(paired_ttest(a, b)[1])})"


def claim_3(results: Mapping) -> Verdict:
    """Claim 3 by :data:`RULE_3` (``gfae_ablation.json``)."""
    runs = table_ii_runs(results)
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
        f"{p_text(paired_ttest(layer_spread, pool_spread)[1])}): "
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
    tests = typed(results, TSNE).require("tests")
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
        for order in ORDERS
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
            f"{mean['BC'][c]:.3f} (p = {p_text(paired_ttest(ge[c], bc[c])[1])}): "
            f"{'significant' if beats[c] else 'not significant'}"
        )
    social = {}
    for c in sorted(SOCIAL, key=TABLE_III_METRICS.index):  # Table III's order: MDTP, PZIC, IZIC
        social[c] = _versus(ge[c], line[c], metrics[c].higher_is_better)
        ev.append(
            f"{name}, {metrics[c].name}, GE+CNMP vs {STRAIGHT_LINE}: {mean['GE+CNMP'][c]:.3f} vs "
            f"{mean[STRAIGHT_LINE][c]:.3f} (p = {p_text(paired_ttest(ge[c], line[c])[1])}): "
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
        obj = typed(results, RealWorld, RealWorld.file_of(key))
        if obj.ground_truth_check is not None:
            check = ground_truth_lines(obj, metrics, RealWorld.file_of(key))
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
