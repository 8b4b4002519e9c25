"""What the real-world experiment reports (paper Table III and Fig. 6), from its outcomes.

Results (:func:`results_json`, the file ``results.RealWorld.file_of(dataset)``): per row and
metric the mean over each run's windows, the bootstrap 95 % interval of their mean over runs
(each run's windows resampled within the run, ``stats.bootstrap_mean_over_runs``), the folds,
the scenes' window counts, the robots' limits, the rules, and for NavWareSet the check the
paper cannot make: does the compliant Ground Truth score better than the non-compliant one
(MDTP, PZIC; :func:`ground_truth_difference`)? Fig. 6's windows are chosen by a rule
(:func:`samples`). The tables themselves are formatted by the report
(``report.table3.table_iii_dataset``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from socialnav_lib.core.stats import bootstrap_difference, bootstrap_mean_over_runs
from socialnav_lib.experiments.evaluation import json_float
from socialnav_lib.experiments.metric_validity import compare
from socialnav_lib.experiments.real_world import LEARNT_METHODS, DatasetOutcome
from socialnav_lib.real_world.replay import (
    GROUND_TRUTH,
    STRAIGHT_LINE,
    thresholds,
    window_values,
)
from socialnav_lib.real_world.store import REFERENCE_SPLIT, WindowSource
from socialnav_lib.real_world.windows import Window
from socialnav_lib.world import metrics
from socialnav_lib.world.records import EpisodeRecord

RESULTS_FORMAT = 2
"""``format`` of ``real_world_<dataset>.json`` (2: folds by scene, reference rows, intervals)."""
INTERVAL_OF = "mean over runs"
"""``interval_of`` of ``real_world_<dataset>.json``: what its ``intervals`` are the bootstrap
intervals of (files without it have intervals of the pooled windows' mean)."""


def _pooled(per_run: Sequence[Sequence[EpisodeRecord]]) -> dict[str, np.ndarray]:
    return window_values([rec for recs in per_run for rec in recs])


_EPS = 1e-9  # a difference of floating-point noise is none
GROUND_TRUTH_CHECK = {"mdtp": True, "pzic": False}
"""The metrics of the compliant-vs-non-compliant check -> whether higher is better."""


def ground_truth_difference(outcome: DatasetOutcome) -> dict | None:
    """Does the compliant Ground Truth score better than the reference (non-compliant) one?
    Per metric of :data:`GROUND_TRUTH_CHECK`: both means over the windows of all runs, their
    difference (compliant - non-compliant) with its bootstrap 95 % interval
    (``stats.bootstrap_difference``), and ``better``: the interval lies wholly on the good
    side of 0. None when the source has no reference row."""
    ref = outcome.source.reference
    if ref is None:
        return None
    a, b = _pooled(outcome.records[GROUND_TRUTH]), _pooled(outcome.records[ref])
    out = {}
    for k, higher in GROUND_TRUTH_CHECK.items():
        diff, (lo, hi) = bootstrap_difference(a[k], b[k])
        out[k] = {
            "compliant": json_float(np.nanmean(a[k])),
            "non_compliant": json_float(np.nanmean(b[k])),
            "difference": json_float(diff),
            "interval": [json_float(lo), json_float(hi)],
            "better": bool(lo > _EPS if higher else hi < -_EPS),
        }
    return out


def _by_robot(outcome: DatasetOutcome, row: str, split: str) -> dict[str, dict[str, np.ndarray]]:
    """{robot, and "pooled": per metric the values of ``row``'s windows of all runs}, the
    windows of ``split`` of each run in order (one record per window)."""
    robots = [w.info["robot"] for s in outcome.splits for w in s[split]]
    values = _pooled(outcome.records[row])
    out = {"pooled": values}
    for robot in sorted(set(robots)):
        keep = np.array([r == robot for r in robots])
        out[robot] = {k: v[keep] for k, v in values.items()}
    return out


def metric_validity(outcome: DatasetOutcome) -> dict | None:
    """Which metrics tell the compliant recorded robot (Ground Truth) from the non-compliant
    one (other windows: independent samples) and from the Straight line (the same test
    windows: paired), for each robot and pooled: {"compliant_vs_non_compliant" and
    "compliant_vs_straight_line": {robot or "pooled": ``metric_validity.compare``}}. None
    without a reference row."""
    ref = outcome.source.reference
    if ref is None:
        return None
    gt = _by_robot(outcome, GROUND_TRUTH, "test")
    nc = _by_robot(outcome, ref, REFERENCE_SPLIT)
    sl = _by_robot(outcome, STRAIGHT_LINE, "test")
    return {
        "compliant_vs_non_compliant": {g: compare(gt[g], nc[g]) for g in gt if g in nc},
        "compliant_vs_straight_line": {g: compare(gt[g], sl[g], paired=True) for g in gt},
    }


def _scenes(parts: Mapping[str, Sequence[Window]]) -> dict[str, dict]:
    out: dict[str, dict] = {}
    for ws in parts.values():
        for w in ws:
            s = out.setdefault(
                w.info["scene"],
                {
                    "robot": w.info["robot"],
                    "scenario": w.info.get("scenario"),
                    "compliant": w.info.get("compliant"),
                    "kept": 0,
                    "interaction": 0,
                },
            )
            s["kept"] += 1
            s["interaction"] += int(bool(w.info["interaction"]))
    return dict(sorted(out.items()))


def _robots(parts: Mapping[str, Sequence[Window]]) -> dict[str, dict]:
    return {
        w.info["robot"]: {"v_max": w.info["v_max"], "a_max": w.info["a_max"]}
        for ws in parts.values()
        for w in ws
    }


def _rules(source: WindowSource) -> dict:
    c = source.config
    th = thresholds(source.time_limit)
    return {
        "window_length": c.windows.duration,
        "rate": c.windows.rate,
        "stride": c.windows.stride,
        "n_crowd": c.windows.n_crowd,
        "crowd_radius": c.windows.crowd_radius,
        "min_travel": c.min_travel,
        "time_limit": source.time_limit,
        "personal_zone": th.personal,
        "folds": source.fold_rule,
    }


def results_json(outcome: DatasetOutcome, seconds: float | None = None) -> dict:
    """The ``real_world_<dataset>.json`` contents (format 2; read by the report's Table III):

    ``rows``; ``methods`` {row: {metric: [mean over run r's windows, per run]}} (success in %,
    nan -> null); ``intervals`` {row: {metric: [lo, hi]}} (bootstrap 95 % of the mean over runs,
    each run's windows resampled within the run: ``stats.bootstrap_mean_over_runs``) and
    ``interval_of`` (:data:`INTERVAL_OF`); ``n_windows`` {row: [per run]}; ``folds`` (scenes and
    window counts per run); ``scenes`` (kept and interaction windows per scene); ``robots``
    (limits); ``rules``; ``ground_truth_check`` (:func:`ground_truth_difference`, sources with a
    reference row); ``n_runs``, ``n_test_windows`` (all runs), ``time_limit``,
    ``parameter_count``, ``train_seconds`` / ``eval_seconds`` {method: [per run]}, ``seconds``
    (the stage's wall time, if given), ``frame`` and ``keys``.
    """
    source = outcome.source
    methods, intervals = {}, {}
    for row in outcome.rows:
        per_run = [metrics.aggregate(recs) for recs in outcome.records[row]]
        methods[row] = {k: [json_float(v[k]) for v in per_run] for k in metrics.METRIC_KEYS}
        by_run = [window_values(recs) for recs in outcome.records[row]]
        intervals[row] = {
            k: [json_float(x) for x in bootstrap_mean_over_runs([v[k] for v in by_run])]
            for k in metrics.METRIC_KEYS
        }
    by = {m: [j for j in outcome.jobs if j["method"] == m] for m in LEARNT_METHODS}
    counts = {
        k: [len(s.get(k, ())) for s in outcome.splits]
        for k in ("train", "val", "test", REFERENCE_SPLIT)
    }
    folds = [
        source.fold_info(outcome.parts, r) | {f"n_{k}": v[r] for k, v in counts.items()}
        for r in range(len(outcome.splits))
    ]
    out = {
        "format": RESULTS_FORMAT,
        "dataset": outcome.dataset,
        "dataset_name": source.title,
        "rows": outcome.rows,
        "methods": methods,
        "intervals": intervals,
        "interval_of": INTERVAL_OF,
        "n_windows": {row: [len(recs) for recs in outcome.records[row]] for row in outcome.rows},
        "folds": folds,
        "scenes": _scenes(outcome.parts),
        "robots": _robots(outcome.parts),
        "rules": _rules(source),
        "n_runs": len(outcome.splits),
        "n_test_windows": int(sum(counts["test"])),
        "time_limit": source.time_limit,
        "parameter_count": {m: int(by[m][0]["parameter_count"]) for m in LEARNT_METHODS if by[m]},
        "train_seconds": {m: [j["train_seconds"] for j in by[m]] for m in LEARNT_METHODS},
        "eval_seconds": {m: [j["eval_seconds"] for j in by[m]] for m in LEARNT_METHODS},
        "seconds": None if seconds is None else round(float(seconds), 1),
        "frame": {
            "origin": "ego start",
            "heading": "ego initial heading -> +x",
            "scale_m": source.scale,
        },
        "keys": sorted(
            Path(j[k]).name for j in outcome.jobs for k in ("train_artefact", "eval_artefact")
        ),
    }
    check = ground_truth_difference(outcome)
    if check is not None:
        out["ground_truth_check"] = check
        out["metric_validity"] = metric_validity(outcome)
    return out


# --- Fig. 6 --------------------------------------------------------------------------------------

SAMPLE_RULE = (
    "run 0's test windows where the methods' paths differ most (the largest mean over time of "
    "the widest distance between two methods' robots at a step), one window per clip (scene) "
    "before a second, ties by time (scene, clip, start)"
)
"""How Fig. 6's windows are chosen (:func:`samples`)."""
SAMPLE_ROWS = (*LEARNT_METHODS, STRAIGHT_LINE)
"""Fig. 6's columns."""


def path_spread(records: Sequence[EpisodeRecord]) -> float:
    """How far apart the robot paths of ``records`` (one window, one record per method) are: the
    mean over time steps of the largest distance between two robots at the same step [m], a path
    held at its last position once its episode has ended; 0 for one record."""
    longest = max(len(r.robot_pose) for r in records)
    xy = np.stack(  # (methods, T, 2), each path padded with its last position
        [np.pad(r.robot_pose[:, :2], ((0, longest - len(r.robot_pose)), (0, 0)), "edge")
         for r in records]
    )  # fmt: skip
    gaps = np.linalg.norm(xy[:, None] - xy[None, :], axis=-1)  # (methods, methods, T)
    return float(gaps.max(axis=(0, 1)).mean())


def samples(outcome: DatasetOutcome, n: int, run: int = 0) -> tuple[list, dict]:
    """Fig. 6's content by :data:`SAMPLE_RULE`: ``n`` test windows of run ``run`` and {row:
    their records} for the rows of :data:`SAMPLE_ROWS`."""
    test = outcome.splits[run]["test"]
    spread = [
        path_spread([outcome.records[m][run][i] for m in SAMPLE_ROWS]) for i in range(len(test))
    ]

    def clip(i: int) -> tuple:
        return test[i].info["scene"], test[i].info.get("clip", "")

    def rank(i: int) -> tuple:
        return -spread[i], *clip(i), test[i].t_start

    ranked = sorted(range(len(test)), key=rank)
    best = {}  # clip -> its window of the widest spread, in the order of the ranking
    for i in ranked:
        best.setdefault(clip(i), i)
    firsts = set(best.values())
    idx = [*best.values(), *(i for i in ranked if i not in firsts)][:n]
    return [test[i] for i in idx], {
        m: [outcome.records[m][run][i] for i in idx] for m in SAMPLE_ROWS
    }


__all__ = [
    "GROUND_TRUTH_CHECK",
    "INTERVAL_OF",
    "RESULTS_FORMAT",
    "SAMPLE_ROWS",
    "SAMPLE_RULE",
    "ground_truth_difference",
    "path_spread",
    "results_json",
    "samples",
]
