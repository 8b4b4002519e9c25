"""Simulator: Social Force by hand, pedestrian kinds, determinism, validation, replay."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from socialnav_lib.core.seeding import rng
from socialnav_lib.world.sim import (
    Kind,
    ReplayTracks,
    ScenarioConfig,
    Simulator,
    WorldConfig,
    ped_statics,
    pedestrian_acceleration,
    repulsion_magnitude,
)

WORLD = WorldConfig()
FAR_ROBOT = (21.5, 0.5)  # robot parked in a corner, > 4 m from everyone: its force is < 1e-4


def make_config(kinds, starts, goals, speeds, groups=None, robot=FAR_ROBOT, seed=0, replay=None):
    n = len(kinds)
    return ScenarioConfig(
        scenario=1,
        ped_kind=np.array([int(k) for k in kinds]),
        ped_start=np.array(starts, dtype=float),
        ped_goal=np.array(goals, dtype=float),
        ped_speed=np.array(speeds, dtype=float),
        ped_group=np.full(n, -1) if groups is None else np.array(groups),
        robot_start=np.array(robot, dtype=float),
        robot_heading=0.0,
        robot_goal=np.array([20.0, 5.0]),
        seed=seed,
        replay=replay,
    )


def run(configs, steps, world=WORLD, cmd=None):
    """Positions (steps + 1, B, M, 2) of all pedestrians under zero (or given) robot commands."""
    sim = Simulator(world, configs)
    state = sim.reset()
    out = [state.ped_pos]
    for k in range(steps):
        state = sim.step(state, np.zeros((sim.n_envs, 2)) if cmd is None else cmd[k])
        out.append(state.ped_pos)
    return np.stack(out), state


def accel_of(config, vel=None, robot_xy=None):
    """Acceleration (N, 2) of the pedestrians of one config at its start (zero velocity)."""
    state = Simulator(WORLD, [config]).reset()
    st = ped_statics(WORLD, state.ped_kind, state.ped_group, state.ped_speed, state.ped_mask)
    v = state.ped_vel if vel is None else vel
    r = state.robot_pose[:, :2] if robot_xy is None else np.array([robot_xy], dtype=float)
    return pedestrian_acceleration(WORLD, st, state.ped_pos, v, state.ped_goal, r)[0]


def test_world_validate_names_the_field():
    for kwargs, field in [
        ({"ped_radius": -0.2}, "ped_radius"),
        ({"substeps": 0}, "substeps"),
        ({"lambda_fov": 1.5}, "lambda_fov"),
        ({"dt": float("nan")}, "dt"),
        ({"hall": (0.0, 0.0, -1.0, 10.0)}, "hall"),
        ({"ped_radius": 3.0}, "ped_radius"),  # a 6 m wide person in the 10 m wide hall
        ({"robot_radius": 1.5}, "robot_radius"),
        ({"hall": (0.0, 0.0, 22.0, 0.8)}, "hall"),  # narrower than robot + pedestrian (0.9 m)
    ]:
        with pytest.raises(ValueError, match=field):
            WorldConfig(**kwargs)


def test_repulsion_between_two_standing_pedestrians_equals_the_formula():
    # Two holders at their places 0.6 m apart: a = A exp((0.4 - 0.6) / 0.3) = 7 e^(-2/3).
    cfg = make_config([Kind.STANDING] * 2, [[5, 5], [5.6, 5]], [[5, 5], [5.6, 5]], [0, 0])
    a = accel_of(cfg)
    expected = 7.0 * math.exp(-2.0 / 3.0)  # = 3.5939 m/s^2
    assert expected == pytest.approx(3.59392, abs=1e-5)
    assert a[0] == pytest.approx([-expected, 0.0], abs=1e-9)
    assert a[1] == pytest.approx([expected, 0.0], abs=1e-9)
    assert repulsion_magnitude(0.6, 0.4, 7.0, 0.3) == pytest.approx(expected)


def test_field_of_view_halves_the_force_from_behind():
    # A walker moving at exactly its desired velocity (no driving force) along +x; a body
    # 0.6 m behind weighs lambda = 0.5, one 0.6 m ahead weighs 1.
    expected = 7.0 * math.exp(-2.0 / 3.0)
    vel = np.zeros((1, WORLD.n_max, 2))
    vel[0, 0] = (1.0, 0.0)
    for other_x, weight, sign in [(4.4, 0.5, +1.0), (5.6, 1.0, -1.0)]:
        cfg = make_config(
            [Kind.WALKING, Kind.STANDING], [[5, 5], [other_x, 5]], [[20, 5], [other_x, 5]], [1, 0]
        )
        a = accel_of(cfg, vel=vel)
        assert a[0] == pytest.approx([sign * weight * expected, 0.0], abs=1e-9)


def test_wall_and_robot_repulsion_equal_the_formula():
    # Holder 0.5 m above the wall y = 0: A_wall exp((0.2 - 0.5) / 0.1) = 5 e^-3 along +y.
    cfg = make_config([Kind.STANDING], [[5, 0.5]], [[5, 0.5]], [0])
    assert accel_of(cfg)[0] == pytest.approx([0.0, 5.0 * math.exp(-3.0)], abs=1e-9)
    # Robot (radius 0.25) 0.7 m above a holder: A exp((0.45 - 0.7) / 0.3) along -y.
    cfg = make_config([Kind.STANDING], [[5, 5]], [[5, 5]], [0])
    a = accel_of(cfg, robot_xy=(5.0, 5.7))
    assert a[0] == pytest.approx([0.0, -7.0 * math.exp(-0.25 / 0.3)], abs=1e-9)


def test_masked_slots_exert_no_force():
    cfg = make_config([Kind.STANDING], [[0.3, 0.3]], [[0.3, 0.3]], [0])  # empty slots sit at 0
    state = Simulator(WORLD, [cfg]).reset()
    st = ped_statics(WORLD, state.ped_kind, state.ped_group, state.ped_speed, state.ped_mask)
    a = pedestrian_acceleration(WORLD, st, state.ped_pos, state.ped_vel, state.ped_goal, None)
    # Only the two walls 0.3 m away push it: 5 e^-1 along +x and +y.
    assert a[0, 0] == pytest.approx([5 * math.exp(-1.0)] * 2, abs=1e-9)
    assert np.all(a[0, 1:] == 0.0)


def test_lone_walker_reaches_its_goal_at_its_desired_speed():
    cfg = make_config([Kind.WALKING], [[2, 5]], [[20, 5]], [1.2])
    pos, state = run([cfg], 300)
    x = pos[:, 0, 0, 0]
    speed = np.linalg.norm(np.diff(pos[:, 0, 0], axis=0), axis=-1) / WORLD.dt
    middle = (x[1:] > 8) & (x[1:] < 14)
    assert middle.sum() > 30
    assert np.all(np.abs(speed[middle] - 1.2) < 0.05 * 1.2)
    assert np.linalg.norm(state.ped_pos[0, 0] - [20, 5]) < 0.05  # then holds at its goal
    assert np.all(np.linalg.norm(pos[-50:, 0, 0] - [20, 5], axis=-1) < WORLD.arrive_radius)


def test_undisturbed_standing_and_conversational_pedestrians_hold_their_places_for_60s():
    angles = np.array([0.0, 2.0, 4.0]) * math.pi / 3  # conversational group of 3, radius 0.6 m
    circle = np.stack([8 + 0.6 * np.cos(angles), 5 + 0.6 * np.sin(angles)], axis=1)
    places = np.concatenate([[[12.0, 5.0]], circle])
    kinds = [Kind.STANDING] + [Kind.CONVERSATIONAL] * 3
    cfg = make_config(kinds, places, places, [0] * 4, groups=[-1, 0, 0, 0])
    pos, _ = run([cfg], 600)
    offset = np.linalg.norm(pos[:, 0, :4] - places, axis=-1)
    assert offset.max() < 0.1


def test_walker_passing_a_standing_person_deviates_and_never_overlaps():
    cfg = make_config(
        [Kind.WALKING, Kind.STANDING], [[2, 5], [11, 5.1]], [[20, 5], [11, 5.1]], [1.2, 0]
    )
    pos, state = run([cfg], 300)
    gap = np.linalg.norm(pos[:, 0, 0] - pos[:, 0, 1], axis=-1)
    assert gap.min() > 2 * WORLD.ped_radius
    assert np.abs(pos[:, 0, 0, 1] - 5).max() > 0.2  # it went around
    assert np.linalg.norm(state.ped_pos[0, 0] - [20, 5]) < WORLD.arrive_radius
    assert np.linalg.norm(state.ped_pos[0, 1] - [11, 5.1]) < 0.05  # and the other returned


def test_walking_group_cohesion_pulls_members_together():
    starts, goals = [[2, 3.5], [2, 6.5]], [[20, 3.5], [20, 6.5]]
    grouped = make_config([Kind.WALKING_GROUP] * 2, starts, goals, [1.0, 1.0], groups=[0, 0])
    alone = make_config([Kind.WALKING] * 2, starts, goals, [1.0, 1.0])
    pos, _ = run([grouped, alone], 80)
    sep = np.linalg.norm(pos[-1, :, 0] - pos[-1, :, 1], axis=-1)
    assert sep[1] == pytest.approx(3.0, abs=0.05)
    assert sep[0] < 2.5


def test_robot_is_kinematic_and_pushes_a_standing_pedestrian():
    near = make_config([Kind.STANDING], [[6, 5.1]], [[6, 5.1]], [0], robot=(2.0, 5.0))
    far = make_config([Kind.STANDING], [[6, 9.5]], [[6, 9.5]], [0], robot=(2.0, 5.0))
    sim = Simulator(WORLD, [near, far])
    state = sim.reset()
    cmd = np.array([[0.6, 0.0], [0.6, 0.0]])
    shift = 0.0
    for _ in range(150):
        state = sim.step(state, cmd)
        shift = max(shift, np.linalg.norm(state.ped_pos[0, 0] - [6, 5.1]))
    assert shift > 0.2  # the pedestrian made way for the robot ...
    assert np.array_equal(state.robot_pose[0], state.robot_pose[1])  # ... which was not pushed
    assert state.robot_pose[0, 0] > 10.0


def test_changing_the_mask_of_a_copied_state_changes_the_forces():
    cfg = make_config([Kind.STANDING] * 2, [[5, 5], [5.6, 5]], [[5, 5], [5.6, 5]], [0, 0])
    sim = Simulator(WORLD, [cfg])
    s = sim.reset()
    s2 = s.copy()
    s2.ped_mask[0, 1] = False
    zero = np.zeros((1, 2))
    a, b, c = sim.step(s, zero), sim.step(s2, zero), sim.step(s, zero)
    assert a.ped_vel[0, 0, 0] < -0.1 and abs(b.ped_vel[0, 0, 0]) < 1e-12  # walls: ~1e-21
    assert np.array_equal(a.ped_pos, c.ped_pos)


def random_configs(seeds, n=5):
    configs = []
    for seed in seeds:
        g = rng(seed, "test_sim")
        starts = np.stack([g.uniform(3, 19, n), g.uniform(2, 8, n)], axis=1)
        goals = np.stack([g.uniform(3, 19, n), g.uniform(2, 8, n)], axis=1)
        configs.append(
            make_config(
                [Kind.WALKING] * n,
                starts,
                goals,
                g.uniform(0.8, 1.3, n),
                robot=(2.0, 5.0),
                seed=seed,
            )
        )
    return configs


def test_same_config_and_commands_give_the_same_trajectory_and_step_is_pure():
    cmd = rng(7, "cmd").uniform([0.0, -1.5], [0.8, 1.5], size=(100, 2, 2))
    a, _ = run(random_configs([1, 2]), 100, cmd=cmd)
    b, _ = run(random_configs([1, 2]), 100, cmd=cmd)
    c, _ = run(random_configs([1, 3]), 100, cmd=cmd)
    assert np.array_equal(a, b)
    assert not np.allclose(a[:, 1], c[:, 1])
    sim = Simulator(WORLD, random_configs([1]))
    s0 = sim.reset()
    before = s0.copy()
    sim.step(s0, cmd[0, :1])
    assert all(
        np.array_equal(getattr(s0, f), getattr(before, f)) for f in ("ped_pos", "robot_pose")
    )


def test_repeated_state_steps_like_the_original():
    sim = Simulator(WORLD, random_configs([4, 5]))
    s = sim.reset()
    cmd = np.array([[0.5, 0.2], [0.3, -0.1]])
    r = s.repeat(3)
    assert r.n_envs == 6 and np.array_equal(r.ped_pos[3], s.ped_pos[1])
    for _ in range(20):
        s, r = sim.step(s, cmd), sim.step(r, np.repeat(cmd, 3, axis=0))
    assert np.allclose(r.ped_pos[::3], s.ped_pos) and np.allclose(r.ped_pos[5], s.ped_pos[1])


def standing(n):
    """Config fields for n standing pedestrians at (5, 5)."""
    return {
        "ped_kind": [1] * n,
        "ped_start": np.full((n, 2), 5.0),
        "ped_goal": np.full((n, 2), 5.0),
        "ped_speed": [0.0] * n,
        "ped_group": [-1] * n,
    }


@pytest.mark.parametrize(
    "change, field",
    [
        (standing(0), "ped_kind"),  # N = 0
        (standing(8), "ped_kind"),  # N > n_max = 7
        ({"ped_start": [[float("nan"), 5.0], [6, 5]]}, "ped_start"),
        ({"ped_goal": [[5, 5], [25, 5]]}, "ped_goal"),  # outside the 22 x 10 m hall
        ({"robot_start": [-1.0, 5.0]}, "robot_start"),
        ({"ped_speed": [1.0, -0.5]}, "ped_speed"),
        ({"ped_goal": [[5, 5], [6, 5], [7, 5]]}, "ped_goal"),  # 3 goals for 2 pedestrians
        ({"ped_speed": [1.0]}, "ped_speed"),
        ({"ped_group": [0, -1]}, "ped_group"),  # a walker in a group
        ({"scenario": 99}, "scenario"),
        ({"scenario": 1.0}, "scenario"),
        ({"ped_start": [[5, 5], [5, 5]]}, "ped_start"),  # two pedestrians at the same point
        ({"ped_start": [[5, 5], [5.3, 5]]}, "ped_start"),  # bodies overlap (0.3 < 0.4 m)
        ({"robot_start": [5.0, 5.0]}, "robot_start"),  # the robot starts on pedestrian 0
        ({"robot_start": [4.6, 5.0]}, "robot_start"),  # 0.4 m < 0.2 + 0.25 m
    ],
)
def test_bad_scenario_config_raises_naming_the_field(change, field):
    base = {
        "scenario": 1,
        "ped_kind": [0, 0],
        "ped_start": [[5, 5], [6, 5]],
        "ped_goal": [[15, 5], [16, 5]],
        "ped_speed": [1.0, 1.0],
        "ped_group": [-1, -1],
        "robot_start": [2.0, 5.0],
        "robot_heading": 0.0,
        "robot_goal": [20.0, 5.0],
    }
    cfg = ScenarioConfig(**{**base, **change})
    with pytest.raises(ValueError, match=field):
        cfg.validate(WORLD)
    with pytest.raises(ValueError, match=rf"configs\[0\].*{field}"):
        Simulator(WORLD, [cfg])


def test_replay_reproduces_the_recorded_tracks_and_ignores_the_robot():
    world = WorldConfig(hall=None, n_max=10)
    t = np.arange(101) * 0.05  # 20 Hz for 5 s
    xy = np.stack(
        [
            np.stack([1 + 0.8 * t, 2 + np.sin(t)], axis=1),
            np.stack([3 - 0.5 * t, 1 + 0 * t], axis=1),
        ],
        axis=1,
    )  # (T, 2, 2)
    present = np.ones((101, 2), dtype=bool)
    present[40:60, 1] = False
    tracks = ReplayTracks(t=t, xy=xy, present=present)
    cfg = make_config([Kind.WALKING] * 2, xy[0], xy[-1], [1, 1], robot=(1.0, 2.0), replay=tracks)
    sim = Simulator(world, [cfg])
    state = sim.reset()
    cmd = np.array([[0.8, 0.0]])  # the robot drives straight through pedestrian 0's track
    for k in range(50):
        i = 2 * k  # recorded sample at state.t = 0.1 k
        assert np.allclose(state.ped_pos[0, :2], xy[i], atol=1e-9)
        assert np.array_equal(state.ped_mask[0, :2], present[i])
        assert not state.ped_mask[0, 2:].any()
        if k > 0:
            fd = (xy[i] - xy[i - 1]) / 0.05
            assert np.allclose(state.ped_vel[0, :2], fd, atol=1e-6)
        state = sim.step(state, cmd)
    state = sim.step(state, cmd)  # after the end: held at the last sample, at rest
    state = sim.step(state, cmd)
    assert np.allclose(state.ped_pos[0, :2], xy[-1]) and np.all(state.ped_vel[0, :2] == 0)


def test_bad_replay_tracks_raise_naming_the_field():
    world = WorldConfig(hall=None, n_max=10)
    t = np.array([0.0, 0.1, 0.1])
    tracks = ReplayTracks(t=t, xy=np.zeros((3, 1, 2)), present=np.ones((3, 1), bool))
    cfg = make_config([Kind.WALKING], [[0, 0]], [[1, 1]], [1], replay=tracks)
    with pytest.raises(ValueError, match="ReplayTracks.t"):
        cfg.validate(world)
    tracks = ReplayTracks(t=[0.0, 0.1], xy=np.zeros((2, 2, 2)), present=np.ones((2, 2), bool))
    cfg = make_config([Kind.WALKING], [[0, 0]], [[1, 1]], [1], replay=tracks)
    with pytest.raises(ValueError, match="ReplayTracks.xy"):
        cfg.validate(world)


def test_replayed_crowds_may_start_close_to_the_robot_and_to_each_other():
    """Recorded people walk in close pairs: only reactive configurations are checked."""
    world = WorldConfig(hall=None, n_max=10)
    t = np.arange(3) * 0.1
    xy = np.zeros((3, 2, 2)) + [[[1.0, 1.0], [1.1, 1.0]]]  # 0.1 m apart, 0.1 m from the robot
    tracks = ReplayTracks(t=t, xy=xy, present=np.ones((3, 2), dtype=bool))
    cfg = make_config([Kind.WALKING] * 2, xy[0], xy[-1], [1, 1], robot=(1.0, 1.1), replay=tracks)
    cfg = dataclasses.replace(cfg, scenario=0)
    cfg.validate(world)  # no error
