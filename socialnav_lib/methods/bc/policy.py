"""BC's planning: the one-step model behind the Policy interface, and its open-loop forecast.

:class:`BCPolicy` (BC on [raw state, g], GE+BC on [z, p, g]) rolls the one-step model forward
on its own displacements to build a short reference path (paper Sec. IV-B "Baselines");
:func:`bc_forecast` rolls it the same way on a recorded demonstration
(``forecast.ForecastContext``), against the recorded crowd.

Choices the paper leaves open (listed in the README "Deviations"; the re-planning period Table
I uses is picked on validation episodes, ``socialnav_lib.experiments.choices``): in closed loop
the crowd is moved by its observed velocities during the forward roll (constant-velocity
prediction; ``crowd_motion="hold"`` keeps it at its observed positions), and the state is
re-built (for GE+BC: re-embedded) at every predicted robot position.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch

from socialnav_lib.methods.bc.model import BC, bc_rollout_path, bc_state
from socialnav_lib.methods.encoder import CrowdEncoder, as_numpy, hold_path
from socialnav_lib.methods.forecast import (
    ForecastContext,
    along_path,
    n_model_steps,
    nan_at_zero_offset,
    state_on_record,
)
from socialnav_lib.world.rollout import Observation, ReferencePath
from socialnav_lib.world.sim.state import ScenarioConfig
from socialnav_lib.world.sim.world import WorldConfig

__all__ = ["BCPlanConfig", "BCPolicy", "bc_forecast"]


@dataclass(frozen=True)
class BCPlanConfig:
    """How :class:`BCPolicy` builds its reference path (our choices)."""

    replan_period: float = 0.2
    """Seconds between plans [s]."""
    steps: int = 15
    """k, model steps rolled forward per plan (k step_dt s of path)."""
    crowd_motion: str = "constant_velocity"
    """Pedestrians during the roll: "constant_velocity" (moved by their observed velocities) or
    "hold" (kept at their observed positions)."""

    def __post_init__(self) -> None:
        if self.crowd_motion not in ("constant_velocity", "hold"):
            raise ValueError(
                f"BCPlanConfig.crowd_motion: expected 'constant_velocity' or 'hold', got "
                f"{self.crowd_motion!r}"
            )
        if self.steps < 1 or not self.replan_period > 0:
            raise ValueError("BCPlanConfig: expected steps >= 1 and replan_period > 0")


class BCPolicy:
    """BC / GE+BC: the path p_1..p_k of the model rolled forward on its own displacements.

    ``include_p``: the state is [z, p, g] (GE+BC) or [z, g] (BC, z the raw state that holds p);
    ``step_dt`` [s] is the demonstrations' step, the time one predicted displacement takes.
    """

    def __init__(
        self,
        name: str,
        model: BC,
        encoder: CrowdEncoder,
        include_p: bool,
        step_dt: float,
        cfg: BCPlanConfig | None = None,
    ) -> None:
        width = encoder.dim + (2 if include_p else 0) + 2
        if width != model.state_dim:
            raise ValueError(
                f"model: expects states of width {model.state_dim}, the encoder gives {width}"
            )
        self.name, self.model, self.encoder = name, model.eval(), encoder
        self.include_p, self.step_dt = bool(include_p), float(step_dt)
        self.cfg = cfg or BCPlanConfig()
        self.replan_period = self.cfg.replan_period

    def reset(self, configs: Sequence[ScenarioConfig], world: WorldConfig) -> None:
        """Nothing to forget: BC is memoryless."""

    def _state_fn(self, obs: Observation, idx: np.ndarray) -> Callable:
        ped, vel, mask = obs.ped_pos[idx], obs.ped_vel[idx], obs.ped_mask[idx]
        moving = self.cfg.crowd_motion == "constant_velocity"
        g = self.encoder.normalise(obs.goal[idx])

        def state(p: torch.Tensor, j: int) -> np.ndarray:  # p (n, 2) normalised, step j
            p_n = as_numpy(p).astype(np.float64)
            peds = ped + vel * (j * self.step_dt) if moving else ped
            z = self.encoder(self.encoder.denormalise(p_n), peds, mask)
            return bc_state(z, p_n, g, self.include_p)

        return state

    @torch.no_grad()
    def plan(self, obs: Observation) -> ReferencePath:
        """p_1..p_k at t + step_dt .. t + k step_dt for every active environment."""
        k = self.cfg.steps
        t_ref, xy = hold_path(obs, k, self.step_dt)
        idx = np.flatnonzero(obs.active)
        if idx.size == 0:
            return ReferencePath(t_ref, xy)
        p0 = self.encoder.normalise(obs.robot_pose[idx, :2])
        path = bc_rollout_path(self.model, p0, self._state_fn(obs, idx), k)  # (n, k + 1, 2)
        xy[idx] = self.encoder.denormalise(as_numpy(path)[:, 1:].astype(np.float64))
        return ReferencePath(t_ref, xy)


@torch.no_grad()
def bc_forecast(
    model: BC, encoder: CrowdEncoder, include_p: bool, step_dt: float, context: ForecastContext
) -> np.ndarray:
    """The path (S, O, 2) [m] of the one-step model rolled forward on its own displacements
    from the recorded position at each start, p_{j+1} = p_j + pi(s(p_j, crowd at t_k + j dt)),
    one displacement per ``step_dt`` s, the crowd taken from the record; NaN at offset 0."""
    rec = context.record
    state = state_on_record(encoder, context, include_p, step_dt)
    p0 = encoder.normalise(rec.robot_pose[context.starts, :2])  # (S, 2)
    steps = n_model_steps(context.offsets, step_dt)

    def roll(p: torch.Tensor, j: int) -> np.ndarray:  # p (S, 2) normalised, step j
        return state(as_numpy(p).astype(np.float64), j)

    path = as_numpy(bc_rollout_path(model, p0, roll, steps)).astype(np.float64)  # (S, k + 1, 2)
    xy = along_path(encoder.denormalise(path), step_dt, context.offsets)
    return nan_at_zero_offset(xy, context.offsets)
