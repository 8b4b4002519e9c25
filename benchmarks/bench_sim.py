"""Simulator throughput: our batched numpy Social Force vs PySocialForce one scene at a time.

The same scenes on both sides: N agents, the robot and N - 1 walking pedestrians, each starting
at a random place of a 0.6 m lattice over the 22 x 10 m hall and walking to the mirror image of
its start across the hall's middle (so two crowds cross head-on), with the four walls and
``substeps`` force evaluations per 0.1 s control step. PySocialForce has no kinematic robot, so
there the robot is an N-th pedestrian walking to its goal; its walls are line obstacles; its
scenes are the first ``--psf-scenes`` of ours (same starts, goals and speeds). It is timed on
fewer scenes and steps (it is slow) and its rate is per env-step, so both rates count the same
unit of work. Both run on one thread (``--threads``).

Run: python benchmarks/bench_sim.py [--agents 8 --envs 160 --steps 600 --psf-scenes 4
     --psf-steps 150]   (the sweep over crowd sizes: benchmarks/bench_scaling.py)
"""

from __future__ import annotations

import argparse
import logging
import os
import tempfile

import numpy as np
from timing import median_seconds, threads

from socialnav_lib.core.seeding import rng
from socialnav_lib.world.paper_layouts import ROBOT_GOAL, ROBOT_START
from socialnav_lib.world.sim import Kind, ScenarioConfig, Simulator, WorldConfig

LATTICE = 0.6
"""Spacing of the start lattice [m]."""
JITTER = 0.09
"""Uniform jitter of each start [m]: lattice neighbours stay >= 0.6 - 2 * 0.09 = 0.42 m apart,
more than two body radii (0.4 m)."""
MARGIN = 1.0
"""The lattice keeps this far from the walls and from the robot's start [m]."""
ROBOT_SPEED = 0.6
"""The robot's command (and PySocialForce robot's initial speed) [m/s]."""
GOAL_RATIO = 20.0
"""Least ratio asked for at 8 agents, the paper's largest crowd (at 256: bench_scaling.py)."""


