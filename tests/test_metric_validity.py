"""Table I's Straight line reference and the rule of which metrics separate two behaviours."""

import numpy as np
import pytest

from socialnav_lib.demos.demonstrator import DemonstratorConfig, draw_style
from socialnav_lib.demos.reference_policies import StraightLine, demonstrator_speeds
from socialnav_lib.experiments.evaluation import evaluate
from socialnav_lib.experiments.metric_validity import compare, separation
from socialnav_lib.world.sim.state import Kind, ScenarioConfig
from socialnav_lib.world.sim.world import WorldConfig


def empty(seed):
    """The hall with one person standing in a far corner (a world needs N >= 1)."""
    return ScenarioConfig(
        scenario=1,
        ped_kind=[Kind.STANDING],
        ped_start=[[21.0, 9.0]],
        ped_goal=[[21.0, 9.0]],
        ped_speed=[0.0],
        ped_group=[-1],
        robot_start=[2.0, 5.0],
        robot_heading=0.0,
        robot_goal=[20.0, 5.0],
        seed=seed,
    )


def test_straight_line_at_the_demonstrators_speed_arrives_in_an_empty_hall_on_time():
    world, cfg = WorldConfig(), DemonstratorConfig()
    configs = [empty(s) for s in (3, 4, 5)]
    speeds = demonstrator_speeds(configs, cfg)
    assert speeds.tolist() == [draw_style(s, cfg).preferred_speed for s in (3, 4, 5)]
    assert np.all((speeds >= 0.6) & (speeds <= 0.75)) and len(set(speeds)) == 3
    records = evaluate(StraightLine(speeds), world, configs, time_limit=60.0, progress=False)
    for rec, v in zip(records, speeds, strict=True):
        tol = rec.thresholds.goal_tolerance
        assert np.linalg.norm(rec.robot_pose[-1, :2] - [20.0, 5.0]) < tol  # arrived
        assert np.allclose(rec.robot_pose[:, 1], 5.0, atol=1e-6)  # on the straight line
        ideal = (18.0 - tol) / v  # the route to the goal zone at cruise speed
        assert ideal < rec.t[-1] < ideal + 2.0  # plus the start-up lag
        assert rec.info == {"speed": pytest.approx(v)}


def test_a_difference_inside_its_interval_does_not_separate():
    gen = np.random.default_rng(0)
    a = gen.normal(1.0, 0.1, 200)
    far, near = separation(a, a - 0.5), separation(a, gen.normal(1.0, 0.1, 200))
    assert far["difference"] == pytest.approx(0.5) and far["separates"]
    assert far["interval"][0] > 0 and far["n"] == [200, 200]
    assert not near["separates"] and near["interval"][0] < 0 < near["interval"][1]
    # paired: the same windows shifted by a constant separate however noisy they are
    noisy = gen.normal(0.0, 5.0, 50)
    paired = separation(noisy + 0.1, noisy, paired=True)
    assert paired["separates"] and paired["interval"] == [pytest.approx(0.1)] * 2
    assert not separation(noisy + 0.1, noisy)["separates"]  # independent: lost in the noise
    # nan (undefined) values are left out; a metric without values separates nothing
    nan = separation(np.array([np.nan, 1.0, 1.0]), np.array([0.0, np.nan, 0.0]))
    assert nan["n"] == [2, 2] and nan["difference"] == pytest.approx(1.0)
    assert not separation(np.full(3, np.nan), np.zeros(3))["separates"]
    assert set(compare({"pzic": a, "nope": a}, {"pzic": a})) == {"pzic"}


def _cell(diff, lo, hi):
    return {
        "a": 1.0,
        "b": 1.0 - diff,
        "difference": diff,
        "interval": [lo, hi],
        "separates": separation_rule(lo, hi),
        "n": [5, 5],
    }


def separation_rule(lo, hi):
    return lo > 0 or hi < 0


def test_the_section_bolds_and_counts_only_the_metrics_that_separate():
    from socialnav_lib.report.validity import metric_validity_section, simulation_part

    table = {"pzic": _cell(0.4, 0.1, 0.7), "mdtp": _cell(0.05, -0.02, 0.12)}
    sim = {
        "metric_validity": {
            "demonstrations_vs_straight_line": table,
            "n_demonstrations": 5,
            "n_straight_line": 5,
        }
    }
    text = simulation_part(sim)
    assert "1 of 2 metrics separate them: PZIC" in text
    assert "| PZIC | 1.00 | 0.60 | **+0.40 [+0.10, +0.70]** | yes |" in text
    assert "| MDTP (m) | 1.00 | 0.95 | +0.05 [-0.02, +0.12] | no |" in text
    real = {
        "metric_validity": {
            "compliant_vs_non_compliant": {"HSR": table, "pooled": table},
            "compliant_vs_straight_line": {
                "HSR": {"pzic": _cell(0.0, -0.1, 0.1)},
                "pooled": {"pzic": _cell(-0.3, -0.5, -0.1)},
            },
        }
    }
    text = metric_validity_section({"sim_eval.json": sim, "real_world_navwareset.json": real})
    assert "| Metric | HSR | pooled |" in text
    assert "| PZIC | +0.00 [-0.10, +0.10] | **-0.30 [-0.50, -0.10]** |" in text
    assert "HSR: 0 of 1 metrics separate them; pooled: 1 of 1" in text
    assert "Not run yet" not in text


def test_the_section_says_not_run_yet_for_files_without_the_field():
    from socialnav_lib.report.validity import metric_validity_section

    assert metric_validity_section({}).count("Not run yet") == 2
    old = {"sim_eval.json": {"methods": {}}, "real_world_navwareset.json": {"methods": {}}}
    text = metric_validity_section(old)
    assert "stage simulation_eval" in text and "stage real_world" in text
