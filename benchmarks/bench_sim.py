"""Simulator throughput: our batched numpy Social Force vs PySocialForce one scene at a time.

The same work on both sides: scenes of 8 agents (7 walking pedestrians crossing the 22 x 10 m
hall, plus the robot) with the four walls, `substeps` force evaluations per 0.1 s control step.
PySocialForce has no kinematic robot, so there the robot is an 8th pedestrian walking to its
goal; its walls are line obstacles. PySocialForce is timed on fewer scenes and steps (it is
slow) and its rate is per env-step, so both rates count the same unit of work.

Run: python benchmarks/bench_sim.py [--envs 160 --steps 600 --psf-scenes 4 --psf-steps 150]
"""

from __future__ import annotations

import argparse
import logging
import os
import tempfile
import time

import numpy as np

from socialnav_lib.seeding import rng
from socialnav_lib.sim import Kind, ScenarioConfig, Simulator, WorldConfig

N_PEDS = 7
GOAL_RATIO = 20.0


def crossing_scene(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Starts (7, 2), goals (7, 2), speeds (7,): pedestrians crossing left<->right and diagonally."""
    g = rng(seed, "bench_sim")
    ys = np.linspace(1.5, 8.5, N_PEDS)
    left = np.arange(N_PEDS) % 2 == 0
    starts = np.stack([np.where(left, 3.0, 19.0), ys], axis=1) + g.normal(0, 0.2, (N_PEDS, 2))
    goals = np.stack([np.where(left, 19.0, 3.0), ys[::-1]], axis=1) + g.normal(0, 0.2, (N_PEDS, 2))
    return starts, goals, g.uniform(0.8, 1.3, N_PEDS)


def scene_config(seed: int) -> ScenarioConfig:
    starts, goals, speeds = crossing_scene(seed)
    return ScenarioConfig(
        scenario=1,
        ped_kind=[Kind.WALKING] * N_PEDS,
        ped_start=starts,
        ped_goal=goals,
        ped_speed=speeds,
        ped_group=[-1] * N_PEDS,
        robot_start=[2.0, 5.0],
        robot_heading=0.0,
        robot_goal=[20.0, 5.0],
        seed=seed,
    )


def bench_ours(world: WorldConfig, n_envs: int, n_steps: int) -> float:
    """Env-steps per second of Simulator.step on n_envs environments."""
    sim = Simulator(world, [scene_config(s) for s in range(n_envs)])
    state = sim.reset()
    cmd = np.tile([0.6, 0.0], (n_envs, 1))
    state = sim.step(state, cmd)  # warm-up
    start = time.perf_counter()
    for _ in range(n_steps):
        state = sim.step(state, cmd)
    return n_envs * n_steps / (time.perf_counter() - start)


def bench_pysocialforce(world: WorldConfig, n_scenes: int, n_steps: int) -> float:
    """Env-steps per second of PySocialForce, one scene at a time, same sub-steps and walls."""
    import pysocialforce

    logging.getLogger().setLevel(logging.WARNING)  # it configures verbose logging on import
    toml = (
        "[scene]\nenable_group = false\n"
        f"step_width = {world.h}\nagent_radius = {world.ped_radius}\n"
        f"max_speed_multiplier = {world.speed_cap_factor}\ntau = {world.tau}\n"
    )
    with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as f:
        f.write(toml)
    x0, y0, x1, y1 = world.hall
    walls = [[x0, x1, y0, y0], [x0, x1, y1, y1], [x0, x0, y0, y1], [x1, x1, y0, y1]]

    def make(seed: int):
        starts, goals, speeds = crossing_scene(seed)
        state = np.zeros((N_PEDS + 1, 6))  # x, y, vx, vy, gx, gy; the robot is the last row
        state[:N_PEDS, 0:2], state[:N_PEDS, 4:6] = starts, goals
        direction = (goals - starts) / np.linalg.norm(goals - starts, axis=1, keepdims=True)
        state[:N_PEDS, 2:4] = direction * speeds[:, None]  # PySocialForce's v0 = initial speed
        state[N_PEDS] = (2.0, 5.0, 0.6, 0.0, 20.0, 5.0)
        return pysocialforce.Simulator(state, obstacles=walls, config_file=f.name)

    try:
        make(0).step(world.substeps)  # warm-up (numba compilation)
        start = time.perf_counter()
        for seed in range(n_scenes):
            sim = make(seed)
            for _ in range(n_steps):
                sim.step(world.substeps)
        elapsed = time.perf_counter() - start
    finally:
        os.unlink(f.name)
    return n_scenes * n_steps / elapsed


def main(argv: list[str] | None = None) -> float:
    """Print both rates and their ratio; return the ratio."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=160, help="environments stepped together")
    parser.add_argument("--steps", type=int, default=600, help="control steps (0.1 s each)")
    parser.add_argument("--psf-scenes", type=int, default=4, help="PySocialForce scenes timed")
    parser.add_argument("--psf-steps", type=int, default=150, help="PySocialForce steps per scene")
    args = parser.parse_args(argv)
    world = WorldConfig()
    ours = bench_ours(world, args.envs, args.steps)
    print(
        f"socialnav_lib.sim : {args.envs} envs x {args.steps} steps, {N_PEDS} peds + robot, "
        f"{world.substeps} substeps: {ours:,.0f} env-steps/s"
    )
    theirs = bench_pysocialforce(world, args.psf_scenes, args.psf_steps)
    print(
        f"pysocialforce     : {args.psf_scenes} scenes x {args.psf_steps} steps timed, one scene "
        f"at a time (rate per env-step, i.e. scaled to the same work): {theirs:,.1f} env-steps/s"
    )
    ratio = ours / theirs
    verdict = "met" if ratio >= GOAL_RATIO else "NOT met"
    print(f"ratio             : {ratio:,.0f}x (goal >= {GOAL_RATIO:.0f}x: {verdict})")
    return ratio


if __name__ == "__main__":
    main()
