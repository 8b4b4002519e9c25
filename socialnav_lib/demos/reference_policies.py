"""Reference policies that ignore the pedestrians, behind the ``rollout.Policy`` interface.

Two floors for a table of social navigation methods (issue 12, Table III):

- :class:`StraightLine` drives to its goal on the straight line at a given speed (per
  environment: e.g. the recorded robot's mean speed in each window). A method whose social
  metrics are no better than this has not shown that it learnt social behaviour.
- :class:`StandStill` stays where it starts: with replayed people who do not react, its
  collisions are the ones the replay alone causes.

The shared carrot controller drives both, under the world's speed and acceleration limits.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from socialnav_lib.demos.demonstrator import DemonstratorConfig, draw_style
from socialnav_lib.world.rollout import Observation, ReferencePath
from socialnav_lib.world.sim.state import ScenarioConfig
from socialnav_lib.world.sim.world import WorldConfig

STRAIGHT_LINE = "Straight line"
"""The row name of :class:`StraightLine` (Table I's and Table III's reference that drives
straight to the goal, ignoring people)."""


class StraightLine:
    """Plans the straight line from the robot to its goal at ``speed`` [m/s]: every
    ``replan_period`` s, points at ``times`` [s after now], stopping on the goal."""

    replan_period = 0.5
    """Seconds between plans."""

    def __init__(
        self,
        speed: float | Sequence[float] = 0.8,
        name: str = STRAIGHT_LINE,
        times: Sequence[float] | None = None,
    ):
        """``speed``: one speed for every environment, or one per environment (B,) [m/s];
        ``times``: the plan's time stamps after now [s] (default 0, 0.5, ..., 4 s)."""
        self.speed = np.asarray(speed, dtype=float)
        if self.speed.ndim > 1 or not np.all(np.isfinite(self.speed) & (self.speed >= 0)):
            raise ValueError(f"StraightLine.speed: expected finite speeds >= 0 m/s, got {speed}")
        self.name = name
        self.times = np.linspace(0.0, 4.0, 9) if times is None else np.asarray(times, float)

    def reset(self, configs: Sequence[ScenarioConfig], world: WorldConfig) -> None:
        """Check that a per-environment speed has one entry per config."""
        if self.speed.ndim == 1 and len(self.speed) != len(configs):
            raise ValueError(
                f"StraightLine.speed: {len(self.speed)} speeds for {len(configs)} environments"
            )

    def plan(self, obs: Observation) -> ReferencePath:
        """p(s) = p + min(1, v s / |g - p|) (g - p) at s = ``times``, from the robot's p."""
        start, goal = obs.robot_pose[:, :2], obs.goal  # (B, 2) each
        dist = np.linalg.norm(goal - start, axis=1, keepdims=True)  # (B, 1)
        speed = np.broadcast_to(self.speed, (len(goal),))[:, None]  # (B, 1)
        frac = np.minimum(1.0, speed * self.times[None] / np.maximum(dist, 1e-9))  # (B, K)
        xy = start[:, None] + frac[..., None] * (goal - start)[:, None]  # (B, K, 2)
        return ReferencePath(t=obs.t + np.broadcast_to(self.times, frac.shape), xy=xy)

    def episode_info(self, b: int) -> dict:
        """The speed environment ``b`` was driven at (written into its record's info)."""
        return {"speed": float(self.speed if self.speed.ndim == 0 else self.speed[b])}


class StandStill:
    """Plans to stay where the robot is."""

    replan_period = 1.0
    """Seconds between plans."""

    def __init__(self, name: str = "Stand still"):
        self.name = name

    def reset(self, configs: Sequence[ScenarioConfig], world: WorldConfig) -> None:
        """Nothing to set up."""

    def plan(self, obs: Observation) -> ReferencePath:
        """One point: the robot's position now."""
        return ReferencePath(t=np.full((len(obs.goal), 1), obs.t), xy=obs.robot_pose[:, None, :2])


def demonstrator_speeds(configs: Sequence[ScenarioConfig], cfg: DemonstratorConfig) -> np.ndarray:
    """(B,) the preferred speed [m/s] the demonstrator would draw for each configuration
    (``demonstrator.draw_style`` from the configuration's seed): Table I's Straight line drives
    each episode at the demonstrator's speed."""
    return np.array([draw_style(int(c.seed), cfg).preferred_speed for c in configs])
