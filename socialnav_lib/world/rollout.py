"""The one interface between world and methods: policies plan, the controller drives, and
:func:`rollout` steps all environments together and records every control step.

A policy (BC, GE+BC, GE+CNMP, Diffusion Policy, the demonstrator, ...) sees an
:class:`Observation` of B environments every ``replan_period`` seconds and returns a
time-stamped :class:`ReferencePath` per environment; the shared :class:`CarrotController`
turns it into (v, omega), as the paper uses one low-level controller for all methods (Sec. IV).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from tqdm import tqdm

from socialnav_lib.world.records import EpisodeRecord, Thresholds, at_goal
from socialnav_lib.world.sim.controller import CarrotController, ReferencePath
from socialnav_lib.world.sim.simulator import Simulator
from socialnav_lib.world.sim.state import ScenarioConfig, SimState
from socialnav_lib.world.sim.world import WorldConfig

__all__ = ["Ending", "Observation", "Policy", "ReferencePath", "observe", "rollout"]


@dataclass(frozen=True)
class Ending:
    """When an environment's episode ends and how long its recording goes on after that.

    The default is the evaluation protocol: the episode ends at the first step with the robot
    within the success radius (``Thresholds.goal_tolerance``, 0.75 m) of its goal. A
    demonstration ends as a teleoperated one does: on the goal (``radius`` 0.1 m) with the
    robot standing (``at_rest``), then the recording goes on for ``hold`` seconds with the
    robot held there (zero commands) while the pedestrians move on.
    """

    radius: float | None = None
    """Arrival radius around the goal [m]; None: the records' success radius (0.75 m)."""
    at_rest: bool = False
    """Arrival also needs the robot standing (v = omega = 0)."""
    hold: float = 0.0
    """Seconds recorded after the arrival, the robot standing (commands zero) [s]."""

    def __post_init__(self) -> None:
        if self.radius is not None and not self.radius > 0:
            raise ValueError(f"Ending.radius: expected > 0 m or None, got {self.radius}")
        if not (np.isfinite(self.hold) and self.hold >= 0):
            raise ValueError(f"Ending.hold: expected >= 0 s, got {self.hold}")

    def arrived(self, distance: np.ndarray, vel: np.ndarray, tolerance: float) -> np.ndarray:
        """Which environments have arrived: ``distance`` (...,) to the goal [m] within the
        radius (``tolerance`` when it is None; ``records.at_goal``, the rule ``metrics.success``
        uses) and, if ``at_rest``, velocity ``vel`` (..., 2) exactly zero."""
        radius = tolerance if self.radius is None else self.radius
        ok = at_goal(distance, radius)
        return ok & np.all(np.asarray(vel) == 0.0, axis=-1) if self.at_rest else ok

    def arrival_index(self, rec: EpisodeRecord) -> int | None:
        """The first step of ``rec`` at which it has arrived (:meth:`arrived`), or None."""
        dist = np.linalg.norm(rec.robot_pose[:, :2] - rec.robot_goal, axis=-1)
        hit = self.arrived(dist, rec.robot_vel, rec.thresholds.goal_tolerance)
        return int(np.argmax(hit)) if hit.any() else None


@dataclass(frozen=True)
class Observation:
    """What a policy sees at a planning instant (B environments, M pedestrian slots)."""

    t: float
    """Time [s] since the episode start."""
    robot_pose: np.ndarray
    """(B, 3) robot x [m], y [m], heading [rad]."""
    robot_vel: np.ndarray
    """(B, 2) robot v [m/s], omega [rad/s]."""
    ped_pos: np.ndarray
    """(B, M, 2) pedestrian positions [m] (meaningful where ped_mask)."""
    ped_vel: np.ndarray
    """(B, M, 2) pedestrian velocities [m/s]."""
    ped_mask: np.ndarray
    """(B, M) bool: a real (present) pedestrian."""
    goal: np.ndarray
    """(B, 2) robot goal [m]."""
    active: np.ndarray
    """(B,) bool: the episode is still running."""
    state: SimState
    """Privileged full simulator state: ONLY the demonstrator may use it. Read-only."""


def observe(state: SimState, active: np.ndarray) -> Observation:
    """The :class:`Observation` of ``state`` (arrays are views of the state: do not modify)."""
    return Observation(
        t=state.t,
        robot_pose=state.robot_pose,
        robot_vel=state.robot_vel,
        ped_pos=state.ped_pos,
        ped_vel=state.ped_vel,
        ped_mask=state.ped_mask,
        goal=state.robot_goal,
        active=active.copy(),
        state=state,
    )


