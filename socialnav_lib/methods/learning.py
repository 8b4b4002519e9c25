"""What the learned navigation models share: demonstrations as arrays, MLPs, normalisers, EMA.

- :class:`Trajectories`: the demonstrations the models train on (times, robot positions, crowd
  states, goals), built by the caller from episode records (positions normalised by the caller).
- :func:`mlp`: the paper's 5-layer MLPs (Sec. IV-B "Baselines": "5-layer MLPs for the shared
  encoder and the separate decoder heads"; BC "a five-layer multi-layer perceptron").
- :class:`Affine`: a per-feature affine normaliser fitted on training data, kept as buffers so a
  model's ``state_dict`` carries it.
- :func:`fit`: the training loop with validation-based model selection; :class:`TrainHistory`.
- :class:`EMA`: exponential moving average of weights with the warm-up of Chi et al. (2023).
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn
from tqdm import tqdm


@dataclass(frozen=True)
class Trajectories:
    """M demonstrations; demonstration i has T_i >= 2 samples (lengths may differ).

    Build one per split (train / validation / test); the models never see a demonstration's
    length as an input (time is absolute, normalised by a fixed horizon inside the models).
    """

    t: tuple[np.ndarray, ...]
    """M arrays (T_i,): time since the demonstration's start [s], strictly increasing."""
    p: tuple[np.ndarray, ...]
    """M arrays (T_i, 2): robot positions p_t, normalised by the caller (e.g. hall frame /
    scale)."""
    z: tuple[np.ndarray, ...]
    """M arrays (T_i, d): crowd state per step, GFAE embedding z_t or the raw padded state
    (2 (N_max + 1) positions, robot first, absent pedestrians masked) for the raw-state variants."""
    g: np.ndarray
    """(M, 2) goal g of each demonstration, in the same normalised frame as p."""

    def __post_init__(self) -> None:
        t = tuple(np.asarray(a, dtype=np.float64) for a in self.t)
        p = tuple(np.asarray(a, dtype=np.float64) for a in self.p)
        z = tuple(np.asarray(a, dtype=np.float64) for a in self.z)
        g = np.asarray(self.g, dtype=np.float64)
        m = len(t)
        if m == 0:
            raise ValueError("Trajectories.t: expected at least one demonstration, got none")
        if len(p) != m or len(z) != m or g.shape != (m, 2):
            raise ValueError(
                f"Trajectories: expected {m} demonstrations in p, z and g (M, 2), got "
                f"{len(p)}, {len(z)} and g of shape {g.shape}"
            )
        d = z[0].shape[-1] if z[0].ndim == 2 else -1
        for i in range(m):
            T = t[i].shape[0]
            if t[i].ndim != 1 or T < 2 or not np.all(np.diff(t[i]) > 0):
                raise ValueError(f"Trajectories.t[{i}]: expected (T,) increasing, T >= 2")
            if p[i].shape != (T, 2):
                raise ValueError(f"Trajectories.p[{i}]: expected shape ({T}, 2), got {p[i].shape}")
            if z[i].shape != (T, d):
                raise ValueError(
                    f"Trajectories.z[{i}]: expected shape ({T}, {d}), got {z[i].shape}"
                )
            if not (np.isfinite(p[i]).all() and np.isfinite(z[i]).all()):
                raise ValueError(f"Trajectories: demonstration {i} has non-finite p or z")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "p", p)
        object.__setattr__(self, "z", z)
        object.__setattr__(self, "g", g)

    def __len__(self) -> int:
        return len(self.t)

    @property
    def z_dim(self) -> int:
        """d, the width of the crowd state z."""
        return int(self.z[0].shape[1])

    def subset(self, indices: Sequence[int]) -> Trajectories:
        """The demonstrations ``indices`` (in that order)."""
        idx = [int(i) for i in indices]
        return Trajectories(
            t=tuple(self.t[i] for i in idx),
            p=tuple(self.p[i] for i in idx),
            z=tuple(self.z[i] for i in idx),
            g=self.g[idx],
        )

    def padded(self) -> dict[str, torch.Tensor]:
        """float32 tensors padded to T_max: t (M, T), p (M, T, 2), z (M, T, d), g (M, 2),
        length (M,)."""
        m, T = len(self), max(a.shape[0] for a in self.t)
        t = np.zeros((m, T))
        p = np.zeros((m, T, 2))
        z = np.zeros((m, T, self.z_dim))
        for i in range(m):
            n = self.t[i].shape[0]
            t[i, :n], p[i, :n], z[i, :n] = self.t[i], self.p[i], self.z[i]
        f = torch.float32
        return {
            "t": torch.as_tensor(t, dtype=f),
            "p": torch.as_tensor(p, dtype=f),
            "z": torch.as_tensor(z, dtype=f),
            "g": torch.as_tensor(self.g, dtype=f),
            "length": torch.as_tensor([a.shape[0] for a in self.t], dtype=torch.long),
        }


