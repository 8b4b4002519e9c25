"""report: paper_results.md from fixture results: bolding, side by side, verdicts, --check."""

from __future__ import annotations

import json
import re

import pytest

from socialnav_lib.report import build as report
from socialnav_lib.report.build import build_report, load_results
from socialnav_lib.report.claims import evaluate_claims
from socialnav_lib.report.format import load_paper_reference

# fixture runs often differ by a constant (up to rounding): scipy warns, the test is still right
pytestmark = pytest.mark.filterwarnings("ignore:Precision loss:RuntimeWarning")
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


def sim_eval(cnmp_wins: bool = True) -> dict:
    good, bad = (0.09, 1.10, 1.20), (0.30, 1.50, 0.90)
    methods = {
        "BC": method(*(bad if cnmp_wins else good)),
        "Diffusion Policy": method(0.25, 1.40, 1.00),
        "GE+BC": method(0.15, 1.30, 1.05, collisions=0.02, nav=31.0, success=98.0),
        "GE+CNMP": method(*(good if cnmp_wins else bad)),
        "GE+CNMP (lambda=0)": method(0.12, 1.2, 1.1),
        "CNMP (raw states)": method(0.2, 1.3, 1.0),
    }
    if cnmp_wins:  # hand-checked cell: mean 0.30, sample std sqrt(0.0008 / 4) = 0.0141
        methods["BC"]["izic"] = [0.28, 0.30, 0.30, 0.30, 0.32]
    # GE+CNMP izic: a second method not significantly different from the best -> both bold
    methods["GE+BC"]["izic"] = [0.095, 0.08, 0.10, 0.09, 0.095] if cnmp_wins else runs(0.15)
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


def verdicts(tmp_path, **flags) -> list[str]:
    write(tmp_path, full_results(**flags))
    return [v.verdict for v in evaluate_claims(load_results(tmp_path), PAPER)]


def line_of(text: str, start: str) -> str:
    return next(line for line in text.splitlines() if line.startswith(start))


def test_table_i_bold_follows_paired_ttest(tmp_path):
    write(tmp_path, full_results())
    text = build_report(tmp_path)
    table = text.split("## Table I")[1].split("### Paper vs ours")[0]
    cnmp, gebc, bc = (line_of(table, f"| {m} |") for m in ("GE+CNMP (ours)", "GE+BC", "BC"))
    izic = [row.split(" | ")[1] for row in (cnmp, gebc, bc)]
    assert izic[0].startswith("**0.09 ±")  # best
    assert izic[1].startswith("**0.09 ±")  # mean 0.092, paired t-test p > 0.05: bold too
    assert izic[2] == "0.30 ± 0.01"  # significantly worse: not bold
    assert line_of(table, "| Demonstrations |").split(" | ")[1] == "0.02"  # single value
    assert "(lambda=0)" not in table  # extra rows are not in the bolded table


def test_the_kernel_reference_row_is_shown_but_never_bolded_nor_compared(tmp_path):
    results = full_results()
    sim = results["sim_eval.json"]
    best = method(0.01, 0.5, 2.0, collisions=0.0, nav=25.0, success=100.0)  # best everywhere
    sim["methods"]["Kernel regression"] = best
    sim["per_scenario"]["Kernel regression"] = {"1": {"izic": 0.0, "mdtp": 2.0}}
    sim["param_counts"]["Kernel regression"] = 0
    write(tmp_path, results)
    text = build_report(tmp_path)
    table = text.split("## Table I")[1].split("### Paper vs ours")[0]
    row = line_of(table, "| Kernel regression |")
    assert row.split(" | ")[1] == "0.01 ± 0.02" and "**" not in row  # shown, not bold
    assert line_of(table, "| GE+CNMP (ours) |").split(" | ")[1].startswith("**0.09 ±")
    assert table.index("| Kernel regression |") < table.index("| Demonstrations |")
    assert "The Kernel regression row is a reference" in table
    extra = text.split("### Extra rows")[1].split("###")[0]
    assert "Kernel regression" not in extra  # it is in Table I already
    assert "| 1 / Kernel regression |" in text  # per scenario
    claims = evaluate_claims(load_results(tmp_path), PAPER)
    assert claims[0].verdict == "replicated" and "Kernel" not in " ".join(claims[0].evidence)


