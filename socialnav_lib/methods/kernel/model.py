"""Kernel regression: a non-parametric reference, the kernel-weighted mean of the demonstrations'
futures (not a method of the paper; a reference row of Table I, docs/protocol.md).

Nothing is learnt and no scenario label is used. At time t the robot at p_t (the models'
normalised frame) in a crowd q_t (pedestrian slot j at q_t,j, the padded raw state of
``graphs.raw_states``) is compared with every kept step k of every training demonstration i
(time t_ik, robot p_ik, crowd q_ik):

    log w_ik = -(t - t_ik)^2 / (2 h_t^2) - |p_t - p_ik|^2 / (2 h_p^2)
               - mean_j |q_t,j - q_ik,j|^2 / (2 h_c^2),

the mean over the slots j present in both crowds, over the demonstrations whose set of present
slots equals the query's (the same N: a slot is absent where both its coordinates are exactly
0 in the raw state, and a demonstration has a slot if it is present at any of its steps). When
no demonstration has the query's slots every demonstration counts (the fallback). The
prediction tau seconds ahead is

    p_hat(t + tau) = sum_ik w_ik p_i(t_ik + tau) / sum_ik w_ik,

where p_i(s) is demonstration i's recorded robot position at time s (linear in time between
steps, held at its last position after its end: the demonstrations end standing on the goal).
The weights are computed with the largest log-weight subtracted (log-sum-exp), so that tiny
bandwidths select the nearest point instead of dividing 0 by 0, and the points weighing less
than e^-40 of the largest (:data:`NEGLIGIBLE`) are left out of the sum (their exponentials
would only underflow, and slowly). The queries with the same pedestrian slots are weighed in
one batch of array operations. The goal is stored but not weighed: every simulated
demonstration drives to the same goal (``paper_layouts.ROBOT_GOAL``).

What it knows that a deployable policy would not: it carries the whole training set, and it
compares crowds slot by slot, which needs the same N and pedestrians whose slot identities are
consistent between the demonstrations and the episode (the scenarios' layouts give them).

- :class:`KernelRegression`: the training set as buffers, so that it goes through the project's
  one checkpoint format (``checkpoints``) as every model does; :class:`KernelConfig`.
- :class:`KernelPredictor`: the candidate points and their futures at fixed offsets; the
  weighted mean of one query.
- :class:`KernelPlanConfig`: the bandwidths and query times the policy plans with
  (``socialnav_lib.methods.kernel.policy``: ``KernelPolicy`` behind the
  :class:`~socialnav_lib.world.rollout.Policy` interface, and its open-loop forecast).
- :data:`BANDWIDTH_CANDIDATES`: the bandwidths compared on validation episodes.

Shapes: M demonstrations padded to T steps, d = 2 (N_max + 1) raw coordinates, n candidate
points, B queries, Q offsets.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np
import torch
from torch import nn

from socialnav_lib.methods.learning import Trajectories

__all__ = [
    "BANDWIDTH_CANDIDATES",
    "NEGLIGIBLE",
    "KernelConfig",
    "KernelPlanConfig",
    "KernelPredictor",
    "KernelRegression",
    "slot_presence",
]


@dataclass(frozen=True)
class KernelConfig:
    """What of the training set becomes a candidate point (no training sizes: nothing is
    learnt)."""

    stride: int = 2
    """Every ``stride``-th step of a demonstration (from its first) is a candidate point
    (2: every 0.2 s, the re-planning period, which keeps one planning call for one robot well
    under GE+CNMP's; the futures are read from every step)."""

    def __post_init__(self) -> None:
        if isinstance(self.stride, bool) or not isinstance(self.stride, int) or self.stride < 1:
            raise ValueError(f"KernelConfig.stride: expected an integer >= 1, got {self.stride!r}")


@dataclass(frozen=True)
class KernelPlanConfig:
    """How ``kernel.policy.KernelPolicy`` plans: GE+CNMP's query times (``CNMPPlanConfig``) and
    the kernel's bandwidths (planning settings, so that one stored training set is evaluated
    with several bandwidths; picked on validation episodes from :data:`BANDWIDTH_CANDIDATES`)."""

    replan_period: float = 0.2
    """Seconds between plans [s]."""
    horizon: float = 3.0
    """H, how far ahead the mean path is predicted [s] (GE+CNMP's)."""
    query_dt: float = 0.1
    """Spacing of the predicted times t + query_dt .. t + H [s] (GE+CNMP's)."""
    time_bandwidth: float = 1.0
    """h_t, the kernel's width in time [s]."""
    robot_bandwidth: float = 0.3
    """h_p, the kernel's width in the robot position [m]."""
    crowd_bandwidth: float = 0.5
    """h_c, the kernel's width in the pedestrians' positions (root mean square over the present
    slots) [m]."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
                raise ValueError(f"KernelPlanConfig.{f.name}: expected a number, got {value!r}")
            if not (math.isfinite(value) and value > 0):
                raise ValueError(
                    f"KernelPlanConfig.{f.name}: expected a finite value > 0, got {value}"
                )
        if self.horizon < self.query_dt:
            raise ValueError(
                f"KernelPlanConfig.horizon: expected >= query_dt = {self.query_dt} s, got "
                f"{self.horizon}"
            )

    @property
    def n_queries(self) -> int:
        """K, the number of predicted times."""
        return int(round(self.horizon / self.query_dt))

    @property
    def label(self) -> str:
        """The bandwidths in words, e.g. ``h_t 1 s, h_p 0.3 m, h_c 0.5 m``."""
        return (
            f"h_t {self.time_bandwidth:g} s, h_p {self.robot_bandwidth:g} m, "
            f"h_c {self.crowd_bandwidth:g} m"
        )


BANDWIDTH_CANDIDATES: tuple[KernelPlanConfig, ...] = tuple(
    KernelPlanConfig(time_bandwidth=h_t, robot_bandwidth=h_p, crowd_bandwidth=h_c)
    for h_t in (1.0, 3.0)
    for h_p in (0.3, 0.6)
    for h_c in (0.5, 1.0)
)
"""The 8 bandwidth settings compared on validation episodes (re-planning every 0.2 s, GE+CNMP's
query times), each width and twice it: h_t 1 or 3 s (at 3 s a robot that is late or early
against the demonstrations is still compared with them); h_p 0.3 or 0.6 m (0.3 m: the robot's
way in about 0.4 s, two candidate steps; both well under the 1 m between the demonstrator's
lanes, so that a pass on the left is not averaged with one on the right); h_c 0.5 or 1 m
(0.5 m: 2.5 times the scenarios' noise sigma = 0.2 m on the pedestrians' starts and goals,
about half a second's walk)."""


def slot_presence(z: np.ndarray, length: np.ndarray | None = None) -> np.ndarray:
    """Which pedestrian slots a raw padded crowd state holds: ``z`` (..., T, d) or, with
    ``length`` (...,) valid steps, per sequence -> (..., T, N_max) bool per step (without
    ``length``) or (..., N_max) bool per sequence (present at any of its first ``length``
    steps). A slot is absent where both its coordinates are exactly 0 (``graphs.raw_states``)."""
    z = np.asarray(z)
    if z.shape[-1] < 2 or z.shape[-1] % 2:
        raise ValueError(f"z: expected an even width 2 (N_max + 1), got shape {z.shape}")
    slots = z[..., 2:].reshape(*z.shape[:-1], -1, 2)  # (..., T, N_max, 2)
    nonzero = np.any(slots != 0, axis=-1)  # (..., T, N_max)
    if length is None:
        return nonzero
    valid = np.arange(z.shape[-2]) < np.asarray(length)[..., None]  # (..., T)
    return np.any(nonzero & valid[..., None], axis=-2)


class KernelRegression(nn.Module):
    """The training set of the kernel reference (module doc), as buffers.

    Shapes: t (M, T) [s]; p (M, T, 2) and z (M, T, d) in the models' normalised frame (z the
    padded raw state, robot first); g (M, 2); length (M,) int64; present (M, N_max) bool, the
    slots of each demonstration (:func:`slot_presence`). Steps beyond a demonstration's length
    are 0. There are no parameters.
    """

    def __init__(self, cfg: KernelConfig, n_demos: int, n_steps: int, z_dim: int) -> None:
        super().__init__()
        if n_demos < 1 or n_steps < 2 or z_dim < 2 or z_dim % 2:
            raise ValueError(
                "KernelRegression: expected n_demos >= 1, n_steps >= 2 and an even z_dim >= 2, "
                f"got {n_demos}, {n_steps}, {z_dim}"
            )
        self.cfg = cfg
        f = torch.float32
        self.register_buffer("t", torch.zeros(n_demos, n_steps, dtype=f))
        self.register_buffer("p", torch.zeros(n_demos, n_steps, 2, dtype=f))
        self.register_buffer("z", torch.zeros(n_demos, n_steps, z_dim, dtype=f))
        self.register_buffer("g", torch.zeros(n_demos, 2, dtype=f))
        self.register_buffer("length", torch.zeros(n_demos, dtype=torch.long))
        self.register_buffer("present", torch.zeros(n_demos, z_dim // 2 - 1, dtype=torch.bool))

    @property
    def n_max(self) -> int:
        """N_max, the pedestrian slots of the stored crowd states."""
        return int(self.present.shape[1])

    @property
    def z_dim(self) -> int:
        """d = 2 (N_max + 1), the width of the stored raw crowd states."""
        return int(self.z.shape[2])

    @classmethod
    def from_trajectories(cls, cfg: KernelConfig, trajectories: Trajectories) -> KernelRegression:
        """The model holding ``trajectories`` (``learning.Trajectories`` of the raw crowd state:
        ValueError when z's first two columns are not the robot position p, e.g. a GFAE
        embedding)."""
        padded = trajectories.padded()
        for i, (p, z) in enumerate(zip(trajectories.p, trajectories.z, strict=True)):
            if z.shape[1] % 2 or not np.allclose(z[:, :2], p, atol=1e-5):
                raise ValueError(
                    f"trajectories.z[{i}]: expected the raw padded crowd state, robot position "
                    "first (graphs.raw_states); Kernel regression compares crowds slot by slot"
                )
        m, T, d = padded["z"].shape
        model = cls(cfg, m, T, d)
        for name in ("t", "p", "z", "g", "length"):
            getattr(model, name).copy_(padded[name])
        present = slot_presence(padded["z"].numpy(), padded["length"].numpy())
        model.present.copy_(torch.as_tensor(present))
        return model.eval()


class _Points(NamedTuple):
    """Candidate points (n of them) with their futures at Q offsets, contiguous."""

    t: np.ndarray
    """(n,) times t_ik [s]."""
    p: np.ndarray
    """(n, 2) robot positions p_ik, normalised."""
    q: np.ndarray
    """(n, 2 N_max) pedestrian positions q_ik, (x, y) per slot (0 in absent slots),
    normalised."""
    q2: np.ndarray
    """(n, 2 N_max) their squares."""
    slots: np.ndarray
    """(n, 2 N_max) float: 1 at both coordinates of a slot of the point's demonstration, else
    0."""
    future: np.ndarray
    """(n, Q * 2) positions p_i(t_ik + tau) at every offset, (x, y) interleaved, normalised."""

    def subset(self, rows: np.ndarray) -> _Points:
        """The points ``rows``, copied contiguously."""
        return _Points(*(np.ascontiguousarray(a[rows]) for a in self))


NEGLIGIBLE = 40.0
"""Points whose log-weight is this far below the largest are left out of the weighted mean
(each weighs less than e^-40 = 4e-18 of the largest)."""


def _crowd(pts: _Points, s_b: np.ndarray, q_b: np.ndarray) -> np.ndarray:
    """mean_j |q_ik,j - q_j|^2 of every point for each of B queries, over the slots present in
    both (coordinate masks ``s_b`` (B, 2 N_max), positions ``q_b`` (B, 2 N_max), 0 where
    absent) -> (B, n); 0 where no slot is shared. Expanded into products: a point's coordinates
    are 0 outside its slots and a query's outside its own."""
    sq = s_b @ pts.q2.T - 2.0 * (q_b @ pts.q.T) + (q_b * q_b) @ pts.slots.T  # (B, n) sums
    return 2.0 * np.maximum(sq, 0.0) / np.maximum(s_b @ pts.slots.T, 2.0)  # (B, n) means


class KernelPredictor:
    """The candidate points of a :class:`KernelRegression` (every ``cfg.stride``-th step of
    every demonstration) with their futures at ``offsets`` (Q,) [s] >= 0, grouped by their
    demonstration's pedestrian slots, and the kernel-weighted mean of a query (module doc).
    Everything in float64, in the normalised frame.
    """

    def __init__(self, model: KernelRegression, offsets: Sequence[float]) -> None:
        offsets = np.asarray(offsets, dtype=np.float64)
        if offsets.ndim != 1 or offsets.size == 0 or not np.all(np.isfinite(offsets)):
            raise ValueError(f"offsets: expected a non-empty 1-D array of seconds, got {offsets}")
        if np.any(offsets < 0):
            raise ValueError(f"offsets: expected seconds >= 0 ahead, got {offsets}")
        self.offsets, self.n_max = offsets, model.n_max
        t, p = model.t.double().numpy(), model.p.double().numpy()  # (M, T), (M, T, 2)
        z, length = model.z.double().numpy(), model.length.numpy()  # (M, T, d), (M,)
        steps = np.arange(t.shape[1])  # (T,)
        kept = (steps < length[:, None]) & (steps % model.cfg.stride == 0)  # (M, T)
        i, k = np.nonzero(kept)  # (n,) each: demonstration, step
        future = np.empty((len(i), offsets.size, 2))  # (n, Q, 2)
        for demo in range(len(length)):
            rows = i == demo
            n = length[demo]
            when = t[demo, k[rows], None] + offsets[None]  # (rows, Q); np.interp holds at the end
            for c in range(2):
                future[rows, :, c] = np.interp(when, t[demo, :n], p[demo, :n, c])
        slots = model.present.numpy()[i]  # (n, N_max)
        coords = np.repeat(slots, 2, axis=1).astype(np.float64)  # (n, 2 N_max)
        q = z[i, k, 2:]  # (n, 2 N_max)
        self.points = _Points(t[i, k], p[i, k], q, q * q, coords, future.reshape(len(i), -1))
        """Every candidate point (the fallback)."""
        self.groups = {
            s.tobytes(): self.points.subset(np.all(slots == s, axis=1))
            for s in np.unique(slots, axis=0)
        }
        """The candidate points of the demonstrations with each set of slots (N_max,) bool, by
        its bytes."""

    def candidates(self, slots: np.ndarray) -> _Points:
        """The candidate points whose demonstration has exactly the pedestrian slots ``slots``
        (N_max,) bool; every point when none has them (the fallback)."""
        return self.groups.get(np.asarray(slots, dtype=bool).tobytes(), self.points)

    def predict(
        self, t: np.ndarray, p: np.ndarray, z: np.ndarray, plan: KernelPlanConfig, scale: float
    ) -> np.ndarray:
        """The kernel-weighted mean of the futures (B, Q, 2) of B queries at times ``t`` (B,)
        [s], robot positions ``p`` (B, 2) and raw crowd states ``z`` (B, d) in the normalised
        frame of ``scale`` [m per unit], with the bandwidths of ``plan`` (metres converted by
        ``scale``)."""
        t = np.broadcast_to(np.asarray(t, dtype=np.float64), (len(z),))
        p, z = np.asarray(p, dtype=np.float64), np.asarray(z, dtype=np.float64)
        if z.ndim != 2 or z.shape[1] != 2 * (self.n_max + 1) or p.shape != (len(z), 2):
            raise ValueError(
                f"p, z: expected (B, 2) and (B, {2 * (self.n_max + 1)}), got {p.shape} and "
                f"{z.shape}"
            )
        inv_t = 1.0 / (2.0 * plan.time_bandwidth**2)
        inv_p = 1.0 / (2.0 * (plan.robot_bandwidth / scale) ** 2)
        inv_c = 1.0 / (2.0 * (plan.crowd_bandwidth / scale) ** 2)
        slots = slot_presence(z)  # (B, N_max)
        coords = np.repeat(slots, 2, axis=1).astype(np.float64)  # (B, 2 N_max)
        out = np.empty((len(z), self.offsets.size * 2))
        _, group = np.unique(slots, axis=0, return_inverse=True)  # (B,): the queries' slot sets
        for g in range(group.max() + 1):
            b = np.flatnonzero(group == g)  # (B_g,) queries with the same slots
            pts = self.candidates(slots[b[0]])
            dt = t[b, None] - pts.t  # (B_g, n)
            dx, dy = p[b, 0, None] - pts.p[:, 0], p[b, 1, None] - pts.p[:, 1]  # (B_g, n) each
            log_w = -dt * dt * inv_t - (dx * dx + dy * dy) * inv_p  # (B_g, n)
            log_w -= _crowd(pts, coords[b], z[b, 2:]) * inv_c  # z 0 in absent slots
            top = log_w.max(axis=1, keepdims=True)  # (B_g, 1)
            kept = log_w >= top - NEGLIGIBLE  # (B_g, n)
            w = np.zeros_like(log_w)
            w[kept] = np.exp((log_w - top)[kept])  # the largest 1 per query
            out[b] = w @ pts.future / w.sum(axis=1, keepdims=True)
        return out.reshape(len(z), self.offsets.size, 2)
