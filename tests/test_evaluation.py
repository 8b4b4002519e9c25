"""Closed-loop evaluation: paired configurations, one outcome per episode, same seed same
episode, the sim_eval.json structure, and the episode figures."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from PIL import Image

from socialnav_lib.core import seeding
from socialnav_lib.demos.reference_policies import StandStill, StraightLine
from socialnav_lib.experiments import evaluation
from socialnav_lib.figures import episodes
from socialnav_lib.world import metrics, scenarios
from socialnav_lib.world.records import load_records, save_records
from socialnav_lib.world.sim import WorldConfig

WORLD = WorldConfig()
TIME_LIMIT = 35.0  # s: a straight line at 0.8 m/s needs about 22 s
CFG = evaluation.EvalConfig(per_sub_scenario=1, time_limit=TIME_LIMIT)


@pytest.fixture(scope="module")
def configs():
    return evaluation.eval_configs(CFG, WORLD)  # one per sub-scenario: 16


@pytest.fixture(scope="module")
def straight(configs):
    return evaluation.evaluate(
        StraightLine(), WORLD, configs, time_limit=TIME_LIMIT, progress=False
    )


@pytest.fixture(scope="module")
def still(configs):
    return evaluation.evaluate(StandStill(), WORLD, configs, time_limit=TIME_LIMIT, progress=False)


def test_default_protocol_is_the_papers():
    cfg = evaluation.EvalConfig()
    assert cfg.per_sub_scenario == 10 and cfg.episodes_per_run == 160
    assert cfg.time_limit == 60.0 and cfg.seed_base == seeding.EVAL_SEED_BASE
    with pytest.raises(ValueError, match="per_sub_scenario"):
        evaluation.EvalConfig(per_sub_scenario=0)


def test_eval_configs_are_identical_for_every_call_and_disjoint_from_the_demos():
    cfg = evaluation.EvalConfig(per_sub_scenario=2)
    a, b = evaluation.eval_configs(cfg, WORLD), evaluation.eval_configs(cfg, WORLD)
    assert len(a) == cfg.episodes_per_run == 32
    for x, y in zip(a, b, strict=True):
        assert (x.scenario, x.n_peds, x.seed) == (y.scenario, y.n_peds, y.seed)
        for field in ("ped_start", "ped_goal", "ped_speed", "ped_kind", "robot_goal"):
            np.testing.assert_array_equal(getattr(x, field), getattr(y, field))
    assert [(c.scenario, c.n_peds) for c in a[::2]] == scenarios.SUB_SCENARIOS
    demo = {c.seed for c in scenarios.generate(seeding.DEMO_SEED_BASE, 10, WORLD)}
    full = evaluation.eval_configs(evaluation.EvalConfig(), WORLD)
    assert len({c.seed for c in full}) == 160 and demo.isdisjoint(c.seed for c in full)


def test_same_policy_and_configs_give_identical_records(configs, straight):
    again = evaluation.evaluate(
        StraightLine(), WORLD, configs, time_limit=TIME_LIMIT, progress=False
    )
    for x, y in zip(straight, again, strict=True):
        for field in ("t", "robot_pose", "robot_vel", "ped_pos", "ped_vel", "ped_present"):
            np.testing.assert_array_equal(getattr(x, field), getattr(y, field))
        assert (x.seed, x.method) == (y.seed, y.method)


@pytest.mark.parametrize("which", ["straight", "still"])
def test_every_episode_ends_in_exactly_one_of_success_or_timeout(which, configs, request):
    records = request.getfixturevalue(which)
    assert len(records) == len(configs)
    for rec, c in zip(records, configs, strict=True):
        assert rec.seed == c.seed and rec.robot_pose[0, :2] == pytest.approx(c.robot_start)
        dist = np.linalg.norm(rec.robot_pose[:, :2] - rec.robot_goal, axis=1)
        arrived = dist[-1] < 0.75 and rec.t[-1] < TIME_LIMIT
        timeout = rec.t[-1] == pytest.approx(TIME_LIMIT)
        assert arrived != timeout  # exactly one outcome
        assert np.all(dist[:-1] >= 0.75)  # it ends at its first arrival, not later
        assert metrics.success(rec) == arrived


def test_straight_line_mostly_succeeds_and_standing_still_never_does(straight, still):
    assert sum(metrics.success(r) for r in straight) >= 0.75 * len(straight)
    assert not any(metrics.success(r) for r in still)
    assert evaluation.run_metrics(still)["success"] == 0.0
    assert math.isnan(evaluation.run_metrics(still)["navigation_time"])
    ok = evaluation.run_metrics(straight)
    assert ok["success"] >= 75.0 and 20.0 < ok["navigation_time"] < TIME_LIMIT
    per = evaluation.per_scenario_metrics(straight)
    assert sorted(per) == [1, 2, 3, 4] and all(v["n_episodes"] == 4 for v in per.values())


def test_evaluate_rejects_what_is_not_a_policy(configs):
    with pytest.raises(TypeError, match="policy"):
        evaluation.evaluate(object(), WORLD, configs[:1], progress=False)


def test_planning_latency_is_a_positive_finite_time(configs):
    ms = evaluation.planning_latency(StraightLine(), WORLD, configs[0], n_calls=5)
    assert math.isfinite(ms) and ms > 0


def test_sim_eval_summary_gives_the_sim_eval_structure(configs, straight, still):
    slow = evaluation.evaluate(
        StraightLine(0.6), WORLD, configs, time_limit=TIME_LIMIT, progress=False
    )
    by_method = {"straight": [straight, slow], "stand still": [still, still]}
    out = evaluation.sim_eval_summary(
        by_method, {"straight": 0, "stand still": 0}, {"straight": 0.1, "stand still": 0.01}
    )
    json.dumps(out, allow_nan=False)  # JSON-serialisable, no nan
    assert set(out) == {
        "methods",
        "param_counts",
        "latency_ms",
        "per_scenario",
        "failures",
        "n_runs",
        "episodes_per_run",
    }
    assert out["n_runs"] == 2 and out["episodes_per_run"] == 16
    assert set(out["methods"]["straight"]) == set(metrics.METRIC_KEYS)
    for k in metrics.METRIC_KEYS:
        assert out["methods"]["straight"][k] == pytest.approx(
            [evaluation.run_metrics(r)[k] for r in (straight, slow)]
        )
    assert out["methods"]["stand still"]["navigation_time"] == [None, None]
    assert out["methods"]["stand still"]["success"] == [0.0, 0.0]
    per = out["per_scenario"]["straight"]
    assert sorted(per) == ["1", "2", "3", "4"]
    runs = [evaluation.per_scenario_metrics(r)[3]["izic"] for r in (straight, slow)]
    assert per["3"]["izic"] == pytest.approx(np.mean(runs))
    assert out["latency_ms"] == {"straight": 0.1, "stand still": 0.01}
    still_fails = out["failures"]["stand still"]  # never moves: every episode fails, far away
    assert still_fails["n_failures"] == still_fails["n_episodes"] == 32
    assert still_fails["per_scenario"] == {"1": 8, "2": 8, "3": 8, "4": 8}
    assert still_fails["near_misses"] == 0
    assert still_fails["closest_goal_approach_median"] == pytest.approx(
        np.median([metrics.closest_goal_approach(r) for r in still])
    )
    n_failed = sum(not metrics.success(r) for r in straight + slow)
    assert out["failures"]["straight"]["n_failures"] == n_failed
    with pytest.raises(ValueError, match="stand still"):  # unpaired episodes
        evaluation.sim_eval_summary({"straight": [straight], "stand still": [still[::-1]]}, {}, {})
    # an ablation with fewer runs (Profile.runs_of): its own runs, n_runs the most
    fewer = evaluation.sim_eval_summary({"straight": [straight, slow], "ablation": [still]}, {}, {})
    assert fewer["n_runs"] == 2 and fewer["methods"]["ablation"]["success"] == [0.0]
    with pytest.raises(ValueError, match="ablation"):
        evaluation.sim_eval_summary({"straight": [straight], "ablation": []}, {}, {})


def test_records_path_names_method_and_run_and_records_round_trip(tmp_path, still):
    p = evaluation.records_path(tmp_path, "GE+CNMP (lambda=0)", 3)
    assert p == tmp_path / "ge-cnmp-lambda-0_run3.npz"
    assert evaluation.records_path(tmp_path, "GE+BC", 0) != evaluation.records_path(
        tmp_path, "GE+BC", 1
    )
    save_records(p, still[:2])
    back = load_records(p)
    np.testing.assert_array_equal(back[1].robot_pose, still[1].robot_pose)


def test_snapshots_and_gif_are_readable_images(tmp_path, straight):
    by_scenario = {r.scenario: r for r in straight if r.n_peds == 7 and r.scenario in (1, 3)}
    png = episodes.plot_snapshots(WORLD, by_scenario, tmp_path / "snapshots.png", n_cols=3)
    with Image.open(png) as im:
        im.verify()
    with Image.open(png) as im:
        assert im.width > im.height > 100  # 2 rows of 3 wide panels
    gif = episodes.save_episode_gif(WORLD, by_scenario[1], tmp_path / "episode.gif", stride=20)
    T = len(by_scenario[1].t)
    with Image.open(gif) as im:  # every 20th step and the last
        assert im.format == "GIF" and im.n_frames == len({*range(0, T, 20), T - 1}) > 1
    assert gif.stat().st_size < 2_000_000
    assert not list(tmp_path.glob("*.tmp"))  # atomic writes leave no temp files
    with pytest.raises(ValueError, match="times"):
        episodes.plot_snapshots(WORLD, by_scenario, tmp_path / "x.png", times=[])