def test_side_by_side_difference_hand_checked(tmp_path):
    write(tmp_path, full_results())
    text = build_report(tmp_path)
    # BC IZIC: paper 0.26 ± 0.07; ours mean 0.30, std sqrt(0.0008 / 4) = 0.014; 0.30 - 0.26
    assert "| BC | IZIC | 0.26 ± 0.07 | 0.30 ± 0.01 | +0.04 |" in text
    assert "| GE+CNMP | 800,003 | 800K | 1.50 |" in text  # params: ours, paper, latency


def test_table_ii_bold_over_nine_cells(tmp_path):
    write(tmp_path, full_results())
    section = build_report(tmp_path).split("## Table II")[1].split("### Paper vs ours")[0]
    row = line_of(section, "| TransformerConv |").split(" | ")
    assert row[1].startswith("**0.010") and row[2].startswith("**0.010")  # mean, max pooling
    assert not line_of(section, "| GATv2Conv |").split(" | ")[1].startswith("**")


def table_iii_part(text: str, title: str) -> str:
    """One dataset's part of the Table III section."""
    return text.split(f"### {title}")[1].split("\n## ")[0].split("\n### ")[0]


NAVWARE = "NavWareSet (15 compliant scenes, 5 folds by scene)"
ETH_UCY = "ETH/UCY (5 scenes, leave one scene out)"


def test_table_iii_section_has_protocol_folds_every_row_and_intervals(tmp_path):
    write(tmp_path, full_results())
    text = build_report(tmp_path)
    part = table_iii_part(text, NAVWARE)
    assert "windows of 5 s at 20 Hz, starting 1 s apart" in part
    assert "HSR v_max 0.42 m/s, a_max 0.61 m/s²; Jackal v_max 1.20 m/s" in part
    assert "Folds: run r tests on the scenes of fold r, validates on fold r + 1." in part
    assert "| Run | Test scenes | Train | Val | Test | Reference (Ground Truth, non-" in part
    assert "| 3 | scene 10, scene 11 | 403 | 50 | 12 | 9 |" in part  # the fold table
    assert part.count("| scene ") == 6  # 5 folds and the one scene of the scenes table
    assert "| scene 1 | HSR | Blind Corner | yes | 40 | 12 |" in part
    for row in real_world()["rows"]:
        assert f"| {row} |" in part.split("Paper (SCAND)")[0]
    # Ground Truth MDTP: runs(1.40), mean 1.40, std 0.0158; interval mean -/+ 0.05
    assert "| Ground Truth | 1.40 ± 0.02 [1.35, 1.45] |" in part
    assert "| Stand still |" in part and "| n/a |" in line_of(part, "| Stand still |") + " "
    assert "| GE+CNMP | MDTP (m) | **1.28 ± 0.05** | **1.30 ± 0.02** | +0.02 |" in part
    eth = table_iii_part(text, ETH_UCY)
    assert "Ground Truth, non-compliant" not in eth.split("Table III:")[1]
    assert "| 0 | scene 1, scene 2 | 400 | 50 | 12 |\n" in eth  # no reference windows


def test_table_iii_states_one_definition_its_interval_is_of_the_mean_over_runs(tmp_path):
    write(tmp_path, full_results())
    text = build_report(tmp_path)
    head = text.split("## Table III")[1].split("\n### ")[0]
    assert "the bootstrap 95 % interval of that same mean over runs" in head
    assert "within the run" in head and "pooled" not in head
    part = table_iii_part(text, NAVWARE)
    brackets = (
        "[bootstrap 95 % interval of the mean over runs, each run's test windows resampled "
        "within the run]"
    )
    assert part.count(brackets) == 2  # Table III and its guidelines' metrics
    assert "| Ground Truth | 1.40 ± 0.02 [1.35, 1.45] |" in part


def test_table_iii_leaves_out_the_pooled_intervals_of_older_results(tmp_path):
    """A file without ``interval_of`` has intervals of the pooled windows' mean, another
    statistic than the cell's: they are left out, and the table says to rerun the stage."""
    results = full_results()
    del results["real_world_navwareset.json"]["interval_of"]
    write(tmp_path, results)
    text = build_report(tmp_path)
    part = table_iii_part(text, NAVWARE)
    assert part.count("*old intervals left out*") == 2
    assert "rerun the stage `real_world`" in part
    assert "| Ground Truth | 1.40 ± 0.02 |" in part  # no brackets
    assert "*old intervals left out*" not in table_iii_part(text, ETH_UCY)


