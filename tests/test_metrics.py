"""Metrics on hand-made trajectories with hand-computed answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from socialnav_lib.world import metrics
from socialnav_lib.world.records import EpisodeRecord, Thresholds

DT = 0.1


def make_record(robot_xy, ped_xy, present=None, goal=(100.0, 0.0), thresholds=None):
    """Record with robot positions (T, 2) and pedestrian positions (T, N, 2)."""
    robot_xy = np.asarray(robot_xy, dtype=float)
    ped_xy = np.asarray(ped_xy, dtype=float).reshape(len(robot_xy), -1, 2)
    T, N = ped_xy.shape[:2]
    if present is None:
        present = np.ones((T, N), dtype=bool)
    pose = np.concatenate([robot_xy, np.zeros((T, 1))], axis=1)
    return EpisodeRecord(
        t=DT * np.arange(T),
        robot_pose=pose,
        robot_vel=np.zeros((T, 2)),
        ped_pos=ped_xy,
        ped_vel=np.zeros((T, N, 2)),
        ped_present=np.asarray(present, dtype=bool),
        ped_kind=np.zeros(N, dtype=int),
        robot_goal=np.asarray(goal, dtype=float),
        scenario=1,
        n_peds=N,
        seed=0,
        method="test",
        thresholds=thresholds or Thresholds(),
    )


def robot_at_distances(d_values, r_ped=0.2):
    """Robot on the x axis such that d = |p_r - p_ped| - r_ped takes ``d_values``; ped at origin."""
    x = np.asarray(d_values, dtype=float) + r_ped
    robot = np.stack([x, np.zeros_like(x)], axis=1)
    return robot, np.zeros((len(x), 1, 2))


def test_izic_counts_each_entry_once():
    # in and out of 0.45 m twice: two entries, however long each stay inside lasts
    robot, ped = robot_at_distances([1.0, 0.4, 0.3, 0.4, 1.0, 0.44, 0.5, 2.0])
    rec = make_record(robot, ped)
    assert metrics.izic(rec) == 2
    # PZIC (1.2 m): inside from step 0 to step 7 is one stay (starts inside)
    assert metrics.pzic(rec) == 1


def test_entry_requires_crossing_from_at_or_above_threshold():
    # exactly 0.45 is outside (d < threshold is inside)
    robot, ped = robot_at_distances([0.45, 0.45, 0.449, 0.45])
    assert metrics.izic(make_record(robot, ped)) == 1


def test_pedestrian_starting_inside_counts_once():
    robot, ped = robot_at_distances([0.1, 0.2, 0.3, 0.35, 2.0])
    rec = make_record(robot, ped)
    assert metrics.izic(rec) == 1
    assert metrics.collisions(rec) == 1  # 0.1, 0.2 < 0.25, then out


def test_absent_pedestrian_inside_does_not_count():
    robot, ped = robot_at_distances([0.1, 0.1, 0.1, 2.0])
    rec = make_record(robot, ped, present=np.zeros((4, 1), dtype=bool))
    assert metrics.izic(rec) == 0
    assert metrics.collisions(rec) == 0
    assert math.isnan(metrics.mdtp(rec))  # nobody present: no MDTP


def test_pedestrian_appearing_inside_counts_once_per_appearance():
    robot, ped = robot_at_distances([0.3, 0.3, 0.3, 0.3, 0.3, 0.3])
    present = np.array([False, True, True, False, True, True])[:, None]
    rec = make_record(robot, ped, present=present)
    assert metrics.izic(rec) == 2  # appears inside at step 1 and again at step 4
    assert metrics.mdtp(rec) == pytest.approx(0.3)


def test_entries_sum_over_pedestrians():
    # two pedestrians at (0, 0) and (10, 0); the robot passes both along the x axis
    x = np.arange(-1.0, 11.01, 0.5)
    robot = np.stack([x, np.zeros_like(x)], axis=1)
    ped = np.broadcast_to(np.array([[0.0, 0.0], [10.0, 0.0]]), (len(x), 2, 2))
    rec = make_record(robot, ped)
    assert metrics.izic(rec) == 2
    assert metrics.collisions(rec) == 2
    assert metrics.pzic(rec) == 2
    assert metrics.mdtp(rec) == pytest.approx(-0.2)  # robot centre on a pedestrian centre


def test_mdtp_exact_over_time_and_pedestrians():
    robot = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    ped = np.array(
        [
            [[3.0, 4.0], [0.0, 9.0]],  # dist 5.0 and 9.0
            [[1.0, 1.7], [1.0, 3.0]],  # dist 1.7 and 3.0
            [[2.0, 2.5], [6.0, 3.0]],  # dist 2.5 and 5.0
        ]
    )
    rec = make_record(robot, ped)
    assert metrics.mdtp(rec) == pytest.approx(1.7 - 0.2)


def test_mdtp_ignores_absent_steps():
    robot = np.zeros((3, 2))
    ped = np.array([[[0.5, 0.0]], [[3.0, 0.0]], [[2.0, 0.0]]])
    present = np.array([[False], [True], [True]])
    assert metrics.mdtp(make_record(robot, ped, present=present)) == pytest.approx(1.8)


@pytest.mark.parametrize(("gap", "expected"), [(0.74, True), (0.76, False)])
def test_success_at_goal_tolerance(gap, expected):
    robot = np.array([[0.0, 0.0], [5.0, 0.0], [10.0 - gap, 0.0]])
    rec = make_record(robot, np.full((3, 1, 2), 50.0), goal=(10.0, 0.0))
    assert metrics.success(rec) is expected
    nav = metrics.navigation_time(rec)
    assert nav == pytest.approx(0.2) if expected else math.isnan(nav)


def test_success_needs_time_limit():
    robot = np.array([[0.0, 0.0], [5.0, 0.0], [10.0, 0.0]])
    th = Thresholds(time_limit=0.15)  # arrival at t = 0.2 s is too late
    rec = make_record(robot, np.full((3, 1, 2), 50.0), goal=(10.0, 0.0), thresholds=th)
    assert not metrics.success(rec)
    assert math.isnan(metrics.navigation_time(rec))


def test_navigation_time_first_arrival_and_metrics_stop_there():
    # robot reaches the goal at step 4 (t = 0.4 s), then drives on through a pedestrian
    x = np.array([0.0, 1.0, 2.0, 3.0, 3.5, 4.0, 5.0, 6.0])
    robot = np.stack([x, np.zeros_like(x)], axis=1)
    ped = np.broadcast_to(np.array([6.0, 0.0]), (len(x), 1, 2))
    rec = make_record(robot, ped, goal=(4.0, 0.0))
    assert metrics.navigation_time(rec) == pytest.approx(0.4)
    assert metrics.collisions(rec) == 0  # the collision at x = 6 is after the episode's end
    assert metrics.mdtp(rec) == pytest.approx(2.5 - 0.2)
    assert metrics.path_length(rec) == pytest.approx(3.5)


def test_personal_zone_time():
    # inside 1.2 m at steps 1, 2, 3 (each 0.1 s); step 5 is the last step and contributes 0
    robot, ped = robot_at_distances([2.0, 1.0, 0.5, 1.1, 1.5, 1.0])
    assert metrics.personal_zone_time(make_record(robot, ped)) == pytest.approx(0.3)


def test_episode_metrics_keys_and_consistency():
    robot, ped = robot_at_distances([1.0, 0.4, 0.3, 0.4, 1.0, 0.44, 0.5, 2.0])
    rec = make_record(robot, ped)
    m = metrics.episode_metrics(rec)
    assert tuple(m) == metrics.METRIC_KEYS
    assert m["izic"] == metrics.izic(rec)
    assert m["pzic"] == metrics.pzic(rec)
    assert m["mdtp"] == metrics.mdtp(rec)
    assert m["collisions"] == metrics.collisions(rec)
    assert m["success"] == 0.0 and math.isnan(m["navigation_time"])


def test_aggregate_means_success_percent_and_nav_time_over_successes():
    goal = (10.0, 0.0)
    far = np.full((3, 1, 2), 50.0)
    ok1 = make_record([[0, 0], [5, 0], [10, 0]], far, goal=goal)  # arrives at 0.2 s
    ok2 = make_record([[0, 0], [9.5, 0], [9.5, 0]], far, goal=goal)  # arrives at 0.1 s
    fail = make_record([[0, 0], [1, 0], [2, 0]], far, goal=goal)
    agg = metrics.aggregate([ok1, ok2, fail])
    assert agg["success"] == pytest.approx(200.0 / 3.0)
    assert agg["navigation_time"] == pytest.approx(0.15)
    assert agg["path_length"] == pytest.approx((10.0 + 9.5 + 2.0) / 3.0)
    assert agg["n_episodes"] == 3.0
    by = metrics.aggregate_by([ok1, ok2, fail], "scenario")
    assert list(by) == [1] and by[1]["success"] == agg["success"]
    with pytest.raises(ValueError, match="empty"):
        metrics.aggregate([])


def test_a_rollout_keeps_its_episode_rows_and_a_summary_of_them_equals_one_of_the_records(
    tmp_path,
):
    from dataclasses import replace

    goal = (10.0, 0.0)
    near = np.array([[[1.0, 0.5]], [[5.0, 0.5]], [[9.0, 0.5]]])  # a pedestrian along the way
    recs = [
        make_record([[0, 0], [5, 0], [10, 0]], near, goal=goal),
        replace(make_record([[0, 0], [1, 0], [2, 0]], near, goal=goal), scenario=2, seed=7),
    ]
    metrics.save_rollout(tmp_path, recs)
    rows = metrics.rollout_rows(tmp_path)
    assert [(r["scenario"], r["seed"]) for r in rows] == [(1, 0), (2, 7)]
    np.testing.assert_equal(metrics.aggregate_rows(rows), metrics.aggregate(recs))  # nan == nan
    np.testing.assert_equal(metrics.aggregate_rows_by(rows), metrics.aggregate_by(recs))
    (tmp_path / metrics.ROWS_FILE).unlink()  # an artefact without rows: computed from records
    np.testing.assert_equal(metrics.rollout_rows(tmp_path), rows)
    (tmp_path / metrics.ROWS_FILE).write_text('[{"izic": 0.0}]')
    with pytest.raises(ValueError, match="episode_metrics.json: expected a list of episode rows"):
        metrics.rollout_rows(tmp_path)
    with pytest.raises(ValueError, match="no episodes"):
        metrics.aggregate_rows([])


def test_episode_metrics_are_computed_once_per_record_and_handed_out_as_copies():
    rec = make_record([[0, 0], [1, 0], [2, 0]], np.full((3, 1, 2), 50.0))
    first = metrics.episode_metrics(rec)
    first["izic"] = 99.0  # the caller's copy
    assert metrics.episode_metrics(rec)["izic"] == 0.0
    moved = make_record([[0, 0], [1, 0], [2, 0]], np.full((3, 1, 2), 3.0))  # another record
    assert metrics.episode_metrics(moved)["mdtp"] < metrics.episode_metrics(rec)["mdtp"]


def test_closest_goal_approach_stops_at_the_episode_end():
    robot = np.array([[0.0, 1.0], [3.0, 1.0], [5.0, 0.5], [8.0, 0.0]])  # goal (5, 0)
    peds = np.full((4, 1, 2), 50.0)
    rec = make_record(robot, peds, goal=(5.0, 0.0))
    assert metrics.closest_goal_approach(rec) == pytest.approx(0.5)  # arrives at step 2
    late = make_record(robot, peds, goal=(8.0, 0.0), thresholds=Thresholds(time_limit=0.25))
    assert metrics.closest_goal_approach(late) == pytest.approx(math.hypot(3.0, 0.5))


def test_episode_without_a_present_pedestrian_has_no_mdtp_and_is_left_out_of_the_mean():
    robot = np.zeros((3, 2))
    ped = np.array([[[0.5, 0.0]], [[3.0, 0.0]], [[2.0, 0.0]]])
    alone = make_record(robot, ped, present=np.zeros((3, 1), dtype=bool))
    assert math.isnan(metrics.mdtp(alone))
    assert math.isnan(metrics.episode_metrics(alone)["mdtp"])
    crowded = make_record(robot, ped)  # MDTP 0.5 - 0.2 = 0.3 m
    agg = metrics.aggregate([crowded, alone, crowded])
    assert agg["mdtp"] == pytest.approx(0.3)  # finite: the mean of the two that have one
    assert agg["n_mdtp_undefined"] == 1.0
    assert "n_mdtp_undefined" not in metrics.aggregate([crowded, crowded])
    only_alone = metrics.aggregate([alone])
    assert math.isnan(only_alone["mdtp"]) and only_alone["n_mdtp_undefined"] == 1.0


def test_robot_exactly_on_the_success_radius_has_arrived_in_metrics_and_rollout():
    from socialnav_lib.world.rollout import Ending

    th = Thresholds(goal_tolerance=0.5)  # 0.5 is exact in binary: the distance is exactly 0.5
    robot = np.array([[0.0, 0.0], [5.0, 0.0], [9.5, 0.0]])
    rec = make_record(robot, np.full((3, 1, 2), 50.0), goal=(10.0, 0.0), thresholds=th)
    assert np.linalg.norm(rec.robot_pose[2, :2] - rec.robot_goal) == th.goal_tolerance
    assert metrics.success(rec)
    assert Ending().arrival_index(rec) == 2
    assert bool(Ending().arrived(np.array(0.5), np.zeros(2), tolerance=0.5))


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"intimate": -0.45}, "intimate"),
        ({"personal": float("nan")}, "personal"),
        ({"goal_tolerance": 0.0}, "goal_tolerance"),
        ({"time_limit": -60.0}, "time_limit"),
        ({"ped_radius": float("inf")}, "ped_radius"),
        ({"robot_radius": "0.25"}, "robot_radius"),
        ({"intimate": 2.0}, "intimate"),  # outside the personal zone (1.2 m)
    ],
)
def test_bad_thresholds_raise_naming_the_field(change, field):
    with pytest.raises(ValueError, match=rf"Thresholds\.{field}"):
        Thresholds(**change)


# --- the guidelines' metrics (Francis et al. 2025; docs/protocol.md, Metrics) ---------------


def driven(speeds, heading=0.0, ped_xy=None, ped_vel=None, goal=(100.0, 0.0), thresholds=None):
    """A robot driving along ``heading`` from the origin with the speed ``speeds[i]`` [m/s]
    during interval i (T = len(speeds) + 1 steps), its v recorded along its heading; one
    pedestrian far away unless ``ped_xy`` (T, N, 2) is given, with velocities ``ped_vel``."""
    s = np.concatenate([[0.0], np.cumsum(np.asarray(speeds, dtype=float) * DT)])
    direction = np.array([math.cos(heading), math.sin(heading)])
    robot = s[:, None] * direction
    ped = np.full((len(s), 1, 2), 50.0) if ped_xy is None else np.asarray(ped_xy, dtype=float)
    rec = make_record(robot, ped, goal=goal, thresholds=thresholds)
    pose = rec.robot_pose.copy()
    pose[:, 2] = heading
    vel = np.zeros((len(s), 2))
    vel[:-1, 0] = speeds
    vel[-1, 0] = speeds[-1]
    ped_v = np.zeros_like(ped) if ped_vel is None else np.asarray(ped_vel, dtype=float)
    return EpisodeRecord(**{**rec.__dict__, "robot_pose": pose, "robot_vel": vel, "ped_vel": ped_v})


def test_spl_weighs_success_by_the_shortest_path_to_the_success_circle():
    # 10 m straight to a goal 10.7 m away: the shortest path to the 0.75 m circle is 9.95 m,
    # the robot arrives at x = 10 (the first step within 0.75 m)
    rec = driven([1.0] * 100, goal=(10.7, 0.0))
    assert metrics.success(rec) and metrics.spl(rec) == pytest.approx(9.95 / 10.0)
    # a detour up 3 m, along 10 m and down 3 m onto the circle: l = 10 m, p = 16 m
    robot = np.array([[0.0, 0.0], [0.0, 3.0], [10.0, 3.0], [10.0, 0.0]])
    detour = make_record(robot, np.full((4, 1, 2), 50.0), goal=(10.75, 0.0))
    assert metrics.path_length(detour) == pytest.approx(16.0)
    assert metrics.spl(detour) == pytest.approx(10.0 / 16.0)
    assert metrics.spl(driven([1.0] * 10, goal=(20.0, 0.0))) == 0.0  # no arrival, SPL 0


def test_a_timeout_is_a_failed_episode_that_reaches_the_time_limit():
    th = Thresholds(time_limit=1.0)
    assert metrics.timeout(driven([0.1] * 10, thresholds=th))  # t = 0 .. 1.0 s, no arrival
    assert not metrics.timeout(driven([0.1] * 5, thresholds=th))  # a recording stopped early
    assert not metrics.timeout(driven([1.0] * 10, goal=(1.5, 0.0), thresholds=th))  # arrived
    rows = [driven([0.1] * 10, thresholds=th), driven([1.0] * 10, goal=(1.5, 0.0), thresholds=th)]
    assert metrics.aggregate(rows)["timeout"] == 50.0  # a percentage, as success


def test_time_not_moving_counts_the_slow_intervals():
    # 0.5 s at 0.02 m/s (below 0.05 m/s), then 1 s at 0.5 m/s, then 0.3 s standing
    rec = driven([0.02] * 5 + [0.5] * 10 + [0.0] * 3)
    assert metrics.time_not_moving(rec) == pytest.approx(0.8)


def test_speed_acceleration_and_jerk_of_a_known_motion():
    # speed 0.5 m/s for 1 s, then 1.0 m/s: one jump of 0.5 m/s between two intervals
    rec = driven([0.5] * 10 + [1.0] * 10)
    k = metrics.kinematics(rec)
    assert k["speed_mean"] == pytest.approx(0.75) and k["speed_peak"] == pytest.approx(1.0)
    assert k["acceleration_peak"] == pytest.approx(0.5 / DT)  # 5 m/s^2 over one step
    assert k["acceleration_mean"] == pytest.approx(5.0 / 19)  # one non-zero of 19
    assert k["jerk_peak"] == pytest.approx(5.0 / DT)  # +50 then -50 m/s^3
    assert k["jerk_mean"] == pytest.approx(100.0 / 18)
    steady = metrics.kinematics(driven([0.7] * 20, heading=1.0))
    assert steady["speed_mean"] == pytest.approx(0.7) and steady["jerk_peak"] == pytest.approx(0)
    assert math.isnan(metrics.kinematics(driven([0.7]))["jerk_mean"])  # 2 steps: no jerk


def test_min_ttc_of_a_head_on_approach_at_constant_velocity():
    # robot at 1 m/s towards a pedestrian 10 m ahead walking at 1 m/s towards it: the gap
    # of 10 - 0.45 m (the two radii) closes at 2 m/s -> TTC 4.775 s at the first step
    T = 11
    ped = np.stack([10.0 - DT * np.arange(T), np.zeros(T)], axis=1)[:, None]
    rec = driven([1.0] * (T - 1), ped_xy=ped, ped_vel=np.tile([-1.0, 0.0], (T, 1, 1)))
    first = (10.0 - 0.45) / 2.0
    assert metrics.min_ttc(rec) == pytest.approx(first - (T - 1) * DT)  # the last step's
    # the same pedestrian 2 m to the side is on no collision course: the horizon
    side = driven([1.0] * (T - 1), ped_xy=ped + [0.0, 2.0], ped_vel=rec.ped_vel)
    assert metrics.min_ttc(side) == metrics.TTC_HORIZON
    # bodies touching: 0
    touching = driven([0.0] * 3, ped_xy=np.tile([0.4, 0.0], (4, 1, 1)))
    assert metrics.min_ttc(touching) == 0.0


def test_path_irregularity_is_the_turning_per_metre():
    robot = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [2.0, 1.0]])
    rec = make_record(robot, np.full((4, 1, 2), 50.0))
    pose = rec.robot_pose.copy()
    pose[:, 2] = [0.0, math.pi / 2, 0.0, 0.0]  # left 90 degrees, right 90 degrees
    rec = EpisodeRecord(**{**rec.__dict__, "robot_pose": pose})
    assert metrics.path_irregularity(rec) == pytest.approx(math.pi / 3.0)
    # heading wraps: from 179 to -179 degrees is a turn of 2 degrees
    pose[:, 2] = np.radians([179.0, -179.0, -179.0, -179.0])
    assert metrics.path_irregularity(
        EpisodeRecord(**{**rec.__dict__, "robot_pose": pose})
    ) == pytest.approx(math.radians(2.0) / 3.0)
    assert math.isnan(metrics.path_irregularity(driven([0.0] * 3)))  # no path


def test_intrusions_go_to_whoever_closed_the_distance():
    # pedestrian at x = 3 standing, robot drives in from x = 0: robot on person (entry when
    # d = |x_r - 3| - 0.2 < 1.2, at x_r > 1.6). Then the robot stands and the person walks
    # out and back in: person on robot.
    xs = [0.0, 1.0, 1.7, 1.7, 1.7, 1.7]
    px = [3.0, 3.0, 3.0, 5.0, 2.5, 2.5]
    robot = np.stack([xs, np.zeros(6)], axis=1)
    ped = np.stack([px, np.zeros(6)], axis=1)[:, None]
    rec = make_record(robot, ped)
    assert metrics.intrusions_by_who(rec) == (1, 1)
    assert sum(metrics.intrusions_by_who(rec)) == metrics.pzic(rec)
    # a pedestrian that appears inside is the person's
    present = np.array([True, True, True, True, False, True])[:, None]
    ped_in = np.stack([px[:4] + [2.5, 2.5], np.zeros(6)], axis=1)[:, None]
    appears = make_record(robot, ped_in, present=present)
    assert metrics.intrusions_by_who(appears) == (1, 1)
    m = metrics.episode_metrics(rec)
    assert (m["robot_on_person"], m["person_on_robot"]) == (1.0, 1.0)
    assert set(metrics.GUIDELINES) <= set(m)
