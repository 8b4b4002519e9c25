"""report.table1: Table I (bolding, side by side, the reference and extra rows, the guidelines'
metrics), the training and the failure tables."""

from __future__ import annotations

import pytest
from report_fixtures import PAPER, TIED_IZIC, full_results, line_of, method, runs, write

from socialnav_lib.report.build import build_report, load_results
from socialnav_lib.report.claims import evaluate_claims

# fixture runs often differ by a constant (up to rounding): scipy warns, the test is still right
pytestmark = pytest.mark.filterwarnings("ignore:Precision loss:RuntimeWarning")


def test_table_i_bold_follows_paired_ttest(tmp_path):
    results = full_results()
    results["sim_eval.json"]["methods"]["GE+BC"]["izic"] = TIED_IZIC  # not significantly worse
    write(tmp_path, results)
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


def test_ablations_on_fewer_runs_are_stated_and_shown_over_their_own_runs(tmp_path):
    results = full_results()
    ablations = ("GE+CNMP (lambda=0)", "CNMP (raw states)")
    for m in ablations:  # Profile.ablation_runs = 3 of n_runs = 5
        metrics = results["sim_eval.json"]["methods"][m]
        metrics.update({k: v[:3] for k, v in metrics.items()})
    write(tmp_path, results)
    text = build_report(tmp_path)
    assert "over 5 runs (3 for GE+CNMP (lambda=0), CNMP (raw states)) of 160" in text
    extra = text.split("### Extra rows")[1].split("###")[0]
    assert line_of(extra, "| GE+CNMP (lambda=0) |").split(" | ")[1] == "0.12 ± 0.02"  # 3 runs
    write(tmp_path, full_results())
    assert "over 5 runs of 160" in build_report(tmp_path)  # equal runs: nothing added
