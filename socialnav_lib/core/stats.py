"""Statistics over runs, the paper's bolding rules, clustering scores, and the growth exponent
of a cost against a size (benchmarks/bench_scaling.py).

Protocol (docs/protocol.md, Statistics): a run's value is the mean over its episodes; a table
cell shows mean +- sample standard deviation over the runs. Tables I and II bold the best method
and every method not significantly different from it (paired t-test over runs,
``scipy.stats.ttest_rel``, p > 0.05); Table III bolds the best only if it is significantly better
(p < 0.05). The report formats these numbers (``socialnav_lib.report.format``).
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats as st


@dataclass(frozen=True)
class RunStats:
    """Summary of one table cell over runs."""

    mean: float
    """Mean over runs (unit of the metric)."""
    std: float
    """Sample standard deviation over runs (ddof=1; nan with a single run)."""
    n: int
    """Number of runs."""

    @classmethod
    def of(cls, values_per_run: Sequence[float]) -> RunStats:
        """Summarise one value per run."""
        mean, std = summarise(values_per_run)
        return cls(mean, std, len(values_per_run))


def summarise(values_per_run: Sequence[float]) -> tuple[float, float]:
    """(mean, sample std with ddof=1) of one value per run; std is nan for a single run."""
    x = np.asarray(values_per_run, dtype=float)
    if x.ndim != 1 or x.size == 0:
        raise ValueError(f"values_per_run must be a non-empty 1-D sequence, got shape {x.shape}")
    std = float(x.std(ddof=1)) if x.size > 1 else math.nan
    return float(x.mean()), std


BOOTSTRAP_RESAMPLES = 2000
"""Resamples of :func:`bootstrap_interval`, :func:`bootstrap_mean_over_runs` and
:func:`bootstrap_difference`."""


def percentile_interval(draws: np.ndarray, level: float = 0.95) -> tuple[float, float]:
    """The (1 - level) / 2 and (1 + level) / 2 quantiles of bootstrap ``draws``."""
    if not 0 < level < 1:
        raise ValueError(f"level: expected in (0, 1), got {level}")
    lo, hi = np.quantile(np.asarray(draws, dtype=float), [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


def bootstrap_interval(
    values: Sequence[float], level: float = 0.95, n: int = BOOTSTRAP_RESAMPLES, seed: int = 0
) -> tuple[float, float]:
    """Percentile bootstrap interval at ``level`` of the mean of ``values`` (e.g. one value
    per test window): resample with replacement ``n`` times (generator ``seed``), take the
    (1 - level) / 2 and (1 + level) / 2 quantiles of the resampled means. nan values are left
    out; (nan, nan) when none is left."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if not 0 < level < 1:
        raise ValueError(f"level: expected in (0, 1), got {level}")
    if x.size == 0:
        return math.nan, math.nan
    idx = np.random.default_rng(seed).integers(0, x.size, size=(n, x.size))
    return percentile_interval(x[idx].mean(axis=1), level)


def bootstrap_mean_over_runs(
    values_per_run: Sequence[Sequence[float]],
    level: float = 0.95,
    n: int = BOOTSTRAP_RESAMPLES,
    seed: int = 0,
) -> tuple[float, float]:
    """Percentile bootstrap interval at ``level`` of the mean over runs of each run's mean
    (e.g. one value per test window of each run; Table III's cells): each of the ``n``
    resamples (generator ``seed``, the runs drawn in order) resamples every run's values with
    replacement, within that run, takes each run's mean and then the mean over runs, so every
    run weighs the same however many values it has. nan values are left out of a run's mean, as
    ``metrics.aggregate`` leaves them out; a resample in which some run has no value left is
    left out. (nan, nan) when some run has no value at all (its mean, hence the mean over runs,
    is nan) or no resample is left."""
    if not 0 < level < 1:
        raise ValueError(f"level: expected in (0, 1), got {level}")
    runs = [np.asarray(v, dtype=float) for v in values_per_run]
    if not runs or any(x.ndim != 1 for x in runs):
        raise ValueError("values_per_run: expected a non-empty sequence of 1-D sequences")
    rng = np.random.default_rng(seed)
    means = np.empty((n, len(runs)))
    for r, x in enumerate(runs):
        if not np.isfinite(x).any():
            return math.nan, math.nan
        draw = x[rng.integers(0, x.size, size=(n, x.size))]
        ok = np.isfinite(draw)
        count = ok.sum(axis=1)
        total = np.where(ok, draw, 0.0).sum(axis=1)
        means[:, r] = np.divide(total, count, out=np.full(n, math.nan), where=count > 0)
    draws = means.mean(axis=1)
    draws = draws[np.isfinite(draws)]
    if draws.size == 0:
        return math.nan, math.nan
    return percentile_interval(draws, level)


