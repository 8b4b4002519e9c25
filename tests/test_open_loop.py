"""The open-loop check: a CNMP trained on demonstrations that stop on their goal ends its mean
path within the success radius; one trained to stop short of it is caught."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from socialnav_lib.demos.demonstrator import Demonstrator
from socialnav_lib.demos.embedding_store import raw_crowd_states
from socialnav_lib.demos.graphs import SIM_CENTRE, SIM_SCALE
from socialnav_lib.experiments.open_loop import FRACTIONS, mean_path_check, open_loop_summary
from socialnav_lib.experiments.training import demo_trajectories
from socialnav_lib.methods.cnmp.model import CNMPConfig, train_cnmp
from socialnav_lib.world.rollout import Ending, rollout
from socialnav_lib.world.sim import Kind, ScenarioConfig, WorldConfig

WORLD = WorldConfig()
ENDING = Ending(radius=0.1, at_rest=True, hold=3.0)
torch.set_num_threads(1)  # tiny models: threads only add contention on a shared 2-core machine


def _config(goal_x: float, seed: int) -> ScenarioConfig:
    """A short route with one person standing on it (the robot passes them)."""
    return ScenarioConfig(
        scenario=1,
        ped_kind=np.array([int(Kind.STANDING)]),
        ped_start=np.array([[5.5, 5.0]]),
        ped_goal=np.array([[5.5, 5.0]]),
        ped_speed=np.array([0.0]),
        ped_group=np.array([-1]),
        robot_start=np.array([2.0, 5.0]),
        robot_heading=0.0,
        robot_goal=np.array([goal_x, 5.0]),
        seed=seed,
    )


@pytest.fixture(scope="module")
def demos():
    configs = [_config(9.0, 1), _config(9.5, 2)]
    return rollout(WORLD, configs, Demonstrator(), time_limit=30.0, progress=False, ending=ENDING)


def _train(records, iterations=2000):
    zs = raw_crowd_states(records, WORLD.n_max)
    trajs = demo_trajectories(records, zs)
    cfg = CNMPConfig(
        hidden=64,
        n_max_obs=3,
        n_targets=16,
        batch_size=16,
        lr=2e-3,
        iterations=iterations,
        eval_every=iterations,
        frame="absolute",
        lr_decay=True,
    )  # fmt: skip  (whole mean paths, in the paper's frame; the cosine decay: with the rate
    # held constant the path's end depended on the seed, 0.1 to 0.8 m for seeds 0-3)
    model, _ = train_cnmp(cfg, trajs, None, seed=0, progress=False)
    return model, zs


def test_a_trained_model_mean_path_ends_within_the_success_radius(demos):
    model, zs = _train(demos)
    rows = mean_path_check(model, demos, zs, ENDING, SIM_CENTRE, SIM_SCALE)
    assert len(rows) == len(demos) * len(FRACTIONS)
    for r in rows:
        assert r["within"] and r["end"] < 0.75, r
        assert r["closest"] <= r["end"] + 1e-9
    s = open_loop_summary({0: rows})
    assert s["n_demos"] == 2 and s["per_scenario"]["1"]["0.8"]["within"] == 100.0


def test_demonstrations_cut_on_the_success_circle_are_caught(demos):
    # the old data: each demonstration ends at its first step within 0.75 m of the goal
    short = []
    for rec in demos:
        d = np.linalg.norm(rec.robot_pose[:, :2] - rec.robot_goal, axis=1)
        short.append(rec.head(int(np.argmax(d <= 0.75)) + 1))
    model, zs = _train(short)
    rows = mean_path_check(model, short, zs, ENDING, SIM_CENTRE, SIM_SCALE)
    assert np.mean([r["after"] for r in rows]) > 0.75  # the mean drives on past the goal
