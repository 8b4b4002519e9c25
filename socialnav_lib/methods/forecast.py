"""Open-loop forecasts of the learned methods on a recorded demonstration (the fit measure).

The fit measure (``socialnav_lib.experiments.fit``; docs/protocol.md, Fit to the demonstrations) conditions
a method on what it would see at step k of a recorded demonstration and compares the robot
positions it predicts at t_k + tau with the recorded ones. A :class:`ForecastContext` is that
question: the record, the conditioning steps k and the offsets tau. Each family answers it with
its ``forecast`` (``families.Forecaster``), made of the functions here:

- :func:`cnmp_forecast`: the CNMP's plain mean mu(t_k + tau), conditioned on the observations
  (t, p, z, g) the policy would hold at step k (``CNMPPlanConfig.n_context``: the current one
  and the earlier ones at k - j replan_period);
- :func:`bc_forecast`: the one-step model rolled forward on its own displacements from the
  recorded state at k (``bc.bc_rollout_path``);
- :func:`diffusion_forecast`: Diffusion Policy's sampled actions, T_a executed at a time and
  then sampled again from the predicted position, as ``policies.DiffusionPolicyWrapper`` does
  in closed loop (the last sample followed to the end of its prediction).

The crowd is always the recorded one: where a model needs it ahead of step k (BC's roll,
Diffusion Policy's re-observation), the pedestrians at t_k + j dt come from the record, not
from a prediction, so that the measure scores the robot's model, not a crowd model. Positions
between predicted steps are interpolated linearly (:func:`along_path`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from socialnav_lib.core.seeding import torch_generator
from socialnav_lib.methods.bc.model import BC, bc_rollout_path, bc_state
from socialnav_lib.methods.cnmp.model import CNMP
from socialnav_lib.methods.diffusion.model import DiffusionPolicy, make_schedulers, sample_actions
from socialnav_lib.methods.policies import CNMPPlanConfig, CrowdEncoder
from socialnav_lib.world.records import EpisodeRecord

__all__ = [
    "ForecastContext",
    "along_path",
    "bc_forecast",
    "cnmp_forecast",
    "diffusion_forecast",
    "encode_steps",
]


@dataclass(frozen=True, eq=False)
class ForecastContext:
    """Where a method is conditioned on a recorded demonstration and how far ahead it is asked.

    ValueError naming the field for starts outside the record or offsets that are not finite
    and >= 0.
    """

    record: EpisodeRecord
    """The demonstration, world frame, with a uniform time step (at least 2 steps)."""
    starts: np.ndarray
    """(S,) int: the conditioning steps k (indices into the record's steps)."""
    offsets: np.ndarray
    """(O,) float: the times ahead tau of each prediction [s] (0.0: the conditioning time)."""

    def __post_init__(self) -> None:
        starts, offsets = np.asarray(self.starts), np.asarray(self.offsets, dtype=np.float64)
        T = len(self.record.t)
        if T < 2:
            raise ValueError(f"ForecastContext.record: expected >= 2 steps, got {T}")
        if starts.ndim != 1 or (starts.size and not np.issubdtype(starts.dtype, np.integer)):
            raise ValueError(f"ForecastContext.starts: expected (S,) ints, got {starts!r}")
        if starts.size and (starts.min() < 0 or starts.max() >= T):
            raise ValueError(f"ForecastContext.starts: expected steps in 0..{T - 1}, got {starts}")
        if offsets.ndim != 1 or not offsets.size or not np.all(np.isfinite(offsets)):
            raise ValueError(f"ForecastContext.offsets: expected (O,) finite s, got {offsets}")
        if offsets.min() < 0:
            raise ValueError(f"ForecastContext.offsets: expected >= 0 s, got {offsets}")
        object.__setattr__(self, "starts", starts.astype(np.int64))
        object.__setattr__(self, "offsets", offsets)

    @property
    def step_dt(self) -> float:
        """The record's time step [s]."""
        return float(self.record.t[1] - self.record.t[0])

    @property
    def times(self) -> np.ndarray:
        """(S, O) the absolute times t_k + tau of the predictions [s]."""
        return self.record.t[self.starts][:, None] + self.offsets[None, :]

    def index(self, seconds: float | np.ndarray) -> np.ndarray:
        """The recorded step ``seconds`` after each start ((S,) for a number, (S, O) for an
        (O,) array; negative: before), clipped to the record's steps."""
        shift = np.rint(np.asarray(seconds, dtype=np.float64) / self.step_dt).astype(np.int64)
        k = self.starts.reshape((-1,) + (1,) * shift.ndim)
        return np.clip(k + shift, 0, len(self.record.t) - 1)

    def recorded(self) -> np.ndarray:
        """(S, O, 2) the recorded robot positions at t_k + tau [m], the fit's targets."""
        return self.record.robot_pose[self.index(self.offsets), :2]


def along_path(xy: np.ndarray, dt: float, offsets: np.ndarray) -> np.ndarray:
    """Positions (S, O, 2) at ``offsets`` [s] on paths xy (S, K + 1, 2) whose point j lies at
    j ``dt`` s: linear interpolation between points, held at the last beyond it."""
    xy, offsets = np.asarray(xy, dtype=np.float64), np.asarray(offsets, dtype=np.float64)
    K = xy.shape[1] - 1
    if K == 0:
        return np.repeat(xy, len(offsets), axis=1)
    x = np.clip(offsets / dt, 0.0, K)  # (O,) fractional point index
    i = np.minimum(np.floor(x).astype(np.int64), K - 1)
    w = (x - i)[None, :, None]  # (1, O, 1)
    return xy[:, i] * (1 - w) + xy[:, i + 1] * w


def encode_steps(encoder: CrowdEncoder, record: EpisodeRecord, steps: np.ndarray) -> np.ndarray:
    """The crowd state z (..., d) of the record at ``steps`` (any int array): the encoder on the
    recorded robot and crowd, each distinct step encoded once."""
    unique, inverse = np.unique(steps, return_inverse=True)
    robot = record.robot_pose[unique, :2]
    z = encoder(robot, record.ped_pos[unique], record.ped_present[unique])  # (U, d)
    return z[inverse.reshape(np.shape(steps))]


def _n_steps(offsets: np.ndarray, step_dt: float) -> int:
    """Model steps of ``step_dt`` s that reach the largest offset."""
    return int(np.ceil(float(np.max(offsets)) / step_dt - 1e-9))


def _not_now(xy: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """``xy`` (S, O, 2) with NaN at offset 0: a model of displacements does not predict the
    position it starts from."""
    xy[:, offsets <= 0] = np.nan
    return xy


def _state_on_record(
    encoder: CrowdEncoder, context: ForecastContext, include_p: bool, step_dt: float
) -> Callable[[np.ndarray, int], np.ndarray]:
    """``state(p (S, 2) normalised, j) -> (S, D)``: the BC state [z, (p,) g] at the predicted
    positions p, z of the recorded crowd j model steps after each start."""
    rec = context.record
    g = encoder.normalise(rec.robot_goal)

    def state(p: np.ndarray, j: int) -> np.ndarray:
        idx = context.index(j * step_dt)  # (S,)
        z = encoder(encoder.denormalise(p), rec.ped_pos[idx], rec.ped_present[idx])
        return bc_state(z, p, g, include_p)

    return state


def _numpy(x: torch.Tensor | np.ndarray) -> np.ndarray:
    """``x`` as a float64 NumPy array."""
    x = x.detach().cpu().numpy() if torch.is_tensor(x) else np.asarray(x)
    return x.astype(np.float64)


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
    return encoder.denormalise(_numpy(mean))


@torch.no_grad()
def bc_forecast(
    model: BC, encoder: CrowdEncoder, include_p: bool, step_dt: float, context: ForecastContext
) -> np.ndarray:
    """The path (S, O, 2) [m] of the one-step model rolled forward on its own displacements
    from the recorded position at each start, p_{j+1} = p_j + pi(s(p_j, crowd at t_k + j dt)),
    one displacement per ``step_dt`` s, the crowd taken from the record; NaN at offset 0."""
    rec = context.record
    state = _state_on_record(encoder, context, include_p, step_dt)
    p0 = encoder.normalise(rec.robot_pose[context.starts, :2])  # (S, 2)
    steps = _n_steps(context.offsets, step_dt)
    path = bc_rollout_path(model, p0, lambda p, j: state(_numpy(p), j), steps)  # (S, k + 1, 2)
    xy = along_path(encoder.denormalise(_numpy(path)), step_dt, context.offsets)
    return _not_now(xy, context.offsets)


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
    observe = _state_on_record(encoder, context, False, step_dt)
    path = [encoder.normalise(rec.robot_pose[context.starts, :2])]  # p_k, (S, 2) each
    prev = observe(encoder.normalise(rec.robot_pose[context.index(-step_dt), :2]), -1)
    current = observe(path[0], 0)
    steps = _n_steps(context.offsets, step_dt)
    n_pred = cfg.pred_horizon - (cfg.obs_horizon - 1)  # actions from the current step on
    while len(path) - 1 < steps:
        window = np.stack([prev, current], axis=1)  # (S, T_o = 2, D)
        actions = _numpy(sample_actions(model, scheduler, window, generator))  # (S, T_p, 2)
        left = steps - (len(path) - 1)
        n = left if left <= n_pred else cfg.action_horizon  # the last sample: to its end
        for a in np.moveaxis(actions[:, cfg.obs_horizon - 1 :][:, :n], 1, 0):  # n x (S, 2)
            path.append(path[-1] + a)
        j = len(path) - 1
        prev, current = observe(path[-2], j - 1), observe(path[-1], j)
    xy = along_path(encoder.denormalise(np.stack(path, axis=1)), step_dt, context.offsets)
    return _not_now(xy, context.offsets)
