"""Which metrics tell a social robot from one that ignores people (issue 22; docs/protocol.md,
Which metrics tell good from bad).

Two behaviours are compared metric by metric on per-episode values (one value per episode or
window, as ``real_world.replay.window_values`` gives them): the difference of their means with
its bootstrap 95 % interval, and whether the metric *separates* them (the interval excludes 0,
``stats.interval_sign``). Independent samples (other episodes) resample each sample on its own
(``stats.bootstrap_difference``); paired samples (the same windows driven two ways) resample
the windows' differences (``stats.bootstrap_interval``).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from socialnav_lib.core.stats import bootstrap_difference, bootstrap_interval, interval_sign
from socialnav_lib.experiments.evaluation import json_float
from socialnav_lib.world import metrics


def separation(a: np.ndarray, b: np.ndarray, paired: bool = False) -> dict:
    """{"a", "b" (means, nan left out), "difference" (a - b), "interval" (bootstrap 95 %),
    "separates" (the interval excludes 0), "n"} of one metric. ``paired``: a[i] and b[i] are
    the same window (only windows where both are defined count)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if paired:
        if a.shape != b.shape:
            raise ValueError(f"paired: expected a and b of one shape, got {a.shape}, {b.shape}")
        d = (a - b)[np.isfinite(a) & np.isfinite(b)]
        diff = float(d.mean()) if d.size else np.nan
        lo, hi = bootstrap_interval(d)
        n = [int(d.size)] * 2
    else:
        diff, (lo, hi) = bootstrap_difference(a, b)
        n = [int(np.isfinite(a).sum()), int(np.isfinite(b).sum())]
    mean = [float(np.nanmean(x)) if np.isfinite(x).any() else np.nan for x in (a, b)]
    interval = [json_float(lo), json_float(hi)]
    return {
        "a": json_float(mean[0]),
        "b": json_float(mean[1]),
        "difference": json_float(diff),
        "interval": interval,
        "separates": interval_sign(interval) != "no difference",
        "n": n,
    }


def compare(
    a: Mapping[str, np.ndarray], b: Mapping[str, np.ndarray], paired: bool = False
) -> dict[str, dict]:
    """:func:`separation` of every metric of ``metrics.METRIC_KEYS`` present in both."""
    return {k: separation(a[k], b[k], paired) for k in metrics.METRIC_KEYS if k in a and k in b}
