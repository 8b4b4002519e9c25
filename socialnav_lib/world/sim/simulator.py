"""Batched warehouse simulator: B environments stepped together (reactive or replay)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from socialnav_lib.world.sim.robot import unicycle_step
from socialnav_lib.world.sim.social_force import PedStatics, ped_statics, step_pedestrians
from socialnav_lib.world.sim.state import ScenarioConfig, SimState
from socialnav_lib.world.sim.world import WorldConfig


class _ReplayTable:
    """The replay tracks of R environments, padded to (R, T_max, M) for batched interpolation."""

    def __init__(self, configs: Sequence[ScenarioConfig], M: int) -> None:
        tracks = [c.replay for c in configs]
        T_max = max(max(len(tr.t) for tr in tracks), 2)
        R = len(tracks)
        self.t = np.full((R, T_max), np.inf)  # (R, T_max), +inf pads beyond a track's end
        self.xy = np.zeros((R, T_max, M, 2))
        self.present = np.zeros((R, T_max, M), dtype=bool)
        self.length = np.zeros(R, dtype=np.int64)
        for r, tr in enumerate(tracks):
            T, N = tr.present.shape
            t, xy, present = tr.t, tr.xy, tr.present
            if T == 1:  # one sample: hold it (a second stamp 1 s later makes a zero velocity)
                t, xy, present = np.array([0.0, 1.0]), np.repeat(xy, 2, 0), np.repeat(present, 2, 0)
                T = 2
            self.t[r, :T], self.xy[r, :T, :N], self.present[r, :T, :N] = t, xy, present
            self.length[r] = T

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(pos (R, M, 2), vel (R, M, 2), present (R, M)) at time ``t``.

        Positions are interpolated linearly in the segment (t_lo, t_hi] that holds t (held at
        the last stamp after the end); velocities are that segment's finite difference, i.e.
        the backward difference at a stamp, so an observation does not reveal the next sample
        (forward at t = 0, zero after the end); presence is that of the nearest stamp in time.
        A time within 1e-9 s of a stamp counts as that stamp.
        """
        R = self.t.shape[0]
        rows = np.arange(R)
        hi = np.clip(np.sum(self.t < t - 1e-9, axis=1), 1, self.length - 1)  # (R,)
        lo = hi - 1
        t0, t1 = self.t[rows, lo], self.t[rows, hi]
        w = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)  # (R,)
        x0, x1 = self.xy[rows, lo], self.xy[rows, hi]  # (R, M, 2)
        pos = x0 + w[:, None, None] * (x1 - x0)
        vel = (x1 - x0) / (t1 - t0)[:, None, None]
        vel[t > t1 + 1e-9] = 0.0
        present = np.where((w <= 0.5)[:, None], self.present[rows, lo], self.present[rows, hi])
        return pos, vel, present