def test_table_iii_bold_only_if_significant(tmp_path):
    results = full_results()
    ge = results["real_world_navwareset.json"]["methods"]["GE+CNMP"]
    ge["success"] = [100.0, 40.0, 100.0, 40.0, 100.0]  # better mean, not significant
    write(tmp_path, results)
    table = table_iii_part(build_report(tmp_path), NAVWARE).split("Paper (SCAND)")[0]
    table = table[table.index("| Method |") :]
    header = [h.strip() for h in line_of(table, "| Method |").split("|")[1:-1]]
    assert header[1:] == ["MDTP (m)", "Collisions", "Success Rate (%)", "PZIC", "IZIC",
                          "Navigation Time (s)", "Path length (m)"]  # fmt: skip
    cells = dict(zip(header, line_of(table, "| GE+CNMP |").split(" | "), strict=False))
    assert cells["MDTP (m)"].startswith("**1.30") and cells["Collisions"].startswith("**0.05")
    assert cells["PZIC"].startswith("**0.80")  # lower is better, significantly
    assert not cells["Success Rate (%)"].startswith("**")  # not significant
    assert not cells["IZIC"].startswith("**")  # identical runs
    assert not cells["Path length (m)"].startswith("**")  # no direction: never bold
    bold_lines = [line for line in table.splitlines() if "**" in line]
    assert len(bold_lines) == 1 and bold_lines[0].startswith("| GE+CNMP |")


def test_ground_truth_check_for_navwareset_only(tmp_path):
    write(tmp_path, full_results())
    text = build_report(tmp_path)
    question = "does the compliant Ground Truth score better than the non-compliant one"
    assert question in table_iii_part(text, NAVWARE)
    assert question not in table_iii_part(text, ETH_UCY)
    assert (
        "- MDTP (m): compliant 1.40, non-compliant 1.00, difference +0.40 [+0.30, +0.50]: the "
        "compliant robot scores better\n- PZIC: compliant 0.60, non-compliant 1.40, difference "
        "-0.80 [-1.60, +0.10]: not told apart (the interval reaches 0)" in text
    )
    claim = text.split("### Claim 5")[1]
    assert (
        "NavWareSet, ground-truth check (not part of the verdict): the metrics tell the "
        "compliant robot from the non-compliant one on MDTP (m) only" in claim
    )
    assert "ETH/UCY, ground-truth check" not in claim


def test_format_1_file_asks_to_rerun_the_stage(tmp_path):
    old = {"methods": {"BC": {"mdtp": [1.0]}}, "n_test_windows": 3}  # no "format": format 1
    write(tmp_path, full_results() | {"real_world_navwareset.json": old})
    text = build_report(tmp_path)
    message = (
        "*Old results*: `data/results/real_world_navwareset.json` is format 1 (runs with random "
        "seeds on one scene); Table III needs format 2 (folds by scene): rerun the stage "
        "`real_world`"
    )
    assert message in table_iii_part(text, NAVWARE)
    assert f"- NavWareSet: {message}" in text.split("### Claim 5")[1]
    assert "| GE+CNMP | MDTP (m) | **1.28 ± 0.05** | — | — |" in table_iii_part(text, NAVWARE)
    write(tmp_path, {"real_world_eth_ucy.json": old, "real_world_navwareset.json": old})
    assert evaluate_claims(load_results(tmp_path), PAPER)[4].verdict == "not tested yet"
    write(tmp_path, {"real_world_eth_ucy.json": old | {"format": 3}})
    with pytest.raises(ValueError, match="real_world_eth_ucy.json: format: expected 1 or 2"):
        build_report(tmp_path)


def claim_5(tmp_path, **files) -> tuple[str, str]:
    """Claim 5's verdict and evidence with the real-world files ``files`` (dataset: flags)."""
    write(tmp_path, {f"real_world_{d}.json": real_world(d, **f) for d, f in files.items()})
    v = evaluate_claims(load_results(tmp_path), PAPER)[4]
    return v.verdict, "\n".join(v.evidence)


