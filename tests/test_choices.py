"""The choices the paper leaves open: the candidates, the picking rule (order-invariant, the
success margin, the social tie-breaks, the paper's inference on a tie), JSON round trips,
inheritance, and the plain-mean and anchored planning of the ablation row."""

from __future__ import annotations

import itertools
import random

import pytest

from socialnav_lib.core.seeding import VALIDATION_SEED_BASE
from socialnav_lib.experiments import choice_study, choices
from socialnav_lib.experiments.evaluation import EvalConfig
from socialnav_lib.methods.bc.policy import BCPlanConfig
from socialnav_lib.methods.cnmp.policy import CNMPPlanConfig


def _row(choice, success, pzic, izic=0.0, mdtp=1.0):
    return choice, {
        "success": [success, success],
        "pzic": [pzic, pzic],
        "izic": [izic, izic],
        "mdtp": [mdtp, mdtp],
    }


def _cnmp(hold, anchor=False, n_context=1, replan=0.5):
    plan = CNMPPlanConfig(replan_period=replan, n_context=n_context, anchor=anchor)
    return choices.Choice("GE+CNMP", hold, plan)


def test_candidates_cover_the_grid_once():
    cnmp = choices.candidates("GE+CNMP")
    assert len(cnmp) == len(choices.HOLD_TIMES) * 2 * 2 * 2 == len(set(cnmp))
    assert {c.hold for c in cnmp} == set(choices.HOLD_TIMES)
    bc = choices.candidates("GE+BC")
    assert len(bc) == len(choices.HOLD_TIMES) * 2 and all(
        isinstance(c.plan, BCPlanConfig) for c in bc
    )
    with pytest.raises(ValueError, match="Diffusion Policy"):
        choices.candidates("Diffusion Policy")


def test_pick_is_the_same_whatever_the_order_of_the_rows():
    rows = [
        _row(_cnmp(0.0), 99.5, 1.30),
        _row(_cnmp(5.0), 100.0, 1.40),
        _row(_cnmp(10.0), 98.0, 0.90),  # more social, but 2 points below the best success
        _row(_cnmp(5.0, anchor=True), 99.2, 1.25),  # within the margin, lowest PZIC
        _row(_cnmp(10.0, n_context=3), 99.2, 1.25, izic=0.1),  # same PZIC, more IZIC
        _row(_cnmp(0.0, replan=0.2), 60.0, 0.10),
    ]
    expected = rows[3][0]
    gen = random.Random(0)
    orders = list(itertools.permutations(rows))
    for order in gen.sample(orders, 50) + [tuple(rows), tuple(reversed(rows))]:
        assert choices.pick(list(order)) == expected


def test_pick_ties_go_to_the_paper_inference_then_the_shorter_hold():
    same = [_row(c, 100.0, 1.0) for c in choices.candidates("GE+CNMP")]
    assert choices.pick(same) == _cnmp(0.0, anchor=False, n_context=1, replan=0.5)
    rows = [_row(_cnmp(10.0), 100.0, 1.0), _row(_cnmp(5.0), 100.0, 1.0)]
    assert choices.pick(rows).hold == 5.0


def test_pick_rejects_empty_mixed_or_repeated_rows():
    with pytest.raises(ValueError, match="at least one"):
        choices.pick([])
    bc = choices.Choice("BC", 0.0, BCPlanConfig())
    with pytest.raises(ValueError, match="one method"):
        choices.pick([_row(_cnmp(0.0), 1, 1), _row(bc, 1, 1)])
    with pytest.raises(ValueError, match="twice"):
        choices.pick([_row(_cnmp(0.0), 1, 1), _row(_cnmp(0.0), 2, 1)])


