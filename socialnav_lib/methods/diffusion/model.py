"""Diffusion Policy baseline (Chi et al. 2023, "Diffusion Policy: Visuomotor Policy Learning via
Action Diffusion"; paper Sec. IV-B), state-based with a conditional 1D temporal U-Net (CNN variant).

Observations o_t are the BC state vectors (:func:`socialnav_lib.methods.bc.model.bc_state`),
actions the BC displacements. Given the last T_o = obs_horizon observations, the model denoises a sequence of
T_p = pred_horizon actions starting at the first observed step; the policy executes
T_a = action_horizon of them from the current step on (:attr:`DiffusionConfig.action_slice`).

Training (DDPM, epsilon prediction): a^0 normalised to [-1, 1], k ~ U{0..K-1}, eps ~ N(0, I),
a^k = sqrt(abar_k) a^0 + sqrt(1 - abar_k) eps, loss = |eps - eps_theta(a^k, k, o)|^2, K = 100 with
the squared-cosine schedule. Sampling: DDIM (Song et al. 2021) with 10 steps, on EMA weights.
Normalisation (min/max to [-1, 1]) and U-Net layout follow Chi et al.'s reference code
(``diffusion_policy/model/diffusion/conditional_unet1d.py``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
from diffusers import DDIMScheduler, DDPMScheduler
from diffusers.optimization import get_cosine_schedule_with_warmup
from torch import nn

from socialnav_lib.core.seeding import torch_generator
from socialnav_lib.methods.learning import (
    EMA,
    Affine,
    TrainHistory,
    as_float32,
    epoch_batches,
    fit,
    init_weights_,
)


@dataclass(frozen=True)
class DiffusionConfig:
    """Diffusion Policy sizes; defaults are the CPU profile, :meth:`paper` Chi et al.'s sizes."""

    down_dims: tuple[int, ...] = (64, 128, 256)
    """U-Net channel widths per level (Chi et al.: (256, 512, 1024), about 65M parameters)."""
    step_embed_dim: int = 64
    """Width of the sinusoidal diffusion-step embedding (Chi et al.: 256)."""
    kernel_size: int = 5
    """Temporal convolution kernel (Chi et al.: 5)."""
    n_groups: int = 8
    """GroupNorm groups (Chi et al.: 8)."""
    obs_horizon: int = 2
    """T_o, observations conditioning one prediction (Chi et al.: 2)."""
    pred_horizon: int = 16
    """T_p, predicted actions (Chi et al.: 16); divisible by 2^(len(down_dims) - 1)."""
    action_horizon: int = 8
    """T_a, actions executed before re-planning (Chi et al.: 8)."""
    num_train_timesteps: int = 100
    """K, DDPM diffusion steps in training (Chi et al.: 100)."""
    beta_schedule: str = "squaredcos_cap_v2"
    """Noise schedule (Chi et al.: squared cosine, Nichol & Dhariwal 2021)."""
    num_inference_steps: int = 10
    """DDIM denoising steps at inference (paper: 10)."""
    batch_size: int = 256
    """Training windows per optimiser step (Chi et al.: 256)."""
    lr: float = 1e-4
    """AdamW learning rate (Chi et al.: 1e-4), cosine decay after warm-up."""
    weight_decay: float = 1e-6
    """AdamW weight decay (Chi et al.: 1e-6)."""
    lr_warmup_steps: int = 500
    """Linear learning-rate warm-up steps (Chi et al.: 500)."""
    epochs: int = 30
    """Passes over the training windows (Chi et al.'s notebook: 100; fewer on a CPU)."""
    ema_power: float = 0.75
    """EMA warm-up power (Chi et al.: 0.75)."""
    ema_max_decay: float = 0.9999
    """EMA maximum decay (Chi et al.: 0.9999); 0 = no averaging."""
    n_val_windows: int = 2048
    """Validation windows (fixed noise and steps) scored after each epoch for model selection."""
    device: str = "cpu"
    """Torch device for training and sampling ("cuda" for the paper profile); random numbers are
    drawn on the CPU, so results do not depend on the device's generator."""

    def __post_init__(self) -> None:
        if self.pred_horizon % 2 ** (len(self.down_dims) - 1):
            raise ValueError("DiffusionConfig.pred_horizon: expected a multiple of 2^(levels - 1)")
        if any(d % self.n_groups for d in self.down_dims):
            raise ValueError(
                f"DiffusionConfig.down_dims: expected multiples of n_groups={self.n_groups}"
            )
        if not 1 <= self.obs_horizon <= self.pred_horizon - self.action_horizon + 1:
            raise ValueError(
                "DiffusionConfig.action_horizon: expected obs_horizon - 1 + T_a <= T_p"
            )

    @classmethod
    def paper(cls, **changes) -> DiffusionConfig:
        """Chi et al.'s original sizes (the paper's "67M"), for a GPU."""
        base = {
            "down_dims": (256, 512, 1024),
            "step_embed_dim": 256,
            "epochs": 100,
            "device": "cuda",
        }
        return cls(**{**base, **changes})

    @property
    def action_slice(self) -> slice:
        """The actions to execute: from the current step (index T_o - 1) for T_a steps."""
        return slice(self.obs_horizon - 1, self.obs_horizon - 1 + self.action_horizon)


