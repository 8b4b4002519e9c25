"""The hand-made results files of the report's tests (tests/test_report_*.py): per-run
values around a mean, one builder per results file, the whole folder, writing it."""

from __future__ import annotations

import json

from socialnav_lib.report.build import build_report
from socialnav_lib.report.format import load_paper_reference

PAPER = load_paper_reference()
NOISE = (-0.02, 0.01, 0.0, 0.02, -0.01)  # per-run offsets, mean 0


def runs(mean: float, scale: float = 1.0) -> list[float]:
    """Five runs around ``mean`` (offsets ``scale * NOISE``)."""
    return [round(mean + scale * e, 6) for e in NOISE]


def rates(success: float) -> list[float]:
    """Five per-run success rates around ``success`` [%]; 0 and 100 % are the same in every run
    (a rate stays in 0..100)."""
    return runs(success, 0 if success in (0, 100) else 50)


def method(izic, pzic, mdtp, collisions=0.05, nav=32.0, success=95.0) -> dict:
    return {
        "izic": runs(izic),
        "pzic": runs(pzic),
        "mdtp": runs(mdtp),
        "collisions": runs(collisions, 0.5),
        "navigation_time": runs(nav, 10),
        "success": rates(success),
        "path_length": runs(18.5),
    }


TIED_IZIC = [0.095, 0.08, 0.10, 0.09, 0.095]
"""GE+BC's IZIC runs tied with GE+CNMP's (mean 0.092 against 0.09, paired t-test p > 0.05)."""


def sim_eval(cnmp_wins: bool = True) -> dict:
    good, bad = (0.09, 1.10, 1.20), (0.30, 1.50, 0.90)
    methods = {
        "BC": method(*(bad if cnmp_wins else good)),
        "Diffusion Policy": method(0.25, 1.40, 1.00),
        "GE+BC": (  # better than BC on its other three metrics only where claim 2 holds
            method(0.15, 1.30, 1.05, collisions=0.02, nav=31.0, success=98.0)
            if cnmp_wins
            else method(0.15, 1.30, 1.05)
        ),
        "GE+CNMP": method(*(good if cnmp_wins else bad)),
        "GE+CNMP (lambda=0)": method(0.12, 1.2, 1.1),
        "CNMP (raw states)": method(0.2, 1.3, 1.0),
    }
    if cnmp_wins:  # hand-checked cell: mean 0.30, sample std sqrt(0.0008 / 4) = 0.0141
        methods["BC"]["izic"] = [0.28, 0.30, 0.30, 0.30, 0.32]
    counts = {m: 800_000 + i for i, m in enumerate(methods)}
    return {
        "methods": methods,
        "param_counts": counts,
        "latency_ms": {m: 1.5 for m in methods},
        "per_scenario": {m: {"1": {"izic": 0.1, "mdtp": 1.0}, "2": {"izic": 0.2}} for m in methods},
        "n_runs": 5,
        "episodes_per_run": 160,
    }


def ablation(transformer_best: bool = True) -> dict:
    base = {"transformer": 0.010, "gatv2": 0.040, "gcn": 0.480}
    if not transformer_best:  # layers barely matter, poolings do, GATv2 lowest
        base = {"transformer": 0.050, "gatv2": 0.049, "gcn": 0.051}
    pool = {"mean": 0.0, "max": 0.0 if transformer_best else 0.1, "attention": 0.001}
    cells = {f"{lay}/{p}": runs(base[lay] + pool[p], 0.01) for lay in base for p in pool}
    cells["transformer/max"] = (
        [0.0101, 0.0099, 0.0102, 0.0098, 0.0100] if transformer_best else (runs(0.15, 0.01))
    )
    return {"runs": cells, "seconds": 12.0}


def score(value: float, half_width: float = 0.02) -> dict:
    """A score of the clustering tests with its interval."""
    return {"value": value, "interval": [value - half_width, value + half_width]}


