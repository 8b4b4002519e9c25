"""stats: summaries, paired t-test by hand, bolding rules, clustering; and the report's markdown
tables and the paper reference (``report.format``), which the bolding rules are checked against."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from socialnav_lib.core.stats import (
    RunStats,
    bold_if_significant,
    bold_set,
    bootstrap_interval,
    bootstrap_mean_over_runs,
    clustering_scores,
    growth_exponent,
    paired_ttest,
    significantly_better,
    summarise,
)
from socialnav_lib.report.format import format_table, load_paper_reference


def test_summarise_mean_and_sample_std():
    mean, std = summarise([1.0, 2.0, 3.0, 4.0])
    assert mean == 2.5 and std == pytest.approx(math.sqrt(5 / 3))  # sum sq dev 5, ddof 1
    assert RunStats.of([2.0]).n == 1 and math.isnan(RunStats.of([2.0]).std)
    with pytest.raises(ValueError):
        summarise([])


def test_growth_exponent_recovers_a_known_power_law():
    n = np.array([8, 32, 64, 128, 256])
    assert growth_exponent(n, 3.0 * n**1.7) == pytest.approx((1.7, 3.0))
    noise = np.exp(np.random.default_rng(0).normal(0.0, 0.05, n.size))  # 5 % timing noise
    k, _ = growth_exponent(n, 1e-4 * n**2.0 * noise)
    assert k == pytest.approx(2.0, abs=0.1)
    for sizes, costs in (([8, 8], [1.0, 2.0]), ([8, 16], [1.0, 0.0]), ([8, 16], [1.0])):
        with pytest.raises(ValueError, match="sizes"):
            growth_exponent(sizes, costs)


def test_paired_ttest_matches_hand_computation():
    # d = a - b = (1, 2, 3): mean 2, sd 1, t = 2 / (1 / sqrt 3) = 2 sqrt 3, df = 2.
    # Student t with 2 df: P(|T| > t) = 1 - t / sqrt(t^2 + 2).
    t, p = paired_ttest([2.0, 4.0, 6.0], [1.0, 2.0, 3.0])
    assert t == pytest.approx(2 * math.sqrt(3))
    assert p == pytest.approx(1 - 2 * math.sqrt(3) / math.sqrt(14))
    # df = 1 is Cauchy: d = (1, 3), t = 2 / (sqrt 2 / sqrt 2) = 2, p = 1 - (2 / pi) atan 2.
    t, p = paired_ttest([1.0, 3.0], [0.0, 0.0])
    assert t == pytest.approx(2.0) and p == pytest.approx(1 - 2 / math.pi * math.atan(2))
    assert all(math.isnan(v) for v in paired_ttest([1.0, 2.0], [1.0, 2.0]))
    with pytest.raises(ValueError, match="equal"):
        paired_ttest([1.0, 2.0], [1.0])


def test_bold_set_rules():
    best = [0.10, 0.12, 0.09, 0.11, 0.10]
    table = {
        "same": list(best),  # identical runs: test undefined -> not different -> bold
        "best": best,
        "worse": [0.50, 0.55, 0.52, 0.49, 0.51],  # clearly worse -> not bold
        "noisy": [0.05, 0.30, 0.02, 0.25, 0.01],  # p > 0.05 -> bold
    }
    assert bold_set(table, higher_is_better=False) == {"same", "best", "noisy"}
    # higher is better: "worse" is now the best and everything else is clearly below it
    assert bold_set(table, higher_is_better=True) == {"worse"}
    shifted = {"a": [1.0, 2.0, 3.0], "b": [1.5, 2.5, 3.5]}  # constant offset: p = 0
    assert bold_set(shifted, higher_is_better=True) == {"b"}
    assert bold_set({"a": [1.0], "b": [2.0]}, higher_is_better=True) == {"a", "b"}  # one run
    assert bold_set({"a": [math.nan] * 3, "b": [1.0, 2.0, 3.0]}, True) == {"b"}


def test_significantly_better_table_iii_style():
    gecnmp, bc = [1.28, 1.30, 1.25, 1.31, 1.27], [1.10, 1.02, 1.18, 1.05, 1.15]
    assert significantly_better(gecnmp, bc, higher_is_better=True)
    assert not significantly_better(bc, gecnmp, higher_is_better=True)  # worse mean
    assert not significantly_better([1.0, 2.0, 3.0], [1.1, 1.9, 3.05], higher_is_better=True)
    table = {"BC": bc, "GE+CNMP": gecnmp}
    assert bold_if_significant(table, higher_is_better=True) == {"GE+CNMP"}
    assert bold_if_significant({"a": [1.0, 2.0], "b": [2.0, 1.0]}, True) == set()


def test_format_table():
    cells = {("BC", "izic"): (0.26, 0.071), ("GE", "izic"): (0.094, 0.04), ("GE", "t"): (31.0, 2.0)}
    text = format_table(
        ["BC", "GE"], ["izic", "t"], cells, {("GE", "izic")}, {"izic": 2, "t": 1},
        row_label="Method", column_names={"izic": "IZIC", "t": "Time (s)"},
    )  # fmt: skip
    assert text == (
        "| Method | IZIC | Time (s) |\n"
        "|:---|---:|---:|\n"
        "| BC | 0.26 ± 0.07 | — |\n"
        "| GE | **0.09 ± 0.04** | 31.0 ± 2.0 |\n"
    )
    assert "| a | 1.000 |" in format_table(["a"], ["x"], {("a", "x"): (1.0, math.nan)}, digits=3)
    assert "| a | 1 [0, 2] |" in format_table(["a"], ["x"], {("a", "x"): "1 [0, 2]"})  # as is


def test_clustering_scores_blobs_and_random_labels():
    rng = np.random.default_rng(0)
    centres = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [10.0, 10.0]])
    labels = np.repeat(np.arange(4), 50)
    X = centres[labels] + rng.normal(scale=0.5, size=(200, 2))
    good = clustering_scores(X, labels, k=5, seed=0)
    assert good["silhouette"] > 0.5 and good["knn_accuracy"] == 1.0 and good["chance"] == 0.25
    shuffled = rng.permutation(labels)
    bad = clustering_scores(X, shuffled, k=5, seed=0)
    assert abs(bad["silhouette"]) < 0.1 and abs(bad["knn_accuracy"] - 0.25) < 0.12
    with pytest.raises(ValueError, match="classes"):
        clustering_scores(X, np.zeros(200, dtype=int))


def test_paper_reference_structure_and_bolding_consistency():
    tables = load_paper_reference()
    assert set(tables) == {"table_I", "table_II", "table_III"}
    t1, t2, t3 = tables["table_I"], tables["table_II"], tables["table_III"]
    assert t1.rows == ("BC", "Diffusion Policy", "GE+BC", "GE+CNMP")
    assert t1.columns == ("izic", "pzic", "mdtp", "collisions", "navigation_time", "success")
    assert (
        t1.cells[("GE+CNMP", "izic")] == (0.09, 0.04)
        and t1.row_names["GE+CNMP"] == "GE+CNMP (ours)"
    )
    assert t2.cells[("TransformerConv", "max")] == (0.010, 0.002) and len(t2.cells) == 9
    assert t3.cells[("Ground Truth", "success")] == (100.0, 0.0) and t3.compared_rows == (
        "BC",
        "GE+CNMP",
    )
    assert len(t1.bold) == 10 and len(t2.bold) == 3 and len(t3.bold) == 3
    # the best printed mean is bold in every column (Table II: over the whole table)
    for t in (t1, t3):
        for c in t.columns:
            pick = max if t.higher_is_better[c] else min
            best = pick(t.compared_rows, key=lambda r, c=c: t.cells[(r, c)][0])
            assert (best, c) in t.bold, (t.name, c)
    assert min(t2.cells, key=lambda rc: t2.cells[rc][0]) in t2.bold


def test_paper_reference_validation_names_the_cell(tmp_path):
    tables = load_paper_reference()
    assert tables  # sanity
    from socialnav_lib.report.format import PAPER_REFERENCE

    raw = json.loads(PAPER_REFERENCE.read_text())
    del raw["tables"]["table_III"]["cells"]["BC"]["collisions"]["std"]
    bad = tmp_path / "ref.json"
    bad.write_text(json.dumps(raw))
    with pytest.raises(ValueError, match=r"table_III\.cells\.BC\.collisions: missing field 'std'"):
        load_paper_reference(bad)


def test_bootstrap_mean_over_runs_contains_the_mean_over_runs_that_the_pooled_one_excludes():
    """Run 0 has 90 windows around 0, run 1 ten around 1: the mean over runs is about 0.5, the
    pooled mean about 0.1. The pooled interval (the old Table III one) excludes the mean over
    runs; the interval of the mean over runs, windows resampled within each run, holds it."""
    rng = np.random.default_rng(3)
    runs = [rng.normal(0.0, 0.2, 90), rng.normal(1.0, 0.2, 10)]
    mean_over_runs = float(np.mean([r.mean() for r in runs]))
    lo, hi = bootstrap_interval(np.concatenate(runs))
    assert not lo <= mean_over_runs <= hi
    lo, hi = bootstrap_mean_over_runs(runs)
    assert lo <= mean_over_runs <= hi and hi - lo < 0.3
    assert bootstrap_mean_over_runs(runs) == (lo, hi)  # seeded: the same each call
    assert bootstrap_mean_over_runs(runs, seed=1) != (lo, hi)


def test_bootstrap_mean_over_runs_leaves_out_nan_as_a_runs_mean_does():
    """nan windows (e.g. navigation time of a failed window) are left out of a run's mean; a run
    with no defined window makes the mean over runs, and so the interval, nan."""
    a, b = [1.0, 1.0, math.nan], [3.0, 3.0]
    assert bootstrap_mean_over_runs([a, b]) == pytest.approx((2.0, 2.0))
    assert all(math.isnan(x) for x in bootstrap_mean_over_runs([a, [math.nan]]))
    assert all(math.isnan(x) for x in bootstrap_mean_over_runs([a, []]))
    lo, hi = bootstrap_mean_over_runs([[0.0, math.nan, math.nan, 1.0], [1.0]])
    assert 0.5 <= lo <= hi <= 1.0  # resamples with run 0 all nan left out
    with pytest.raises(ValueError, match="level"):
        bootstrap_mean_over_runs([a], level=1.0)
    with pytest.raises(ValueError, match="values_per_run"):
        bootstrap_mean_over_runs([])