def test_claim_5_follows_the_rule(tmp_path):
    both = dict.fromkeys(("navwareset", "eth_ucy"), {})
    verdict, ev = claim_5(tmp_path / "a", **both)
    assert verdict == "replicated"
    assert "NavWareSet, MDTP (m), GE+CNMP vs BC: 1.300 vs 1.000 (p = 0): significant" in ev
    pzic = line_of(ev, "ETH/UCY, PZIC, GE+CNMP vs Straight line: 0.800 vs 1.500 (p = ")
    assert pzic.endswith("): significantly better")
    assert (
        "ETH/UCY: GE+CNMP has shown social behaviour (significantly better than the Straight "
        "line on MDTP (m), PZIC, significantly worse on none)" in ev
    )
    loses = {"cnmp_wins": False, "social": False}
    assert claim_5(tmp_path / "b", navwareset=loses, eth_ucy=loses)[0] == "not replicated"
    assert claim_5(tmp_path / "c", navwareset={}, eth_ucy=loses)[0] == "partly replicated"
    assert claim_5(tmp_path / "d", eth_ucy={})[0] == "replicated"  # NavWareSet not run
    tie = real_world("eth_ucy")  # (b) and (c) without (a): BC as good as GE+CNMP
    tie["methods"]["BC"] = tie["methods"]["GE+CNMP"]
    write(tmp_path / "e", {"real_world_eth_ucy.json": tie})
    v = evaluate_claims(load_results(tmp_path / "e"), PAPER)[4]
    assert (
        v.verdict == "partly replicated" and "ETH/UCY: GE+CNMP has shown social" in v.evidence[-2]
    )


def test_claim_5_beating_bc_is_not_social_behaviour(tmp_path):
    # GE+CNMP beats BC significantly on all three, is close to the Ground Truth, but is no
    # better than driving straight to the goal on any social metric
    flat = {"social": False}
    verdict, ev = claim_5(tmp_path, navwareset=flat, eth_ucy=flat)
    assert verdict == "partly replicated"
    assert ev.count(": significant\n") == 6  # (a) on every metric of both datasets
    assert "NavWareSet, IZIC, GE+CNMP vs Straight line: 0.100 vs 0.100 (p = undefined " in ev
    assert (
        "NavWareSet: GE+CNMP has not shown that it learnt social behaviour (significantly "
        "better than the Straight line on no social metric, significantly worse on none)" in ev
    )
    worse = real_world()
    worse["methods"]["Straight line"]["pzic"] = runs(0.5)  # better than GE+CNMP's 0.8
    write(tmp_path, {"real_world_navwareset.json": worse})
    ev = "\n".join(evaluate_claims(load_results(tmp_path), PAPER)[4].evidence)
    assert (
        "has not shown that it learnt social behaviour (significantly better than the "
        "Straight line on MDTP (m), significantly worse on PZIC)" in ev
    )


@pytest.mark.parametrize(
    ("flags", "expected"),
    [
        ({}, ["replicated"] * 5),
        (
            {"cnmp_wins": False, "transformer_best": False, "clusters": False, "real_wins": False},
            ["not replicated"] * 5,
        ),
    ],
)
def test_verdicts_follow_the_rules(tmp_path, flags, expected):
    assert verdicts(tmp_path, **flags) == expected


def test_partial_verdicts(tmp_path):
    results = full_results()
    results["tsne.json"] = tsne(n_higher=2)  # the GFAE higher on 2 of the 8 tests only
    results["real_world_eth_ucy.json"] = real_world("eth_ucy", cnmp_wins=False)  # one fails
    write(tmp_path, results)
    got = [v.verdict for v in evaluate_claims(load_results(tmp_path), PAPER)]
    assert got[3] == "partly replicated" and got[4] == "partly replicated"


def test_claim_4_counts_a_difference_inside_its_interval_as_none(tmp_path):
    """The GFAE scores 0.1 above raw on every test, but each interval holds 0: no difference,
    so claim 4 is not replicated; with intervals that exclude 0 it is."""
    results = full_results()
    results["tsne.json"] = tsne(half_width=0.11)
    write(tmp_path, results)
    claim = evaluate_claims(load_results(tmp_path), PAPER)[3]
    assert claim.verdict == "not replicated"
    assert "GFAE higher on 0 of 8 tests, lower on 0" in claim.evidence[-1]
    assert "+0.100 [-0.010, +0.210]" in build_report(tmp_path)
    results["tsne.json"] = tsne(half_width=0.09)
    write(tmp_path, results)
    assert evaluate_claims(load_results(tmp_path), PAPER)[3].verdict == "replicated"


