"""The one low-level controller shared by every method: time-stamped reference -> (v, omega).

The paper drives every method's output trajectory with the same low-level controller
(Sec. IV); here it is a carrot (time-lookahead pursuit) controller.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from socialnav_lib.world.sim.robot import wrap_angle
from socialnav_lib.world.sim.state import SimState
from socialnav_lib.world.sim.world import WorldConfig


@dataclass(frozen=True, eq=False)
class ReferencePath:
    """A time-stamped reference path for each of B environments."""

    t: np.ndarray
    """(B, K) absolute time [s], non-decreasing along K."""
    xy: np.ndarray
    """(B, K, 2) positions [m]."""

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        xy = np.asarray(self.xy, dtype=float)
        if t.ndim != 2 or t.shape[1] < 1:
            raise ValueError(f"ReferencePath.t: expected shape (B, K) with K >= 1, got {t.shape}")
        if xy.shape != t.shape + (2,):
            raise ValueError(f"ReferencePath.xy: expected shape {t.shape + (2,)}, got {xy.shape}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(xy))):
            raise ValueError("ReferencePath: t or xy holds NaN or inf")
        if np.any(np.diff(t, axis=1) < 0):
            raise ValueError("ReferencePath.t: expected non-decreasing times along K")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "xy", xy)

    @property
    def n_envs(self) -> int:
        """B, the number of environments."""
        return int(self.t.shape[0])

    def at(self, t: float | np.ndarray) -> np.ndarray:
        """Positions (B, 2) linearly interpolated at time ``t`` (scalar or (B,)), clamped to the
        first and last points."""
        B, K = self.t.shape
        tq = np.broadcast_to(np.asarray(t, dtype=float), (B,))
        if K == 1:
            return self.xy[:, 0].copy()
        hi = np.clip(np.sum(self.t <= tq[:, None], axis=1), 1, K - 1)  # (B,)
        rows = np.arange(B)
        t0, t1 = self.t[rows, hi - 1], self.t[rows, hi]
        w = np.clip((tq - t0) / np.maximum(t1 - t0, 1e-12), 0.0, 1.0)
        return self.xy[rows, hi - 1] + w[:, None] * (self.xy[rows, hi] - self.xy[rows, hi - 1])


class CarrotController:
    """Carrot controller: pursue the reference point ``lookahead`` seconds ahead of now.

    With the carrot c = ref(t + lookahead) (clamped to the ends), the distance d and the heading
    error e (bearing of c minus heading, wrapped):

        v     = min(v_max, k_v d) * max(0, cos e)      (slow down, or turn in place, when e is large)
        omega = clip(k_omega e, -omega_max, omega_max)

    and (v, omega) = 0 once d < stop_radius (e.g. at the final point). With k_v = 1/lookahead a
    reference moving at constant speed is tracked without steady-state lag; k_omega = 2 k_v
    makes the turn rate that of pure pursuit (omega = 2 v sin e / d) for small e.
    """

    def __init__(
        self,
        world: WorldConfig,
        lookahead: float = 1.0,
        k_v: float | None = None,
        k_omega: float = 2.0,
        stop_radius: float = 0.05,
    ) -> None:
        """``lookahead`` [s]; ``k_v`` [1/s] (default 1/lookahead); ``k_omega`` [1/s];
        ``stop_radius`` [m]."""
        for name, value in (("lookahead", lookahead), ("k_omega", k_omega)):
            if not value > 0:
                raise ValueError(f"CarrotController.{name}: expected > 0, got {value}")
        if not stop_radius >= 0:
            raise ValueError(f"CarrotController.stop_radius: expected >= 0, got {stop_radius}")
        self.world = world
        self.lookahead = float(lookahead)
        self.k_v = 1.0 / self.lookahead if k_v is None else float(k_v)
        if not self.k_v > 0:
            raise ValueError(f"CarrotController.k_v: expected > 0, got {k_v}")
        self.k_omega = float(k_omega)
        self.stop_radius = float(stop_radius)

    def command(self, state: SimState, ref: ReferencePath) -> np.ndarray:
        """(B, 2) command (v [m/s], omega [rad/s]) for every environment of ``state``."""
        if ref.n_envs != state.n_envs:
            raise ValueError(
                f"ref: expected a ReferencePath for {state.n_envs} envs, got {ref.n_envs}"
            )
        carrot = ref.at(state.t + self.lookahead)  # (B, 2)
        delta = carrot - state.robot_pose[:, :2]
        dist = np.hypot(delta[:, 0], delta[:, 1])
        err = wrap_angle(np.arctan2(delta[:, 1], delta[:, 0]) - state.robot_pose[:, 2])
        v = np.minimum(self.world.v_max, self.k_v * dist) * np.maximum(0.0, np.cos(err))
        omega = np.clip(self.k_omega * err, -self.world.omega_max, self.world.omega_max)
        arrived = dist < self.stop_radius
        return np.stack([np.where(arrived, 0.0, v), np.where(arrived, 0.0, omega)], axis=1)
