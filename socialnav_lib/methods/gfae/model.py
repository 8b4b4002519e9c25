"""Graph Feature Autoencoder (GFAE; paper Sec. III-A, Fig. 2, Alg. 1 lines 1-5).

    h = GraphLayer(X, A)                    node embeddings, the layer output as is (paper eq. 3)
    z = Pool_{i real}(h_i)                  crowd embedding, d = hidden
    p_hat_i = MLP_3([z, onehot_i])          decoder queried with node i's one-hot index
    L = mean over real nodes i of |p_hat_i - p_i|^2 / 2

Choices (paper silent; listed in the README):
- no activation after the graph layer: h_i is eq. 3's output and z pools it directly;
- the decoder reconstructs the normalised 2D position of each node, not the one-hot index (which
  is the decoder's own input, so reconstructing it would only dilute the MSE); Table II's metric
  here is that position MSE on the test graphs (normalised units, ``graphs.SIM_SCALE``).
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
import torch
from torch import Tensor, nn
from tqdm import tqdm

from socialnav_lib.core.checkpoints import load_checkpoint, save_checkpoint
from socialnav_lib.core.executor import one_torch_thread
from socialnav_lib.core.seeding import torch_generator
from socialnav_lib.demos.graphs import POS_DIM, CrowdGraphs, load_graph_splits
from socialnav_lib.methods.gfae.layers import (
    LAYERS,
    POOLINGS,
    make_layer,
    make_pooling,
    reset_linear,
)


@dataclass(frozen=True)
class GFAEConfig:
    """GFAE architecture and training (defaults: the CPU ``default`` profile)."""

    layer: str = "transformer"
    """Graph layer, one of ``graph_layers.LAYERS`` (paper: TransformerConv; Table II ablation)."""
    pooling: str = "max"
    """Global pooling, one of ``graph_layers.POOLINGS`` (paper: max; Table II ablation)."""
    hidden: int = 64
    """Graph-layer output channels = crowd-embedding size d (our choice; paper unstated)."""
    decoder_hidden: int = 64
    """Width of the two hidden layers of the 3-layer MLP decoder (our choice; paper unstated)."""
    lr: float = 1e-3
    """Adam learning rate (our choice)."""
    batch_size: int = 256
    """Graphs per mini-batch."""
    max_epochs: int = 100
    """Upper bound on training epochs (sized for the 45 ablation trainings on 2 cores)."""
    patience: int = 10
    """Stop after this many epochs without a lower validation MSE; the best weights are kept."""

    def __post_init__(self) -> None:
        if self.layer not in LAYERS:
            raise ValueError(f"GFAEConfig.layer: expected one of {LAYERS}, got {self.layer!r}")
        if self.pooling not in POOLINGS:
            raise ValueError(
                f"GFAEConfig.pooling: expected one of {POOLINGS}, got {self.pooling!r}"
            )
        for name in ("hidden", "decoder_hidden", "batch_size", "max_epochs", "patience"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"GFAEConfig.{name}: expected >= 1, got {getattr(self, name)}")
        if not self.lr > 0:
            raise ValueError(f"GFAEConfig.lr: expected > 0, got {self.lr}")

    @property
    def embedding_dim(self) -> int:
        """d, the size of z (the pooled node embedding, so = hidden)."""
        return self.hidden


class GFAE(nn.Module):
    """Graph layer -> pooling -> z; MLP decoder [z, one-hot] -> node position (module docstring).

    ``n_slots`` = n_max + 1 node slots (the one-hot size); ``generator`` draws the initial weights.
    """

    def __init__(self, cfg: GFAEConfig, n_slots: int, generator: torch.Generator | None = None):
        super().__init__()
        self.cfg, self.n_slots = cfg, n_slots
        d, w = cfg.embedding_dim, cfg.decoder_hidden
        with torch.random.fork_rng(devices=[]):  # torch's default init draws from the global
            # RNG; fork_rng restores it, and the weights are drawn again from `generator` below
            self.layer = make_layer(cfg.layer, POS_DIM + n_slots, cfg.hidden)
            self.pool = make_pooling(cfg.pooling, cfg.hidden)
            self.decoder = nn.Sequential(
                nn.Linear(d + n_slots, w),
                nn.ReLU(),
                nn.Linear(w, w),
                nn.ReLU(),
                nn.Linear(w, POS_DIM),
            )
        self.layer.reset_parameters(generator)
        if hasattr(self.pool, "reset_parameters"):
            self.pool.reset_parameters(generator)
        for lin in self.decoder[::2]:
            reset_linear(lin, generator)

    def encode(self, x: Tensor, mask: Tensor) -> Tensor:
        """``x`` (G, n, F), ``mask`` (G, n) -> z (G, d)."""
        return self.pool(self.layer(x, mask), mask)

    def decode(self, z: Tensor, one_hot: Tensor) -> Tensor:
        """z (G, d) and node indices ``one_hot`` (G, n, n_slots) -> positions (G, n, 2).

        Equals ``decoder(cat[z, one_hot])`` per node; the first layer is split as
        W [z; e] = W_z z + W_e e so that W_z z is computed once per graph, not once per node.
        """
        first = self.decoder[0]
        d = z.shape[-1]
        h1 = (z @ first.weight[:, :d].T)[:, None] + one_hot @ first.weight[:, d:].T + first.bias
        return self.decoder[1:](h1)  # (G, n, 2)

    def forward(self, x: Tensor, mask: Tensor) -> tuple[Tensor, Tensor]:
        """-> (reconstructed positions (G, n, 2), z (G, d)); one-hot indices are read from x."""
        z = self.encode(x, mask)
        return self.decode(z, x[..., POS_DIM:]), z


def squared_error(model: GFAE, x: Tensor, mask: Tensor) -> tuple[Tensor, Tensor]:
    """Sum of squared position errors over the real nodes of a batch, and the number of terms
    (real nodes x 2): the training loss is their ratio, the MSE over real nodes."""
    x_hat, _ = model(x, mask)
    err = ((x_hat - x[..., :POS_DIM]) ** 2).sum(-1) * mask
    return err.sum(), mask.sum() * POS_DIM


def _tensors(graphs: CrowdGraphs, device: str | torch.device) -> tuple[Tensor, Tensor]:
    return torch.from_numpy(graphs.x).to(device), torch.from_numpy(graphs.mask).to(device)


@torch.no_grad()
def _mse(model: GFAE, x: Tensor, mask: Tensor, batch_size: int) -> float:
    total, count = torch.zeros((), device=x.device), torch.zeros((), device=x.device)
    for s in range(0, len(x), batch_size):
        e, c = squared_error(model, x[s : s + batch_size], mask[s : s + batch_size])
        total, count = total + e, count + c
    return float(total / count)


def reconstruction_mse(model: GFAE, graphs: CrowdGraphs, batch_size: int = 4096) -> float:
    """MSE of the reconstructed normalised positions over all real nodes of ``graphs``."""
    if len(graphs) == 0:
        raise ValueError("graphs: expected at least one graph")
    model.eval()
    device = next(model.parameters()).device
    return _mse(model, *_tensors(graphs, device), batch_size)


@torch.no_grad()
def embed(model: GFAE, graphs: CrowdGraphs, batch_size: int = 4096) -> np.ndarray:
    """Crowd embeddings z (G, d) float32 of ``graphs`` (paper Alg. 1 line 7)."""
    model.eval()
    x, mask = _tensors(graphs, next(model.parameters()).device)
    zs = [
        model.encode(x[s : s + batch_size], mask[s : s + batch_size])
        for s in range(0, len(x), batch_size)
    ]
    if not zs:
        return np.zeros((0, model.cfg.embedding_dim), np.float32)
    return torch.cat(zs).cpu().numpy()


def train_gfae(
    cfg: GFAEConfig,
    train: CrowdGraphs,
    val: CrowdGraphs,
    seed: int,
    progress: bool = True,
    device: str | torch.device = "cpu",
) -> tuple[GFAE, dict]:
    """Train a GFAE with Adam on shuffled mini-batches (paper Alg. 1 lines 1-5), stopping after
    ``cfg.patience`` epochs without a lower validation MSE; returns the best-validation model and
    the history {train_loss, val_loss (per epoch), best_epoch, best_val_loss, n_epochs}.

    Initial weights come from ``torch_generator(seed, 'gfae', 'init')``, batch order from
    ``torch_generator(seed, 'gfae')``: the same seed gives the same history (on CPU).
    """
    if len(train) == 0 or len(val) == 0:
        raise ValueError(f"train/val: expected graphs in both, got {len(train)} and {len(val)}")
    if train.n_slots != val.n_slots:
        raise ValueError(f"val: expected {train.n_slots} node slots like train, got {val.n_slots}")
    model = GFAE(cfg, train.n_slots, generator=torch_generator(seed, "gfae", "init")).to(device)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, fused=True)
    order = torch_generator(seed, "gfae")
    x_tr, m_tr = _tensors(train, device)
    x_va, m_va = _tensors(val, device)
    history: dict = {"train_loss": [], "val_loss": []}
    best_val, best_epoch, best_state = float("inf"), -1, None
    bar = tqdm(range(cfg.max_epochs), desc=f"GFAE {cfg.layer}/{cfg.pooling}", disable=not progress)
    for epoch in bar:
        model.train()
        total, count = torch.zeros((), device=device), torch.zeros((), device=device)
        perm = torch.randperm(len(train), generator=order).to(device)
        for s in range(0, len(perm), cfg.batch_size):
            idx = perm[s : s + cfg.batch_size]
            err, n = squared_error(model, x_tr[idx], m_tr[idx])
            opt.zero_grad(set_to_none=True)
            (err / n).backward()
            opt.step()
            total, count = total + err.detach(), count + n
        model.eval()
        val_loss = _mse(model, x_va, m_va, 4096)
        if not math.isfinite(val_loss):
            raise ValueError(
                f"train_gfae: validation MSE is {val_loss} at epoch {epoch} (diverged; lower lr?)"
            )
        history["train_loss"].append(float(total / count))
        history["val_loss"].append(val_loss)
        bar.set_postfix(train=history["train_loss"][-1], val=val_loss)
        if val_loss < best_val:
            best_val, best_epoch = val_loss, epoch
            best_state = copy.deepcopy(model.state_dict())
        elif epoch - best_epoch >= cfg.patience:
            break
    model.load_state_dict(best_state)
    model.eval()
    history.update(best_epoch=best_epoch, best_val_loss=best_val, n_epochs=len(history["val_loss"]))
    return model, history


def save_gfae(path: str | Path, model: GFAE, cfg: GFAEConfig) -> None:
    """Write the GFAE as a checkpoint (``checkpoints.save_checkpoint``) whose info is
    ``{"config": cfg's fields, "n_slots": model.n_slots}``."""
    save_checkpoint(path, model.state_dict(), {"config": asdict(cfg), "n_slots": model.n_slots})


def load_gfae(path: str | Path, device: str | torch.device = "cpu") -> tuple[GFAE, GFAEConfig]:
    """Read what :func:`save_gfae` wrote, verified (``checkpoints.load_checkpoint``) ->
    (model in eval mode, its config). ValueError names the file and a missing info field."""
    state, info = load_checkpoint(path)
    try:
        cfg = GFAEConfig(**info["config"])
        model = GFAE(cfg, int(info["n_slots"]))
    except (KeyError, TypeError) as exc:
        raise ValueError(f"{path}: checkpoint field 'info': not a GFAE's ({exc})") from None
    model.load_state_dict(state)
    return model.to(device).eval(), cfg


@dataclass(frozen=True)
class AblationJob:
    """One (layer, pooling, run) training of the Table II ablation; pickle-able."""

    cfg: GFAEConfig
    """Full config (its ``layer`` and ``pooling`` are this job's)."""
    run: int
    """Run index r; also the training seed (docs/protocol.md, Evaluation protocol: seeds 0..4)."""
    graphs_path: str
    """``.npz`` from ``graphs.save_graph_splits`` with splits 'train', 'val' and 'test'."""
    model_path: str | None = None
    """Where to save the trained model (safetensors), or None."""


def ablation_jobs(
    graphs_path: str | Path,
    cfg: GFAEConfig = GFAEConfig(),  # noqa: B008 (frozen, so a shared default is safe)
    n_runs: int = 5,
    layers: Sequence[str] = LAYERS,
    poolings: Sequence[str] = POOLINGS,
    model_dir: str | Path | None = None,
) -> list[AblationJob]:
    """The jobs of paper Table II: every layer x pooling x run (default 3 x 3 x 5 = 45)."""
    jobs = []
    for layer in layers:
        for pooling in poolings:
            for run in range(n_runs):
                name = f"gfae_{layer}_{pooling}_run{run}.safetensors"
                model_path = None if model_dir is None else str(Path(model_dir) / name)
                job_cfg = replace(cfg, layer=layer, pooling=pooling)
                jobs.append(AblationJob(job_cfg, run, str(graphs_path), model_path))
    return jobs


def run_ablation_job(job: AblationJob, progress: bool = False) -> dict:
    """Train one ablation job on one CPU thread -> {layer, pooling, run, test_mse, val_mse,
    best_epoch, n_epochs, seconds} (JSON-able). Meant for a worker process of an Executor.
    """
    with one_torch_thread():
        splits = load_graph_splits(job.graphs_path)
        missing = [s for s in ("train", "val", "test") if s not in splits]
        if missing:
            raise ValueError(f"{job.graphs_path}: missing split {missing[0]!r}")
        start = time.perf_counter()
        model, hist = train_gfae(job.cfg, splits["train"], splits["val"], job.run, progress)
        if job.model_path is not None:
            save_gfae(job.model_path, model, job.cfg)
        return {
            "layer": job.cfg.layer,
            "pooling": job.cfg.pooling,
            "run": job.run,
            "test_mse": reconstruction_mse(model, splits["test"]),
            "val_mse": hist["best_val_loss"],
            "best_epoch": hist["best_epoch"],
            "n_epochs": hist["n_epochs"],
            "seconds": time.perf_counter() - start,
        }