class SinusoidalPosEmb(nn.Module):
    """Transformer sinusoidal embedding of the diffusion step k (Vaswani et al. 2017)."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.dim = dim

    def forward(self, k: torch.Tensor) -> torch.Tensor:
        half = self.dim // 2
        freq = torch.exp(torch.arange(half, device=k.device) * -(math.log(10000) / (half - 1)))
        arg = k.float()[:, None] * freq[None, :]  # (B, half)
        return torch.cat([arg.sin(), arg.cos()], dim=-1)  # (B, dim)


class _MishFunction(torch.autograd.Function):
    """mish(x) = x tanh(softplus(x)) from one exp: with e = exp(x) and n = e (e + 2),
    tanh(softplus(x)) = n / (n + 2), and mish'(x) = t + x sigmoid(x) (1 - t^2), t = n / (n + 2),
    sigmoid(x) = e / (e + 1). x is clamped at 20 inside exp (t = 1 in float32 beyond it)."""

    @staticmethod
    def forward(ctx, x: torch.Tensor) -> torch.Tensor:
        e = torch.exp(x.clamp(max=20.0))
        t = e.add(2.0).mul_(e)  # n
        t = t.div_(t + 2.0)  # tanh(softplus(x))
        ctx.save_for_backward(x, e, t)
        return x * t

    @staticmethod
    def backward(ctx, grad: torch.Tensor) -> torch.Tensor:
        x, e, t = ctx.saved_tensors
        slope = torch.addcmul(torch.ones_like(t), t, t, value=-1.0)  # 1 - t^2
        return slope.mul_(e / (e + 1.0)).mul_(x).add_(t).mul_(grad)


class Mish(nn.Module):
    """Mish activation (Misra 2019), as ``nn.Mish`` up to float32 rounding (relative error
    below 1e-6), about a third faster forward and backward on a CPU (a single transcendental
    per element; ``nn.Mish``'s kernels compute tanh and softplus, and the backward recomputes
    them). No parameters, so checkpoints are unchanged."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return _MishFunction.apply(x)


