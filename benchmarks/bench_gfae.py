"""Benchmark: one GFAE training step, dense path vs PyTorch Geometric's layers.

Both sides run the same model (TransformerConv, max pooling, the same decoder and weights) on the
same batch of 4096 complete graphs of 8 nodes (hidden 64): forward, MSE over real nodes, backward
and an Adam step. The dense side is ``socialnav_lib.methods.gfae.model.GFAE``; the PyG side replaces the graph
layer and pooling by ``TransformerConv`` + ``global_max_pool`` on a ``Batch`` with ``edge_index``
(and the decoder's per-graph first layer by its node-list form). Prints medians and the ratio
(goal: dense at least 5x faster), for the full step and for the encoder (layer + pooling) alone.
The embedding throughput against graph size is in benchmarks/bench_scaling.py (it uses
:func:`complete_graphs` and :class:`PyGEncoder` from here).

    python benchmarks/bench_gfae.py [--graphs 4096] [--nodes 8] [--repeats 20] [--threads 1]
"""

from __future__ import annotations

import argparse

import numpy as np
import torch
from timing import median_seconds, threads
from torch import Tensor
from torch_geometric.nn import TransformerConv, global_max_pool

from socialnav_lib.core.seeding import rng, torch_generator
from socialnav_lib.demos.graphs import POS_DIM, crowd_graphs
from socialnav_lib.methods.gfae.model import GFAE, GFAEConfig, squared_error


def complete_graphs(n_graphs: int, n_nodes: int, seed: int = 0) -> tuple[Tensor, Tensor]:
    """x (G, n, 2 + n) and mask (G, n) of ``n_graphs`` crowd graphs of ``n_nodes`` real nodes
    (the robot and n - 1 pedestrians at uniform places in the 22 x 10 m hall)."""
    g = rng(seed, "bench_gfae")
    G, n = n_graphs, n_nodes
    graphs = crowd_graphs(
        g.uniform((0, 0), (22, 10), (G, 2)),
        g.uniform((0, 0), (22, 10), (G, n - 1, 2)),
        np.ones((G, n - 1), bool),
        n_max=n - 1,
    )
    return torch.from_numpy(graphs.x), torch.from_numpy(graphs.mask)


class PyGEncoder:
    """The encoder (layer + pooling) of a transformer / max-pooling ``GFAE`` as PyG computes
    it: ``TransformerConv`` with the GFAE's weights and ``global_max_pool`` on the node list of
    ``x`` with the ``edge_index`` of its complete graphs (every real node, no self loops)."""

    def __init__(self, dense: GFAE, x: Tensor, mask: Tensor) -> None:
        if (dense.cfg.layer, dense.cfg.pooling) != ("transformer", "max"):
            raise ValueError(
                f"dense.cfg: expected layer 'transformer' and pooling 'max', got "
                f"{dense.cfg.layer!r} and {dense.cfg.pooling!r}"
            )
        if not bool(mask.all()):
            raise ValueError("mask: expected complete graphs (every node slot real)")
        G, n, F = x.shape
        self.conv = TransformerConv(F, dense.cfg.hidden)
        self.conv.load_state_dict(dense.layer.state_dict(), strict=True)
        self.n_graphs = G
        self.x_flat = x[mask]  # (G n, F)
        self.batch = torch.arange(G).repeat_interleave(n)
        src, dst = torch.meshgrid(torch.arange(n), torch.arange(n), indexing="ij")
        keep = src != dst
        self.edge_index = (
            torch.stack([src[keep], dst[keep]])[:, None] + n * torch.arange(G)[None, :, None]
        ).reshape(2, -1)  # (2, G n (n - 1))

    def encode(self) -> Tensor:
        """z (G, d) of the graphs given at construction."""
        h = self.conv(self.x_flat, self.edge_index)  # (G n, d)
        return global_max_pool(h, self.batch, size=self.n_graphs)


def main() -> None:
    """Time both training steps and print the medians and ratios."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--graphs", type=int, default=4096)
    parser.add_argument("--nodes", type=int, default=8, help="nodes per graph (robot + peds)")
    parser.add_argument("--hidden", type=int, default=64)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument(
        "--threads", type=int, default=1, help="torch threads (1: steadiest on a shared machine)"
    )
    args = parser.parse_args()
    G, n = args.graphs, args.nodes
    x, mask = complete_graphs(G, n)
    cfg = GFAEConfig(layer="transformer", pooling="max", hidden=args.hidden)
    dense = GFAE(cfg, n, generator=torch_generator(0, "bench_gfae"))

    # PyG side: same weights, the same graphs as one Batch-style node list with edge_index
    pyg = PyGEncoder(dense, x, mask)
    decoder = GFAE(cfg, n).decoder
    decoder.load_state_dict(dense.decoder.state_dict(), strict=True)
    x_flat = pyg.x_flat

    def pyg_forward() -> tuple[torch.Tensor, torch.Tensor]:
        z = pyg.encode()
        first, d = decoder[0], z.shape[1]
        h1 = (
            (z @ first.weight[:, :d].T)[pyg.batch]
            + x_flat[:, POS_DIM:] @ first.weight[:, d:].T
            + first.bias
        )
        return decoder[1:](h1), z

    def dense_loss() -> (
        torch.Tensor
    ):  # the training loss of socialnav_lib.methods.gfae.model.train_gfae
        err, count = squared_error(dense, x, mask)
        return err / count

    def pyg_loss() -> torch.Tensor:
        return torch.nn.functional.mse_loss(pyg_forward()[0], x_flat[:, :POS_DIM])

    def median_ms(fn) -> tuple[float, float]:
        return tuple(1e3 * s for s in median_seconds(fn, args.repeats, warmup=3))

    results = {}
    with threads(args.threads):
        for name, loss_fn, encode, params in (
            ("dense", dense_loss, lambda: dense.encode(x, mask), list(dense.parameters())),
            ("pyg", pyg_loss, pyg.encode, list(pyg.conv.parameters()) + list(decoder.parameters())),
        ):
            opt = torch.optim.Adam(params, lr=1e-3)

            def step(loss_fn=loss_fn, opt=opt) -> None:
                loss = loss_fn()
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()

            def encoder_step(encode=encode) -> None:
                encode().sum().backward()

            with torch.no_grad():
                check = (loss_fn(), encode())
            results[name] = (median_ms(step), median_ms(encoder_step), check)
        n_threads = torch.get_num_threads()

    for a, b in zip(
        results["dense"][2], results["pyg"][2], strict=True
    ):  # same model, same numbers
        torch.testing.assert_close(a, b, atol=1e-4, rtol=1e-4)
    print(f"GFAE training step, {G} graphs x {n} nodes, hidden {args.hidden}, "
          f"{n_threads} threads, median of {args.repeats}")  # fmt: skip
    for label, k in (("full step (fwd+bwd+Adam)", 0), ("encoder only (fwd+bwd)", 1)):
        for clock, c in (("wall", 0), ("cpu", 1)):
            d, p = results["dense"][k][c], results["pyg"][k][c]
            print(
                f"  {label:26s} {clock:4s} dense {d:8.2f} ms  PyG {p:8.2f} ms  ratio {p / d:5.2f}x"
            )


if __name__ == "__main__":
    main()
