"""The open-loop question the fit measure asks of every learned method, and what its answers share.

The fit measure (``socialnav_lib.experiments.fit``; docs/protocol.md, Fit to the
demonstrations) conditions a method on what it would see at step k of a recorded demonstration
and compares the robot positions it predicts at t_k + tau with the recorded ones. A
:class:`ForecastContext` is that question: the record, the conditioning steps k and the offsets
tau. Each family answers it with its ``forecast`` (``registry.Forecaster``), written beside its
policy (``methods/<family>/policy.py``) from the pieces here.

The crowd is always the recorded one: where a model needs it ahead of step k (BC's roll,
Diffusion Policy's re-observation, :func:`state_on_record`), the pedestrians at t_k + j dt come
from the record, not from a prediction, so that the measure scores the robot's model, not a
crowd model. Positions between predicted steps are interpolated linearly (:func:`along_path`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from socialnav_lib.methods.bc.model import bc_state
from socialnav_lib.methods.encoder import CrowdEncoder
from socialnav_lib.world.records import EpisodeRecord

__all__ = [
    "ForecastContext",
    "along_path",
    "encode_steps",
    "n_model_steps",
    "nan_at_zero_offset",
    "state_on_record",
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


def n_model_steps(offsets: np.ndarray, step_dt: float) -> int:
    """Model steps of ``step_dt`` s that reach the largest offset."""
    return int(np.ceil(float(np.max(offsets)) / step_dt - 1e-9))


def nan_at_zero_offset(xy: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """``xy`` (S, O, 2) with NaN at offset 0: a model of displacements does not predict the
    position it starts from."""
    xy[:, offsets <= 0] = np.nan
    return xy


def state_on_record(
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
