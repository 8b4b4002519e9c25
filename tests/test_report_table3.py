"""report.table3: Table III per dataset: protocol, folds, intervals, bolding, the ground-truth
check, old formats."""

from __future__ import annotations

import pytest
from report_fixtures import PAPER, full_results, line_of, real_world, write

from socialnav_lib.report.build import build_report, load_results
from socialnav_lib.report.claims import evaluate_claims

# fixture runs often differ by a constant (up to rounding): scipy warns, the test is still right
pytestmark = pytest.mark.filterwarnings("ignore:Precision loss:RuntimeWarning")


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