def crowd_scene(n_peds: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Starts (n, 2), goals (n, 2) [m] and desired speeds (n,) [m/s] of ``n_peds`` walkers.

    Starts are distinct random lattice places (``LATTICE``, within ``MARGIN`` of the walls, at
    least ``MARGIN`` from the robot's start) plus U(-JITTER, JITTER) jitter; goals are the starts
    mirrored across x = 11 m plus N(0, 0.2^2) noise, kept in the hall; speeds U(0.8, 1.3).
    """
    x0, y0, x1, y1 = WorldConfig().hall
    xs = np.arange(x0 + MARGIN, x1 - MARGIN + 1e-9, LATTICE)
    ys = np.arange(y0 + MARGIN, y1 - MARGIN + 1e-9, LATTICE)
    places = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)  # (P, 2)
    places = places[np.linalg.norm(places - ROBOT_START, axis=1) >= MARGIN]
    if not 0 <= n_peds <= len(places):
        raise ValueError(f"n_peds: expected 0..{len(places)} (lattice places), got {n_peds}")
    g = rng(seed, "bench_sim")
    starts = places[g.choice(len(places), n_peds, replace=False)]
    starts = starts + g.uniform(-JITTER, JITTER, starts.shape)
    goals = np.stack([x0 + x1 - starts[:, 0], starts[:, 1]], axis=1) + g.normal(
        0, 0.2, starts.shape
    )
    goals = np.clip(goals, [x0 + 0.5, y0 + 0.5], [x1 - 0.5, y1 - 0.5])
    return starts, goals, g.uniform(0.8, 1.3, n_peds)


def scene_config(n_agents: int, seed: int) -> ScenarioConfig:
    """The scene of ``seed`` with ``n_agents`` agents (the robot and n_agents - 1 walkers)."""
    n = n_agents - 1
    starts, goals, speeds = crowd_scene(n, seed)
    return ScenarioConfig(
        scenario=1,
        ped_kind=[Kind.WALKING] * n,
        ped_start=starts,
        ped_goal=goals,
        ped_speed=speeds,
        ped_group=[-1] * n,
        robot_start=ROBOT_START,
        robot_heading=0.0,
        robot_goal=ROBOT_GOAL,
        seed=seed,
    )


def world_for(n_agents: int) -> WorldConfig:
    """The default world with one pedestrian slot per walker."""
    return WorldConfig(n_max=max(1, n_agents - 1))


def bench_ours(n_agents: int, n_envs: int, n_steps: int, repeats: int = 1) -> tuple[float, float]:
    """Env-steps per second (wall, CPU) of ``Simulator.step`` on ``n_envs`` scenes stepped
    together, ``n_steps`` steps a timing, median of ``repeats``."""
    sim = Simulator(world_for(n_agents), [scene_config(n_agents, s) for s in range(n_envs)])
    box = [sim.reset()]
    cmd = np.tile([ROBOT_SPEED, 0.0], (n_envs, 1))

    def run(steps: int = n_steps) -> None:
        for _ in range(steps):
            box[0] = sim.step(box[0], cmd)

    run(1)  # warm-up
    wall, cpu = median_seconds(run, repeats, warmup=0)
    return n_envs * n_steps / wall, n_envs * n_steps / cpu


def import_pysocialforce():
    """The ``pysocialforce`` module, imported without its logging set-up: on import it sets the
    root logger to DEBUG with a console handler (matplotlib, which it imports, then prints DEBUG
    lines) and a ``file.log`` handler in the working directory. The import runs in a temporary
    directory with matplotlib's and numba's loggers at WARNING; afterwards the root logger has
    its level and handlers back."""
    root = logging.getLogger()
    level, handlers = root.level, list(root.handlers)
    quiet = [logging.getLogger(name) for name in ("matplotlib", "numba")]
    levels = [q.level for q in quiet]
    cwd = os.getcwd()
    with tempfile.TemporaryDirectory() as tmp:
        try:
            for q in quiet:
                q.setLevel(logging.WARNING)
            os.chdir(tmp)  # its file.log goes here
            import pysocialforce
        finally:
            os.chdir(cwd)
            for h in [h for h in root.handlers if h not in handlers]:
                root.removeHandler(h)
                h.close()
            root.setLevel(level)
            for q, lv in zip(quiet, levels, strict=True):
                q.setLevel(lv)
    return pysocialforce


def bench_pysocialforce(
    n_agents: int, n_scenes: int, n_steps: int, repeats: int = 1
) -> tuple[float, float]:
    """Env-steps per second (wall, CPU) of PySocialForce on the first ``n_scenes`` scenes, one
    at a time, with the same sub-steps, radii, relaxation time, speed cap and walls."""
    pysocialforce = import_pysocialforce()
    world = world_for(n_agents)
    toml = (
        "[scene]\nenable_group = false\n"
        f"step_width = {world.h}\nagent_radius = {world.ped_radius}\n"
        f"max_speed_multiplier = {world.speed_cap_factor}\ntau = {world.tau}\n"
    )
    x0, y0, x1, y1 = world.hall
    walls = [[x0, x1, y0, y0], [x0, x1, y1, y1], [x0, x0, y0, y1], [x1, x1, y0, y1]]

    def make(seed: int, config_file: str):
        c = scene_config(n_agents, seed)
        n = c.n_peds
        state = np.zeros((n + 1, 6))  # x, y, vx, vy, gx, gy; the robot is the last row
        state[:n, 0:2], state[:n, 4:6] = c.ped_start, c.ped_goal
        direction = (c.ped_goal - c.ped_start) / np.linalg.norm(
            c.ped_goal - c.ped_start, axis=1, keepdims=True
        )
        state[:n, 2:4] = direction * c.ped_speed[:, None]  # PySocialForce's v0 = initial speed
        state[n] = (*c.robot_start, ROBOT_SPEED, 0.0, *c.robot_goal)
        return pysocialforce.Simulator(state, obstacles=walls, config_file=config_file)

    with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as f:
        f.write(toml)
    try:
        make(0, f.name).step(world.substeps)  # warm-up (numba compilation)
        sims = [make(seed, f.name) for seed in range(n_scenes)]
    finally:
        os.unlink(f.name)

    def run() -> None:
        for sim in sims:
            for _ in range(n_steps):
                sim.step(world.substeps)

    wall, cpu = median_seconds(run, repeats, warmup=0)
    return n_scenes * n_steps / wall, n_scenes * n_steps / cpu


def main(argv: list[str] | None = None) -> float:
    """Print both rates and their ratio; return the wall-clock ratio."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agents", type=int, default=8, help="robot + pedestrians per scene")
    parser.add_argument("--envs", type=int, default=160, help="environments stepped together")
    parser.add_argument("--steps", type=int, default=600, help="control steps (0.1 s each)")
    parser.add_argument("--psf-scenes", type=int, default=4, help="PySocialForce scenes timed")
    parser.add_argument("--psf-steps", type=int, default=150, help="PySocialForce steps per scene")
    parser.add_argument("--threads", type=int, default=1, help="threads (0: the libraries' own)")
    args = parser.parse_args(argv)
    n, world = args.agents, world_for(args.agents)
    with threads(args.threads):
        ours = bench_ours(n, args.envs, args.steps)
        theirs = bench_pysocialforce(n, args.psf_scenes, args.psf_steps)
    print(
        f"socialnav_lib.world.sim : {args.envs} envs x {args.steps} steps, {n - 1} peds + robot, "
        f"{world.substeps} substeps: {ours[0]:,.0f} env-steps/s (CPU time: {ours[1]:,.0f})"
    )
    print(
        f"pysocialforce     : {args.psf_scenes} scenes x {args.psf_steps} steps timed, one scene "
        f"at a time (rate per env-step, i.e. scaled to the same work): {theirs[0]:,.1f} "
        f"env-steps/s (CPU time: {theirs[1]:,.1f})"
    )
    ratio = ours[0] / theirs[0]
    goal = ""
    if n == 8:
        goal = f", goal >= {GOAL_RATIO:.0f}x: {'met' if ratio >= GOAL_RATIO else 'NOT met'}"
    print(f"ratio             : {ratio:,.0f}x (CPU time: {ours[1] / theirs[1]:,.0f}x{goal})")
    return ratio


if __name__ == "__main__":
    main()