class Simulator:
    """B environments (one per :class:`ScenarioConfig`) of the warehouse world.

    Social Force pedestrians (world.py) react to each other, to the robot and to the walls; the
    robot is kinematic (a unicycle, robot.py) and is not pushed by them, but it cannot leave
    the hall (its position is clamped to the hall shrunk by its radius). Environments with
    replay tracks replay their pedestrians instead. There is no randomness in the dynamics.

    :meth:`step` also accepts a state of B*k environments made by ``SimState.repeat(k)`` from
    one of this simulator's states (rows b*k .. b*k+k-1 are environment b), for candidate
    rollouts. States are treated as immutable: arrays that do not change are shared between
    successive states, so call ``SimState.copy()`` before editing one in place.
    """

    def __init__(self, world: WorldConfig, configs: Sequence[ScenarioConfig]) -> None:
        """Validate ``configs`` against ``world`` (ValueError naming the config and field)."""
        configs = list(configs)
        if not configs:
            raise ValueError("configs: expected at least one ScenarioConfig")
        for i, config in enumerate(configs):
            if not isinstance(config, ScenarioConfig):
                raise TypeError(f"configs[{i}]: expected a ScenarioConfig, got {type(config)}")
            try:
                config.validate(world)
            except ValueError as exc:
                raise ValueError(f"configs[{i}]: {exc}") from exc
        self.world = world
        self.configs = configs
        self.replay_envs = np.array(
            [i for i, c in enumerate(configs) if c.replay is not None], dtype=np.int64
        )
        replayed = [configs[i] for i in self.replay_envs]
        self._replay = _ReplayTable(replayed, world.n_max) if replayed else None
        # batch size -> (copies of kinds, groups, speeds, masks; their PedStatics)
        self._statics: dict[int, tuple[tuple[np.ndarray, ...], PedStatics]] = {}

    @property
    def n_envs(self) -> int:
        """B, the number of environments."""
        return len(self.configs)

    def reset(self) -> SimState:
        """The state at t = 0: everyone at their start, at rest."""
        B, M = self.n_envs, self.world.n_max
        ped_pos = np.zeros((B, M, 2))
        ped_goal = np.zeros((B, M, 2))
        ped_speed = np.zeros((B, M))
        ped_mask = np.zeros((B, M), dtype=bool)
        ped_kind = np.full((B, M), -1, dtype=np.int64)  # -1: empty slot
        ped_group = np.full((B, M), -1, dtype=np.int64)
        robot_pose = np.zeros((B, 3))
        robot_goal = np.zeros((B, 2))
        for b, c in enumerate(self.configs):
            N = c.n_peds
            ped_pos[b, :N], ped_goal[b, :N], ped_speed[b, :N] = c.ped_start, c.ped_goal, c.ped_speed
            ped_mask[b, :N], ped_kind[b, :N], ped_group[b, :N] = True, c.ped_kind, c.ped_group
            robot_pose[b] = (*c.robot_start, c.robot_heading)
            robot_goal[b] = c.robot_goal
        state = SimState(
            t=0.0,
            ped_pos=ped_pos,
            ped_vel=np.zeros((B, M, 2)),
            ped_mask=ped_mask,
            ped_goal=ped_goal,
            ped_speed=ped_speed,
            ped_kind=ped_kind,
            ped_group=ped_group,
            robot_pose=robot_pose,
            robot_vel=np.zeros((B, 2)),
            robot_goal=robot_goal,
        )
        if self._replay is not None:
            self._apply_replay(state, 1)
        return state

    def _apply_replay(self, state: SimState, k: int) -> None:
        """Overwrite (in place) the replayed pedestrians of ``state`` (B*k rows) at state.t."""
        pos, vel, present = self._replay.at(state.t)
        rows = (self.replay_envs[:, None] * k + np.arange(k)).ravel()  # env b -> b*k .. b*k+k-1
        state.ped_pos[rows] = np.repeat(pos, k, axis=0)
        state.ped_vel[rows] = np.repeat(vel, k, axis=0)
        state.ped_mask[rows] = np.repeat(present, k, axis=0)

    def _ped_statics(self, state: SimState) -> PedStatics:
        """ped_statics of ``state``, reused while kinds, groups, speeds and masks are unchanged
        (one cache entry per batch size, for states and their repeats)."""
        key = (state.ped_kind, state.ped_group, state.ped_speed, state.ped_mask)
        cached = self._statics.get(state.n_envs)
        if cached is None or not all(
            a.shape == b.shape and np.array_equal(a, b) for a, b in zip(cached[0], key, strict=True)
        ):
            cached = (tuple(a.copy() for a in key), ped_statics(self.world, *key))
            self._statics[state.n_envs] = cached
        return cached[1]

    def step(self, state: SimState, cmd: np.ndarray) -> SimState:
        """The state one control step (dt) later under robot command ``cmd`` (B, 2) = (v, omega).

        The command is limited as in :func:`~socialnav_lib.world.sim.robot.unicycle_step`; pedestrians
        see the robot move linearly over the step. Pure: ``state`` is not modified.
        """
        B = state.n_envs
        if B % self.n_envs != 0:
            raise ValueError(
                f"state: {B} envs is not a multiple of this simulator's {self.n_envs} envs"
            )
        k = B // self.n_envs
        world = self.world
        robot_pose, robot_vel = unicycle_step(world, state.robot_pose, state.robot_vel, cmd)
        if world.hall is not None:
            x0, y0, x1, y1 = world.hall
            r = world.robot_radius
            robot_pose[:, 0] = np.clip(robot_pose[:, 0], x0 + r, x1 - r)
            robot_pose[:, 1] = np.clip(robot_pose[:, 1], y0 + r, y1 - r)
        statics = self._ped_statics(state)
        ped_pos, ped_vel = step_pedestrians(
            world,
            statics,
            state.ped_pos,
            state.ped_vel,
            state.ped_goal,
            state.robot_pose[:, :2],
            robot_pose[:, :2],
        )
        new = SimState(
            t=state.t + world.dt,
            ped_pos=ped_pos,
            ped_vel=ped_vel,
            ped_mask=state.ped_mask,
            ped_goal=state.ped_goal,
            ped_speed=state.ped_speed,
            ped_kind=state.ped_kind,
            ped_group=state.ped_group,
            robot_pose=robot_pose,
            robot_vel=robot_vel,
            robot_goal=state.robot_goal,
        )
        if self._replay is not None:
            new.ped_mask = state.ped_mask.copy()
            self._apply_replay(new, k)
        return new