def test_a_tsne_file_older_than_the_clustering_tests_is_not_tested(tmp_path):
    results = full_results()
    results["tsne.json"] = {k: v for k, v in tsne().items() if k not in ("format", "tests")}
    write(tmp_path, results)
    assert evaluate_claims(load_results(tmp_path), PAPER)[3].verdict == "not tested yet"
    assert "`data/results/tsne.json` is format 1" in build_report(tmp_path)


def test_claim_3_needs_transformerconv_significantly_lower(tmp_path):
    """TransformerConv lowest by mean in every column, but GATv2Conv's runs straddle its own
    (no significant difference): (a) fails, claim 3 is only partly replicated."""
    results = full_results()
    for p in ("mean", "max", "attention"):
        low = results["gfae_ablation.json"]["runs"][f"transformer/{p}"]
        results["gfae_ablation.json"]["runs"][f"gatv2/{p}"] = [
            x + e for x, e in zip(low, (0.004, -0.003, 0.003, -0.002, 0.0005), strict=True)
        ]
    write(tmp_path, results)
    claim = evaluate_claims(load_results(tmp_path), PAPER)[2]
    assert claim.verdict == "partly replicated"
    assert (
        "GATv2Conv 0.0" in claim.evidence[0] and "not significantly different" in claim.evidence[0]
    )


def test_missing_results_say_not_run_yet(tmp_path):
    text = build_report(tmp_path)  # no results at all
    assert text.count("*Not run yet*") >= 7
    assert text.count("**not tested yet**") == 5
    write(tmp_path, {k: v for k, v in full_results().items() if k != "sim_eval.json"})
    text = build_report(tmp_path)
    assert "`data/results/sim_eval.json` is missing" in text
    assert [v.verdict for v in evaluate_claims(load_results(tmp_path), PAPER)][:3] == [
        "not tested yet",
        "not tested yet",
        "replicated",
    ]


def test_figures_deviations_and_wall_time(tmp_path):
    write(tmp_path, full_results())
    (tmp_path / "figures").mkdir()
    for name in ("tsne_raw_vs_gfae.png", "real_world_samples_eth_ucy.png"):
        (tmp_path / "figures" / name).write_bytes(b"png")
    text = build_report(tmp_path)
    assert "![Fig. 5: t-SNE of the raw crowd states and of the GFAE embeddings]" in text
    assert "figures/real_world_samples_eth_ucy.png" in text and "scenarios.png" not in text
    assert "- `real_world_eth_ucy.json`: ego is a pedestrian" in text
    assert "| **total** | **120.0** | **2.0** |" in text


def test_the_deviations_are_the_protocols_table_rendered_once(tmp_path):
    rows = report.load_deviations()
    assert len(rows) >= 5 and all(len(r) == 3 for r in rows)
    assert rows[0][0] == "SEAN 2.0 (Unity) warehouse"
    write(tmp_path, full_results())
    section = build_report(tmp_path).split("## Deviations\n")[1].split("\n## ")[0]
    assert all(f"| {p} | {h} | {w} |" in section for p, h, w in rows)
    readme = (report.PROTOCOL.parents[1] / "README.md").read_text(encoding="utf-8")
    assert rows[0][1] not in readme and "docs/protocol.md#deviations-from-the-paper" in readme
    bad = tmp_path / "protocol.md"
    bad.write_text(
        "## Deviations from the paper\n\n| paper | here | why |\n|---|---|---|\n| a | b |\n"
    )
    with pytest.raises(ValueError, match="expected 3 cells"):
        report.load_deviations(bad)
    bad.write_text("## Other\n")
    with pytest.raises(ValueError, match="no section"):
        report.load_deviations(bad)


def test_every_figure_has_its_own_caption_and_the_gifs_are_linked(tmp_path):
    write(tmp_path, full_results())
    figures = tmp_path / "figures"
    figures.mkdir()
    names = [name for name, _ in report.FIGURES] + ["new_figure.png"]
    gifs = [f"{p}{s}.gif" for p, _ in report.ANIMATIONS for s in (1, 2, 3, 4)]
    for name in names + gifs:
        (figures / name).write_bytes(b"x")
    section = build_report(tmp_path).split("## Figures\n")[1].split("\n## ")[0]
    captions = re.findall(r"^- (.*): `figures/", section, flags=re.M)
    assert len(captions) == len(names) == len(set(captions))  # one each, no two alike
    assert not any("(none, ours" in c for c in captions)
    assert "Ours: new figure" in captions
    assert "cost" in dict(report.FIGURES)["cost_scaling.png"]
    for gif in gifs:
        assert f"[figures/{gif}](figures/{gif})" in section
    assert "a GE+CNMP episode of scenario 3" in section


