"""report: paper_results.md from fixture results: bolding, side by side, verdicts, --check."""

from __future__ import annotations

import json

import pytest

from socialnav_lib import report
from socialnav_lib.report import build_report, load_results
from socialnav_lib.report_claims import evaluate_claims
from socialnav_lib.stats import load_paper_reference

# fixture runs often differ by a constant (up to rounding): scipy warns, the test is still right
pytestmark = pytest.mark.filterwarnings("ignore:Precision loss:RuntimeWarning")
PAPER = load_paper_reference()
NOISE = (-0.02, 0.01, 0.0, 0.02, -0.01)  # per-run offsets, mean 0


def runs(mean: float, scale: float = 1.0) -> list[float]:
    """Five runs around ``mean`` (offsets ``scale * NOISE``)."""
    return [round(mean + scale * e, 6) for e in NOISE]


def method(izic, pzic, mdtp, collisions=0.05, nav=32.0, success=95.0) -> dict:
    return {
        "izic": runs(izic),
        "pzic": runs(pzic),
        "mdtp": runs(mdtp),
        "collisions": runs(collisions, 0.5),
        "navigation_time": runs(nav, 10),
        "success": runs(success, 50),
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


def tsne(clusters: bool = True) -> dict:
    raw = {"silhouette": 0.05, "knn_accuracy": 0.40, "chance": 0.25}
    gfae = {"silhouette": 0.45, "knn_accuracy": 0.95, "chance": 0.25}
    return {"raw": raw, "gfae": gfae if clusters else raw, "figure": "figures/tsne_raw_vs_gfae.png"}


def real_world(cnmp_wins: bool = True) -> dict:
    good = {"mdtp": runs(1.30), "collisions": runs(0.05, 1), "success": runs(97.0, 50)}
    bad = {"mdtp": runs(1.00), "collisions": runs(0.90, 1), "success": runs(55.0, 50)}
    truth = {"mdtp": runs(1.40), "collisions": [0.0] * 5, "success": [100.0] * 5}
    return {
        "methods": {"BC": bad, "GE+CNMP": good, "Ground Truth": truth}
        if cnmp_wins
        else {"BC": good, "GE+CNMP": bad, "Ground Truth": truth},
        "n_test_windows": 60,
    }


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
            "collect_seconds": 90.0,
        },
        "gfae_ablation.json": ablation(flags.get("transformer_best", True)),
        "tsne.json": tsne(flags.get("clusters", True)),
        "sim_eval.json": sim_eval(flags.get("cnmp_wins", True)),
        "real_world_navwareset.json": real_world(flags.get("real_wins", True)),
        "real_world_eth_ucy.json": {**real_world(flags.get("real_wins", True)),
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


def test_table_iii_bold_only_if_significant(tmp_path):
    results = full_results()
    ge = results["real_world_navwareset.json"]["methods"]["GE+CNMP"]
    ge["success"] = [100.0, 40.0, 100.0, 40.0, 100.0]  # better mean, not significant
    write(tmp_path, results)
    section = build_report(tmp_path).split("### NavWareSet scene 13")[1].split("Paper (SCAND)")[0]
    cells = line_of(section, "| GE+CNMP |").split(" | ")
    assert cells[1].startswith("**1.30") and not cells[3].startswith("**")
    assert not line_of(section, "| Ground Truth |").count("**")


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
    results["tsne.json"]["gfae"]["knn_accuracy"] = 0.30  # silhouette better, kNN worse
    results["real_world_eth_ucy.json"] = real_world(cnmp_wins=False)  # one dataset fails
    write(tmp_path, results)
    got = [v.verdict for v in evaluate_claims(load_results(tmp_path), PAPER)]
    assert got[3] == "partly replicated" and got[4] == "partly replicated"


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
    assert "![Fig. 5 (t-SNE, raw vs GFAE)](figures/tsne_raw_vs_gfae.png)" in text
    assert "figures/real_world_samples_eth_ucy.png" in text and "scenarios.png" not in text
    assert "- `real_world_eth_ucy.json`: ego is a pedestrian" in text
    assert "| **total** | **120.0** | **2.0** |" in text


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
    from socialnav_lib import choices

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
