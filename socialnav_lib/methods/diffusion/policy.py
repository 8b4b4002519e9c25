"""Diffusion Policy's planning: the sampled actions behind the Policy interface, and its forecast.

:class:`DiffusionPolicyWrapper` (Diffusion Policy): observation horizon 2, DDIM sampling of 16
actions, 8 executed before re-planning (Chi et al. 2023). :func:`diffusion_forecast` executes
its own samples the same way on a recorded demonstration (``forecast.ForecastContext``),
against the recorded crowd (the last sample followed to the end of its prediction).

Choices the paper leaves open (listed in the README "Deviations"): the wrapper is called every
control step so it can keep the previous observation (T_o = 2 consecutive steps, as in
training) and samples a new plan every T_a = 8 calls; between samples it returns the same
:class:`ReferencePath` object. The path holds the predicted positions from the current step to
the end of the prediction (the 8 executed ones and the 7 after them) and is extended linearly
for ``extend`` seconds, so that the shared controller's carrot (1 s ahead) stays on the
prediction while the 8 steps execute.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from socialnav_lib.core.seeding import torch_generator
from socialnav_lib.methods.bc.model import bc_state
from socialnav_lib.methods.diffusion.model import DiffusionPolicy, make_schedulers, sample_actions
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

__all__ = ["DiffusionPlanConfig", "DiffusionPolicyWrapper", "diffusion_forecast"]


@dataclass(frozen=True)
class DiffusionPlanConfig:
    """How :class:`DiffusionPolicyWrapper` turns sampled actions into a path (our choices)."""

    extend: float = 1.0
    """Linear extension of the path beyond the predicted actions [s], at the mean velocity of
    the last 4 predicted actions (the controller's carrot looks 1 s ahead)."""

    def __post_init__(self) -> None:
        if self.extend < 0:
            raise ValueError(f"DiffusionPlanConfig.extend: expected >= 0 s, got {self.extend}")


class DiffusionPolicyWrapper:
    """Diffusion Policy: T_o = 2 observations, T_p = 16 sampled actions (DDIM), T_a = 8 executed.

    Called every control step (``replan_period`` = ``step_dt``, the demonstrations' step) so that
    it keeps each environment's previous observation; samples a new plan on the first call and
    then every T_a calls, returning the same path object in between. Noise comes from
    ``torch_generator(seed, 'diffusion', 'sampling')``, restarted at every :meth:`reset`, so the
    same seed gives the same episodes. Observations are the BC states [raw state, g].
    """

    def __init__(
        self,
        name: str,
        model: DiffusionPolicy,
        encoder: CrowdEncoder,
        step_dt: float,
        seed: int,
        cfg: DiffusionPlanConfig | None = None,
    ) -> None:
        if encoder.dim + 2 != model.obs_dim:
            raise ValueError(
                f"model: expects observations of width {model.obs_dim}, the encoder gives "
                f"{encoder.dim + 2}"
            )
        if model.cfg.obs_horizon != 2:
            raise ValueError(
                f"model.cfg.obs_horizon: the wrapper keeps 2 observations, got "
                f"{model.cfg.obs_horizon}"
            )
        self.name, self.model, self.encoder = name, model.eval(), encoder
        self.step_dt, self.seed = float(step_dt), int(seed)
        self.cfg = cfg or DiffusionPlanConfig()
        self.replan_period = self.step_dt
        _, self.scheduler = make_schedulers(model.cfg)

    def reset(self, configs: Sequence[ScenarioConfig], world: WorldConfig) -> None:
        """Restart the noise stream and forget the observations."""
        B = len(configs)
        self._generator = torch_generator(self.seed, "diffusion", "sampling")
        self._prev = np.zeros((B, self.model.obs_dim))
        self._seen = np.zeros(B, dtype=bool)
        self._calls = 0
        self._ref: ReferencePath | None = None

    def _observe(self, obs: Observation, idx: np.ndarray) -> np.ndarray:
        robot = obs.robot_pose[idx, :2]
        z = self.encoder(robot, obs.ped_pos[idx], obs.ped_mask[idx])
        return bc_state(
            z, self.encoder.normalise(robot), self.encoder.normalise(obs.goal[idx]), False
        )

    @torch.no_grad()
    def plan(self, obs: Observation) -> ReferencePath:
        """The current plan; a fresh one (sampled for the active environments) every T_a calls."""
        cfg = self.model.cfg
        idx = np.flatnonzero(obs.active)
        current = self._observe(obs, idx) if idx.size else np.zeros((0, self.model.obs_dim))
        unseen = ~self._seen[idx]
        self._prev[idx[unseen]] = current[unseen]  # before the start: the first state
        self._seen[idx] = True
        due = self._ref is None or self._calls % cfg.action_horizon == 0
        self._calls += 1
        if due:
            self._ref = self._sample(obs, idx, current)
        self._prev[idx] = current
        return self._ref

    def _sample(self, obs: Observation, idx: np.ndarray, current: np.ndarray) -> ReferencePath:
        cfg = self.model.cfg
        n_pred = cfg.pred_horizon - (cfg.obs_horizon - 1)  # actions from the current step on
        n_ext = int(round(self.cfg.extend / self.step_dt))
        t_ref, xy = hold_path(obs, n_pred + n_ext, self.step_dt)
        if idx.size == 0:
            return ReferencePath(t_ref, xy)
        window = np.stack([self._prev[idx], current], axis=1)  # (n, T_o = 2, D)
        actions = as_numpy(sample_actions(self.model, self.scheduler, window, self._generator))
        a = actions[:, cfg.obs_horizon - 1 :].astype(np.float64)  # (n, n_pred, 2) from now on
        if n_ext:
            v = a[:, -4:].mean(axis=1, keepdims=True)  # (n, 1, 2) per step
            a = np.concatenate([a, np.repeat(v, n_ext, axis=1)], axis=1)
        p0 = self.encoder.normalise(obs.robot_pose[idx, :2])
        xy[idx] = self.encoder.denormalise(p0[:, None] + np.cumsum(a, axis=1))
        return ReferencePath(t_ref, xy)


@torch.no_grad()
def diffusion_forecast(
    model: DiffusionPolicy,
    encoder: CrowdEncoder,
    step_dt: float,
    seed: int,
    context: ForecastContext,
) -> np.ndarray:
    """The path (S, O, 2) [m] of Diffusion Policy's own actions from the recorded position at
    each start: observe the recorded steps k - 1 and k (T_o = 2), sample T_p actions (DDIM),
    execute T_a of them, re-observe at the predicted position (the crowd from the record, the
    previous step's observation kept for the window) and sample again, as the policy does in
    closed loop; the last sample's actions are followed to the end of its prediction (the
    T_p - T_o + 1 steps of the path the policy hands its controller) where that reaches the
    largest offset. NaN at offset 0. Noise from ``torch_generator(seed, 'diffusion',
    'forecast')``, restarted for every context, so the forecast is deterministic."""
    cfg, rec = model.cfg, context.record
    if cfg.obs_horizon != 2:
        raise ValueError(f"model.cfg.obs_horizon: expected 2 observations, got {cfg.obs_horizon}")
    _, scheduler = make_schedulers(cfg)
    generator = torch_generator(seed, "diffusion", "forecast")
    observe = state_on_record(encoder, context, False, step_dt)
    path = [encoder.normalise(rec.robot_pose[context.starts, :2])]  # p_k, (S, 2) each
    prev = observe(encoder.normalise(rec.robot_pose[context.index(-step_dt), :2]), -1)
    current = observe(path[0], 0)
    steps = n_model_steps(context.offsets, step_dt)
    n_pred = cfg.pred_horizon - (cfg.obs_horizon - 1)  # actions from the current step on
    while len(path) - 1 < steps:
        window = np.stack([prev, current], axis=1)  # (S, T_o = 2, D)
        actions = sample_actions(model, scheduler, window, generator)  # (S, T_p, 2)
        actions = as_numpy(actions).astype(np.float64)
        left = steps - (len(path) - 1)
        n = left if left <= n_pred else cfg.action_horizon  # the last sample: to its end
        for a in np.moveaxis(actions[:, cfg.obs_horizon - 1 :][:, :n], 1, 0):  # n x (S, 2)
            path.append(path[-1] + a)
        j = len(path) - 1
        prev, current = observe(path[-2], j - 1), observe(path[-1], j)
    xy = along_path(encoder.denormalise(np.stack(path, axis=1)), step_dt, context.offsets)
    return nan_at_zero_offset(xy, context.offsets)