@runtime_checkable
class Policy(Protocol):
    """A navigation method acting on B environments at once."""

    name: str
    """Method name written into every episode record."""
    replan_period: float
    """Seconds between :meth:`plan` calls (a multiple of the world's dt)."""

    def reset(self, configs: Sequence[ScenarioConfig], world: WorldConfig) -> None:
        """Start B new episodes (one per config)."""
        ...

    def plan(self, obs: Observation) -> ReferencePath:
        """A time-stamped reference path (absolute times) for every environment."""
        ...


def _replan_steps(policy: Policy, dt: float) -> int:
    period = float(policy.replan_period)
    steps = round(period / dt)
    if steps < 1 or abs(steps * dt - period) > 1e-6:
        raise ValueError(
            f"policy.replan_period: expected a positive multiple of dt = {dt} s, got {period}"
        )
    return steps


def rollout(
    world: WorldConfig,
    configs: Sequence[ScenarioConfig],
    policy: Policy,
    *,
    time_limit: float = 60.0,
    controller: CarrotController | None = None,
    progress: bool = True,
    desc: str | None = None,
    ending: Ending = Ending(),  # noqa: B008
) -> list[EpisodeRecord]:
    """Run one closed-loop episode per config, all environments stepped together.

    Every ``round(replan_period / dt)`` steps the policy plans for all environments; between
    plans the controller (default :class:`CarrotController`) follows the latest reference.
    Every control step, t = 0 included, is recorded. An environment's episode ends at the first
    step where it has arrived (``ending``; by default within ``Thresholds.goal_tolerance`` of
    its goal) or at ``time_limit``; after an arrival its robot gets zero commands and the
    policy sees it inactive, and its record goes on for ``ending.hold`` seconds (0 by default:
    it ends there). The loop stops when every record has ended. Returns one
    :class:`EpisodeRecord` per config, in order.
    """
    configs = list(configs)
    sim = Simulator(world, configs)
    ctrl = controller if controller is not None else CarrotController(world)
    thresholds = Thresholds(
        ped_radius=world.ped_radius, robot_radius=world.robot_radius, time_limit=time_limit
    )
    replan = _replan_steps(policy, world.dt)
    n_steps = int(round(time_limit / world.dt))
    n_hold = int(round(ending.hold / world.dt))
    n_total = n_steps + n_hold  # a late arrival still gets its whole hold
    B, M = sim.n_envs, world.n_max

    # Preallocated histories, (n_total + 1, B, ...).
    robot_pose = np.zeros((n_total + 1, B, 3))
    robot_vel = np.zeros((n_total + 1, B, 2))
    ped_pos = np.zeros((n_total + 1, B, M, 2))
    ped_vel = np.zeros((n_total + 1, B, M, 2))
    ped_mask = np.zeros((n_total + 1, B, M), dtype=bool)
    end = np.full(B, n_steps)  # index of each env's last recorded step
    active = np.ones(B, dtype=bool)

    policy.reset(configs, world)
    state = sim.reset()
    ref: ReferencePath | None = None
    bar = tqdm(total=n_steps, desc=desc or f"rollout {policy.name}", disable=not progress)
    for k in range(n_total + 1):
        robot_pose[k], robot_vel[k] = state.robot_pose, state.robot_vel
        ped_pos[k], ped_vel[k], ped_mask[k] = state.ped_pos, state.ped_vel, state.ped_mask
        dist = np.hypot(*(state.robot_pose[:, :2] - state.robot_goal).T)
        arrived = active & (k <= n_steps)
        arrived &= ending.arrived(dist, state.robot_vel, thresholds.goal_tolerance)
        end[arrived] = k + n_hold
        active &= ~arrived & (k < n_steps)  # past the time limit nobody is active
        if k >= end.max() and not active.any():
            break
        if k % replan == 0:
            ref = policy.plan(observe(state, active))
        cmd = ctrl.command(state, ref)
        cmd[~active] = 0.0
        state = sim.step(state, cmd)
        bar.update(int(k < n_steps))
        bar.set_postfix(active=int(active.sum()), refresh=False)
    bar.close()

    info_of = getattr(policy, "episode_info", None)
    records = []
    t = np.arange(n_total + 1) * world.dt
    for b, c in enumerate(configs):
        T, N = end[b] + 1, c.n_peds
        records.append(
            EpisodeRecord(
                t=t[:T].copy(),
                robot_pose=robot_pose[:T, b].copy(),
                robot_vel=robot_vel[:T, b].copy(),
                ped_pos=ped_pos[:T, b, :N].copy(),
                ped_vel=ped_vel[:T, b, :N].copy(),
                ped_present=ped_mask[:T, b, :N].copy(),
                ped_kind=c.ped_kind.copy(),
                robot_goal=c.robot_goal.copy(),
                scenario=int(c.scenario),
                n_peds=N,
                seed=int(c.seed),
                method=policy.name,
                thresholds=thresholds,
                info=dict(info_of(b)) if callable(info_of) else {},
            )
        )
    return records