def bootstrap_difference(
    a: Sequence[float],
    b: Sequence[float],
    level: float = 0.95,
    n: int = BOOTSTRAP_RESAMPLES,
    seed: int = 0,
) -> tuple[float, tuple[float, float]]:
    """mean(a) - mean(b) of two independent samples and its percentile bootstrap interval at
    ``level`` (each sample resampled on its own, ``n`` times); nan values are left out."""
    x, y = (np.asarray(v, dtype=float) for v in (a, b))
    x, y = x[np.isfinite(x)], y[np.isfinite(y)]
    if x.size == 0 or y.size == 0:
        return math.nan, (math.nan, math.nan)
    rng = np.random.default_rng(seed)
    diff = x[rng.integers(0, x.size, (n, x.size))].mean(1) - y[
        rng.integers(0, y.size, (n, y.size))
    ].mean(1)
    return float(x.mean() - y.mean()), percentile_interval(diff, level)


def group_bootstrap(
    values: Sequence[np.ndarray],
    groups: Sequence[Hashable],
    n: int = BOOTSTRAP_RESAMPLES,
    seed: int = 0,
) -> list[np.ndarray]:
    """Bootstrap of mean per-point scores that resamples whole groups (e.g. demonstrations),
    never single points: the states of one demonstration are near copies of each other, so
    resampling states would treat them as independent and give too narrow an interval.

    ``values``: arrays of shape (R, P) (or (P,), R = 1): a score per point p and per run r of
    one space (R = 1 for a space without runs). ``groups`` (P,): the group of each point. Each
    of the ``n`` resamples (generator ``seed``) draws as many groups as there are, with
    replacement, the same draw for every array (so the difference of two arrays is paired by
    point), and for each array draws R runs with replacement; its value is the mean over the
    drawn runs of the mean over the drawn groups' points (a group drawn twice counts twice).
    Returns one (n,) array of resampled values per element of ``values``. ValueError names the
    argument whose shape or values are wrong (every value must be finite)."""
    ids, inverse = np.unique(np.asarray(groups), return_inverse=True)
    if inverse.ndim != 1 or inverse.size == 0:
        raise ValueError(f"groups: expected a non-empty 1-D sequence, got shape {inverse.shape}")
    rng = np.random.default_rng(seed)
    G = ids.size
    draws = rng.integers(0, G, (n, G))
    weight = np.zeros((n, G))  # (n, G) times each group is drawn
    np.add.at(weight, (np.repeat(np.arange(n), G), draws.ravel()), 1.0)
    points = weight @ np.bincount(inverse, minlength=G)  # (n,) points drawn
    out = []
    for i, v in enumerate(values):
        v = np.atleast_2d(np.asarray(v, dtype=float))
        if v.ndim != 2 or v.shape[1] != inverse.size:
            raise ValueError(f"values[{i}]: expected shape (R, {inverse.size}), got {v.shape}")
        if not np.isfinite(v).all():
            raise ValueError(f"values[{i}]: expected finite scores")
        sums = np.stack([np.bincount(inverse, weights=row, minlength=G) for row in v])  # (R, G)
        per_run = (weight @ sums.T) / points[:, None]  # (n, R)
        runs = rng.integers(0, v.shape[0], per_run.shape)
        out.append(np.take_along_axis(per_run, runs, axis=1).mean(axis=1))
    return out


INTERVAL_SIGNS = ("higher", "lower", "no difference")
"""What :func:`interval_sign` says of a difference."""


def interval_sign(interval: Sequence[float | None]) -> str:
    """Whether a difference with the interval ``(lo, hi)`` is ``higher`` (lo > 0), ``lower``
    (hi < 0) or ``no difference`` (the interval holds 0, or is missing / nan): a difference
    inside its interval counts as none."""
    lo, hi = (math.nan if x is None else float(x) for x in interval)
    if lo > 0:
        return "higher"
    if hi < 0:
        return "lower"
    return "no difference"