def as_float32(x, name: str, shape: tuple[int | None, ...], where: str) -> torch.Tensor:
    """``x`` (array-like or tensor) as a float32 tensor of ``shape`` (None: any size); a
    ValueError naming ``where`` and ``name`` otherwise."""
    t = torch.as_tensor(x if torch.is_tensor(x) else np.asarray(x), dtype=torch.float32)
    if t.ndim != len(shape) or any(
        s is not None and s != d for s, d in zip(shape, t.shape, strict=True)
    ):
        want = tuple("*" if s is None else s for s in shape)
        raise ValueError(f"{where}: {name} expected shape {want}, got {tuple(t.shape)}")
    return t


def mlp(in_dim: int, hidden: int, out_dim: int, n_layers: int = 5) -> nn.Sequential:
    """An MLP of ``n_layers`` linear layers with ReLU between them (none after the last)."""
    if n_layers < 1:
        raise ValueError(f"mlp: n_layers must be >= 1, got {n_layers}")
    dims = [in_dim] + [hidden] * (n_layers - 1) + [out_dim]
    layers: list[nn.Module] = []
    for i in range(n_layers):
        layers.append(nn.Linear(dims[i], dims[i + 1]))
        if i < n_layers - 1:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


@torch.no_grad()
def init_weights_(model: nn.Module, generator: torch.Generator) -> nn.Module:
    """Re-draw every Linear / Conv weight and bias from ``generator``, in place.

    The distributions are PyTorch's defaults (kaiming_uniform_(a=sqrt(5)) for weights,
    U(-1/sqrt(fan_in), 1/sqrt(fan_in)) for biases); only the random source differs, so that model
    initialisation never touches global random state. Normalisation layers keep (1, 0).
    """
    for module in model.modules():
        if isinstance(module, (nn.Linear, nn.Conv1d, nn.ConvTranspose1d)):
            nn.init.kaiming_uniform_(module.weight, a=5**0.5, generator=generator)
            if module.bias is not None:
                fan_in, _ = nn.init._calculate_fan_in_and_fan_out(module.weight)
                bound = 1.0 / fan_in**0.5 if fan_in > 0 else 0.0
                nn.init.uniform_(module.bias, -bound, bound, generator=generator)
    return model


