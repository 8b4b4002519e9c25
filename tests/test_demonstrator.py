"""The demonstrator on hand-built situations: clearance, groups, overtaking, yielding; styles;
and invariants (same seed same episode, independent of the other environments of a batch)."""

from __future__ import annotations

import numpy as np
import pytest

from socialnav_lib.demos.demonstrator import Demonstrator, DemonstratorConfig, draw_style
from socialnav_lib.world.metrics import episode_metrics
from socialnav_lib.world.rollout import rollout
from socialnav_lib.world.sim import Kind, ScenarioConfig, WorldConfig

WORLD = WorldConfig()
R_PED = WORLD.ped_radius


def _config(kinds, starts, goals, speeds, groups, start, goal, seed):
    return ScenarioConfig(
        scenario=1,
        ped_kind=np.array(kinds),
        ped_start=np.array(starts, dtype=float),
        ped_goal=np.array(goals, dtype=float),
        ped_speed=np.array(speeds, dtype=float),
        ped_group=np.array(groups),
        robot_start=np.array(start, dtype=float),
        robot_heading=0.0,
        robot_goal=np.array(goal, dtype=float),
        seed=seed,
    )


S, C, W = int(Kind.STANDING), int(Kind.CONVERSATIONAL), int(Kind.WALKING)
CASES = {
    # one person standing on the route, 5 m ahead
    "standing": _config([S], [(7.0, 5.0)], [(7.0, 5.0)], [0.0], [-1], (2, 5), (13, 5), 11),
    # a pair talking across the route (1 m apart, the route between them)
    "pair": _config(
        [C, C],
        [(7.0, 5.5), (7.0, 4.5)],
        [(7.0, 5.5), (7.0, 4.5)],
        [0, 0],
        [0, 0],
        (2, 5),
        (13, 5),
        12,
    ),
    # three on a circle of radius 0.6 m around a point of the route
    "circle": _config(
        [C, C, C],
        [(7.0, 5.6), (6.48, 4.7), (7.52, 4.7)],
        [(7.0, 5.6), (6.48, 4.7), (7.52, 4.7)],
        [0, 0, 0],
        [0, 0, 0],
        (2, 5),
        (13, 5),
        13,
    ),
    # a slow walker (0.35 m/s) 3 m ahead on the route, going the same way
    "slow": _config([W], [(5.0, 5.0)], [(21.0, 5.0)], [0.35], [-1], (2, 5), (16, 5), 14),
    # a walker crossing the route at x = 9, timed to meet a robot that drives straight
    "crossing": _config([W], [(9.0, 1.0)], [(9.0, 9.0)], [0.65], [-1], (5, 5), (15, 5), 15),
}


@pytest.fixture(scope="module")
def episodes():
    """One batched rollout of all hand-built cases."""
    records = rollout(WORLD, list(CASES.values()), Demonstrator(), time_limit=40.0, progress=False)
    return dict(zip(CASES, records, strict=True))


def _d(rec):
    """(T, N) d_k(t) = centre distance - r_ped, as the metrics measure it."""
    return np.linalg.norm(rec.robot_pose[:, None, :2] - rec.ped_pos, axis=-1) - R_PED


def test_every_case_reaches_its_goal_without_collision(episodes):
    for name, rec in episodes.items():
        m = episode_metrics(rec)
        assert m["success"] == 1.0, name
        assert m["collisions"] == 0 and m["izic"] == 0, name


def test_passes_a_standing_person_with_more_than_personal_clearance(episodes):
    rec = episodes["standing"]
    assert _d(rec).min() > 1.2
    assert np.abs(rec.robot_pose[:, 1] - 5.0).max() > 1.2  # it went around, not through


@pytest.mark.parametrize("name", ["pair", "circle"])
def test_never_passes_between_members_of_a_conversational_group(episodes, name):
    rec = episodes[name]
    members = CASES[name].ped_start
    centre = members.mean(axis=0)
    radius = np.linalg.norm(members - centre, axis=1).max()
    to_centre = np.linalg.norm(rec.robot_pose[:, :2] - centre, axis=1)
    assert to_centre.min() > radius + R_PED + WORLD.robot_radius  # never inside the circle
    # where the robot is level with the group (|x - x_c| < radius) it is above or below all of it
    level = np.abs(rec.robot_pose[:, 0] - centre[0]) < radius
    assert level.any()
    y = rec.robot_pose[level, 1]
    assert np.all(y > members[:, 1].max() + 0.45) or np.all(y < members[:, 1].min() - 0.45)


