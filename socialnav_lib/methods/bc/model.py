"""Behaviour Cloning baselines BC and GE+BC (paper Sec. IV-B "Baselines").

A 5-layer MLP maps a state vector s_t to the action a_t = p_{t+1} - p_t (the next displacement of
the robot, in the caller's normalised position units, one demonstration step ahead):

- BC: s_t = [padded raw state (2 (N_max + 1) positions, robot first, absent pedestrians masked), g]
- GE+BC: s_t = [z_t, p_t, g] with z_t the GFAE crowd embedding.

The goal g is part of both states (docs/protocol.md, Models; the paper conditions every method
on the goal).
Conditioning: states are standardised per feature and the network predicts the standardised
action (a - mean_a) / std_a, both statistics fitted on the training data and stored as buffers;
one demonstration step moves the robot by a few cm, so unscaled targets would be ~1e-3.
Loss: MSE in standardised action units.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from socialnav_lib.core.seeding import torch_generator
from socialnav_lib.methods.learning import (
    Affine,
    TrainHistory,
    Trajectories,
    as_float32,
    cosine_decay,
    epoch_batches,
    fit,
    init_weights_,
    mlp,
)


@dataclass(frozen=True)
class BCConfig:
    """BC / GE+BC model and training sizes (defaults: the ``default`` profile)."""

    hidden: int = 256
    """Width of the hidden layers [-] (our choice; the paper gives only the depth)."""
    n_layers: int = 5
    """Linear layers of the MLP: 5 (paper Sec. IV-B)."""
    batch_size: int = 256
    """(state, action) pairs per optimiser step."""
    lr: float = 1e-3
    """Adam learning rate (our choice)."""
    epochs: int = 100
    """Passes over the training pairs."""
    weight_decay: float = 0.0
    """Adam L2 weight decay."""
    lr_decay: bool = False
    """Cosine decay of the learning rate from lr to 0 over the ``epochs`` (False: constant)."""
    patience: int = 0
    """Stop after this many epochs without a new lowest validation loss; 0: train all
    ``epochs`` (then a cap either way)."""

    def __post_init__(self) -> None:
        for name in ("hidden", "n_layers", "batch_size", "epochs"):
            if getattr(self, name) < 1:
                raise ValueError(f"BCConfig.{name}: expected >= 1, got {getattr(self, name)}")
        if self.patience < 0:
            raise ValueError(f"BCConfig.patience: expected >= 0, got {self.patience}")


def bc_state(z: np.ndarray, p: np.ndarray, g: np.ndarray, include_p: bool) -> np.ndarray:
    """The state vector s = [z, p, g] (GE+BC, ``include_p``) or [z, g] (BC: z is the raw padded
    state, which already holds p). Broadcasts over leading axes: z (..., d), p (..., 2),
    g (..., 2)."""
    z, p, g = (np.asarray(a, dtype=np.float64) for a in (z, p, g))
    lead = np.broadcast_shapes(z.shape[:-1], p.shape[:-1], g.shape[:-1])
    parts = [z, p, g] if include_p else [z, g]
    return np.concatenate([np.broadcast_to(a, lead + a.shape[-1:]) for a in parts], axis=-1)


def bc_episodes(trajs: Trajectories, include_p: bool) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per demonstration: states s_t (T-1, D) and actions a_t = p_{t+1} - p_t (T-1, 2)."""
    return [
        (bc_state(z[:-1], p[:-1], g, include_p), np.diff(p, axis=0))
        for z, p, g in zip(trajs.z, trajs.p, trajs.g, strict=True)
    ]


def bc_pairs(trajs: Trajectories, include_p: bool) -> tuple[np.ndarray, np.ndarray]:
    """All (s_t, a_t) pairs of ``trajs``: states (N, D), actions (N, 2)."""
    episodes = bc_episodes(trajs, include_p)
    return np.concatenate([s for s, _ in episodes]), np.concatenate([a for _, a in episodes])


