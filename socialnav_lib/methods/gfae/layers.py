"""Dense graph layers and poolings on batches of complete crowd graphs (PyG semantics).

A batch is ``x`` (G, n, F) with a node mask ``mask`` (G, n) bool; the graph of row g is the
complete graph over its real nodes: one edge j -> i for every ordered pair of distinct real nodes.
Padded nodes take part in nothing, and every layer returns zeros on them.

Each module computes exactly what its PyTorch Geometric counterpart computes on the same graphs
(``torch_geometric.nn.TransformerConv``, ``GATv2Conv``, ``GCNConv`` with their default arguments;
``global_max_pool``, ``global_mean_pool``, ``AttentionalAggregation(gate_nn=Linear(C, 1))``) and
has the same parameter names, so ``dense.load_state_dict(pyg_module.state_dict())`` loads a PyG
module's weights (the parity tests do this). Dense batched matmuls replace PyG's edge gathers and
scatters, which is several times faster on graphs of at most a dozen nodes.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn

LAYERS = ("transformer", "gatv2", "gcn")
"""Graph layer names of the ablation (paper Table II rows)."""
POOLINGS = ("max", "mean", "attention")
"""Global pooling names of the ablation (paper Table II columns)."""


def complete_adjacency(mask: Tensor, self_loops: bool) -> Tensor:
    """(G, n, n) bool, ``adj[g, i, j]``: node j sends to node i (both real; i != j unless loops)."""
    adj = mask[:, :, None] & mask[:, None, :]
    if not self_loops:
        adj = adj & ~torch.eye(mask.shape[1], dtype=torch.bool, device=mask.device)
    return adj


def edge_weights(allowed: Tensor, dtype: torch.dtype) -> tuple[Tensor, Tensor]:
    """``allowed`` as 0/1 weights, and the additive score bias (0 where allowed, -max/2 elsewhere).

    The bias is finite, so a row with nothing allowed stays finite through softmax (no NaN in
    either pass) and is then zeroed by the weights.
    """
    weights = allowed.to(dtype)
    return weights, (weights - 1.0) * (torch.finfo(dtype).max / 2)


def masked_softmax(scores: Tensor, allowed: Tensor, dim: int = -1) -> Tensor:
    """Softmax of ``scores`` along ``dim`` over the ``allowed`` entries; 0 elsewhere.

    A row with nothing allowed (a node without neighbours) is all zeros, as PyG's scatter softmax
    followed by an empty sum gives.
    """
    weights, bias = edge_weights(allowed, scores.dtype)
    return torch.softmax(scores + bias, dim=dim) * weights


def _uniform(t: Tensor | None, bound: float, generator: torch.Generator | None) -> None:
    if t is not None:
        nn.init.uniform_(t, -bound, bound, generator=generator)


def reset_linear(lin: nn.Linear, generator: torch.Generator | None, glorot: bool = False) -> None:
    """Initialise ``lin`` as PyG's ``Linear`` does, drawing from ``generator``.

    Default: U(-1/sqrt(fan_in), 1/sqrt(fan_in)) for weight and bias (= torch's nn.Linear);
    ``glorot``: weight U(-sqrt(6/(fan_in+fan_out)), +...) (Glorot & Bengio 2010), bias as default.
    """
    fan_out, fan_in = lin.weight.shape
    with torch.no_grad():
        bound = math.sqrt(6.0 / (fan_in + fan_out)) if glorot else 1.0 / math.sqrt(fan_in)
        _uniform(lin.weight, bound, generator)
        _uniform(lin.bias, 1.0 / math.sqrt(fan_in), generator)


class DenseTransformerConv(nn.Module):
    """Graph Transformer layer (Shi et al. 2021; PyG ``TransformerConv``, beta=False,
    root_weight=True), paper Sec. III-A:

        beta_ij  = (W_Q x_i)^T (W_K x_j) / sqrt(d)                     (paper eq. 1)
        alpha_ij = exp(beta_ij) / sum_{k in N(i)} exp(beta_ik)          (paper eq. 2)
        h_i      = W_R x_i + sum_{j in N(i)} alpha_ij W_V x_j            (paper eq. 3)

    with N(i) = the other real nodes (PyG's TransformerConv adds no self loops), d = out_channels
    per head, and a bias in each of W_Q, W_K, W_V, W_R (``lin_query``, ``lin_key``, ``lin_value``,
    ``lin_skip``). With several heads the per-head outputs are concatenated (``concat``) or averaged.
    """

    def __init__(self, in_channels: int, out_channels: int, heads: int = 1, concat: bool = True):
        super().__init__()
        self.heads, self.out_channels, self.concat = heads, out_channels, concat
        self.lin_key = nn.Linear(in_channels, heads * out_channels)
        self.lin_query = nn.Linear(in_channels, heads * out_channels)
        self.lin_value = nn.Linear(in_channels, heads * out_channels)
        self.lin_skip = nn.Linear(in_channels, heads * out_channels if concat else out_channels)
        self.reset_parameters()

    def reset_parameters(self, generator: torch.Generator | None = None) -> None:
        """PyG's initialisation (torch's nn.Linear default for every linear map)."""
        for lin in (self.lin_key, self.lin_query, self.lin_value, self.lin_skip):
            reset_linear(lin, generator)

    def _augmented(self, lin: nn.Linear) -> Tensor:
        """[W, b] of ``lin`` per head: (H, C, F + 1), so that W x + b = [W, b] [x; 1]."""
        w = torch.cat([lin.weight, lin.bias[:, None]], dim=1)
        return w.view(self.heads, self.out_channels, -1)

    def forward(self, x: Tensor, mask: Tensor) -> Tensor:
        """``x`` (G, n, F), ``mask`` (G, n) -> h (G, n, heads*C or C), zeros on padded nodes.

        Computed in input space, which is cheaper when F < C (here F = 2 + n_slots, C = 64):
        with x~ = [x; 1] and [W, b] the augmented weights,
            beta_ij = x~_i^T A x~_j,  A = [W_Q, b_Q]^T [W_K, b_K] / sqrt(C)       (eq. 1)
            sum_j alpha_ij (W_V x_j + b_V) = [W_V, b_V] (sum_j alpha_ij x~_j)      (eq. 3)
        so the only (G, n, C) tensors made are the value and skip terms.
        """
        G, n, _ = x.shape
        H, C = self.heads, self.out_channels
        x1 = torch.cat([x, torch.ones_like(x[..., :1])], dim=-1)  # (G, n, F + 1)
        wq, wk, wv = (
            self._augmented(lin) for lin in (self.lin_query, self.lin_key, self.lin_value)
        )
        a = wq.transpose(1, 2) @ wk / math.sqrt(C)  # (H, F + 1, F + 1)
        u = torch.einsum("gif,hfe->ghie", x1, a)  # (G, H, n, F + 1), u_i = x~_i^T A
        # The adjacency is symmetric, so beta is built transposed, beta_t[j, i] = beta_ij, and
        # the softmax over j runs along dim -2 (several times faster on CPU than along a last
        # dim of ~8 entries).
        beta_t = torch.einsum("gje,ghie->ghji", x1, u)  # (G, H, n_j, n_i), eq. 1
        weights, bias = edge_weights(complete_adjacency(mask, self_loops=False)[:, None], x.dtype)
        alpha_t = torch.softmax(beta_t + bias, dim=-2) * weights  # eq. 2
        agg = torch.einsum("ghji,gjf->ghif", alpha_t, x1)  # (G, H, n, F + 1) = sum_j alpha_ij x~_j
        value = torch.einsum("ghif,hcf->gihc", agg, wv)  # (G, n, H, C)
        out = value.reshape(G, n, H * C) if self.concat else value.mean(dim=2)
        out = out + self.lin_skip(x)  # eq. 3, + W_R x_i
        return out * mask[..., None].to(out.dtype)


class DenseGATv2Conv(nn.Module):
    """GATv2 layer (Brody et al. 2022; PyG ``GATv2Conv`` defaults: add_self_loops=True,
    share_weights=False, negative_slope=0.2, bias). From the PyG documentation:

        e_ij     = a^T LeakyReLU(W_r x_i + W_l x_j)          (``lin_r`` target, ``lin_l`` source)
        alpha_ij = softmax_j over N(i) u {i} of e_ij
        h_i      = sum_{j in N(i) u {i}} alpha_ij W_l x_j + b

    ``lin_l``/``lin_r`` carry biases (PyG's Linear with bias=True), ``att`` is a (1, H, C).
    """

    def __init__(
        self,
        in_channels: int,
        out_channels: int,
        heads: int = 1,
        concat: bool = True,
        negative_slope: float = 0.2,
    ):
        super().__init__()
        self.heads, self.out_channels, self.concat = heads, out_channels, concat
        self.negative_slope = negative_slope
        self.lin_l = nn.Linear(in_channels, heads * out_channels)
        self.lin_r = nn.Linear(in_channels, heads * out_channels)
        self.att = nn.Parameter(torch.empty(1, heads, out_channels))
        self.bias = nn.Parameter(torch.empty(heads * out_channels if concat else out_channels))
        self.reset_parameters()

    def reset_parameters(self, generator: torch.Generator | None = None) -> None:
        """PyG's initialisation: Glorot weights and attention vector, zero output bias."""
        reset_linear(self.lin_l, generator, glorot=True)
        reset_linear(self.lin_r, generator, glorot=True)
        with torch.no_grad():
            _uniform(self.att, math.sqrt(6.0 / (self.heads + self.out_channels)), generator)
            self.bias.zero_()

    def forward(self, x: Tensor, mask: Tensor) -> Tensor:
        """``x`` (G, n, F), ``mask`` (G, n) -> h (G, n, heads*C or C), zeros on padded nodes."""
        G, n, _ = x.shape
        H, C = self.heads, self.out_channels
        x_l = self.lin_l(x).view(G, n, H, C)  # source j
        x_r = self.lin_r(x).view(G, n, H, C)  # target i
        pair = nn.functional.leaky_relu(x_r[:, :, None] + x_l[:, None, :], self.negative_slope)
        e = (pair * self.att).sum(-1).permute(0, 3, 1, 2)  # (G, n_i, n_j, H, C) -> (G, H, n_i, n_j)
        alpha = masked_softmax(e, complete_adjacency(mask, self_loops=True)[:, None])
        out = alpha @ x_l.transpose(1, 2)  # (G, H, n, C)
        out = out.transpose(1, 2).reshape(G, n, H * C) if self.concat else out.mean(dim=1)
        return (out + self.bias) * mask[..., None].to(out.dtype)


class DenseGCNConv(nn.Module):
    """Graph convolution (Kipf & Welling 2017; PyG ``GCNConv`` defaults: add_self_loops=True,
    normalize=True, bias). From the PyG documentation:

        H = D^-1/2 (A + I) D^-1/2 X W + b,   D_ii = sum_j (A + I)_ij

    On a complete graph of n real nodes every entry of the normalised matrix is 1/n, so all nodes
    of a graph get the same embedding (mean of W x over the graph): the reason GCNConv trails in
    paper Table II. (Not to be confused with PyG's own ``DenseGCNConv``, which takes an adjacency.)
    """

    def __init__(self, in_channels: int, out_channels: int):
        super().__init__()
        self.lin = nn.Linear(in_channels, out_channels, bias=False)
        self.bias = nn.Parameter(torch.empty(out_channels))
        self.reset_parameters()

    def reset_parameters(self, generator: torch.Generator | None = None) -> None:
        """PyG's initialisation: Glorot weight, zero bias."""
        reset_linear(self.lin, generator, glorot=True)
        with torch.no_grad():
            self.bias.zero_()

    def forward(self, x: Tensor, mask: Tensor) -> Tensor:
        """``x`` (G, n, F), ``mask`` (G, n) -> h (G, n, C), zeros on padded nodes."""
        a_hat = complete_adjacency(mask, self_loops=True).to(x.dtype)  # A + I on real nodes
        d_inv_sqrt = a_hat.sum(-1).clamp(min=1.0).rsqrt() * mask  # (G, n)
        norm = d_inv_sqrt[:, :, None] * a_hat * d_inv_sqrt[:, None, :]  # (G, n, n)
        return (norm @ self.lin(x) + self.bias) * mask[..., None].to(x.dtype)


class DenseMaxPool(nn.Module):
    """z = max over the real nodes of h, per channel (PyG ``global_max_pool``)."""

    def forward(self, h: Tensor, mask: Tensor) -> Tensor:
        """``h`` (G, n, C), ``mask`` (G, n) -> z (G, C)."""
        return h.masked_fill(~mask[..., None], -math.inf).amax(dim=1)


class DenseMeanPool(nn.Module):
    """z = mean over the real nodes of h (PyG ``global_mean_pool``)."""

    def forward(self, h: Tensor, mask: Tensor) -> Tensor:
        """``h`` (G, n, C), ``mask`` (G, n) -> z (G, C)."""
        m = mask[..., None].to(h.dtype)
        return (h * m).sum(dim=1) / m.sum(dim=1).clamp(min=1.0)


class DenseAttentionalAggregation(nn.Module):
    """Global soft attention (Li et al. 2016; PyG ``AttentionalAggregation(gate_nn)``, nn=None):

        z = sum_i softmax_i(gate_nn(h_i)) h_i,  softmax over the real nodes of each graph,

    with ``gate_nn`` = Linear(C, 1).
    """

    def __init__(self, channels: int):
        super().__init__()
        self.gate_nn = nn.Linear(channels, 1)
        self.reset_parameters()

    def reset_parameters(self, generator: torch.Generator | None = None) -> None:
        """torch's nn.Linear initialisation, drawn from ``generator``."""
        reset_linear(self.gate_nn, generator)

    def forward(self, h: Tensor, mask: Tensor) -> Tensor:
        """``h`` (G, n, C), ``mask`` (G, n) -> z (G, C)."""
        gate = masked_softmax(self.gate_nn(h).squeeze(-1), mask)  # (G, n)
        return (gate[..., None] * h).sum(dim=1)


def make_layer(name: str, in_channels: int, out_channels: int) -> nn.Module:
    """The dense graph layer called ``name`` (one of :data:`LAYERS`), PyG's default arguments."""
    if name == "transformer":
        return DenseTransformerConv(in_channels, out_channels)
    if name == "gatv2":
        return DenseGATv2Conv(in_channels, out_channels)
    if name == "gcn":
        return DenseGCNConv(in_channels, out_channels)
    raise ValueError(f"layer: expected one of {LAYERS}, got {name!r}")


def make_pooling(name: str, channels: int) -> nn.Module:
    """The dense global pooling called ``name`` (one of :data:`POOLINGS`)."""
    if name == "max":
        return DenseMaxPool()
    if name == "mean":
        return DenseMeanPool()
    if name == "attention":
        return DenseAttentionalAggregation(channels)
    raise ValueError(f"pooling: expected one of {POOLINGS}, got {name!r}")
