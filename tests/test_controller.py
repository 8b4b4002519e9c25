"""Robot limits and the carrot controller's tracking of time-stamped references."""

from __future__ import annotations

import math

import numpy as np
import pytest

from socialnav_lib.core.seeding import rng
from socialnav_lib.world.sim import (
    CarrotController,
    Kind,
    ReferencePath,
    ScenarioConfig,
    Simulator,
    WorldConfig,
    unicycle_step,
)

WORLD = WorldConfig()


def robot_sim(start, heading, n_envs=1):
    """A simulator whose only pedestrian stands in a far corner (it never matters here)."""
    config = ScenarioConfig(
        scenario=1,
        ped_kind=[Kind.STANDING],
        ped_start=[[21.5, 9.5]],
        ped_goal=[[21.5, 9.5]],
        ped_speed=[0.0],
        ped_group=[-1],
        robot_start=start,
        robot_heading=heading,
        robot_goal=[20.0, 5.0],
    )
    return Simulator(WORLD, [config] * n_envs)


def track(ref_fn, start, heading, duration, ref_duration):
    """Drive the controller along ref_fn(t) -> (K, 2); return t, robot xy, ref_fn(t), velocities."""
    t_ref = np.arange(0.0, ref_duration + 1e-9, 0.1)
    ref = ReferencePath(t=t_ref[None], xy=ref_fn(t_ref)[None])
    sim, ctrl = robot_sim(start, heading), CarrotController(WORLD)
    state = sim.reset()
    ts, xs, vs = [], [], []
    for _ in range(int(round(duration / WORLD.dt))):
        ts.append(state.t)
        xs.append(state.robot_pose[0, :2])
        vs.append(state.robot_vel[0])
        state = sim.step(state, ctrl.command(state, ref))
    ts = np.array(ts)
    return ts, np.array(xs), ref_fn(ts), vs


def test_robot_respects_velocity_and_acceleration_limits_under_random_commands():
    B, steps = 16, 400
    g = rng(3, "test_controller", "commands")
    pose, vel = np.zeros((B, 3)), np.zeros((B, 2))
    for _ in range(steps):
        cmd = g.uniform([-3.0, -6.0], [3.0, 6.0], size=(B, 2))
        new_pose, new_vel = unicycle_step(WORLD, pose, vel, cmd)
        assert np.all((new_vel[:, 0] >= 0) & (new_vel[:, 0] <= WORLD.v_max))
        assert np.all(np.abs(new_vel[:, 1]) <= WORLD.omega_max)
        assert np.all(np.abs(new_vel[:, 0] - vel[:, 0]) <= WORLD.a_max * WORLD.dt + 1e-12)
        assert np.all(np.abs(new_vel[:, 1] - vel[:, 1]) <= WORLD.alpha_max * WORLD.dt + 1e-12)
        step = np.linalg.norm(new_pose[:, :2] - pose[:, :2], axis=1)
        assert np.all(step <= new_vel[:, 0] * WORLD.dt + 1e-12)
        pose, vel = new_pose, new_vel
    with pytest.raises(ValueError, match="cmd"):
        unicycle_step(WORLD, pose, vel, np.full((B, 2), np.nan))


def test_unicycle_integrates_the_arc_exactly():
    # v = 0.5 m/s, omega = 0.5 rad/s held: a circle of radius 1 m around (0, 1).
    pose, vel = np.zeros((1, 3)), np.array([[0.5, 0.5]])
    for _ in range(37):
        pose, vel = unicycle_step(WORLD, pose, vel, vel)
    theta = 0.5 * 3.7
    assert pose[0, :2] == pytest.approx([math.sin(theta), 1 - math.cos(theta)], abs=1e-12)
    assert pose[0, 2] == pytest.approx(theta)


def test_reference_path_interpolates_and_clamps():
    ref = ReferencePath(t=[[0.0, 1.0, 3.0]], xy=[[[0, 0], [1, 0], [1, 2]]])
    assert ref.at(0.5)[0] == pytest.approx([0.5, 0.0])
    assert ref.at(2.0)[0] == pytest.approx([1.0, 1.0])
    assert ref.at(-1.0)[0] == pytest.approx([0.0, 0.0])
    assert ref.at(9.0)[0] == pytest.approx([1.0, 2.0])
    with pytest.raises(ValueError, match="ReferencePath.xy"):
        ReferencePath(t=[[0.0, 1.0]], xy=[[[0, 0]]])
    with pytest.raises(ValueError, match="ReferencePath.t"):
        ReferencePath(t=[[0.0, 2.0, 1.0]], xy=np.zeros((1, 3, 2)))


def test_tracks_a_straight_reference_and_stops_at_its_end():
    # 0.5 m/s along y = 5 for 16 s (8 m), then the reference stays at its end.
    def line(t):
        s = np.minimum(t, 16.0)
        return np.stack([2 + 0.5 * s, 5 + 0 * s], axis=1)

    t, xy, ref, vs = track(line, [2.0, 5.0], 0.0, 24.0, 16.0)
    after = t > 3.0  # transient: the robot starts at rest
    assert np.abs(xy[after, 1] - 5.0).max() < 0.01  # cross-track error < 1 cm
    moving = after & (t < 15.0)  # until the carrot (1 s ahead) reaches the end and it brakes
    assert np.abs(xy[moving, 0] - ref[moving, 0]).max() < 0.1  # along-track error < 10 cm
    assert np.linalg.norm(xy[-1] - [10.0, 5.0]) < 0.06  # stopped within a few cm of the end
    assert vs[-1][0] == 0.0 and vs[-1][1] == 0.0


def test_converges_to_a_straight_reference_from_an_offset_start():
    def line(t):
        return np.stack([2 + 0.5 * t, 5 + 0 * t], axis=1)

    t, xy, _, _ = track(line, [2.0, 5.4], -0.5, 20.0, 25.0)
    assert np.abs(xy[t > 8.0, 1] - 5.0).max() < 0.05


def test_tracks_a_circular_arc_of_radius_3m_at_half_a_metre_per_second():
    R, v, c = 3.0, 0.5, np.array([11.0, 5.0])

    def arc(t):  # counter-clockwise from (11, 2), heading +x
        phi = v * t / R - math.pi / 2
        return c + R * np.stack([np.cos(phi), np.sin(phi)], axis=1)

    t, xy, ref, _ = track(arc, [11.0, 2.0], 0.0, 30.0, 40.0)
    after = t > 3.0
    cross = np.abs(np.linalg.norm(xy - c, axis=1) - R)
    assert cross[after].max() < 0.05  # max cross-track error < 5 cm after the transient
    assert np.linalg.norm(xy - ref, axis=1)[after].max() < 0.05  # and within 5 cm of ref(t)
