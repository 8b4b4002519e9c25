"""The crowd encoder every policy and forecast sees a crowd through, and the steps all
wrappers share.

A :class:`CrowdEncoder` turns an observation's crowd into the state z every model was trained
on: the GFAE embedding of the crowd graph (``graphs.crowd_graphs`` with the training
normalisation ``SIM_CENTRE`` / ``SIM_SCALE``) or the raw padded state (``graphs.raw_states``).
Positions enter the models in the same normalised frame, p_n = (p - centre) / scale.

Every family's wrapper (``methods/<family>/policy.py``) plans for a batch of B environments at
once and computes only for the environments still running (``obs.active``): it conditions on
:func:`observe_active` and gives the finished ones the cheap "hold" path of :func:`hold_path`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from socialnav_lib.demos.graphs import (
    SIM_CENTRE,
    SIM_SCALE,
    CrowdGraphs,
    crowd_graphs,
    nearest_crowd,
    raw_states,
)
from socialnav_lib.methods.gfae.model import GFAE, embed
from socialnav_lib.world.rollout import Observation

__all__ = ["CrowdEncoder", "as_numpy", "hold_path", "observe_active"]


class CrowdEncoder:
    """Crowd state z of observations: GFAE embedding (``gfae`` given) or raw padded state.

    ``n_max`` pedestrian slots (the world's; 7 in simulation), positions normalised as
    (p - ``centre``) / ``scale`` exactly as the training graphs (``graphs.graphs_from_records``).
    ``nearest`` = True: observations with more than ``n_max`` pedestrian slots are seen through
    ``graphs.nearest_crowd`` (the ``n_max`` present pedestrians nearest to the robot), so that a
    model trained with N_max = 7 can run in a crowd of 12 (issue 14); with at most ``n_max``
    slots nothing changes. False (default): more slots than ``n_max`` raise a ValueError.
    """

    def __init__(
        self,
        gfae: GFAE | None,
        n_max: int,
        centre: Sequence[float] = SIM_CENTRE,
        scale: float = SIM_SCALE,
        nearest: bool = False,
    ) -> None:
        if gfae is not None and gfae.n_slots != n_max + 1:
            raise ValueError(
                f"gfae: expected a GFAE with n_max + 1 = {n_max + 1} node slots, got {gfae.n_slots}"
            )
        self.gfae, self.n_max, self.nearest = gfae, int(n_max), bool(nearest)
        self.centre = np.asarray(centre, dtype=np.float64)
        self.scale = float(scale)

    @property
    def dim(self) -> int:
        """d, the width of z: the GFAE embedding size, or 2 (n_max + 1) raw coordinates."""
        return self.gfae.cfg.embedding_dim if self.gfae is not None else 2 * (self.n_max + 1)

    def normalise(self, xy: np.ndarray) -> np.ndarray:
        """World positions [m] (..., 2) -> the models' frame (p - centre) / scale."""
        return (np.asarray(xy, dtype=np.float64) - self.centre) / self.scale

    def denormalise(self, xy: np.ndarray) -> np.ndarray:
        """The models' frame (..., 2) -> world positions [m]."""
        return np.asarray(xy, dtype=np.float64) * self.scale + self.centre

    def graphs(self, robot_xy: np.ndarray, ped_xy: np.ndarray, ped_mask: np.ndarray) -> CrowdGraphs:
        """Crowd graphs of G crowds: robot (G, 2), pedestrians (G, M, 2) [m], mask (G, M)
        (M > n_max only with ``nearest``)."""
        if self.nearest:
            ped_xy, ped_mask = nearest_crowd(robot_xy, ped_xy, ped_mask, self.n_max)
        return crowd_graphs(robot_xy, ped_xy, ped_mask, self.n_max, self.centre, self.scale)

    def __call__(
        self, robot_xy: np.ndarray, ped_xy: np.ndarray, ped_mask: np.ndarray
    ) -> np.ndarray:
        """z (G, d) float32 of G crowds (see :meth:`graphs`)."""
        g = self.graphs(robot_xy, ped_xy, ped_mask)
        return embed(self.gfae, g) if self.gfae is not None else raw_states(g)


def hold_path(obs: Observation, n_points: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Times (B, K) = t + dt, ..., t + K dt and positions (B, K, 2) all at the robot: the path
    every wrapper gives a finished (or not yet planned) environment."""
    t = obs.t + dt * np.arange(1, n_points + 1)
    xy = np.repeat(obs.robot_pose[:, None, :2], n_points, axis=1)
    return np.broadcast_to(t, (len(obs.active), n_points)).copy(), xy


def observe_active(
    obs: Observation, encoder: CrowdEncoder
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The environments still running: their indices (n,), crowd states z (n, d) and robot
    positions p (n, 2) in the models' frame, as every wrapper conditions on them (n may be 0)."""
    idx = np.flatnonzero(obs.active)
    if idx.size == 0:
        return idx, np.zeros((0, encoder.dim), dtype=np.float32), np.zeros((0, 2))
    robot = obs.robot_pose[idx, :2]
    z = encoder(robot, obs.ped_pos[idx], obs.ped_mask[idx])  # (n, d)
    return idx, z, encoder.normalise(robot)


def as_numpy(x: torch.Tensor | np.ndarray) -> np.ndarray:
    """``x`` (a tensor, on any device, or an array) as a NumPy array of its dtype."""
    return x.detach().cpu().numpy() if torch.is_tensor(x) else np.asarray(x)