class BC(nn.Module):
    """pi(s) = a: 5-layer MLP on standardised states, predicting standardised displacements."""

    def __init__(
        self,
        cfg: BCConfig,
        state_dim: int,
        state_norm: Affine | None = None,
        action_norm: Affine | None = None,
    ) -> None:
        super().__init__()
        self.cfg, self.state_dim = cfg, int(state_dim)
        self.state_norm = state_norm if state_norm is not None else Affine.identity(state_dim)
        self.action_norm = action_norm if action_norm is not None else Affine.identity(2)
        self.net = mlp(state_dim, cfg.hidden, 2, cfg.n_layers)

    def forward(self, states: torch.Tensor) -> torch.Tensor:
        """Standardised action (B, 2) for raw states (B, D)."""
        return self.net(self.state_norm(states))

    @torch.no_grad()
    def predict(self, states) -> torch.Tensor:
        """Displacement p_{t+1} - p_t (B, 2) in normalised position units; states (B, D)."""
        x = as_float32(states, "states", (None, self.state_dim), "BC.predict")
        return self.action_norm.inverse(self(x))


@torch.no_grad()
def bc_rollout_path(
    model: BC, p0, state_fn: Callable[[torch.Tensor, int], torch.Tensor | np.ndarray], k: int
) -> torch.Tensor:
    """Roll the policy forward on its own predictions: p_{j+1} = p_j + pi(state_fn(p_j, j)).

    ``state_fn(p_j (B, 2), j)`` builds the state at the j-th predicted position (e.g. with the
    crowd held at its last observation). Returns the path p_0..p_k (B, k + 1, 2); with the
    demonstration step dt, point j belongs to time t_0 + j dt.
    """
    p = as_float32(p0, "p0", (None, 2), "bc_rollout_path")
    path = [p]
    for j in range(k):
        p = p + model.predict(state_fn(p, j))
        path.append(p)
    return torch.stack(path, dim=1)  # (B, k + 1, 2)


def train_bc(
    cfg: BCConfig,
    states: np.ndarray,
    actions: np.ndarray,
    val_states: np.ndarray | None,
    val_actions: np.ndarray | None,
    seed: int,
    progress: bool = True,
) -> tuple[BC, TrainHistory]:
    """Fit pi by MSE on standardised actions with Adam; return the weights of lowest validation
    loss (checked after every epoch, stopping early by ``cfg.patience``; the last weights
    without validation data).

    states (N, D), actions (N, 2) from :func:`bc_pairs`. Randomness: streams ``seed / 'bc' / ...``.
    """
    states, actions = np.asarray(states), np.asarray(actions)
    if states.ndim != 2 or actions.shape != (states.shape[0], 2):
        raise ValueError(
            f"train_bc: expected states (N, D) and actions (N, 2), got {states.shape}, {actions.shape}"
        )
    model = BC(cfg, states.shape[1], Affine.standard(states), Affine.standard(actions))
    init_weights_(model, torch_generator(seed, "bc", "init"))
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay, fused=True)
    gen = torch_generator(seed, "bc", "batches")
    x = torch.as_tensor(states, dtype=torch.float32)
    y_n = model.action_norm(torch.as_tensor(actions, dtype=torch.float32))  # standardised a
    val_fn = None
    if val_states is not None and val_actions is not None:
        vx = torch.as_tensor(np.asarray(val_states), dtype=torch.float32)
        vy_n = model.action_norm(torch.as_tensor(np.asarray(val_actions), dtype=torch.float32))

        def val_fn() -> float:
            return float(((model(vx) - vy_n) ** 2).mean())

    def loss_fn(idx: torch.Tensor) -> torch.Tensor:
        return ((model(x[idx]) - y_n[idx]) ** 2).mean()

    rounds = epoch_batches(len(x), cfg.batch_size, cfg.epochs, gen)
    n_steps = cfg.epochs * -(-len(x) // cfg.batch_size)
    history = fit(
        opt,
        loss_fn,
        rounds,
        cfg.epochs,
        val_fn,
        model,
        after_step=cosine_decay(opt, n_steps, cfg.lr_decay),
        desc="train BC",
        progress=progress,
        patience=cfg.patience,
    )
    return model.eval(), history
