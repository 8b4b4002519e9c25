"""One seed tree (issue 13): the root seed reaches the demonstrations', Table I's, the
validation and the crowd configurations as well as the run seeds; root 0 keeps the base
ranges, and two roots never share a configuration or a run seed."""

from __future__ import annotations

import pytest

from socialnav_lib.core import seeding
from socialnav_lib.core.layout import Layout
from socialnav_lib.core.seeding import RUN_STRIDE, run_seed
from socialnav_lib.experiments import crowd_scaling
from socialnav_lib.experiments.evaluation import eval_configs
from socialnav_lib.experiments.profiles import get_profile
from socialnav_lib.world import scenarios


def _seeds(root: int) -> dict[str, set[int]]:
    """Every configuration seed one root's default replication draws, by range."""
    cfg = get_profile("default", root)
    demos = {
        scenarios.config_seed(s, n, i, cfg.demos.seed_base)
        for s, n in cfg.demos.sub_scenarios
        for i in range(cfg.demos.per_sub_scenario)
    }
    out = {
        "demos": demos,
        "table_i": {c.seed for c in eval_configs(cfg.eval, cfg.world)},
        "validation": {c.seed for c in eval_configs(cfg.choices.eval, cfg.world)},
        "crowds": set(),
        "crowd_demos": set(),
    }
    for n in crowd_scaling.UNSEEN_NS:
        protocol, world = cfg.crowd_scaling.protocol(n, cfg.eval)
        out["crowds"] |= {c.seed for c in eval_configs(protocol, world)}
    for job in crowd_scaling.crowd_demo_jobs(cfg.demos, Layout("/nowhere")):
        out["crowd_demos"] |= {c.seed for c in eval_configs(job.eval_cfg, job.world)}
    return out


def test_root_0_keeps_the_base_ranges():
    cfg = get_profile("default")
    assert cfg.demos.seed_base == seeding.DEMO_SEED_BASE
    assert cfg.eval.seed_base == seeding.EVAL_SEED_BASE
    assert cfg.choices.eval.seed_base == seeding.VALIDATION_SEED_BASE
    assert min(_seeds(0)["crowds"]) == seeding.CROWD_SEED_BASE
    assert get_profile("default", 0) == cfg and get_profile("default", 0).seeded(0) == cfg


def test_two_roots_never_share_a_configuration_and_each_keeps_its_ranges_apart():
    zero, one = _seeds(0), _seeds(1)
    every_zero = set().union(*zero.values())
    every_one = set().union(*one.values())
    assert not every_zero & every_one
    for seeds in (zero, one):
        assert sum(len(v) for v in seeds.values()) == len(set().union(*seeds.values()))
    shift = seeding.ROOT_STRIDE
    assert one["table_i"] == {s + shift for s in zero["table_i"]}
    assert get_profile("default", 2).seeded(2).eval.seed_base == seeding.EVAL_SEED_BASE + 2 * shift
    assert {run_seed(0, r) for r in range(5)}.isdisjoint({run_seed(1, r) for r in range(5)})


def test_seed_ranges_are_checked():
    with pytest.raises(ValueError, match="index: expected 0 <= index < 10000"):
        seeding.sub_scenario_seed(seeding.DEMO_SEED_BASE, 0, seeding.SEEDS_PER_SUB_SCENARIO)
    with pytest.raises(ValueError, match="root"):
        seeding.seed_range(seeding.EVAL_SEED_BASE, -1)
    with pytest.raises(ValueError, match="root"):
        get_profile("default", 1.5)
    assert seeding.root_of(seeding.seed_range(seeding.CROWD_SEED_BASE, 3)) == 3


def test_runs_of_different_root_seeds_never_share_a_training_seed():
    assert [run_seed(0, r) for r in range(5)] == [0, 1, 2, 3, 4]  # the committed runs
    seeds = {run_seed(s, r) for s in range(4) for r in range(5)}
    assert len(seeds) == 20 and run_seed(1, 0) == RUN_STRIDE
    with pytest.raises(ValueError, match="run: expected < 1000"):
        run_seed(0, RUN_STRIDE)
    with pytest.raises(ValueError, match="seed / run"):
        run_seed(-1, 0)
