"""The clustering tests of claim 4: the bootstrap over demonstrations, the cross-N k-NN, the
slot shuffle, and the rule that a difference inside its interval is no difference."""

from __future__ import annotations

import numpy as np
import pytest

from socialnav_lib.core.stats import (
    bootstrap_interval,
    clustering_scores,
    group_bootstrap,
    interval_sign,
    percentile_interval,
)
from socialnav_lib.experiments import clustering
from tests.test_embeddings import _record


def test_the_bootstrap_resamples_demonstrations_not_states() -> None:
    """8 demonstrations of 50 identical states each, scoring 0 or 1 by demonstration: the
    states are 400 but the evidence is 8 demonstrations. Resampling states gives an interval of
    about +-0.05; resampling demonstrations one of about +-0.35."""
    demos = np.repeat(np.arange(8), 50)
    values = np.repeat([0, 1, 1, 0, 1, 0, 0, 1], 50).astype(float)
    (draws,) = group_bootstrap([values], demos, n=2000, seed=0)
    lo, hi = percentile_interval(draws)
    s_lo, s_hi = bootstrap_interval(values, n=2000, seed=0)
    assert lo < 0.25 and hi > 0.75  # the demonstrations' spread
    assert s_hi - s_lo < 0.2  # what resampling states would claim
    assert np.mean(draws) == pytest.approx(0.5, abs=0.02)
    # one state per demonstration: the group bootstrap is the plain one, in distribution
    (single,) = group_bootstrap([values[::50]], np.arange(8), n=4000, seed=1)
    assert np.std(single) == pytest.approx(np.std(values[::50]) / np.sqrt(8), rel=0.1)


def test_the_bootstrap_resamples_runs_and_pairs_spaces_by_state() -> None:
    """Run 0 scores 0 and run 1 scores 1 on every state: the runs' spread is the interval.
    Two arrays get the same draw of demonstrations, so an array minus itself is exactly 0."""
    demos = np.repeat(np.arange(10), 5)
    two_runs = np.stack([np.zeros(50), np.ones(50)])
    varied = np.random.default_rng(0).random(50)
    runs, a, b = group_bootstrap([two_runs, varied, varied], demos, n=1000, seed=0)
    assert set(np.unique(runs)) == {0.0, 0.5, 1.0}
    assert percentile_interval(runs) == (0.0, 1.0)
    np.testing.assert_array_equal(a - b, 0.0)


def test_the_bootstrap_names_a_bad_argument() -> None:
    with pytest.raises(ValueError, match=r"values\[0\]: expected shape"):
        group_bootstrap([np.zeros(4)], np.arange(5))
    with pytest.raises(ValueError, match=r"values\[1\]: expected finite"):
        group_bootstrap([np.zeros(3), np.array([0.0, np.nan, 1.0])], np.arange(3))


def test_a_difference_inside_its_interval_is_no_difference() -> None:
    assert interval_sign((0.01, 0.2)) == "higher"
    assert interval_sign((-0.3, -0.001)) == "lower"
    assert interval_sign((-0.001, 0.2)) == "no difference"  # mean 0.1, but 0 is inside
    assert interval_sign((None, None)) == "no difference"


def test_cross_n_knn_fails_a_space_whose_scenarios_swap_with_n() -> None:
    """Scenario s sits at x = s for N = 4 and at x = 1 - s for N = 5 (y = 3 for N = 5):
    states cluster by scenario within each N (the plain k-NN scores 1) but not across N
    (cross-N scores 0)."""
    scenario = np.repeat([0, 1, 0, 1], 20)
    n_peds = np.repeat([4, 4, 5, 5], 20)
    x = np.where(n_peds == 4, scenario, 1 - scenario) + np.random.default_rng(0).normal(0, 0.05, 80)
    X = np.stack([x, 3.0 * (n_peds == 5)], axis=1)
    assert clustering_scores(X, scenario)["knn_accuracy"] == 1.0
    np.testing.assert_array_equal(clustering.cross_n_correct(X, scenario, n_peds, k=3), 0.0)
    same = np.stack([scenario + np.random.default_rng(1).normal(0, 0.05, 80), np.zeros(80)], 1)
    np.testing.assert_array_equal(clustering.cross_n_correct(same, scenario, n_peds, k=3), 1.0)
    with pytest.raises(ValueError, match="n_peds: cross-N k-NN needs two crowd sizes"):
        clustering.cross_n_correct(X, scenario, np.full(80, 4), k=3)


def test_shuffled_slots_permute_the_pedestrians_of_each_record_at_every_step() -> None:
    records = [_record(1, 5, 7), _record(2, 4, 8), _record(1, 4, 9)]
    shuffled = clustering.shuffled_slots(records, seed=0)
    moved = 0
    for rec, new in zip(records, shuffled, strict=True):
        perm = [int(np.flatnonzero((rec.ped_pos[0] == p).all(1))[0]) for p in new.ped_pos[0]]
        assert sorted(perm) == list(range(rec.n_peds))
        np.testing.assert_array_equal(new.ped_pos, rec.ped_pos[:, perm])  # one order, all steps
        np.testing.assert_array_equal(new.ped_kind, rec.ped_kind[perm])
        moved += perm != list(range(rec.n_peds))
    assert moved >= 2
    again = clustering.shuffled_slots(records, seed=0)
    np.testing.assert_array_equal(again[0].ped_pos, shuffled[0].ped_pos)


def test_clustering_tests_report_both_spaces_and_their_difference() -> None:
    """The raw space carries the scenario, the GFAE's two runs carry none (noise): the
    difference GFAE - raw is negative and its interval excludes 0 on cross-N k-NN."""
    g = np.random.default_rng(0)
    scenario = np.repeat([1, 2, 1, 2], 30)
    n_peds = np.repeat([4, 4, 5, 5], 30)
    demos = np.repeat(np.arange(12), 10)
    raw = np.stack([scenario + g.normal(0, 0.1, 120), g.normal(0, 0.1, 120)], 1)
    noise = [g.normal(size=(120, 3)) for _ in range(2)]
    spaces = {("full", "recorded"): {"raw": [raw], "gfae": noise}}
    out = clustering.clustering_tests(spaces, scenario, n_peds, demos, k=3, n_resamples=500)
    cell = out["scores"]["cross_n_knn"]["full"]["recorded"]
    assert cell["raw"]["value"] == 1.0 and len(cell["gfae"]["runs"]) == 2
    assert cell["difference"]["value"] == pytest.approx(cell["gfae"]["value"] - 1.0)
    assert interval_sign(cell["difference"]["interval"]) == "lower"
    assert out["chance"] == 0.5 and out["n_demos"] == 12 and out["runs"] == {"full": 2}
    with pytest.raises(ValueError, match="expected a view of"):
        clustering.clustering_tests({("flat", "recorded"): spaces[("full", "recorded")]},
                                    scenario, n_peds, demos)  # fmt: skip