def test_choices_round_trip_through_json_and_are_inherited():
    for c in [*choices.candidates("GE+CNMP")[:3], *choices.candidates("BC")[:2]]:
        assert choices.Choice.from_json(c.to_json()) == c
    picks = {"GE+CNMP": _cnmp(5.0, n_context=3), "BC": choices.Choice("BC", 10.0, BCPlanConfig())}
    out = choices.inherited(picks)
    assert out["Diffusion Policy"] == choices.Choice("Diffusion Policy", 10.0, None)
    assert out["GE+CNMP (lambda=0)"].plan == picks["GE+CNMP"].plan
    assert out["CNMP (raw states)"].hold == 5.0
    assert choices.Choice.from_json(out["CNMP (raw states)"].to_json()) == out["CNMP (raw states)"]
    with pytest.raises(ValueError, match="picked.BC"):
        choices.Choice.from_json({"method": "BC"}, "picked.BC")


def test_the_anchoring_ablation_flips_only_the_anchoring():
    name, plans = choices.ablation_of_anchoring(_cnmp(5.0, n_context=3, replan=0.2))
    assert name == "GE+CNMP (anchored)"
    assert plans.cnmp == CNMPPlanConfig(replan_period=0.2, n_context=3, anchor=True)
    name, _ = choices.ablation_of_anchoring(_cnmp(5.0, anchor=True))
    assert name == "GE+CNMP (plain mean)"


def test_the_study_compares_only_validation_episodes():
    study = choice_study.ChoiceStudyConfig()
    assert study.eval.seed_base == VALIDATION_SEED_BASE
    with pytest.raises(ValueError, match="validation range"):
        choice_study.ChoiceStudyConfig(eval=EvalConfig())


def test_training_candidates_change_one_factor_of_the_current_pick():
    current = _cnmp(5.0, n_context=3).with_training({"hidden": 64})
    for family, factors in choices.TRAINING_FACTORS.items():
        method = next(m for m, f in choices.STUDIED.items() if f == family)
        cur = choices.Choice(method, current.hold, current.plan if family == "cnmp" else None)
        for i, (_, levels) in enumerate(factors):
            cands = choices.training_candidates(cur, i)
            assert cands[0] == cur and len(cands) == 1 + len(levels) == len(set(cands))
            for c, level in zip(cands[1:], levels, strict=True):
                assert c.overrides == cur.overrides | level and c.plan == cur.plan
        assert choices.training_candidates(cur, len(factors)) == []


def test_every_learned_family_gets_the_same_number_of_training_alternatives():
    counts = {
        fam: sum(len(levels) for _, levels in factors)
        for fam, factors in choices.TRAINING_FACTORS.items()
    }
    assert len(set(counts.values())) == 1 and min(counts.values()) >= 1, counts


def test_the_extended_rule_picks_the_same_training_candidate_whatever_the_order():
    base = _cnmp(5.0, n_context=3)
    rows = [
        _row(base, 100.0, 1.40),
        _row(base.with_training({"frame": "relative"}), 99.5, 1.10),  # within the margin, best
        _row(base.with_training({"targets": "ahead"}), 97.0, 0.50),  # social but fails more
        _row(base.with_training({"frame": "relative", "targets": "ahead"}), 100.0, 1.10, 0.2),
    ]
    for order in itertools.permutations(rows):
        assert choices.pick(list(order)) == rows[1][0]
    tie = [_row(base, 100.0, 1.0), _row(base.with_training({"hidden": 256}), 100.0, 1.0)]
    assert choices.pick(tie) == base  # a tie goes to the fewest changes of the training


def test_training_choices_round_trip_and_are_inherited():
    pick = _cnmp(5.0, n_context=3).with_training({"frame": "relative", "hidden": 256})
    assert choices.Choice.from_json(pick.to_json()) == pick
    assert "frame=relative" in pick.label and "hidden=256" in pick.label
    out = choices.inherited({"GE+CNMP": pick, "BC": choices.Choice("BC", 0.0, BCPlanConfig())})
    assert out["CNMP (raw states)"].training == pick.training
    assert out["Diffusion Policy"].training == ()
    with pytest.raises(ValueError, match="training fields"):
        choices.Choice.from_json(pick.to_json() | {"training": {"widht": 3}}, "picked.GE+CNMP")
