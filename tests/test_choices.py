"""The choices the paper leaves open: the candidates, the picking rule (order-invariant, the
success margin, the social tie-breaks, the paper's inference on a tie), JSON round trips,
inheritance, and the plain-mean and anchored planning of the ablation row."""

from __future__ import annotations

import itertools
import random

import pytest

from socialnav_lib import choices
from socialnav_lib.policies import BCPlanConfig, CNMPPlanConfig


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
    assert len(cnmp) == 3 * 2 * 2 * 2 == len(set(cnmp))
    assert {c.hold for c in cnmp} == set(choices.HOLD_TIMES)
    bc = choices.candidates("GE+BC")
    assert len(bc) == 3 * 2 and all(isinstance(c.plan, BCPlanConfig) for c in bc)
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
    study = choices.ChoiceStudyConfig()
    assert study.eval.seed_base == choices.scenarios.VALIDATION_SEED_BASE
    with pytest.raises(ValueError, match="validation range"):
        choices.ChoiceStudyConfig(eval=choices.EvalConfig())
