"""report.claims: the claims' verdicts by their rules, and whether each changed since the recorded
ones."""

from __future__ import annotations

import json

import pytest
from report_fixtures import (
    PAPER,
    TIED_IZIC,
    full_results,
    line_of,
    real_world,
    runs,
    tsne,
    write,
)

from socialnav_lib.report.build import build_report, load_results
from socialnav_lib.report.claims import evaluate_claims

# fixture runs often differ by a constant (up to rounding): scipy warns, the test is still right
pytestmark = pytest.mark.filterwarnings("ignore:Precision loss:RuntimeWarning")


def verdicts(tmp_path, **flags) -> list[str]:
    write(tmp_path, full_results(**flags))
    return [v.verdict for v in evaluate_claims(load_results(tmp_path), PAPER)]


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


def test_claims_1_and_2_count_a_difference_without_significance_as_none(tmp_path):
    results = full_results()
    sim = results["sim_eval.json"]["methods"]
    sim["GE+BC"]["izic"] = TIED_IZIC  # GE+CNMP best by mean, p > 0.05 against GE+BC
    write(tmp_path / "a", results)
    claim = evaluate_claims(load_results(tmp_path / "a"), PAPER)[0]
    assert claim.verdict == "partly replicated"  # beats the others on PZIC and MDTP only
    assert "IZIC: GE+CNMP 0.090, best other GE+BC 0.092 (p = " in claim.evidence[1]
    assert claim.evidence[1].endswith("best by mean, not significantly better than GE+BC")
    # GE+BC better than BC by mean on every metric, but never significantly: no difference
    sim["GE+BC"] = {
        k: [v + e for e in (0.3, -0.3, 0.1, -0.1, 0.0)]
        for k, v in (
            (k, min(sim["BC"][k]) if k != "mdtp" and k != "success" else max(sim["BC"][k]))
            for k in sim["BC"]
        )
    }
    write(tmp_path / "b", results)
    claim = evaluate_claims(load_results(tmp_path / "b"), PAPER)[1]
    assert "significantly better on 0 of 6, better by mean on" in claim.evidence[-1]
    assert claim.verdict == "not replicated"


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
