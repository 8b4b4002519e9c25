"""report.studies: the choices the paper leaves open, the open-loop check and the fit to the
demonstrations."""

from __future__ import annotations

import pytest
from report_fixtures import full_results, write

from socialnav_lib.report.build import build_report

# fixture runs often differ by a constant (up to rounding): scipy warns, the test is still right
pytestmark = pytest.mark.filterwarnings("ignore:Precision loss:RuntimeWarning")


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
        "rule": choices.RULE, "runs": [0], "episodes_per_run": 160, "seed_base": 2_000_000,
        "candidates": [{"choice": c.to_json(), "metrics": m} for c, m in rows],
        "picked": {name: c.to_json() for name, c in picks.items()},
        "inherited": {"Diffusion Policy": "BC"},
    }  # fmt: skip


def test_choices_section_bolds_the_picked_candidate_and_names_the_source(tmp_path):
    write(tmp_path, full_results() | {"choices.json": _choices_json()})
    text = build_report(tmp_path)
    section = text.split("## Choices the paper leaves open")[1].split("\n## ")[0]
    assert "runs 0" not in section and "run 0 of each candidate" in section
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
