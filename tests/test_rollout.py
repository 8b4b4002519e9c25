"""rollout(): every env ends exactly once, at its first arrival or at the time limit."""

from __future__ import annotations

import numpy as np
import pytest

from socialnav_lib.world.records import EpisodeRecord
from socialnav_lib.world.rollout import Ending, Observation, Policy, ReferencePath, rollout
from socialnav_lib.world.sim import Kind, ScenarioConfig, WorldConfig

WORLD = WorldConfig()


class StraightLinePolicy:
    """Plans a straight line from the robot to its goal at a per-env speed (0 = stay)."""

    name = "straight"
    replan_period = 0.5

    def __init__(self, speeds):
        self.speeds = np.asarray(speeds, dtype=float)
        self.plans = 0

    def reset(self, configs, world):
        assert len(configs) == len(self.speeds)
        self.plans = 0

    def plan(self, obs: Observation) -> ReferencePath:
        self.plans += 1
        start, goal = obs.robot_pose[:, :2], obs.goal
        dist = np.linalg.norm(goal - start, axis=1, keepdims=True)
        s = np.linspace(0.0, 8.0, 17)  # 8 s horizon
        frac = np.minimum(1.0, self.speeds[:, None] * s[None] / np.maximum(dist, 1e-9))
        xy = start[:, None] + frac[..., None] * (goal - start)[:, None]  # (B, K, 2)
        return ReferencePath(t=obs.t + np.broadcast_to(s, frac.shape), xy=xy)

    def episode_info(self, b):
        return {"speed": float(self.speeds[b])}


def config(seed, goal=(20.0, 5.0)):
    return ScenarioConfig(
        scenario=2,
        ped_kind=[Kind.STANDING, Kind.WALKING],
        ped_start=[[11.0, 9.0], [3.0, 1.0]],
        ped_goal=[[11.0, 9.0], [19.0, 1.0]],
        ped_speed=[0.0, 1.0],
        ped_group=[-1, -1],
        robot_start=[2.0, 5.0],
        robot_heading=0.0,
        robot_goal=goal,
        seed=seed,
    )


def test_straight_line_policy_reaches_the_goal_and_each_env_ends_once():
    policy = StraightLinePolicy([0.6, 0.75, 0.0])
    assert isinstance(policy, Policy)
    configs = [config(11), config(12, goal=(14.0, 6.0)), config(13)]
    records = rollout(WORLD, configs, policy, time_limit=40.0, progress=False)
    assert len(records) == 3 and all(isinstance(r, EpisodeRecord) for r in records)
    tol = records[0].thresholds.goal_tolerance
    for rec, c in zip(records, configs, strict=True):
        dist = np.linalg.norm(rec.robot_pose[:, :2] - c.robot_goal, axis=1)
        assert rec.t[0] == 0.0 and np.allclose(np.diff(rec.t), WORLD.dt)
        assert rec.robot_pose[0, :2] == pytest.approx(c.robot_start)
        assert rec.seed == c.seed and rec.scenario == 2 and rec.n_peds == 2
        assert rec.method == "straight" and rec.ped_pos.shape == (len(rec.t), 2, 2)
        assert rec.ped_present.all()
        assert np.all(dist[:-1] >= tol)  # the record ends at the first arrival, not later
    d0 = np.linalg.norm(records[0].robot_pose[-1, :2] - configs[0].robot_goal)
    d1 = np.linalg.norm(records[1].robot_pose[-1, :2] - configs[1].robot_goal)
    assert d0 < tol and d1 < tol  # success
    assert records[2].t[-1] == pytest.approx(40.0) and len(records[2].t) == 401  # timeout
    assert records[0].info == {"speed": 0.6}
    # about 17.25 m to the edge of the goal zone at 0.6 m/s, plus the start-up lag
    assert 28.0 < records[0].t[-1] < 31.0
    # plans every 5 steps until the last env ends (at the time limit)
    assert policy.plans == 80


def test_rollout_rejects_a_replan_period_that_is_not_a_multiple_of_dt():
    policy = StraightLinePolicy([0.5])
    policy.replan_period = 0.15
    with pytest.raises(ValueError, match="replan_period"):
        rollout(WORLD, [config(1)], policy, time_limit=1.0, progress=False)


def test_ending_counts_the_radius_itself_and_needs_rest_only_when_asked():
    dist = np.array([0.75, 0.7500001, 0.05, 0.05])
    vel = np.array([[0.3, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.1]])
    np.testing.assert_array_equal(Ending().arrived(dist, vel, 0.75), [True, False, True, True])
    at_rest = Ending(radius=0.1, at_rest=True)
    np.testing.assert_array_equal(at_rest.arrived(dist, vel, 0.75), [False, False, True, False])
    for bad in ({"radius": 0.0}, {"hold": -1.0}, {"hold": float("nan")}):
        with pytest.raises(ValueError, match="Ending"):
            Ending(**bad)