def parameter_count(model: nn.Module) -> int:
    """Number of trainable parameters of ``model`` (what the paper's "67M vs 800K" counts)."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)


class Affine(nn.Module):
    """Per-feature affine normaliser x_n = (x - shift) / scale, stored as buffers.

    ``Affine.standard(x)`` fits mean / std (std floored at ``eps``); ``Affine.range(x)`` fits
    min / max to [-1, 1] (Chi et al. 2023 normalise diffusion actions and observations this way).
    """

    def __init__(self, shift: torch.Tensor, scale: torch.Tensor) -> None:
        super().__init__()
        self.register_buffer("shift", torch.as_tensor(shift, dtype=torch.float32).clone())
        self.register_buffer("scale", torch.as_tensor(scale, dtype=torch.float32).clone())

    @classmethod
    def identity(cls, dim: int) -> Affine:
        return cls(torch.zeros(dim), torch.ones(dim))

    @classmethod
    def standard(cls, x: np.ndarray | torch.Tensor, eps: float = 1e-6) -> Affine:
        x = torch.as_tensor(np.asarray(x), dtype=torch.float32).reshape(-1, np.shape(x)[-1])
        return cls(x.mean(0), x.std(0, unbiased=False).clamp_min(eps))

    @classmethod
    def range(cls, x: np.ndarray | torch.Tensor, eps: float = 1e-6) -> Affine:
        x = torch.as_tensor(np.asarray(x), dtype=torch.float32).reshape(-1, np.shape(x)[-1])
        lo, hi = x.min(0).values, x.max(0).values
        return cls((hi + lo) / 2, ((hi - lo) / 2).clamp_min(eps))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Normalise: (x - shift) / scale."""
        return (x - self.shift) / self.scale

    def inverse(self, x: torch.Tensor) -> torch.Tensor:
        """Un-normalise: x * scale + shift."""
        return x * self.scale + self.shift


@dataclass(frozen=True)
class TrainHistory:
    """Loss curves of one training run and the step model selection kept."""

    step: tuple[int, ...]
    """Optimiser steps at which the losses were recorded."""
    train_loss: tuple[float, ...]
    """Mean training loss over the steps since the previous record."""
    val_loss: tuple[float, ...]
    """Validation loss at that step (nan without validation data)."""
    best_step: int
    """Step of the returned weights (lowest validation loss; the last step without validation)."""
    best_val_loss: float
    """Validation loss of the returned weights (nan without validation data)."""


def fit(
    opt: torch.optim.Optimizer,
    loss_fn: Callable[[Any], torch.Tensor],
    rounds: Iterable[Iterable[Any]],
    n_rounds: int,
    val_fn: Callable[[], float] | None,
    selected: nn.Module,
    after_step: Callable[[], None] | None = None,
    desc: str = "train",
    progress: bool = True,
    patience: int = 0,
) -> TrainHistory:
    """The training loop the models share, with validation-based model selection.

    For each of the ``n_rounds`` rounds (an epoch, or ``eval_every`` sampled batches), for each
    batch key in it: ``loss_fn(key).backward()``, an optimiser step, then ``after_step()`` (a
    learning-rate schedule, an EMA update). After each round ``val_fn()`` scores ``selected`` (the model, or its
    EMA); the weights of lowest validation loss are loaded into ``selected`` at the end (the last
    weights without ``val_fn``). With ``patience`` > 0 and ``val_fn``, training stops early
    after ``patience`` rounds in a row without a new lowest validation loss (the rounds are
    then a cap).
    """
    best_loss, best_step, best_state = float("inf"), -1, None
    steps: list[int] = []
    train_loss: list[float] = []
    val_loss: list[float] = []
    step = 0
    bar = tqdm(rounds, total=n_rounds, desc=desc, disable=not progress)
    for batches in bar:
        running = []
        for key in batches:
            loss = loss_fn(key)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            if after_step is not None:
                after_step()
            running.append(float(loss.detach()))
            step += 1
        with torch.no_grad():
            v = float(val_fn()) if val_fn is not None else float("nan")
        steps.append(step)
        train_loss.append(float(np.mean(running)))
        val_loss.append(v)
        if np.isfinite(v) and v < best_loss:  # nan counts as worse
            best_loss, best_step, best_state = v, step, copy.deepcopy(selected.state_dict())
        bar.set_postfix(train=train_loss[-1], val=v)
        if (
            patience > 0
            and val_fn is not None
            and len(steps) - 1 - _index(steps, best_step) >= patience
        ):
            break
    if best_state is not None:
        selected.load_state_dict(best_state)
    return TrainHistory(
        step=tuple(steps),
        train_loss=tuple(train_loss),
        val_loss=tuple(val_loss),
        best_step=best_step if best_state is not None else step,
        best_val_loss=best_loss if best_state is not None else float("nan"),
    )


