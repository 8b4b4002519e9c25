"""report.build: paper_results.md as a whole: not-run sections, figures, deviations, wall time,
--check and invalid results."""

from __future__ import annotations

import re

import pytest
from report_fixtures import PAPER, build_report_of, full_results, write

from socialnav_lib.report import build as report
from socialnav_lib.report.build import build_report, load_results
from socialnav_lib.report.claims import evaluate_claims

# fixture runs often differ by a constant (up to rounding): scipy warns, the test is still right
pytestmark = pytest.mark.filterwarnings("ignore:Precision loss:RuntimeWarning")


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


def test_a_folder_without_results_or_unwritable_is_refused_in_one_line(tmp_path, capsys):
    empty = tmp_path / "nothing_here"
    assert report.main(["--out-dir", str(empty)]) == report.EXIT_INVALID
    err = capsys.readouterr().err
    assert err.startswith(f"error: --out-dir {empty}: no results") and err.count("\n") == 1
    assert not empty.exists()  # not a report of "Not run yet" sections
    write(tmp_path, full_results())
    (tmp_path / "paper_results.md").mkdir()  # the report's path is taken by a folder
    assert report.main(["--out-dir", str(tmp_path)]) == report.EXIT_INVALID
    assert "cannot write the report" in capsys.readouterr().err


def test_the_robustness_section_sets_the_perturbed_run_beside_the_pinned_one(tmp_path):
    from socialnav_lib.core.layout import Layout
    from socialnav_lib.report.robustness import PERTURBATION

    write(tmp_path, full_results())
    section = "## Robustness to float-level noise\n\n"
    assert section + "*Not run yet*: no results under `data/robustness/" in build_report(tmp_path)
    perturbed = full_results()
    pzic = perturbed["sim_eval.json"]["methods"]["GE+CNMP"]["pzic"]
    perturbed["sim_eval.json"]["methods"]["GE+CNMP"]["pzic"] = [x + 1.0 for x in pzic]
    write(Layout(tmp_path).robustness(PERTURBATION).root, perturbed)
    text = build_report(tmp_path).split(section)[1].split("\n## ")[0]
    assert "Results files that differ: 1 (sim_eval.json)." in text
    row = next(line for line in text.splitlines() if line.startswith("| GE+CNMP (ours) | PZIC |"))
    assert row.endswith("| +1.00 |"), row
    assert "Changed by the perturbation: 1 of 5 claims' verdicts (claim 1)" in text
    assert "| 1 | replicated | partly replicated | **changed** |" in text