def tsne(clusters: bool = True, n_higher: int = 8, half_width: float = 0.02) -> dict:
    """A format-2 ``tsne.json``: the GFAE scores 0.1 above raw's 0.5 on the first ``n_higher``
    of the 8 clustering tests (difference interval +-``half_width``), the same on the others;
    without ``clusters`` the same on all."""
    raw = {"silhouette": 0.05, "knn_accuracy": 0.40, "chance": 0.25}
    gfae = {"silhouette": 0.45, "knn_accuracy": 0.95, "chance": 0.25}
    scores, i = {}, 0
    for test in ("cross_n_knn", "silhouette"):
        for view in ("full", "tsne2d"):
            for order in ("recorded", "shuffled"):
                d = 0.1 if clusters and i < n_higher else 0.0
                cell = {"raw": score(0.5), "gfae": score(0.5 + d) | {"runs": [0.5 + d] * 5}}
                cell["difference"] = score(d, half_width)
                scores.setdefault(test, {}).setdefault(view, {})[order] = cell
                i += 1
    tests = {"scores": scores, "chance": 0.25, "k": 5, "n_states": 3000, "n_demos": 160}
    tests |= {"runs": {"full": 5, "tsne2d": 1}, "level": 0.95, "resamples": 2000}
    return {"raw": raw, "gfae": gfae if clusters else raw, "format": 2, "tests": tests}


def rw_row(mdtp, collisions, success, pzic=1.0, izic=0.10, nav=5.0, path=4.0) -> dict:
    """One row of a format-2 real-world file: {metric: five per-run values}."""
    return {
        "mdtp": runs(mdtp), "collisions": runs(collisions, 1), "success": rates(success),
        "pzic": runs(pzic), "izic": runs(izic), "navigation_time": runs(nav, 10),
        "path_length": runs(path), "personal_zone_time": runs(0.5),
    }  # fmt: skip


def real_world(dataset: str = "navwareset", cnmp_wins: bool = True, social: bool = True) -> dict:
    """A hand-made format-2 ``real_world_<dataset>.json`` (notes: rw_schema): GE+CNMP beats BC
    on MDTP, collisions, success (``cnmp_wins``; else they swap), beats the Straight line on
    MDTP and PZIC (``social``; else the Straight line has GE+CNMP's social metrics) and is close
    to the Ground Truth."""
    good = rw_row(1.30, 0.05, 97.0, pzic=0.8, path=5.0)
    bad = rw_row(1.00, 0.90, 55.0, pzic=2.0)
    methods = {
        "BC": bad if cnmp_wins else good,
        "GE+CNMP": good if cnmp_wins else bad,
        "Straight line": rw_row(1.10, 0.30, 100.0, pzic=1.5),
        "Stand still": rw_row(1.50, 0.02, 0.0) | {"navigation_time": [None] * 5},
        "Ground Truth": rw_row(1.40, 0.0, 100.0, pzic=0.6),
        "Ground Truth, non-compliant": rw_row(1.00, 0.10, 100.0, pzic=1.4),
    }
    if not social:  # no better (and no worse) than driving straight on any social metric
        methods["Straight line"] |= {c: methods["GE+CNMP"][c] for c in ("mdtp", "pzic", "izic")}
    navware = dataset == "navwareset"
    if not navware:
        del methods["Ground Truth, non-compliant"]

    def interval(metric: str, v: list) -> list[float] | None:
        lo, hi = sum(v) / 5 - 0.05, sum(v) / 5 + 0.05
        return [max(lo, 0.0), min(hi, 100.0)] if metric == "success" else [lo, hi]

    intervals = {
        r: {c: None if None in v else interval(c, v) for c, v in m.items()}
        for r, m in methods.items()
    }
    folds = [
        {
            "run": r,
            "train_scenes": ["a", "b"],
            "val_scenes": ["c"],
            "test_scenes": [f"scene {3 * r + 1}", f"scene {3 * r + 2}"],
            "reference_scenes": [f"scene {3 * r + 20}"] if navware else [],
            "n_train": 400 + r,
            "n_val": 50,
            "n_test": 12,
            "n_reference": 9 if navware else 0,
        }
        for r in range(5)
    ]
    out = {
        "format": 2, "dataset": dataset, "dataset_name": dataset, "rows": list(methods),
        "methods": methods, "intervals": intervals, "interval_of": "mean over runs",
        "n_windows": {r: [12] * 5 for r in methods}, "folds": folds,
        "robots": {"HSR": {"v_max": 0.42, "a_max": 0.61}, "Jackal": {"v_max": 1.2, "a_max": 1.5}}
        if navware else {"pedestrian": {"v_max": 1.8, "a_max": 2.0}},
        "rules": {"window_length": 5.0, "rate": 20.0, "stride": 1.0, "min_travel": 1.5,
                  "time_limit": 7.5, "personal_zone": 1.2, "n_crowd": 10, "crowd_radius": 10.0,
                  "folds": "run r tests on the scenes of fold r, validates on fold r + 1."},
        "n_runs": 5, "n_test_windows": 60, "time_limit": 7.5,
        "scenes": {"scene 1": {"robot": "HSR", "scenario": "Blind Corner", "compliant": True,
                               "kept": 40, "interaction": 12}},
    }  # fmt: skip
    if navware:
        out["ground_truth_check"] = {
            "mdtp": {"compliant": 1.4, "non_compliant": 1.0, "difference": 0.4,
                     "interval": [0.3, 0.5], "better": True},
            "pzic": {"compliant": 0.6, "non_compliant": 1.4, "difference": -0.8,
                     "interval": [-1.6, 0.1], "better": False},
        }  # fmt: skip
    return out


