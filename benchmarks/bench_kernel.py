"""Benchmark: one Kernel regression planning call for a batch of robots, batched vs one query
at a time.

Both sides call ``socialnav_lib.methods.kernel.model.KernelPredictor.predict`` on the same
training set (``--demos`` demonstrations of ``--steps`` steps, four crowd sizes as in the
simulated scenarios) and the same ``--robots`` queries near the demonstrations (Table I's
picked bandwidths, GE+CNMP's 30 query times). The batched side passes every query at once
(what the policy does); the reference passes them one by one (the cost of the former loop
over robots). Prints the medians and the ratio (goal: batched at least 1.5x faster) and checks
that both give the same predictions.

    python benchmarks/bench_kernel.py [--demos 112] [--steps 300] [--robots 160] [--repeats 10]
"""

from __future__ import annotations

import argparse

import numpy as np
from timing import median_seconds, threads

from socialnav_lib.core.seeding import rng
from socialnav_lib.methods.kernel.model import (
    KernelConfig,
    KernelPlanConfig,
    KernelPredictor,
    KernelRegression,
)
from socialnav_lib.methods.learning import Trajectories

N_MAX = 7
"""Pedestrian slots of the raw state (the simulated scenarios' N_max)."""
SCALE = 11.0
"""Metres per normalised unit (the simulated frame's)."""


def demonstrations(n_demos: int, n_steps: int, seed: int = 0) -> Trajectories:
    """Drives along x in lanes, 4 to 7 pedestrians walking towards the robot, in the
    normalised frame (raw padded crowd state, robot first)."""
    g = rng(seed, "bench_kernel")
    t = 0.1 * np.arange(n_steps)
    ts, ps, zs = [], [], []
    for i in range(n_demos):
        p = np.stack([-0.9 + 1.8 * t / t[-1], np.full(n_steps, g.uniform(-0.3, 0.3))], axis=1)
        peds = np.zeros((n_steps, N_MAX, 2))
        n = 4 + i % 4
        start = g.uniform((-0.9, -0.4), (0.9, 0.4), (n, 2))
        peds[:, :n] = start - 0.005 * np.arange(n_steps)[:, None, None] * np.array([1.0, 0.0])
        ts.append(t)
        ps.append(p)
        zs.append(np.concatenate([p, peds.reshape(n_steps, -1)], axis=1))
    return Trajectories(t=ts, p=ps, z=zs, g=np.stack([q[-1] for q in ps]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--demos", type=int, default=112)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--robots", type=int, default=160)
    ap.add_argument("--repeats", type=int, default=10)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    trajs = demonstrations(args.demos, args.steps)
    model = KernelRegression.from_trajectories(KernelConfig(), trajs)
    plan = KernelPlanConfig(time_bandwidth=3.0, robot_bandwidth=0.3, crowd_bandwidth=0.5)
    predictor = KernelPredictor(model, plan.query_dt * np.arange(1, plan.n_queries + 1))
    g = rng(1, "bench_kernel", "queries")
    demo = g.integers(0, args.demos, args.robots)
    step = g.integers(0, args.steps, args.robots)
    t = np.array([trajs.t[i][k] for i, k in zip(demo, step, strict=True)])
    z = np.stack([trajs.z[i][k] for i, k in zip(demo, step, strict=True)])
    z[:, :2] += g.normal(0.0, 0.02, (args.robots, 2))  # the robot a little off its demonstration
    p = z[:, :2]

    def batched():
        return predictor.predict(t, p, z, plan, SCALE)

    def one_by_one():
        rows = range(args.robots)
        return np.stack(
            [
                predictor.predict(t[b : b + 1], p[b : b + 1], z[b : b + 1], plan, SCALE)[0]
                for b in rows
            ]
        )

    np.testing.assert_allclose(batched(), one_by_one(), rtol=1e-9, atol=1e-12)
    with threads(args.threads):
        fast, _ = median_seconds(batched, args.repeats)
        slow, _ = median_seconds(one_by_one, args.repeats)
    n = len(predictor.points.t)
    print(
        f"Kernel regression, {args.robots} robots, {n} candidate points, {args.threads} thread(s)"
    )
    print(f"  batched      {fast * 1e3:8.2f} ms per planning call")
    print(f"  one by one   {slow * 1e3:8.2f} ms per planning call")
    print(f"  ratio        {slow / fast:8.2f}x (goal >= 1.5x)")


if __name__ == "__main__":
    main()
