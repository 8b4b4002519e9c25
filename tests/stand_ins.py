"""Simple policies the tests drive the robot with (they ignore the pedestrians)."""

from __future__ import annotations

import numpy as np

from socialnav_lib.rollout import Observation, ReferencePath


class StraightLine:
    """Plans a straight line from the robot to its goal at ``speed`` [m/s], over ``times``
    [s after now]."""

    replan_period = 0.5

    def __init__(self, speed: float = 0.8, name: str = "straight", times=None):
        self.speed, self.name = speed, name
        self.times = np.linspace(0.0, 4.0, 9) if times is None else np.asarray(times, float)

    def reset(self, configs, world):
        pass

    def plan(self, obs: Observation) -> ReferencePath:
        start, goal = obs.robot_pose[:, :2], obs.goal  # (B, 2) each
        dist = np.linalg.norm(goal - start, axis=1, keepdims=True)  # (B, 1)
        s = self.times
        frac = np.minimum(1.0, self.speed * s[None] / np.maximum(dist, 1e-9))  # (B, K)
        xy = start[:, None] + frac[..., None] * (goal - start)[:, None]  # (B, K, 2)
        return ReferencePath(t=obs.t + np.broadcast_to(s, frac.shape), xy=xy)


class StandStill:
    """Plans to stay where the robot is."""

    name = "stand still"
    replan_period = 1.0

    def reset(self, configs, world):
        pass

    def plan(self, obs: Observation) -> ReferencePath:
        return ReferencePath(t=np.full((len(obs.goal), 1), obs.t), xy=obs.robot_pose[:, None, :2])
