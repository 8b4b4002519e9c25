"""Dense graph layers and poolings: parity with PyTorch Geometric, masking, hand-computed cases."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from socialnav_lib.core.seeding import rng, torch_generator
from socialnav_lib.methods.gfae.layers import (
    DenseAttentionalAggregation,
    DenseGATv2Conv,
    DenseGCNConv,
    DenseMaxPool,
    DenseMeanPool,
    DenseTransformerConv,
    make_layer,
    make_pooling,
)

pyg = pytest.importorskip("torch_geometric")
from torch_geometric.data import Batch, Data  # noqa: E402
from torch_geometric.nn import (  # noqa: E402
    AttentionalAggregation,
    GATv2Conv,
    GCNConv,
    TransformerConv,
    global_max_pool,
    global_mean_pool,
)

F_IN, C, N_SLOTS = 13, 16, 11
TOL = dict(atol=1e-5, rtol=1e-5)


@pytest.fixture(autouse=True)
def one_thread():
    """Tiny tensors: one intra-op thread is several times faster than two on a shared machine."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def random_batch(seed: int, n_graphs: int = 24) -> tuple[torch.Tensor, torch.Tensor]:
    """Dense x (G, 11, F) and mask (G, 11); graph sizes 1..11 (both ends present), real nodes at
    random slots, padded slots filled with garbage that must not matter."""
    g = rng(seed, "batch")
    sizes = np.concatenate([[1, 2, N_SLOTS], g.integers(1, N_SLOTS + 1, n_graphs - 3)])
    mask = np.zeros((n_graphs, N_SLOTS), dtype=bool)
    for i, s in enumerate(sizes):
        mask[i, g.choice(N_SLOTS, size=s, replace=False)] = True
    x = g.normal(size=(n_graphs, N_SLOTS, F_IN)).astype(np.float32)
    return torch.from_numpy(x), torch.from_numpy(mask)


def to_pyg(x: torch.Tensor, mask: torch.Tensor) -> Batch:
    """The same graphs as a PyG Batch: complete graphs, no self loops, nodes in slot order."""
    data = []
    for xg, mg in zip(x, mask, strict=True):
        n = int(mg.sum())
        src, dst = torch.meshgrid(torch.arange(n), torch.arange(n), indexing="ij")
        keep = src != dst
        edge_index = torch.stack([src[keep], dst[keep]])
        data.append(Data(x=xg[mg], edge_index=edge_index, num_nodes=n))
    return Batch.from_data_list(data)


def paired(dense: torch.nn.Module, make_pyg) -> torch.nn.Module:
    """Dense weights drawn from a named stream, loaded into the PyG module (strict names)."""
    dense.reset_parameters(torch_generator(0, "test", type(dense).__name__))
    with torch.random.fork_rng(devices=[]):
        ref = make_pyg()
    ref.load_state_dict(dense.state_dict(), strict=True)
    dense.load_state_dict(ref.state_dict(), strict=True)  # and back: the same parameter names
    return ref


LAYER_CASES = {
    "transformer": (lambda: DenseTransformerConv(F_IN, C), lambda: TransformerConv(F_IN, C)),
    "transformer_2heads": (
        lambda: DenseTransformerConv(F_IN, C, heads=2),
        lambda: TransformerConv(F_IN, C, heads=2),
    ),
    "transformer_2heads_mean": (
        lambda: DenseTransformerConv(F_IN, C, heads=2, concat=False),
        lambda: TransformerConv(F_IN, C, heads=2, concat=False),
    ),
    "gatv2": (lambda: DenseGATv2Conv(F_IN, C), lambda: GATv2Conv(F_IN, C)),
    "gatv2_2heads": (
        lambda: DenseGATv2Conv(F_IN, C, heads=2),
        lambda: GATv2Conv(F_IN, C, heads=2),
    ),
    "gcn": (lambda: DenseGCNConv(F_IN, C), lambda: GCNConv(F_IN, C)),
}