def test_a_results_key_nobody_reads_is_refused_naming_the_file_and_key(tmp_path):
    results = full_results()
    assert "collected in 90 s" in build_report_of(tmp_path / "a", results)
    results["demonstrations_quality.json"]["collect_seconds"] = 90.0  # a misspelt key
    with pytest.raises(
        ValueError, match=r"demonstrations_quality.json: unknown field\(s\) 'collect_seconds'"
    ):
        build_report_of(tmp_path / "b", results)


def build_report_of(out_dir, results: dict[str, dict]) -> str:
    write(out_dir, results)
    return build_report(out_dir)


def test_check_mode_and_determinism(tmp_path, capsys):
    write(tmp_path, full_results())
    assert build_report(tmp_path) == build_report(tmp_path)
    assert report.main(["--out-dir", str(tmp_path), "--check"]) == 1  # nothing written yet
    assert report.main(["--out-dir", str(tmp_path)]) == 0
    path = tmp_path / "paper_results.md"
    assert report.main(["--out-dir", str(tmp_path), "--check"]) == 0
    text = path.read_text()
    path.write_text(text.replace("0.26 ± 0.07", "0.26 ± 0.08", 1))  # a one-character edit
    capsys.readouterr()
    assert report.main(["--out-dir", str(tmp_path), "--check"]) == 1
    assert "1 line(s) -, 1 line(s) +" in capsys.readouterr().out
    assert path.read_text() != text  # --check wrote nothing


def test_training_section_shows_convergence_and_old_files_without_steps(tmp_path):
    m = {"seconds": [10.0, 12.0], "best_val_loss": [0.5, 0.7], "parameter_count": [100, 100]}
    results = full_results() | {
        "training.json": {
            "methods": {
                "BC": m | {"best_step": [40, 100], "steps": [100, 100], "hold": [5.0, 5.0]},
                "GE+CNMP": m | {"best_step": [30, 50]},  # written before "steps" and "hold"
            }
        }
    }
    write(tmp_path, results)
    text = build_report(tmp_path)
    assert "| BC | 5 | 100 | 11.0 | 0.6000 | 70 / 100 | 1 of 2 |" in text
    assert "| GE+CNMP | — | 100 | 11.0 | 0.6000 | 40 / — | — |" in text
    write(tmp_path / "none", full_results())
    assert "`data/results/training.json` is missing (stage `train_policies`)" in build_report(
        tmp_path / "none"
    )


def test_failure_table_lists_every_method_and_scenario(tmp_path):
    results = full_results()
    f = {"n_episodes": 800, "per_scenario": {"1": 3, "4": 40}, "near_misses": 41}
    results["sim_eval.json"]["failures"] = {
        "GE+CNMP": f | {"n_failures": 43, "closest_goal_approach_median": 1.234},
        "BC": {"n_episodes": 800, "n_failures": 0, "per_scenario": {"1": 0, "4": 0},
               "near_misses": 0, "closest_goal_approach_median": None},
    }  # fmt: skip
    write(tmp_path, results)
    text = build_report(tmp_path)
    assert "| Method | Failures | Scenario 1 | Scenario 4 |" in text
    assert "| BC | 0 of 800 | 0 | 0 | — | 0 |" in text
    assert "| GE+CNMP | 43 of 800 | 3 | 40 | 1.23 | 41 |" in text
    assert text.index("| BC | 0 of 800") < text.index("| GE+CNMP | 43 of 800")  # paper's order


def _choices_json() -> dict:
    from socialnav_lib.experiments import choices

    rows = []
    for k, c in enumerate(choices.candidates("BC")):
        success = 100.0 if c.hold == 5.0 else 95.0
        m = {
            "success": [success, success],
            "pzic": [1.0 + k / 10] * 2,
            "izic": [0.0, 0.0],
            "mdtp": [1.0, 1.0],
            "collisions": [0.0, 0.0],
            "navigation_time": [27.0, None],
        }
        rows.append((c, m))
    picked = choices.pick([(c, m) for c, m in rows])
    picks = {"BC": picked} | choices.inherited({"BC": picked})
    return {
        "rule": choices.RULE, "runs": [0, 1], "episodes_per_run": 160, "seed_base": 2_000_000,
        "candidates": [{"choice": c.to_json(), "metrics": m} for c, m in rows],
        "picked": {name: c.to_json() for name, c in picks.items()},
        "inherited": {"Diffusion Policy": "BC"},
    }  # fmt: skip