def _pair(a: Sequence[float], b: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Two equal-length 1-D float arrays (values per run, paired by run index)."""
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if x.ndim != 1 or x.shape != y.shape:
        raise ValueError(f"paired values need equal 1-D shapes, got {x.shape} and {y.shape}")
    return x, y


def paired_ttest(a: Sequence[float], b: Sequence[float]) -> tuple[float, float]:
    """(t, two-sided p) of the paired t-test of ``a`` against ``b`` over runs:
    t = mean(d) / (std(d, ddof=1) / sqrt(n)), d = a - b, n - 1 degrees of freedom. Identical
    runs, a single run or nan values give (nan, nan): the test is undefined."""
    x, y = _pair(a, b)
    d = x - y
    if d.size < 2 or not np.isfinite(d).all() or np.array_equal(x, y):
        return math.nan, math.nan  # undefined: one run, nan values, or identical runs
    if np.all(d == d[0]):  # constant non-zero difference: zero variance, t infinite, p = 0
        return math.copysign(math.inf, d[0]), 0.0
    res = st.ttest_rel(x, y)
    return float(res.statistic), float(res.pvalue)


def _better(a: float, b: float, higher_is_better: bool) -> bool:
    return a > b if higher_is_better else a < b


def _best_by_mean(table: Mapping, higher_is_better: bool) -> tuple[Hashable | None, list]:
    """The method with the best finite mean (the first of equals), and the methods with finite
    means; (None, []) when there is none."""
    means = {m: float(np.mean(v)) for m, v in table.items()}
    valid = [m for m in table if np.isfinite(means[m])]
    if not valid:
        return None, []
    best = valid[0]
    for m in valid[1:]:
        if _better(means[m], means[best], higher_is_better):
            best = m
    return best, valid


def bold_set(
    table: Mapping[Hashable, Sequence[float]], higher_is_better: bool, alpha: float = 0.05
) -> set:
    """Methods bold in Tables I and II: the best by mean and every method whose paired t-test
    against it has p > ``alpha``. Identical runs, or an undefined test (nan p, e.g. a single
    run), count as not different (bold). A method with a nan mean is never bold."""
    best, valid = _best_by_mean(table, higher_is_better)
    if best is None:
        return set()
    bold = {best}
    for m in valid:
        if m != best:
            _, p = paired_ttest(table[m], table[best])
            if math.isnan(p) or p > alpha:
                bold.add(m)
    return bold


def significantly_better(
    a: Sequence[float], b: Sequence[float], higher_is_better: bool, alpha: float = 0.05
) -> bool:
    """Whether ``a`` beats ``b`` (Table III): better mean and paired t-test p < ``alpha``."""
    _, p = paired_ttest(a, b)
    return _better(float(np.mean(a)), float(np.mean(b)), higher_is_better) and p < alpha


def bold_if_significant(
    table: Mapping[Hashable, Sequence[float]], higher_is_better: bool, alpha: float = 0.05
) -> set:
    """Table III's rule: {best} if the best by mean is significantly better than every other
    method (:func:`significantly_better`), else the empty set."""
    best, _ = _best_by_mean(table, higher_is_better)
    if best is None:
        return set()
    others = [m for m in table if m != best]
    ok = all(significantly_better(table[best], table[m], higher_is_better, alpha) for m in others)
    return {best} if ok else set()


def clustering_scores(
    X: np.ndarray, labels: np.ndarray, k: int = 5, seed: int = 0, max_silhouette: int = 5000
) -> dict[str, float]:
    """How well ``labels`` (e.g. scenario) cluster the points ``X`` (N, D) (the paper's t-SNE
    claim, made a number): ``silhouette`` (sklearn, Euclidean; on a random subset of
    ``max_silhouette`` points when N is larger), ``knn_accuracy`` (k-NN classifier, stratified
    5-fold cross-validation, shuffled with ``seed``), and ``chance`` (majority-class share)."""
    from sklearn.metrics import silhouette_score
    from sklearn.model_selection import StratifiedKFold, cross_val_score
    from sklearn.neighbors import KNeighborsClassifier

    X, labels = np.asarray(X, dtype=float), np.asarray(labels)
    if X.ndim != 2 or labels.shape != (X.shape[0],):
        raise ValueError(f"X must be (N, D) and labels (N,), got {X.shape} and {labels.shape}")
    _, counts = np.unique(labels, return_counts=True)
    if counts.size < 2 or counts.min() < 2:
        raise ValueError(f"need >= 2 classes with >= 2 points each, got class sizes {counts}")
    sample = max_silhouette if X.shape[0] > max_silhouette else None
    sil = silhouette_score(X, labels, sample_size=sample, random_state=seed)
    cv = StratifiedKFold(n_splits=min(5, int(counts.min())), shuffle=True, random_state=seed)
    acc = cross_val_score(KNeighborsClassifier(n_neighbors=k), X, labels, cv=cv)
    return {
        "silhouette": float(sil),
        "knn_accuracy": float(acc.mean()),
        "chance": float(counts.max() / counts.sum()),
    }


def growth_exponent(sizes: Sequence[float], costs: Sequence[float]) -> tuple[float, float]:
    """(k, c) of cost ~ c N^k: the least-squares line log(cost) = log(c) + k log(N) through the
    points (``sizes``, ``costs``), both positive, at least two distinct sizes."""
    n, y = np.asarray(sizes, dtype=float), np.asarray(costs, dtype=float)
    if n.ndim != 1 or n.shape != y.shape:
        raise ValueError(f"sizes, costs: expected equal 1-D shapes, got {n.shape} and {y.shape}")
    if not (np.all(n > 0) and np.all(y > 0) and np.all(np.isfinite(n)) and np.all(np.isfinite(y))):
        raise ValueError(f"sizes, costs: expected finite positive values, got {n} and {y}")
    if np.unique(n).size < 2:
        raise ValueError(f"sizes: expected at least two distinct sizes, got {n}")
    k, log_c = np.polyfit(np.log(n), np.log(y), 1)
    return float(k), float(np.exp(log_c))