def cosine_decay(opt: torch.optim.Optimizer, n_steps: int, on: bool) -> Callable[[], None] | None:
    """The ``after_step`` of :func:`fit` that decays ``opt``'s learning rate from its initial
    value to 0 along a cosine over ``n_steps`` optimiser steps; None when not ``on``."""
    return torch.optim.lr_scheduler.CosineAnnealingLR(opt, n_steps).step if on else None


def _index(steps: Sequence[int], step: int) -> int:
    """The round at which ``step`` was recorded (-1 before any best)."""
    return steps.index(step) if step in steps else -1


def epoch_batches(n: int, batch_size: int, epochs: int, generator: torch.Generator) -> Iterator:
    """``epochs`` rounds, each the index batches (<= batch_size) of a fresh permutation of n."""
    for _ in range(epochs):
        yield torch.randperm(n, generator=generator).split(batch_size)


class EMA:
    """Exponential moving average of a model's weights (Polyak averaging), as in Chi et al.

    theta_ema <- d_k theta_ema + (1 - d_k) theta with the warm-up of diffusion_policy's EMAModel
    (and ``diffusers.training_utils.EMAModel(use_ema_warmup=True)``):
    d_k = clip(1 - (1 + (k - 1) / inv_gamma)^(-power), 0, max_decay), d_k = 0 for k <= 1.
    Buffers are copied. ``max_decay = 0`` makes the average equal the raw weights.
    """

    def __init__(
        self,
        model: nn.Module,
        power: float = 0.75,
        max_decay: float = 0.9999,
        inv_gamma: float = 1.0,
    ) -> None:
        self.model = copy.deepcopy(model).eval().requires_grad_(False)
        self.power, self.max_decay, self.inv_gamma = power, max_decay, inv_gamma
        self.n_updates = 0
        self._params = list(self.model.parameters())
        self._buffers = list(self.model.buffers())
        self._source: tuple[nn.Module, list[torch.Tensor], list[torch.Tensor]] | None = None

    def decay(self, optimization_step: int) -> float:
        """d_k at optimiser step k (1-based, the count of updates so far)."""
        step = max(0, optimization_step - 1)
        if step <= 0:
            return 0.0
        value = 1.0 - (1.0 + step / self.inv_gamma) ** -self.power
        return float(min(max(value, 0.0), self.max_decay))

    def _tensors_of(self, model: nn.Module) -> tuple[list[torch.Tensor], list[torch.Tensor]]:
        """``model``'s parameters and buffers, listed once per source model (walking the module
        tree every step costs more than the update itself on a small model)."""
        if self._source is None or self._source[0] is not model:
            params = list(model.parameters())
            buffers = list(model.buffers())
            if len(params) != len(self._params) or len(buffers) != len(self._buffers):
                raise ValueError(
                    f"EMA.update: model has {len(params)} parameters and {len(buffers)} buffers, "
                    f"the average {len(self._params)} and {len(self._buffers)}"
                )
            self._source = (model, params, buffers)
        return self._source[1], self._source[2]

    @torch.no_grad()
    def update(self, model: nn.Module) -> None:
        """One EMA step towards ``model``'s current weights (one fused multi-tensor update;
        the same arithmetic as ``p_ema.mul_(d).add_(p, alpha=1 - d)`` per tensor)."""
        self.n_updates += 1
        d = self.decay(self.n_updates)
        params, buffers = self._tensors_of(model)
        torch._foreach_mul_(self._params, d)
        torch._foreach_add_(self._params, params, alpha=1.0 - d)
        for b_ema, b in zip(self._buffers, buffers, strict=True):
            b_ema.copy_(b)
