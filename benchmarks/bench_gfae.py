"""Benchmark: one GFAE training step, dense path vs PyTorch Geometric's layers.

Both sides run the same model (TransformerConv, max pooling, the same decoder and weights) on the
same batch of 4096 complete graphs of 8 nodes (hidden 64): forward, MSE over real nodes, backward
and an Adam step. The dense side is ``socialnav_lib.gfae.GFAE``; the PyG side replaces the graph
layer and pooling by ``TransformerConv`` + ``global_max_pool`` on a ``Batch`` with ``edge_index``
(and the decoder's per-graph first layer by its node-list form). Prints medians and the ratio
(goal: dense at least 5x faster), for the full step and for the encoder (layer + pooling) alone.

    python benchmarks/bench_gfae.py [--graphs 4096] [--nodes 8] [--repeats 20] [--threads 1]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch
from torch_geometric.nn import TransformerConv, global_max_pool

from socialnav_lib.gfae import GFAE, GFAEConfig, squared_error
from socialnav_lib.graphs import POS_DIM, crowd_graphs
from socialnav_lib.seeding import rng, torch_generator


def _median_ms(step, repeats: int, warmup: int = 3) -> tuple[float, float]:
    """Median wall time and median process CPU time of ``step`` [ms]. On a shared machine the CPU
    time is the steadier of the two (it does not count time spent waiting for a core)."""
    for _ in range(warmup):
        step()
    wall, cpu = [], []
    for _ in range(repeats):
        w, c = time.perf_counter(), time.process_time()
        step()
        wall.append(time.perf_counter() - w)
        cpu.append(time.process_time() - c)
    return 1e3 * statistics.median(wall), 1e3 * statistics.median(cpu)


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
    if args.threads > 0:  # 0: torch's default
        torch.set_num_threads(args.threads)
    G, n = args.graphs, args.nodes
    g = rng(0, "bench_gfae")
    graphs = crowd_graphs(
        g.uniform((0, 0), (22, 10), (G, 2)),
        g.uniform((0, 0), (22, 10), (G, n - 1, 2)),
        np.ones((G, n - 1), bool),
        n_max=n - 1,
    )
    cfg = GFAEConfig(layer="transformer", pooling="max", hidden=args.hidden)
    dense = GFAE(cfg, n, generator=torch_generator(0, "bench_gfae"))
    x, mask = torch.from_numpy(graphs.x), torch.from_numpy(graphs.mask)

    # PyG side: same weights, the same graphs as one Batch-style node list with edge_index
    conv = TransformerConv(POS_DIM + n, args.hidden)
    conv.load_state_dict(dense.layer.state_dict(), strict=True)
    decoder = GFAE(cfg, n).decoder
    decoder.load_state_dict(dense.decoder.state_dict(), strict=True)
    x_flat = x[mask]  # (G n, F)
    batch = torch.arange(G).repeat_interleave(n)
    src, dst = torch.meshgrid(torch.arange(n), torch.arange(n), indexing="ij")
    keep = src != dst
    edge_index = (
        torch.stack([src[keep], dst[keep]])[:, None] + n * torch.arange(G)[None, :, None]
    ).reshape(2, -1)

    def pyg_encode() -> torch.Tensor:
        return global_max_pool(conv(x_flat, edge_index), batch, size=G)  # (G, d)

    def pyg_forward() -> tuple[torch.Tensor, torch.Tensor]:
        z = pyg_encode()
        first, d = decoder[0], z.shape[1]
        h1 = (
            (z @ first.weight[:, :d].T)[batch]
            + x_flat[:, POS_DIM:] @ first.weight[:, d:].T
            + first.bias
        )
        return decoder[1:](h1), z

    def dense_loss() -> torch.Tensor:  # the training loss of socialnav_lib.gfae.train_gfae
        err, count = squared_error(dense, x, mask)
        return err / count

    def pyg_loss() -> torch.Tensor:
        return torch.nn.functional.mse_loss(pyg_forward()[0], x_flat[:, :POS_DIM])

    results = {}
    for name, loss_fn, encode, params in (
        ("dense", dense_loss, lambda: dense.encode(x, mask), list(dense.parameters())),
        ("pyg", pyg_loss, pyg_encode, list(conv.parameters()) + list(decoder.parameters())),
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
        results[name] = (
            _median_ms(step, args.repeats),
            _median_ms(encoder_step, args.repeats),
            check,
        )

    for a, b in zip(
        results["dense"][2], results["pyg"][2], strict=True
    ):  # same model, same numbers
        torch.testing.assert_close(a, b, atol=1e-4, rtol=1e-4)
    print(f"GFAE training step, {G} graphs x {n} nodes, hidden {args.hidden}, "
          f"{torch.get_num_threads()} threads, median of {args.repeats}")  # fmt: skip
    for label, k in (("full step (fwd+bwd+Adam)", 0), ("encoder only (fwd+bwd)", 1)):
        for clock, c in (("wall", 0), ("cpu", 1)):
            d, p = results["dense"][k][c], results["pyg"][k][c]
            print(
                f"  {label:26s} {clock:4s} dense {d:8.2f} ms  PyG {p:8.2f} ms  ratio {p / d:5.2f}x"
            )


if __name__ == "__main__":
    main()