def conv_block(c_in: int, c_out: int, kernel: int, n_groups: int) -> nn.Sequential:
    """Conv1d -> GroupNorm -> Mish."""
    return nn.Sequential(
        nn.Conv1d(c_in, c_out, kernel, padding=kernel // 2),
        nn.GroupNorm(n_groups, c_out),
        Mish(),
    )


class ConditionalResidualBlock1D(nn.Module):
    """Two conv blocks, FiLM between them (Perez et al. 2018): h <- gamma(c) * h + beta(c)."""

    def __init__(self, c_in: int, c_out: int, cond_dim: int, kernel: int, n_groups: int) -> None:
        super().__init__()
        self.blocks = nn.ModuleList(
            [conv_block(c_in, c_out, kernel, n_groups), conv_block(c_out, c_out, kernel, n_groups)]
        )
        self.cond_encoder = nn.Sequential(Mish(), nn.Linear(cond_dim, 2 * c_out))
        self.residual_conv = nn.Conv1d(c_in, c_out, 1) if c_in != c_out else nn.Identity()
        self.c_out = c_out

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        """x (B, c_in, T), cond (B, cond_dim) -> (B, c_out, T)."""
        h = self.blocks[0](x)
        film = self.cond_encoder(cond).reshape(-1, 2, self.c_out, 1)  # (B, 2, c_out, 1)
        h = film[:, 0] * h + film[:, 1]
        return self.blocks[1](h) + self.residual_conv(x)


class ConditionalUnet1D(nn.Module):
    """Chi et al.'s conditional 1D U-Net: the condition is [step embedding, flattened obs]."""

    def __init__(self, input_dim: int, global_cond_dim: int, cfg: DiffusionConfig) -> None:
        super().__init__()
        k, g, e = cfg.kernel_size, cfg.n_groups, cfg.step_embed_dim
        self.step_encoder = nn.Sequential(
            SinusoidalPosEmb(e), nn.Linear(e, 4 * e), Mish(), nn.Linear(4 * e, e)
        )
        cond = e + global_cond_dim
        dims = [input_dim, *cfg.down_dims]
        in_out = list(zip(dims[:-1], dims[1:], strict=True))
        n = len(in_out)

        def block(c_in: int, c_out: int) -> ConditionalResidualBlock1D:
            return ConditionalResidualBlock1D(c_in, c_out, cond, k, g)

        self.down = nn.ModuleList(
            nn.ModuleList(
                [
                    block(c_in, c_out),
                    block(c_out, c_out),
                    nn.Conv1d(c_out, c_out, 3, 2, 1) if i < n - 1 else nn.Identity(),  # T -> T/2
                ]
            )
            for i, (c_in, c_out) in enumerate(in_out)
        )
        self.mid = nn.ModuleList([block(dims[-1], dims[-1]), block(dims[-1], dims[-1])])
        self.up = nn.ModuleList(  # as in the reference code, every up level upsamples (T/2 -> T)
            nn.ModuleList(
                [block(2 * c_out, c_in), block(c_in, c_in), nn.ConvTranspose1d(c_in, c_in, 4, 2, 1)]
            )
            for c_in, c_out in reversed(in_out[1:])
        )
        self.final = nn.Sequential(
            conv_block(dims[1], dims[1], k, g), nn.Conv1d(dims[1], input_dim, 1)
        )

    def forward(
        self, sample: torch.Tensor, k: torch.Tensor, global_cond: torch.Tensor
    ) -> torch.Tensor:
        """eps_theta: sample (B, T_p, A), k scalar or (B,), global_cond (B, T_o D) -> (B, T_p, A)."""
        B = sample.shape[0]
        k = torch.as_tensor(k, device=sample.device).reshape(-1).expand(B)
        cond = torch.cat([self.step_encoder(k), global_cond], dim=-1)  # (B, e + T_o D)
        x = sample.transpose(1, 2)  # (B, A, T_p)
        skips = []
        for res1, res2, downsample in self.down:
            x = res2(res1(x, cond), cond)
            skips.append(x)
            x = downsample(x)
        for res in self.mid:
            x = res(x, cond)
        for res1, res2, upsample in self.up:
            x = torch.cat([x, skips.pop()], dim=1)  # (B, 2 c, T')
            x = upsample(res2(res1(x, cond), cond))
        return self.final(x).transpose(1, 2)  # (B, T_p, A)


class DiffusionPolicy(nn.Module):
    """The U-Net with its observation and action normalisers (buffers)."""

    def __init__(
        self, cfg: DiffusionConfig, obs_dim: int, act_dim: int = 2, obs_norm=None, act_norm=None
    ):
        super().__init__()
        self.cfg, self.obs_dim, self.act_dim = cfg, int(obs_dim), int(act_dim)
        self.obs_norm = obs_norm if obs_norm is not None else Affine.identity(obs_dim)
        self.act_norm = act_norm if act_norm is not None else Affine.identity(act_dim)
        self.unet = ConditionalUnet1D(act_dim, cfg.obs_horizon * obs_dim, cfg)

    def forward(
        self, noisy_actions: torch.Tensor, k: torch.Tensor, obs: torch.Tensor
    ) -> torch.Tensor:
        """eps_theta for normalised noisy actions (B, T_p, A) given raw obs (B, T_o, D)."""
        return self.unet(noisy_actions, k, self.obs_norm(obs).flatten(1))


def make_schedulers(cfg: DiffusionConfig) -> tuple[DDPMScheduler, DDIMScheduler]:
    """(DDPM for training, DDIM for sampling), epsilon prediction, samples clipped to [-1, 1]."""
    common = dict(
        num_train_timesteps=cfg.num_train_timesteps,
        beta_schedule=cfg.beta_schedule,
        clip_sample=True,
        prediction_type="epsilon",
    )
    ddim = DDIMScheduler(**common, set_alpha_to_one=True, steps_offset=0)
    ddim.set_timesteps(cfg.num_inference_steps)
    return DDPMScheduler(**common, variance_type="fixed_small"), ddim


@torch.no_grad()
def sample_actions(
    model: DiffusionPolicy, scheduler: DDIMScheduler, obs, generator: torch.Generator
) -> torch.Tensor:
    """Denoise an action sequence (B, T_p, A) for observations obs (B, T_o, D), in the units of
    the training actions. Deterministic given ``generator`` (CPU), which draws a^K ~ N(0, I)."""
    cfg, device = model.cfg, next(model.parameters()).device
    obs = as_float32(obs, "obs", (None, cfg.obs_horizon, model.obs_dim), "sample_actions")
    obs = obs.to(device)
    x = torch.randn(obs.shape[0], cfg.pred_horizon, model.act_dim, generator=generator).to(device)
    scheduler.set_timesteps(cfg.num_inference_steps)
    for k in scheduler.timesteps:
        x = scheduler.step(model(x, k.to(device), obs), k, x, generator=generator).prev_sample
    return model.act_norm.inverse(x).cpu()


def diffusion_windows(
    episodes: Sequence[tuple[np.ndarray, np.ndarray]], obs_horizon: int, pred_horizon: int
) -> tuple[np.ndarray, np.ndarray]:
    """All training windows: obs (N, T_o, D) and actions (N, T_p, A), one per step i of each episode.

    Observations are steps i - T_o + 1 .. i (before the start: the first state, as Chi et al.);
    actions are steps i - T_o + 1 .. i - T_o + T_p, zero displacement outside the episode (the
    robot stands before its start and after reaching its goal; Chi et al. repeat edge positions).
    """
    obs, act = [], []
    for states, actions in episodes:
        L = len(states)
        i = np.arange(L)[:, None]
        o_idx = np.clip(i + np.arange(obs_horizon) - (obs_horizon - 1), 0, L - 1)  # (L, T_o)
        a_idx = i + np.arange(pred_horizon) - (obs_horizon - 1)  # (L, T_p)
        inside = (a_idx >= 0) & (a_idx < L)
        obs.append(states[o_idx])
        act.append(actions[np.clip(a_idx, 0, L - 1)] * inside[..., None])
    return np.concatenate(obs), np.concatenate(act)


def _noise_batch(model, ddpm, a0, obs, generator):
    """Denoising loss of a batch: |eps - eps_theta(a^k, k, o)|^2 with k, eps from ``generator``."""
    device = a0.device
    noise = torch.randn(a0.shape, generator=generator).to(device)
    k = torch.randint(0, ddpm.config.num_train_timesteps, (a0.shape[0],), generator=generator).to(
        device
    )
    return ((model(ddpm.add_noise(a0, noise, k), k, obs) - noise) ** 2).mean()


def train_diffusion(
    cfg: DiffusionConfig,
    episodes: Sequence[tuple[np.ndarray, np.ndarray]],
    val_episodes: Sequence[tuple[np.ndarray, np.ndarray]] | None,
    seed: int,
    progress: bool = True,
) -> tuple[DiffusionPolicy, TrainHistory]:
    """Train Diffusion Policy (AdamW, cosine schedule with warm-up, EMA) and return the EMA model
    of lowest validation denoising loss (scored after each epoch with fixed noise and steps).

    ``episodes``: per demonstration (states (L, D), actions (L, A)), e.g. from
    :func:`socialnav_lib.methods.bc.model.bc_episodes`. Randomness: streams
    ``seed / 'diffusion' / ...``.
    """
    obs_np, act_np = diffusion_windows(episodes, cfg.obs_horizon, cfg.pred_horizon)
    obs_norm, act_norm = Affine.range(obs_np), Affine.range(act_np)
    model = DiffusionPolicy(cfg, obs_np.shape[-1], act_np.shape[-1], obs_norm, act_norm)
    init_weights_(model, torch_generator(seed, "diffusion", "init")).to(cfg.device)
    ema = EMA(model, power=cfg.ema_power, max_decay=cfg.ema_max_decay)
    ddpm, _ = make_schedulers(cfg)
    n_batches = math.ceil(len(obs_np) / cfg.batch_size)
    opt = torch.optim.AdamW(
        model.parameters(),
        lr=cfg.lr,
        betas=(0.95, 0.999),
        weight_decay=cfg.weight_decay,
        fused=True,  # one fused update kernel: about 3.5 times faster on a CPU than foreach
    )
    lr_sched = get_cosine_schedule_with_warmup(opt, cfg.lr_warmup_steps, n_batches * cfg.epochs)
    obs = torch.as_tensor(obs_np, dtype=torch.float32, device=cfg.device)
    a0 = act_norm(torch.as_tensor(act_np, dtype=torch.float32, device=cfg.device))  # moved by .to
    gen = torch_generator(seed, "diffusion", "batches")
    val_fn = None
    if val_episodes:
        v_obs, v_act = diffusion_windows(val_episodes, cfg.obs_horizon, cfg.pred_horizon)
        pick = torch.randperm(len(v_obs), generator=torch_generator(seed, "diffusion", "val"))
        pick = pick[: cfg.n_val_windows].numpy()
        v_obs = torch.as_tensor(v_obs[pick], dtype=torch.float32, device=cfg.device)
        v_a0 = act_norm(torch.as_tensor(v_act[pick], dtype=torch.float32, device=cfg.device))

        def val_fn() -> float:  # EMA weights, the same noise and steps every time
            noise_gen = torch_generator(seed, "diffusion", "val_noise")
            return float(_noise_batch(ema.model, ddpm, v_a0, v_obs, noise_gen))

    def loss_fn(idx: torch.Tensor) -> torch.Tensor:
        idx = idx.to(cfg.device)
        return _noise_batch(model, ddpm, a0[idx], obs[idx], gen)

    def after_step() -> None:
        lr_sched.step()
        ema.update(model)

    rounds = epoch_batches(len(obs), cfg.batch_size, cfg.epochs, gen)
    desc = "train Diffusion Policy"
    history = fit(opt, loss_fn, rounds, cfg.epochs, val_fn, ema.model, after_step, desc, progress)
    return ema.model.eval(), history