@pytest.mark.parametrize("case", sorted(LAYER_CASES))
def test_layer_parity_with_pyg(case: str) -> None:
    make_dense, make_ref = LAYER_CASES[case]
    dense = make_dense()
    ref = paired(dense, make_ref)
    x, mask = random_batch(1)
    batch = to_pyg(x, mask)
    out = dense(x, mask)
    expected = ref(batch.x, batch.edge_index)
    torch.testing.assert_close(out[mask], expected, **TOL)
    assert torch.all(out[~mask] == 0)
    # gradients of the parameters agree too (training follows the same path)
    w = torch.from_numpy(rng(2, "w").normal(size=expected.shape).astype(np.float32))
    (out[mask] * w).sum().backward()
    (expected * w).sum().backward()
    grads = dict(ref.named_parameters())
    for name, p in dense.named_parameters():
        torch.testing.assert_close(p.grad, grads[name].grad, atol=1e-4, rtol=1e-4, msg=name)


POOL_CASES = {
    "max": (DenseMaxPool, lambda h, b: global_max_pool(h, b)),
    "mean": (DenseMeanPool, lambda h, b: global_mean_pool(h, b)),
}


@pytest.mark.parametrize("case", sorted(POOL_CASES))
def test_pooling_parity_with_pyg(case: str) -> None:
    make_dense, ref = POOL_CASES[case]
    h, mask = random_batch(3)
    batch = to_pyg(h, mask)
    torch.testing.assert_close(make_dense()(h, mask), ref(batch.x, batch.batch), **TOL)


def test_attention_pooling_parity_with_pyg() -> None:
    dense = DenseAttentionalAggregation(F_IN)
    ref = paired(dense, lambda: AttentionalAggregation(gate_nn=torch.nn.Linear(F_IN, 1)))
    h, mask = random_batch(4)
    batch = to_pyg(h, mask)
    torch.testing.assert_close(dense(h, mask), ref(batch.x, batch.batch), **TOL)


@pytest.mark.parametrize("layer", ["transformer", "gatv2", "gcn"])
@pytest.mark.parametrize("pooling", ["max", "mean", "attention"])
def test_padded_nodes_change_nothing(layer: str, pooling: str) -> None:
    conv, pool = make_layer(layer, F_IN, C), make_pooling(pooling, C)
    x, mask = random_batch(5)
    h = conv(x, mask)
    x2 = torch.where(mask[..., None], x, 100.0 * torch.randn(x.shape, generator=torch_generator(5)))
    h2 = conv(x2, mask)
    torch.testing.assert_close(h2, h, atol=0, rtol=0)
    torch.testing.assert_close(pool(h2, mask), pool(h, mask), atol=0, rtol=0)


def test_transformer_two_nodes_by_hand() -> None:
    """With one neighbour alpha = 1, so h_0 = W_R x_0 + W_V x_1 (paper eq. 3)."""
    conv = DenseTransformerConv(F_IN, C)
    x, _ = random_batch(6, n_graphs=3)
    mask = torch.zeros(3, N_SLOTS, dtype=torch.bool)
    mask[:, :2] = True
    h = conv(x, mask)
    expected = conv.lin_skip(x[:, 0]) + conv.lin_value(x[:, 1])
    torch.testing.assert_close(h[:, 0], expected, **TOL)
    lone = torch.zeros_like(mask)
    lone[:, 0] = True  # no neighbour: only the residual term remains
    torch.testing.assert_close(conv(x, lone)[:, 0], conv.lin_skip(x[:, 0]), **TOL)


def test_gcn_on_complete_graph_is_the_graph_mean() -> None:
    """D^-1/2 (A + I) D^-1/2 has every entry 1/n: each node gets mean_j W x_j + b."""
    conv = DenseGCNConv(F_IN, C)
    with torch.no_grad():
        conv.bias.fill_(0.5)
    x, mask = random_batch(7)
    h = conv(x, mask)
    m = mask[..., None].float()
    mean = (conv.lin(x) * m).sum(1) / m.sum(1)
    torch.testing.assert_close(h, (mean[:, None] + 0.5) * m, **TOL)


def test_unknown_names_raise() -> None:
    with pytest.raises(ValueError, match="layer"):
        make_layer("sage", F_IN, C)
    with pytest.raises(ValueError, match="pooling"):
        make_pooling("sum", C)
