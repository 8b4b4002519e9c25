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
from tqdm.auto import tqdm

from socialnav_lib.records import EpisodeRecord, Thresholds
from socialnav_lib.sim.controller import CarrotController, ReferencePath
from socialnav_lib.sim.simulator import Simulator
from socialnav_lib.sim.state import ScenarioConfig, SimState
from socialnav_lib.sim.world import WorldConfig

__all__ = ["Observation", "Policy", "ReferencePath", "observe", "rollout"]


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
) -> list[EpisodeRecord]:
    """Run one closed-loop episode per config, all environments stepped together.

    Every ``round(replan_period / dt)`` steps the policy plans for all environments; between
    plans the controller (default :class:`CarrotController`) follows the latest reference.
    Every control step, t = 0 included, is recorded. An environment ends at the first step
    where its robot is within ``Thresholds.goal_tolerance`` of its goal (its record ends there,
    and its robot gets zero commands thereafter) or at ``time_limit``; the loop stops when all
    have ended. Returns one :class:`EpisodeRecord` per config, in order.
    """
    configs = list(configs)
    sim = Simulator(world, configs)
    ctrl = controller if controller is not None else CarrotController(world)
    thresholds = Thresholds(
        ped_radius=world.ped_radius, robot_radius=world.robot_radius, time_limit=time_limit
    )
    replan = _replan_steps(policy, world.dt)
    n_steps = int(round(time_limit / world.dt))
    B, M = sim.n_envs, world.n_max

    # Preallocated histories, (n_steps + 1, B, ...).
    robot_pose = np.zeros((n_steps + 1, B, 3))
    robot_vel = np.zeros((n_steps + 1, B, 2))
    ped_pos = np.zeros((n_steps + 1, B, M, 2))
    ped_vel = np.zeros((n_steps + 1, B, M, 2))
    ped_mask = np.zeros((n_steps + 1, B, M), dtype=bool)
    end = np.full(B, n_steps)  # index of each env's last recorded step
    active = np.ones(B, dtype=bool)

    policy.reset(configs, world)
    state = sim.reset()
    ref: ReferencePath | None = None
    bar = tqdm(total=n_steps, desc=desc or f"rollout {policy.name}", disable=not progress)
    for k in range(n_steps + 1):
        robot_pose[k], robot_vel[k] = state.robot_pose, state.robot_vel
        ped_pos[k], ped_vel[k], ped_mask[k] = state.ped_pos, state.ped_vel, state.ped_mask
        dist = np.hypot(*(state.robot_pose[:, :2] - state.robot_goal).T)
        arrived = active & (dist < thresholds.goal_tolerance)
        end[arrived] = k
        active &= ~arrived
        if k == n_steps or not active.any():
            break
        if k % replan == 0:
            ref = policy.plan(observe(state, active))
        cmd = ctrl.command(state, ref)
        cmd[~active] = 0.0
        state = sim.step(state, cmd)
        bar.update(1)
        bar.set_postfix(active=int(active.sum()), refresh=False)
    bar.close()

    info_of = getattr(policy, "episode_info", None)
    records = []
    t = np.arange(n_steps + 1) * world.dt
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
