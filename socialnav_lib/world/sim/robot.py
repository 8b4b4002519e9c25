"""Differential-drive (unicycle) robot step with velocity and acceleration limits."""

from __future__ import annotations

import numpy as np

from socialnav_lib.world.sim.world import WorldConfig


def limit_command(world: WorldConfig, vel: np.ndarray, cmd: np.ndarray) -> np.ndarray:
    """The (B, 2) velocity (v, omega) actually reached in one step from ``vel`` towards ``cmd``.

    The command is clipped first to the acceleration limits relative to the current velocity
    (|dv| <= a_max dt, |domega| <= alpha_max dt), then to the velocity limits (0 <= v <= v_max,
    no reversing; |omega| <= omega_max). ValueError if ``cmd`` is not a finite (B, 2) array.
    """
    cmd = np.asarray(cmd, dtype=float)
    if cmd.shape != vel.shape:
        raise ValueError(f"cmd: expected shape {vel.shape} (v, omega) per env, got {cmd.shape}")
    if not np.all(np.isfinite(cmd)):
        raise ValueError("cmd: holds NaN or inf")
    dv_max = np.array([world.a_max, world.alpha_max]) * world.dt
    new = vel + np.clip(cmd - vel, -dv_max, dv_max)
    new[:, 0] = np.clip(new[:, 0], 0.0, world.v_max)
    new[:, 1] = np.clip(new[:, 1], -world.omega_max, world.omega_max)
    return new


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to [-pi, pi)."""
    return (a + np.pi) % (2 * np.pi) - np.pi


def unicycle_step(
    world: WorldConfig, pose: np.ndarray, vel: np.ndarray, cmd: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """One control step of B unicycles: new (pose (B, 3), vel (B, 2)).

    The limited velocity (:func:`limit_command`) is held for dt and integrated exactly along
    the arc: with u = omega dt / 2, the displacement is v dt sinc(u) (cos, sin)(theta + u).
    """
    new_vel = limit_command(world, vel, cmd)
    v, omega = new_vel[:, 0], new_vel[:, 1]
    half = 0.5 * omega * world.dt
    chord = v * world.dt * np.sinc(half / np.pi)  # np.sinc(x) = sin(pi x) / (pi x)
    theta_mid = pose[:, 2] + half
    new_pose = np.empty_like(pose)
    new_pose[:, 0] = pose[:, 0] + chord * np.cos(theta_mid)
    new_pose[:, 1] = pose[:, 1] + chord * np.sin(theta_mid)
    new_pose[:, 2] = wrap_angle(pose[:, 2] + omega * world.dt)
    return new_pose, new_vel
