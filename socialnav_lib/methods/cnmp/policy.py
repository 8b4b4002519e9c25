"""GE+CNMP's planning: the CNMP behind the Policy interface, and its open-loop forecast.

:class:`CNMPPolicy` (GE+CNMP and its ablations "lambda = 0" and "raw states") conditions the
CNMP on the current observation (t, p_t, z_t, g) and hands the mean of the predicted robot
positions at t + dt .. t + H to the controller (paper Sec. III-D "Inference"), re-planning
every ``replan_period``. :func:`cnmp_forecast` is the same mean on a recorded demonstration
(``forecast.ForecastContext``), conditioned as the policy would be.

Choices the paper leaves open (listed in the README "Deviations"; the values Table I uses are
picked on validation episodes, ``socialnav_lib.experiments.choices``): the plain mean
mu(t + k dt) by default (the paper's inference), or anchored at the robot,
xy(t + k dt) = p_t + mu(t + k dt) - mu(t), so that an error of mu at the conditioning time
does not make the controller jump (``anchor``); ``n_context`` > 1 adds the last observations of
the episode (at previous plans) as extra conditioning points (default 1: the current one, as in
the paper); the re-planning period.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from socialnav_lib.methods.cnmp.model import CNMP
from socialnav_lib.methods.encoder import CrowdEncoder, as_numpy, hold_path, observe_active
from socialnav_lib.methods.forecast import ForecastContext, encode_steps
from socialnav_lib.world.rollout import Observation, ReferencePath
from socialnav_lib.world.sim.state import ScenarioConfig
from socialnav_lib.world.sim.world import WorldConfig

__all__ = ["CNMPPlanConfig", "CNMPPolicy", "cnmp_forecast"]


@dataclass(frozen=True)
class CNMPPlanConfig:
    """How :class:`CNMPPolicy` queries its CNMP (our choices; the paper gives none)."""

    replan_period: float = 0.5
    """Seconds between plans [s] (the demonstrator's rate)."""
    horizon: float = 3.0
    """H, how far ahead the trajectory is queried [s] (longer than re-plan period + the
    controller's 1 s carrot)."""
    query_dt: float = 0.1
    """Spacing of the query times t + query_dt .. t + H [s]."""
    n_context: int = 1
    """Observations conditioning the CNMP: the current one and the last n_context - 1 of this
    episode (at previous plans). 1 = the paper's inference."""
    anchor: bool = False
    """Shift the predicted path so that it starts at the robot: p_t + mu(t + tau) - mu(t)
    (False: the plain mean mu(t + tau), the paper's inference)."""

    def __post_init__(self) -> None:
        if not (self.replan_period > 0 and self.query_dt > 0 and self.horizon >= self.query_dt):
            raise ValueError(
                "CNMPPlanConfig: expected replan_period, query_dt > 0, horizon >= query_dt"
            )
        if self.n_context < 1:
            raise ValueError(f"CNMPPlanConfig.n_context: expected >= 1, got {self.n_context}")

    @property
    def n_queries(self) -> int:
        """K, the number of query times."""
        return int(round(self.horizon / self.query_dt))


class CNMPPolicy:
    """GE+CNMP (and ablations): mean CNMP trajectory conditioned on the current observation."""

    def __init__(
        self, name: str, model: CNMP, encoder: CrowdEncoder, cfg: CNMPPlanConfig | None = None
    ) -> None:
        if encoder.dim != model.z_dim:
            raise ValueError(
                f"encoder: gives z of width {encoder.dim}, the CNMP expects {model.z_dim}"
            )
        self.name, self.model, self.encoder = name, model.eval(), encoder
        self.cfg = cfg or CNMPPlanConfig()
        self.replan_period = self.cfg.replan_period

    def reset(self, configs: Sequence[ScenarioConfig], world: WorldConfig) -> None:
        """Forget the previous episodes' observations."""
        B, n, d = len(configs), self.cfg.n_context, self.model.z_dim
        self._t = np.zeros((B, n))  # context ring, newest last
        self._p = np.zeros((B, n, 2))
        self._z = np.zeros((B, n, d), dtype=np.float32)
        self._count = np.zeros(B, dtype=int)

    def _remember(self, idx: np.ndarray, t: float, p: np.ndarray, z: np.ndarray) -> None:
        for arr in (self._t, self._p, self._z):
            arr[idx] = np.roll(arr[idx], -1, axis=1)
        self._t[idx, -1], self._p[idx, -1], self._z[idx, -1] = t, p, z
        self._count[idx] = np.minimum(self._count[idx] + 1, self.cfg.n_context)

    @torch.no_grad()
    def plan(self, obs: Observation) -> ReferencePath:
        """Mean trajectory mu(t + k query_dt), k = 1..K, of every active environment."""
        cfg = self.cfg
        K = cfg.n_queries
        t_ref, xy = hold_path(obs, K, cfg.query_dt)
        idx, z, p = observe_active(obs, self.encoder)  # (n,), (n, d), (n, 2)
        if idx.size == 0:
            return ReferencePath(t_ref, xy)
        g = self.encoder.normalise(obs.goal[idx])  # (n, 2)
        self._remember(idx, obs.t, p, z)
        mask = np.arange(cfg.n_context)[None, :] >= cfg.n_context - self._count[idx, None]
        query = obs.t + cfg.query_dt * np.arange(0, K + 1)  # (K + 1,), the first at t itself
        mean, _ = self.model.predict(
            self._t[idx], self._p[idx], self._z[idx], g, np.tile(query, (idx.size, 1)), mask
        )
        mu = as_numpy(mean).astype(np.float64)  # (n, K + 1, 2)
        offset = p - mu[:, 0] if cfg.anchor else np.zeros_like(p)  # (n, 2), p_t - mu(t)
        xy[idx] = self.encoder.denormalise(mu[:, 1:] + offset[:, None])
        return ReferencePath(t_ref, xy)


@torch.no_grad()
def cnmp_forecast(
    model: CNMP, encoder: CrowdEncoder, plan: CNMPPlanConfig, context: ForecastContext
) -> np.ndarray:
    """mu(t_k + tau) (S, O, 2) [m]: the CNMP's plain mean (no anchoring), conditioned on the
    observations (t, p, z, g) the policy holds at step k: k and the ``plan.n_context - 1``
    earlier plans at k - j ``plan.replan_period`` (those before the record's start masked out,
    as at the start of an episode), z of the recorded robot and crowd at those steps."""
    rec = context.record
    S, n = len(context.starts), plan.n_context
    back = plan.replan_period * np.arange(n - 1, -1, -1)  # (n,) s before t_k, oldest first
    raw = context.starts[:, None] - np.rint(back / context.step_dt).astype(np.int64)  # (S, n)
    mask = raw >= 0
    steps = np.maximum(raw, 0)
    z = encode_steps(encoder, rec, steps)  # (S, n, d)
    p = encoder.normalise(rec.robot_pose[steps, :2])  # (S, n, 2)
    g = np.repeat(encoder.normalise(rec.robot_goal)[None], S, axis=0)  # (S, 2)
    mean, _ = model.predict(rec.t[steps], p, z, g, context.times, mask)  # (S, O, 2)
    return encoder.denormalise(as_numpy(mean).astype(np.float64))
