"""Benchmark: what the CPU pin costs (``socialnav_lib.pin_cpu_kernels``, README "Reproducibility").

One training step (forward, loss, backward, Adam) of the GFAE (TransformerConv, max pooling, 4096
graphs of 8 nodes) and of the GE+CNMP (width 256, 32 tasks of 10 observations and 20 targets), in
a process with the pin and in one without it (``SOCIALNAV_CPU_PIN=off``: each library's own
choice of kernels for this CPU). The kernels are fixed when a process starts, so the two sides run
in child processes, alternately, ``--rounds`` times; each child prints the median of
``--repeats`` steps (wall and process CPU time, the steadier on a shared machine), and the ratio
is pinned over unpinned of the medians over rounds.

    python benchmarks/bench_cpu_pin.py [--rounds 3] [--repeats 20]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

CHILD = "--child"


def child(repeats: int) -> None:
    """Time both steps in this process (its kernels as set at start) and print them as JSON."""
    import socialnav_lib  # noqa: F401  (first: the pin, unless SOCIALNAV_CPU_PIN=off)

    # isort: split
    import torch
    from bench_gfae import complete_graphs
    from timing import median_seconds, threads

    from socialnav_lib.core.seeding import torch_generator
    from socialnav_lib.methods.cnmp.model import CNMP, CNMPConfig
    from socialnav_lib.methods.gfae.model import GFAE, GFAEConfig, squared_error

    x, mask = complete_graphs(4096, 8)
    gfae = GFAE(GFAEConfig(layer="transformer", pooling="max"), 8, torch_generator(0, "bench_pin"))

    def gfae_loss() -> torch.Tensor:
        err, count = squared_error(gfae, x, mask)
        return err / count

    torch.manual_seed(0)
    cfg = CNMPConfig(hidden=256)
    cnmp = CNMP(cfg, z_dim=64)
    B, m, q = 32, cfg.n_max_obs, cfg.n_targets
    obs = (torch.rand(B, m) * 30, torch.randn(B, m, 2), torch.randn(B, m, 64), torch.randn(B, 2))
    obs_mask, query_t = torch.ones(B, m, dtype=torch.bool), torch.rand(B, q) * 30

    def cnmp_loss() -> torch.Tensor:
        mu, sigma, z_hat = cnmp(*obs, obs_mask, query_t)
        return (mu.square() + sigma.log()).mean() + z_hat.square().mean()

    times = {}
    with threads(1):
        for name, model, loss_fn in (("gfae", gfae, gfae_loss), ("cnmp", cnmp, cnmp_loss)):
            opt = torch.optim.Adam(model.parameters(), lr=1e-3, fused=True)

            def step(loss_fn=loss_fn, opt=opt) -> None:
                loss = loss_fn()
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()

            times[name] = [1e3 * t for t in median_seconds(step, repeats, warmup=3)]
    print(json.dumps({"aten": torch.backends.cpu.get_cpu_capability(), **times}))


def run_child(pinned: bool, repeats: int) -> dict:
    """One child's timings: with the pin, or with every pinned variable removed and the pin off."""
    import socialnav_lib

    env = {k: v for k, v in os.environ.items() if k not in socialnav_lib.CPU_PIN}
    env[socialnav_lib.PIN_VARIABLE] = "avx2" if pinned else "off"
    script = Path(__file__).resolve()
    out = subprocess.run(
        [sys.executable, str(script), CHILD, "--repeats", str(repeats)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
        cwd=script.parent,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    """Alternate pinned and unpinned children and print the medians and the ratios."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument(CHILD, action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.repeats)
        return
    runs = {True: [], False: []}
    for _ in range(args.rounds):
        for pinned in (True, False):
            runs[pinned].append(run_child(pinned, args.repeats))
    kernels = {pinned: runs[pinned][0]["aten"] for pinned in runs}
    print(
        f"CPU pin: one training step, 1 thread, median over {args.rounds} rounds of the median of "
        f"{args.repeats} steps; ATen {kernels[True]} pinned, {kernels[False]} unpinned"
    )
    for name in ("gfae", "cnmp"):
        for clock, c in (("wall", 0), ("cpu", 1)):
            pin, free = (statistics.median(r[name][c] for r in runs[p]) for p in (True, False))
            print(
                f"  {name:5s} {clock:4s} pinned {pin:8.2f} ms  unpinned {free:8.2f} ms  "
                f"ratio {pin / free:5.2f}x"
            )


if __name__ == "__main__":
    main()
