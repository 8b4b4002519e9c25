"""Kernel regression's planning: the kernel-weighted mean path behind the Policy interface, and
its open-loop forecast (the model and its bandwidths: ``socialnav_lib.methods.kernel.model``).

:class:`KernelPolicy` plans as GE+CNMP does (mean path at t + query_dt .. t + H, one
observation, no anchoring) with the bandwidths of ``KernelPlanConfig``; :func:`kernel_forecast`
is the same mean on a recorded demonstration.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from socialnav_lib.methods.encoder import CrowdEncoder, hold_path, observe_active
from socialnav_lib.methods.kernel.model import KernelPlanConfig, KernelPredictor, KernelRegression
from socialnav_lib.world.records import EpisodeRecord
from socialnav_lib.world.rollout import Observation, ReferencePath
from socialnav_lib.world.sim.state import ScenarioConfig
from socialnav_lib.world.sim.world import WorldConfig

__all__ = ["KernelPolicy", "kernel_forecast"]


class KernelPolicy:
    """Kernel regression behind the Policy interface: the kernel-weighted mean path at
    t + query_dt .. t + H of the current observation (as ``cnmp.policy.CNMPPolicy`` with one
    context observation and no anchoring), re-planned every ``replan_period``."""

    def __init__(
        self,
        name: str,
        model: KernelRegression,
        encoder: CrowdEncoder,
        cfg: KernelPlanConfig | None = None,
    ) -> None:
        if encoder.gfae is not None or encoder.dim != model.z_dim:
            raise ValueError(
                f"encoder: expected raw crowd states of width {model.z_dim}, got "
                f"{'a GFAE' if encoder.gfae is not None else f'width {encoder.dim}'}"
            )
        self.name, self.model, self.encoder = name, model.eval(), encoder
        self.cfg = cfg or KernelPlanConfig()
        self.replan_period = self.cfg.replan_period
        offsets = self.cfg.query_dt * np.arange(1, self.cfg.n_queries + 1)  # (K,)
        self.predictor = KernelPredictor(model, offsets)

    def reset(self, configs: Sequence[ScenarioConfig], world: WorldConfig) -> None:
        """Nothing to forget: the kernel sees the current observation only."""

    def plan(self, obs: Observation) -> ReferencePath:
        """The mean path p_hat(t + k query_dt), k = 1..K, of every active environment."""
        cfg = self.cfg
        t_ref, xy = hold_path(obs, cfg.n_queries, cfg.query_dt)
        idx, z, p = observe_active(obs, self.encoder)  # (n,), (n, d), (n, 2)
        if idx.size == 0:
            return ReferencePath(t_ref, xy)
        mean = self.predictor.predict(np.full(idx.size, obs.t), p, z, cfg, self.encoder.scale)
        xy[idx] = self.encoder.denormalise(mean)
        return ReferencePath(t_ref, xy)


def kernel_forecast(
    model: KernelRegression,
    encoder: CrowdEncoder,
    plan: KernelPlanConfig,
    record: EpisodeRecord,
    starts: Sequence[int],
    offsets: Sequence[float],
) -> np.ndarray:
    """The open-loop prediction on a recorded demonstration: conditioned on ``record``'s state
    at each step of ``starts`` (n_starts,), the predicted robot positions at ``offsets``
    (n_offsets,) seconds later (0 included: the estimate of the current position), in world
    coordinates (n_starts, n_offsets, 2) [m]."""
    starts = np.asarray(starts, dtype=np.int64)
    if starts.ndim != 1 or np.any((starts < 0) | (starts >= len(record.t))):
        raise ValueError(f"starts: expected step indices in 0..{len(record.t) - 1}, got {starts}")
    robot = record.robot_pose[starts, :2]  # (S, 2)
    z = encoder(robot, record.ped_pos[starts], record.ped_present[starts].astype(bool))
    mean = KernelPredictor(model, offsets).predict(
        record.t[starts], encoder.normalise(robot), z, plan, encoder.scale
    )
    return encoder.denormalise(mean)