def fit_cell(mean: float, reference: bool = False) -> dict:
    """One ``fit.json`` cell: five runs around ``mean``, or the one value of a reference that
    needs no model (as the stage writes it)."""
    if reference:
        return {"runs": [mean], "mean": mean, "std": None, "min": mean, "max": mean}
    x = runs(mean)
    return {"runs": x, "mean": mean, "std": 0.015, "min": min(x), "max": max(x)}


def fit() -> dict:
    """A hand-made ``fit.json``: GE+CNMP, BC (no prediction at tau = 0) and one reference."""

    def row(e0, e1, e3, reference=False):
        cells = [None if e is None else fit_cell(e, reference) for e in (e0, e1, e3)]
        overall = dict(zip(("0", "1", "3"), cells, strict=True))
        return {"reference": reference, "family": None if reference else "cnmp", "runs": None,
                "holds": None, "seconds": 1.0, "overall": overall,
                "per_scenario": {"1": overall}}  # fmt: skip

    methods = {"GE+CNMP": row(0.4, 0.6, 1.2), "BC": row(None, 0.3, 0.8),
               "Blind mean path": row(0.5, 0.6, 0.9, reference=True)}  # fmt: skip
    return {"every": 1.0, "methods": methods, "n_demos": 32, "n_runs": 5, "n_starts": 825,
            "offsets": [0.0, 1.0, 3.0], "scenarios": {"1": {"demos": 8, "starts": 200}},
            "seconds": 95.0, "split": "test"}  # fmt: skip


def full_results(**flags) -> dict[str, dict]:
    overall = {"izic": 0.02, "pzic": 0.9, "mdtp": 1.3, "collisions": 0.0, "success": 100.0}
    return {
        "environment.json": {
            "python": "3.11.9",
            "platform": "Linux",
            "cpu": "x86_64",
            "cores": 2,
            "libraries": {"torch": "2.13.0", "numpy": "2.0"},
            "profile": "default",
            "seed": 0,
        },
        "timings_default.json": {"scenarios": 30.0, "demonstrations": 90.0},
        "demonstrations_quality.json": {
            "overall": {**overall, "navigation_time": 30.0, "path_length": 18.2},
            "per_scenario": {"1": overall},
            "n_demos": 160,
            "collection_seconds": 90.0,
        },
        "gfae_ablation.json": ablation(flags.get("transformer_best", True)),
        "tsne.json": tsne(flags.get("clusters", True)),
        "sim_eval.json": sim_eval(flags.get("cnmp_wins", True)),
        "fit.json": fit(),
        "real_world_navwareset.json": real_world("navwareset", flags.get("real_wins", True)),
        "real_world_eth_ucy.json": {**real_world("eth_ucy", flags.get("real_wins", True)),
                                    "deviations": ["ego is a pedestrian"]},
    }  # fmt: skip


def write(out_dir, results: dict[str, dict]) -> None:
    folder = out_dir / "data" / "results"
    folder.mkdir(parents=True, exist_ok=True)
    for name, obj in results.items():
        (folder / name).write_text(json.dumps(obj))


def line_of(text: str, start: str) -> str:
    return next(line for line in text.splitlines() if line.startswith(start))


def build_report_of(out_dir, results: dict[str, dict]) -> str:
    write(out_dir, results)
    return build_report(out_dir)