def test_choices_section_bolds_the_picked_candidate_and_names_the_source(tmp_path):
    write(tmp_path, full_results() | {"choices.json": _choices_json()})
    text = build_report(tmp_path)
    section = text.split("## Choices the paper leaves open")[1].split("\n## ")[0]
    assert "run 0 and 1" not in section and "runs 0 and 1 of each candidate" in section
    assert "| BC | hold 5 s, re-plan 0.2 s | the rule, on validation |" in section
    assert "| Diffusion Policy | hold 5 s | taken from BC |" in section
    assert "| hold 5 s, re-plan 0.2 s | **100.00** | **1.20** |" in section
    assert "| hold 5 s, re-plan 0.5 s | 100.00 | 1.30 |" in section  # more PZIC: not picked
    write(tmp_path / "none", full_results())
    assert "`data/results/choices.json` is missing (stage `choose_settings`)" in build_report(
        tmp_path / "none"
    )


def test_open_loop_section_lists_every_scenario_and_fraction(tmp_path):
    cell = {"end": 0.31, "after": 0.52, "closest": 0.2, "within": 87.5}
    check = {
        "per_scenario": {s: {f: cell for f in ("0.2", "0.5", "0.8")} for s in ("1", "4")},
        "n_runs": 5, "n_demos": 32, "after_seconds": 10.0, "method": "GE+CNMP",
    }  # fmt: skip
    write(tmp_path, full_results() | {"open_loop.json": check})
    section = build_report(tmp_path).split("## Open-loop check")[1].split("\n## ")[0]
    assert "| 4 / 80 % | 0.31 | 0.52 | 0.20 | 87.5 |" in section
    assert section.count("| 1 / ") == 3 and "32 held-out" in section


def test_fit_section_marks_the_references_and_names_who_fits_worse_than_the_blind_path(tmp_path):
    write(tmp_path, full_results())
    section = build_report(tmp_path).split("## How well each method fits")[1].split("\n## ")[0]
    assert "| GE+CNMP | 0.40 ± 0.01 | 0.60 ± 0.01 | 1.20 ± 0.01 | 1.18 – 1.22 |" in section
    assert "| BC | — | 0.30 ± 0.01 |" in section
    assert "| *Blind mean path* (reference) | 0.50 | 0.60 | 0.90 | 0.90 – 0.90 |" in section
    assert "GE+CNMP fits worse than it" in section and "825 moments" in section


def test_the_claims_say_whether_each_verdict_changed_since_the_recorded_ones(tmp_path):
    from socialnav_lib.report.claims import (
        Verdict,
        claims_section,
        load_verdicts_before,
        verdicts_json,
    )

    then = [Verdict(1, "not replicated", "r", ("a 1",)), Verdict(2, "replicated", "r", ("b",))]
    now = [Verdict(1, "replicated", "r", ("a 2",)), Verdict(2, "replicated", "r", ("b",))]
    path = tmp_path / "before.json"
    path.write_text(json.dumps(verdicts_json(then, "abc123")))
    text = claims_section(now, load_verdicts_before(path))
    assert (
        "Since the results of abc123: **changed** from not replicated to replicated, with the "
        "results regenerated." in text
    )
    assert "Then: a 1 Now: a 2" in text
    ruled = [Verdict(1, "not replicated", "old rule", ("a 1",)), then[1]]
    path.write_text(json.dumps(verdicts_json(ruled, "abc123")))
    assert "from not replicated to replicated, under a new rule." in claims_section(
        now, load_verdicts_before(path)
    )
    path.write_text(json.dumps(verdicts_json(then, "abc123")))
    assert "Since the results of abc123: unchanged (replicated)." in text
    assert "Since the results" not in claims_section(now, None)
    assert load_verdicts_before(tmp_path / "missing.json") is None
    path.write_text(json.dumps({"results": "x", "verdicts": [{"claim": 1}]}))
    with pytest.raises(ValueError, match="before.json"):
        load_verdicts_before(path)


