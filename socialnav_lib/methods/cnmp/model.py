"""GE+CNMP: Conditional Neural Movement Primitives with a crowd-state head (paper Sec. III-D, Alg. 1
stage 2; Seker et al. 2019, "Conditional Neural Movement Primitives").

An observation is o_k = (t_k, p_k, z_k, g): time, robot position, crowd embedding, goal. With
Enc_psi, Dec^traj_phi and Dec^state_omega 5-layer MLPs:

    r = sum_k m_k Enc_psi(o_k) / sum_k m_k                       (mean over real observations)
    mu, sigma = Dec^traj_phi(r, t_tar),  sigma = softplus(.) + sigma_min
    z_hat = Dec^state_omega(r, t_tar)
    L = -log N(p_tar; mu, diag sigma^2) + lambda_state * mean((z_tar - z_hat)^2)

Time enters as t / time_horizon with a fixed horizon (absolute time: the robot does not know a
demonstration's length at test time). z may be GFAE embeddings or raw padded states (ablation);
``lambda_state = 0`` is the ablation without the state loss.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from socialnav_lib.core.seeding import torch_generator
from socialnav_lib.methods.learning import (
    Affine,
    TrainHistory,
    Trajectories,
    as_float32,
    cosine_decay,
    fit,
    init_weights_,
    mlp,
)


@dataclass(frozen=True)
class CNMPConfig:
    """GE+CNMP model and training sizes (defaults: the ``default`` profile)."""

    hidden: int = 256
    """Width of every hidden layer and of r [-]; 256 gives about 0.8M parameters, the paper's
    "800K" (Sec. IV-C)."""
    n_layers: int = 5
    """Linear layers per MLP (encoder and both heads): 5 (paper Sec. IV-B)."""
    n_max_obs: int = 10
    """Most observations per training sample; each sample draws 1..n_max_obs (our choice)."""
    n_targets: int = 20
    """Target times per training sample, drawn uniformly from the demonstration (our choice)."""
    batch_size: int = 32
    """Training samples (one demonstration each, drawn uniformly) per optimiser step."""
    lr: float = 1e-3
    """Adam's initial learning rate (the paper does not give one; Seker et al. use Adam). 1e-3
    with the cosine decay of ``lr_decay``: at the 3e-4 of this project's first CNMP, held
    constant, the model had not converged in its budget and missed the very position it was
    conditioned on (docs/protocol.md, "Fitting the CNMP")."""
    iterations: int = 20_000
    """Optimiser steps."""
    eval_every: int = 500
    """Steps between validation evaluations (model selection keeps the best)."""
    n_val_tasks: int = 512
    """Fixed observation/target samples drawn once from the validation demonstrations."""
    lambda_state: float = 1.0
    """lambda, weight of the state loss L_state (paper Sec. IV-B: 1); 0 = ablation without it."""
    time_horizon: float = 60.0
    """T_h [s]: times enter the networks as t / T_h (the episode time limit)."""
    std_floor: float = 1e-3
    """sigma_min added to softplus for the position std [normalised position units]."""
    standardize_z: bool = True
    """Standardise z per feature with training mean/std (inputs and state targets), so that
    lambda weighs L_state in comparable units whatever the scale of z (our choice)."""
    beta: float = 0.0
    """beta of the beta-NLL (Seitzer et al., ICLR 2022): each target's Gaussian NLL weighted
    by its stop-gradient predicted variance to the power beta; 0 = the plain NLL."""
    frame: str = "relative"
    """The frame of the inputs: "relative": times and positions relative to the latest
    observation ((t - t_last) / target_window, p - p_last, g - p_last; the mean is predicted
    as p_last + offset), so that passing through the observation is what the network does by
    default (docs/protocol.md, "Fitting the CNMP"); "absolute": times t / T_h and positions
    as given (the paper's CNMP, and this project's first, which on unseen demonstrations
    missed the position it was conditioned on by about 0.5 m)."""
    targets: str = "uniform"
    """"uniform": target times uniform over the demonstration (the paper); "ahead": uniform in
    [t_last, t_last + target_window] after the latest observation (what the controller uses)."""
    target_window: float = 3.0
    """Seconds after the latest observation from which "ahead" targets are drawn [s]."""
    lr_decay: bool = True
    """Cosine decay of the learning rate from ``lr`` to 0 over ``iterations`` (False: held
    constant, as this project's first CNMP)."""
    patience: int = 0
    """Stop after this many validation rounds (``eval_every`` steps each) without a new best
    validation criterion; 0: train all ``iterations`` (then a cap either way)."""
    select: str = "nll"
    """Model selection on the validation demonstrations: "nll" (L_total on tasks drawn as in
    training) or "mse_ahead" (mean squared error of the mean over the ``target_window`` after
    the latest observation)."""

    def __post_init__(self) -> None:
        for name in ("hidden", "n_layers", "n_max_obs", "n_targets", "batch_size", "iterations"):
            if getattr(self, name) < 1:
                raise ValueError(f"CNMPConfig.{name}: expected >= 1, got {getattr(self, name)}")
        if self.lambda_state < 0 or self.time_horizon <= 0 or self.std_floor < 0:
            raise ValueError(
                "CNMPConfig: expected lambda_state >= 0, time_horizon > 0, std_floor >= 0"
            )
        for name, allowed in (
            ("frame", ("absolute", "relative")),
            ("targets", ("uniform", "ahead")),
            ("select", ("nll", "mse_ahead")),
        ):
            if getattr(self, name) not in allowed:
                raise ValueError(
                    f"CNMPConfig.{name}: expected one of {allowed}, got {getattr(self, name)!r}"
                )
        if self.beta < 0 or self.target_window <= 0 or self.patience < 0:
            raise ValueError("CNMPConfig: expected beta >= 0, target_window > 0, patience >= 0")


def _head(head: nn.Sequential, r: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """``head`` (an :func:`mlp` on [r, t]) at every query: r (B, h), t (B, m, 1) -> (B, m, out).
    Its first layer W [r, t] + b is taken as W_r r + W_t t + b, W_r r once per sample instead of
    once per query (the same function; about a tenth less training time at width 256)."""
    first, h = head[0], r.shape[-1]
    x = (r @ first.weight[:, :h].T)[:, None, :] + t * first.weight[:, h:].T + first.bias
    return head[1:](x)


class CNMP(nn.Module):
    """Enc_psi, mean aggregation, Dec^traj_phi and Dec^state_omega (paper Fig. 3)."""

    def __init__(self, cfg: CNMPConfig, z_dim: int, z_norm: Affine | None = None) -> None:
        super().__init__()
        self.cfg, self.z_dim = cfg, int(z_dim)
        self.z_norm = z_norm if z_norm is not None else Affine.identity(z_dim)
        h, n = cfg.hidden, cfg.n_layers
        self.encoder = mlp(1 + 2 + z_dim + 2, h, h, n)  # Enc_psi(t, p, z, g) -> latent
        self.traj_head = mlp(h + 1, h, 4, n)  # Dec^traj_phi(r, t) -> (mu, raw sigma)
        self.state_head = mlp(h + 1, h, z_dim, n)  # Dec^state_omega(r, t) -> z_hat

    def origin(self, obs_t, obs_p, obs_mask) -> tuple[torch.Tensor, torch.Tensor]:
        """(t_0 (B,), p_0 (B, 2)): the frame the inputs are taken in (``cfg.frame``): the
        latest real observation's time and position, or zeros."""
        B = obs_t.shape[0]
        t0, p0 = obs_t.new_zeros(B), obs_p.new_zeros(B, 2)
        if self.cfg.frame != "absolute":
            last = obs_t.masked_fill(~obs_mask, -math.inf).argmax(1)  # (B,)
            rows = torch.arange(B)
            t0 = obs_t[rows, last]
            p0 = obs_p[rows, last]
        return t0, p0

    def time_input(self, t: torch.Tensor) -> torch.Tensor:
        """Times [s] (already in the frame) -> network inputs: t / T_h ("absolute") or
        t / target_window (relative to the latest observation)."""
        unit = self.cfg.time_horizon if self.cfg.frame == "absolute" else self.cfg.target_window
        return (t / unit)[..., None]

    def encode(self, obs_t, obs_p, obs_z, obs_g, obs_mask, t0=None, p0=None) -> torch.Tensor:
        """r (B, hidden): masked mean of Enc_psi over the observations (Eq. 4), times and
        positions taken in the frame (t0, p0) (default: :meth:`origin`)."""
        B, n = obs_t.shape
        if t0 is None or p0 is None:
            t0, p0 = self.origin(obs_t, obs_p, obs_mask)
        x = torch.cat(
            [
                self.time_input(obs_t - t0[:, None]),  # (B, n, 1)
                obs_p - p0[:, None],  # (B, n, 2)
                self.z_norm(obs_z),  # (B, n, d)
                (obs_g - p0)[:, None, :].expand(B, n, 2),  # (B, n, 2)
            ],
            dim=-1,
        )
        e = self.encoder(x)  # (B, n, h)
        w = obs_mask.to(e.dtype)[..., None]  # (B, n, 1)
        return (e * w).sum(1) / w.sum(1).clamp_min(1.0)

    def decode(self, r: torch.Tensor, query_t: torch.Tensor, t0=None, p0=None, state=True):
        """mu (B, m, 2), sigma (B, m, 2) and standardised z_hat (B, m, d; None unless ``state``)
        at query times (B, m) [s], in the frame (t0, p0) (default: absolute)."""
        B, m = query_t.shape
        t0 = query_t.new_zeros(B) if t0 is None else t0
        t = self.time_input(query_t - t0[:, None])  # (B, m, 1)
        out = _head(self.traj_head, r, t)  # (B, m, 4)
        mean, std = out[..., :2], F.softplus(out[..., 2:]) + self.cfg.std_floor
        if p0 is not None:
            mean = mean + p0[:, None]
        return mean, std, _head(self.state_head, r, t) if state else None

    def forward(self, obs_t, obs_p, obs_z, obs_g, obs_mask, query_t, state=True):
        """(mu, sigma, z_hat standardised or None unless ``state``) for a batch; times in s."""
        t0, p0 = self.origin(obs_t, obs_p, obs_mask)
        r = self.encode(obs_t, obs_p, obs_z, obs_g, obs_mask, t0, p0)
        return self.decode(r, query_t, t0, p0, state)

    @torch.no_grad()
    def predict(self, obs_t, obs_p, obs_z, obs_g, query_t, obs_mask=None):
        """Position distribution at ``query_t``: mean (B, m, 2), std (B, m, 2), torch float32.

        obs_t (B, n) s, obs_p (B, n, 2), obs_z (B, n, d), obs_g (B, 2), query_t (B, m) s,
        obs_mask (B, n) bool (default all True); numpy or torch inputs.
        """
        mean, std, _ = self._run(obs_t, obs_p, obs_z, obs_g, query_t, obs_mask, state=False)
        return mean, std

    @torch.no_grad()
    def predict_state(self, obs_t, obs_p, obs_z, obs_g, query_t, obs_mask=None) -> torch.Tensor:
        """Predicted crowd state z_hat (B, m, d) at ``query_t``, in the units of z."""
        return self.z_norm.inverse(self._run(obs_t, obs_p, obs_z, obs_g, query_t, obs_mask)[2])

    def _run(self, obs_t, obs_p, obs_z, obs_g, query_t, obs_mask, state=True):
        where = "CNMP.predict"
        obs_t = as_float32(obs_t, "obs_t", (None, None), where)
        B, n = obs_t.shape
        obs_p = as_float32(obs_p, "obs_p", (B, n, 2), where)
        obs_z = as_float32(obs_z, "obs_z", (B, n, self.z_dim), where)
        obs_g = as_float32(obs_g, "obs_g", (B, 2), where)
        query_t = as_float32(query_t, "query_t", (B, None), where)
        mask = torch.ones(B, n, dtype=torch.bool) if obs_mask is None else torch.as_tensor(obs_mask)
        if tuple(mask.shape) != (B, n) or not bool(mask.bool().any(1).all()):
            raise ValueError(f"{where}: obs_mask expected ({B}, {n}) with >= 1 True per row")
        return self(obs_t, obs_p, obs_z, obs_g, mask.bool(), query_t, state)


def sample_tasks(
    data: dict[str, torch.Tensor],
    cfg: CNMPConfig,
    n: int,
    generator: torch.Generator,
    targets: str | None = None,
):
    """Alg. 1 line 9: n samples of (observations, targets), each from one uniform demonstration.

    Each sample takes 1..n_max_obs distinct observation times uniform over the demonstration and
    n_targets target times (with replacement): uniform over the demonstration (``targets``
    "uniform", the paper: before, between or after the observations), or uniform over the
    ``cfg.target_window`` seconds after the latest observation, held at the demonstration's
    end ("ahead"); default ``cfg.targets``. ``data`` is :meth:`Trajectories.padded`.
    """
    targets = cfg.targets if targets is None else targets
    M, T = data["t"].shape
    demo = torch.randint(0, M, (n,), generator=generator)  # (n,)
    length = data["length"][demo]  # (n,)
    count = torch.randint(1, cfg.n_max_obs + 1, (n,), generator=generator).minimum(length)
    keys = torch.rand(n, T, generator=generator).masked_fill(
        torch.arange(T) >= length[:, None], 2.0
    )
    k = min(cfg.n_max_obs, T)
    obs_idx = keys.argsort(dim=1)[:, :k]  # (n, k) distinct valid steps first
    obs_mask = torch.arange(k)[None, :] < count[:, None]  # (n, k)
    u = torch.rand(n, cfg.n_targets, generator=generator)  # (n, m)
    if targets == "uniform":
        tar_idx = (u * length[:, None]).long()
    else:
        step = float(data["t"][0, 1] - data["t"][0, 0])
        last = obs_idx.masked_fill(~obs_mask, -1).max(1).values  # (n,) latest observed step
        tar_idx = last[:, None] + (u * (cfg.target_window / step + 1)).long()
    tar_idx = tar_idx.minimum(length[:, None] - 1)  # (n, m)

    def take(key: str, idx: torch.Tensor) -> torch.Tensor:  # data[key][demo][arange, idx]
        return data[key][demo[:, None], idx]  # (n, k or m, ...), without copying whole demos

    return {
        "obs_t": take("t", obs_idx),
        "obs_p": take("p", obs_idx),
        "obs_z": take("z", obs_idx),
        "obs_g": data["g"][demo],
        "obs_mask": obs_mask,
        "query_t": take("t", tar_idx),
        "p_tar": take("p", tar_idx),
        "z_tar": take("z", tar_idx),
    }


def cnmp_loss(
    model: CNMP, batch: dict[str, torch.Tensor]
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(L_total, L_traj, L_state) of Alg. 1 lines 13-15, averaged over samples and targets.

    L_traj is the Gaussian NLL of the 2-vector p_tar (summed over x, y); L_state the MSE between
    standardised z_tar and z_hat (mean over features). With lambda = 0 the state head is not
    run (L_state is nan and takes no part), which gives the same gradients at less cost.
    """
    keys = ("obs_t", "obs_p", "obs_z", "obs_g", "obs_mask", "query_t")
    lam = model.cfg.lambda_state
    mean, std, z_hat = model(*(batch[k] for k in keys), state=lam != 0)
    nll = torch.log(std) + 0.5 * ((batch["p_tar"] - mean) / std) ** 2 + 0.5 * math.log(2 * math.pi)
    if model.cfg.beta > 0:  # beta-NLL: weight by the stop-gradient variance ** beta
        nll = nll * std.detach() ** (2 * model.cfg.beta)
    l_traj = nll.sum(-1).mean()
    if z_hat is None:
        return l_traj, l_traj, torch.full_like(l_traj, math.nan)
    l_state = ((model.z_norm(batch["z_tar"]) - z_hat) ** 2).mean(-1).mean()
    return l_traj + lam * l_state, l_traj, l_state


def train_cnmp(
    cfg: CNMPConfig,
    train: Trajectories,
    val: Trajectories | None,
    seed: int,
    progress: bool = True,
) -> tuple[CNMP, TrainHistory]:
    """Train GE+CNMP (Alg. 1 stage 2) with Adam; return the weights of the best validation
    criterion (``cfg.select``), stopping early by ``cfg.patience``.

    All randomness (initialisation, task sampling, validation tasks) comes from the streams
    ``seed / 'cnmp' / ...``. Without ``val`` the last weights are returned.
    """
    if val is not None and val.z_dim != train.z_dim:
        raise ValueError(f"train_cnmp: val.z has width {val.z_dim}, train.z has {train.z_dim}")
    z_norm = Affine.standard(np.concatenate(train.z)) if cfg.standardize_z else None
    model = CNMP(cfg, train.z_dim, z_norm)
    init_weights_(model, torch_generator(seed, "cnmp", "init"))
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, fused=True)
    gen = torch_generator(seed, "cnmp", "tasks")
    data = train.padded()
    val_fn = None
    if val is not None:
        targets = "ahead" if cfg.select == "mse_ahead" else None
        val_tasks = sample_tasks(
            val.padded(), cfg, cfg.n_val_tasks, torch_generator(seed, "cnmp", "validation"), targets
        )
        criterion = validation_mse if cfg.select == "mse_ahead" else validation_loss

        def val_fn() -> float:
            return criterion(model, val_tasks)

    def loss_fn(_) -> torch.Tensor:
        return cnmp_loss(model, sample_tasks(data, cfg, cfg.batch_size, gen))[0]

    sizes = [cfg.eval_every] * (cfg.iterations // cfg.eval_every)
    sizes += [cfg.iterations % cfg.eval_every] if cfg.iterations % cfg.eval_every else []
    rounds = (range(size) for size in sizes)
    history = fit(
        opt,
        loss_fn,
        rounds,
        len(sizes),
        val_fn,
        model,
        after_step=cosine_decay(opt, cfg.iterations, cfg.lr_decay),
        desc="train CNMP",
        progress=progress,
        patience=cfg.patience,
    )
    return model.eval(), history


def _chunks(tasks: dict[str, torch.Tensor], chunk: int = 256):
    n = len(tasks["obs_t"])
    return [({k: v[i : i + chunk] for k, v in tasks.items()}) for i in range(0, n, chunk)]


def validation_loss(model: CNMP, tasks: dict[str, torch.Tensor]) -> float:
    """L_total (:func:`cnmp_loss`) over fixed validation ``tasks`` (:func:`sample_tasks`)."""
    n = len(tasks["obs_t"])
    return sum(float(cnmp_loss(model, b)[0]) * len(b["obs_t"]) for b in _chunks(tasks)) / n


def validation_mse(model: CNMP, tasks: dict[str, torch.Tensor]) -> float:
    """Mean squared error of the predicted mean position over fixed validation ``tasks``
    (in the models' normalised frame, summed over x and y)."""
    keys = ("obs_t", "obs_p", "obs_z", "obs_g", "obs_mask", "query_t")
    total = 0.0
    for b in _chunks(tasks):
        mean = model(*(b[k] for k in keys), state=False)[0]
        total += float(((mean - b["p_tar"]) ** 2).sum(-1).mean()) * len(b["obs_t"])
    return total / len(tasks["obs_t"])