def test_overtakes_a_slower_walker_instead_of_trailing(episodes):
    rec = episodes["slow"]
    ahead = rec.robot_pose[:, 0] > rec.ped_pos[:, 0, 0] + 1.0
    assert ahead.any()  # it got ahead of the walker before reaching its goal
    # trailing at 0.35 m/s would take (16 - 0.75 - 2) / 0.35 = 38 s
    assert rec.t[-1] < 30.0


def test_yields_to_a_crossing_walker(episodes):
    rec = episodes["crossing"]
    rel = rec.robot_pose[:, :2] - rec.ped_pos[:, 0]  # (T, 2) robot relative to the walker
    heading = (
        rec.ped_vel[:, 0] / np.maximum(np.linalg.norm(rec.ped_vel[:, 0], axis=1), 1e-9)[:, None]
    )
    in_front = np.einsum("tc,tc->t", rel, heading) > 0
    assert not np.any(in_front & (_d(rec)[:, 0] < 1.0))  # never cuts in front within 1 m
    # the encounter was real (a robot driving straight at 0.6-0.75 m/s reaches x = 9 when the
    # walker crosses y = 5, at about 6.5 s) and the robot gave way: it deviated or slowed
    assert _d(rec)[:, 0].min() < 2.0
    assert np.abs(rec.robot_pose[:, 1] - 5.0).max() > 0.5 or rec.robot_vel[20:, 0].min() < 0.3


def test_styles_are_seeded_and_vary():
    cfg = DemonstratorConfig()
    assert draw_style(7, cfg) == draw_style(7, cfg)
    styles = [draw_style(seed, cfg) for seed in range(10)]
    speeds = [s.preferred_speed for s in styles]
    assert len(set(speeds)) == 10 and cfg.speed_range[0] <= min(speeds) <= max(speeds) <= 0.8
    comforts = [s.comfort_distance for s in styles]
    assert min(comforts) >= cfg.comfort_range[0] and max(comforts) <= cfg.comfort_range[1]
    assert {s.passing_side for s in styles} == {-1, 1}


def test_episode_info_is_the_style(episodes):
    rec = episodes["standing"]
    assert rec.method == "Demonstrations"
    assert (
        rec.info["style"]["preferred_speed"] == draw_style(11, DemonstratorConfig()).preferred_speed
    )


def test_same_seed_same_episode_whatever_the_batch(episodes):
    alone = rollout(WORLD, [CASES["pair"]], Demonstrator(), time_limit=40.0, progress=False)[0]
    batched = episodes["pair"]
    for name in ("t", "robot_pose", "robot_vel", "ped_pos", "ped_vel"):
        np.testing.assert_array_equal(getattr(alone, name), getattr(batched, name), err_msg=name)


def test_a_demonstration_ends_standing_on_its_goal_for_the_hold_time():
    from socialnav_lib.demos.dataset import Dataset, DemoConfig, generator_config, split_indices
    from socialnav_lib.world.rollout import Ending

    cfg = DemoConfig(hold_time=2.0)
    assert cfg.ending == Ending(radius=0.1, at_rest=True, hold=2.0)
    configs = [CASES["standing"], CASES["slow"], CASES["crossing"]]
    records = rollout(WORLD, configs, Demonstrator(), time_limit=40.0, progress=False,
                      ending=cfg.ending)  # fmt: skip
    hold_steps = round(cfg.hold_time / WORLD.dt)
    for rec in records:
        i = cfg.ending.arrival_index(rec)
        assert i is not None and len(rec.t) == i + hold_steps + 1
        last = rec.robot_pose[i:, :2]  # the arrival and the hold
        assert np.all(np.linalg.norm(last - rec.robot_goal, axis=1) <= 0.1)
        assert np.all(rec.robot_vel[i:] == 0.0)
        assert np.any(rec.robot_vel[i - 1] != 0.0)  # it drove onto the goal, then stopped
        m = episode_metrics(rec)  # scored as before: success at the 0.75 m circle
        assert m["success"] == 1.0 and m["navigation_time"] < rec.t[i]
    # the cut of a shorter hold keeps the arrival and hold seconds after it
    dataset = Dataset(
        records * 3, split_indices(records * 3, (1, 1, 1)), generator_config(cfg, WORLD)
    )
    for hold in (0.0, 1.0, 2.0):
        for rec, cut in zip(dataset.records, dataset.with_hold(hold), strict=True):
            i = cfg.ending.arrival_index(rec)
            assert len(cut.t) == i + round(hold / WORLD.dt) + 1
            np.testing.assert_array_equal(cut.robot_pose, rec.robot_pose[: len(cut.t)])
    with pytest.raises(ValueError, match="recorded hold time"):
        dataset.with_hold(2.5)