@pytest.mark.parametrize(
    ("file", "edit", "named"),
    [
        (
            "sim_eval.json",
            lambda r: r["methods"]["BC"]["izic"].__setitem__(1, "0.3"),
            "sim_eval.json: field 'methods.BC.izic': expected numbers (or null), got '0.3'",
        ),
        (
            "sim_eval.json",
            lambda r: r["methods"]["GE+CNMP"]["mdtp"].pop(),
            "sim_eval.json: field 'methods.GE+CNMP.mdtp': 4 values, expected one per run",
        ),
        (
            "sim_eval.json",
            lambda r: r.__setitem__("n_runs", -3),
            "sim_eval.json: field 'n_runs': expected an integer >= 1",
        ),
        (
            "real_world_navwareset.json",
            lambda r: r["methods"]["BC"]["success"].__setitem__(0, 250.0),
            "real_world_navwareset.json: field 'methods.BC.success': expected percentages in 0..100",
        ),
    ],
)
def test_check_names_the_file_and_field_of_invalid_results_and_exits_2(
    tmp_path, capsys, file, edit, named
):
    results = full_results()
    write(tmp_path, results)
    assert report.main(["--out-dir", str(tmp_path)]) == 0
    edit(results[file])
    write(tmp_path, results)
    capsys.readouterr()
    assert report.main(["--out-dir", str(tmp_path), "--check"]) == report.EXIT_INVALID == 2
    err = capsys.readouterr().err
    assert named in err and err.count("\n") == 1, err
    assert report.EXIT_DIFFERS == 1


def test_results_of_two_profiles_in_one_folder_are_refused_naming_the_files(tmp_path, capsys):
    results = full_results()
    results["sim_eval.json"]["n_runs"] = 2  # written by the smoke profile
    for name in ("sim_eval.json", "real_world_navwareset.json"):
        for m in results[name]["methods"].values():
            for k in m:
                m[k] = m[k][:2]
    results["real_world_navwareset.json"]["n_runs"] = 2
    write(tmp_path, results)
    with pytest.raises(ValueError) as err:
        build_report(tmp_path)
    message = str(err.value)
    assert "environment.json: profile default, seed 0" in message
    assert "sim_eval.json: n_runs = 2 (profile default, seed 0 writes 5)" in message
    assert "real_world_navwareset.json: n_runs = 2" in message
    assert "real_world_eth_ucy.json" not in message  # this one is the default profile's
    assert report.main(["--out-dir", str(tmp_path), "--check"]) == 2
    assert "mixes the results of two profiles or seeds" in capsys.readouterr().err
    assert not (tmp_path / "paper_results.md").exists()


def test_a_library_missing_from_the_environment_says_not_installed(tmp_path):
    results = full_results()
    results["environment.json"]["libraries"]["torch_geometric"] = None
    text = build_report_of(tmp_path, results)
    assert "| torch_geometric | not installed |" in text and "| None |" not in text


def test_the_guidelines_metrics_are_in_table_i_and_table_iii(tmp_path):
    """Results without the guidelines' metrics say so; with them, Table I and Table III show
    them (Table III with the bootstrap interval) and the Demonstrations row its own values."""
    results = full_results()
    write(tmp_path, results)
    assert build_report(tmp_path).count("*Not in these results*") == 3  # Table I, 2 datasets
    for m in results["sim_eval.json"]["methods"].values():
        m |= {"spl": runs(0.9, 0.1), "min_ttc": runs(4.0), "jerk_peak": runs(7.0)}
    results["demonstrations_quality.json"]["overall"]["spl"] = 0.95
    rw = results["real_world_navwareset.json"]
    for row in rw["methods"]:
        rw["methods"][row]["timeout"] = runs(20.0, 10)
        rw["intervals"][row]["timeout"] = [12.5, 27.5]
    write(tmp_path, results)
    text = build_report(tmp_path)
    table_i = text.split("### The guidelines' metrics")[1].split("### Per scenario")[0]
    assert line_of(table_i, "| GE+CNMP |").startswith("| GE+CNMP | 0.900 ± 0.002 |")
    assert line_of(table_i, "| Demonstrations |").startswith("| Demonstrations | 0.950 |")
    assert "| Jerk, peak (m/s³) |" in table_i and "7.00 ± 0.02" in table_i
    navware = text.split("### NavWareSet")[1].split("### ETH/UCY")[0]
    assert "20.0 ± 0.2 [12.5, 27.5]" in navware
    assert text.count("*Not in these results*") == 1  # ETH/UCY only
