"""Batched Social Force accelerations and the semi-implicit Euler pedestrian step.

All functions work on B environments x M pedestrian slots at once; masked slots exert and feel
no force. The model and its constants are described in :mod:`socialnav_lib.world.sim.world`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from socialnav_lib.world.sim.state import Kind
from socialnav_lib.world.sim.world import WorldConfig

_EPS = 1e-9
_MAX_EXPONENT = 50.0  # keeps exp() finite for a body pushed far through a wall
PAIR_BLOCK = 1 << 17
"""Pedestrian pairs (environments x M x M) evaluated at once by :func:`pair_repulsion`: its
work arrays (1 MB each) then stay in the CPU cache; one pass over all B environments at M = 256
(84 MB arrays) is about 3 times slower."""


def repulsion_magnitude(d: np.ndarray, r: float, A: float, B: float) -> np.ndarray:
    """Circular-specification repulsion A exp((r - d) / B) [m/s^2] (Helbing et al. 2000).

    ``d`` is the centre distance (or the distance to a wall) [m], ``r`` the sum of the radii.
    """
    return A * np.exp(np.minimum((r - np.asarray(d)) / B, _MAX_EXPONENT))


def _exp_inplace(x: np.ndarray) -> np.ndarray:
    """exp of a float64 array, in place, by torch's vectorised kernel: numpy's float64 exp is
    scalar on CPUs without AVX-512 (10 ns an element on the development machine against 3);
    the two agree to 1 ulp."""
    t = torch.from_numpy(x)
    torch.exp(t, out=t)
    return x


def fov_weight(cos_phi: np.ndarray, lambda_fov: float) -> np.ndarray:
    """Anisotropy w(phi) = lambda + (1 - lambda) (1 + cos phi) / 2 (Helbing et al. 2005)."""
    return lambda_fov + (1.0 - lambda_fov) * 0.5 * (1.0 + cos_phi)


@dataclass(frozen=True)
class PedStatics:
    """Per-step quantities that depend only on kinds, groups, speeds and masks."""

    mask: np.ndarray
    """(B, M) float 1 for a real pedestrian."""
    pair_on: np.ndarray
    """(B, M, M) float 1 where i != j and both are real."""
    inv_B: np.ndarray
    """(B, M, M) 1 / repulsion range of the pair [1/m] (B_group inside a group)."""
    walks: np.ndarray
    """(B, M) bool: a walking or walking-group pedestrian (else it holds its place)."""
    cohesion: np.ndarray
    """(B, M, M) float 1 where i and j (i = j included) are real members of one walking group."""
    in_walk_group: np.ndarray
    """(B, M) float 1 for a real walking-group member with at least one real partner."""
    speed: np.ndarray
    """(B, M) desired speeds v0 [m/s]."""
    cap: np.ndarray
    """(B, M) speed caps [m/s]."""


def ped_statics(
    world: WorldConfig, kind: np.ndarray, group: np.ndarray, speed: np.ndarray, mask: np.ndarray
) -> PedStatics:
    """Precompute :class:`PedStatics` from (B, M) kinds, groups, speeds and masks."""
    M = mask.shape[1]
    m = mask.astype(float)
    pair_on = m[:, :, None] * m[:, None, :] * (1.0 - np.eye(M))  # (B, M, M)
    same = (group[:, :, None] == group[:, None, :]) & (group[:, :, None] >= 0)  # (B, M, M)
    inv_B = np.where(same, 1.0 / world.B_group, 1.0 / world.B_ped)
    walks = (kind == Kind.WALKING) | (kind == Kind.WALKING_GROUP)
    wg = (kind == Kind.WALKING_GROUP) & mask
    cohesion = (same & wg[:, :, None] & wg[:, None, :]).astype(float)
    in_walk_group = (cohesion.sum(axis=2) >= 2).astype(float)
    cap = world.speed_cap_factor * np.where(walks, speed, np.maximum(speed, world.hold_speed))
    return PedStatics(m, pair_on, inv_B, walks, cohesion, in_walk_group, speed, cap)


def _unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors (zero where ``v`` is zero) and norms of (..., 2) vectors."""
    n = np.sqrt(v[..., 0] ** 2 + v[..., 1] ** 2)
    return v / np.maximum(n, _EPS)[..., None], n


def pedestrian_acceleration(
    world: WorldConfig,
    st: PedStatics,
    pos: np.ndarray,
    vel: np.ndarray,
    goal: np.ndarray,
    robot_xy: np.ndarray | None,
) -> np.ndarray:
    """Social Force acceleration (B, M, 2) [m/s^2] of every pedestrian (world.py's equation).

    pos, vel, goal: (B, M, 2); robot_xy: (B, 2) or None (no robot).
    """
    # Driving force (v0 e - v) / tau; a walker near its goal, and every standing or
    # conversational pedestrian, holds its place with desired velocity hold_gain * offset.
    e_goal, dist = _unit(goal - pos)  # (B, M, 2), (B, M)
    walking = st.walks & (dist > world.arrive_radius)
    hold_speed = np.minimum(world.hold_gain * dist, world.hold_speed)
    v_des = e_goal * np.where(walking, st.speed, hold_speed)[..., None]
    acc = (v_des - vel) / world.tau

    # Field of view: walkers weight bodies behind them by lambda; holders are isotropic.
    # w = lambda + (1 - lambda)(1 + cos phi)/2 = (1 - c) + c cos phi with c = (1 - lambda)/2.
    e = e_goal * walking[..., None]  # (B, M, 2), zero for holders
    c = (1.0 - world.lambda_fov) * 0.5 * walking  # (B, M), 0 for holders (w = 1)

    acc += pair_repulsion(world, st, pos, e, c)

    # The robot, another body of radius robot_radius.
    if robot_xy is not None:
        diff_r = pos - robot_xy[:, None, :]  # (B, M, 2)
        n_r, d_r = _unit(diff_r)
        r_sum = world.ped_radius + world.robot_radius
        mag_r = repulsion_magnitude(d_r, r_sum, world.A_robot, world.B_robot)
        cos_r = -(e[..., 0] * n_r[..., 0] + e[..., 1] * n_r[..., 1])
        w_r = (1.0 - c) + c * cos_r
        acc += (mag_r * w_r)[..., None] * n_r

    # The four walls of the hall, each pushing along its inward normal.
    if world.hall is not None:
        x0, y0, x1, y1 = world.hall
        r, A, B = world.ped_radius, world.A_wall, world.B_wall
        x, y = pos[..., 0], pos[..., 1]
        acc[..., 0] += repulsion_magnitude(x - x0, r, A, B) - repulsion_magnitude(x1 - x, r, A, B)
        acc[..., 1] += repulsion_magnitude(y - y0, r, A, B) - repulsion_magnitude(y1 - y, r, A, B)

    # Walking groups: attraction to the centroid beyond group_cohesion_dist (Moussaid 2010).
    if st.in_walk_group.any():
        counts = np.maximum(st.cohesion.sum(axis=2), 1.0)  # (B, M)
        centroid = np.einsum("bij,bjk->bik", st.cohesion, pos) / counts[..., None]
        u_c, d_c = _unit(centroid - pos)
        pull = world.group_cohesion * np.clip(d_c - world.group_cohesion_dist, 0.0, 1.0)
        acc += (pull * st.in_walk_group)[..., None] * u_c

    return acc * st.mask[..., None]


def pair_repulsion(
    world: WorldConfig, st: PedStatics, pos: np.ndarray, e: np.ndarray, c: np.ndarray
) -> np.ndarray:
    """Repulsion (B, M, 2) [m/s^2] of every pedestrian by the others (world.py's equation):

        sum_j w(phi_ij) A exp((2 r - d_ij) / B_ij) n_ij,   w = (1 - c_i) + c_i cos phi_ij,

    with ``pos`` (B, M, 2), the walking directions ``e`` (B, M, 2) (zero for holders) and
    c = (1 - lambda) / 2 for walkers, 0 for holders (B, M). Pairs not in ``st.pair_on`` add
    nothing. Evaluated :data:`PAIR_BLOCK` pairs at a time with in-place operations on four
    work arrays; components are kept separate ((k, M, M) arrays), several times faster than
    (k, M, M, 2). The exponent is at most 2 r / min(B_ped, B_group) (d >= 0), so it is capped
    at _MAX_EXPONENT only where that bound exceeds it.
    """
    B, M, _ = pos.shape
    px, py = np.ascontiguousarray(pos[..., 0]), np.ascontiguousarray(pos[..., 1])  # (B, M)
    cx, cy = -c * e[..., 0], -c * e[..., 1]  # -c_i e_i, (B, M) each
    k = max(1, min(B, PAIR_BLOCK // (M * M)))  # environments per block
    cap = 2 * world.ped_radius / min(world.B_ped, world.B_group) > _MAX_EXPONENT
    work = np.empty((4, k, M, M))
    out = np.empty_like(pos)
    for b0 in range(0, B, k):
        b = slice(b0, min(b0 + k, B))
        dx, dy, d, f = work[:, : b.stop - b.start]  # (k, M, M) each
        np.subtract(px[b, :, None], px[b, None, :], out=dx)  # x_i - x_j
        np.subtract(py[b, :, None], py[b, None, :], out=dy)
        np.multiply(dx, dx, out=d)
        d += np.multiply(dy, dy, out=f)
        np.sqrt(d, out=d)  # d_ij
        np.subtract(2 * world.ped_radius, d, out=f)
        f *= st.inv_B[b]
        if cap:
            np.minimum(f, _MAX_EXPONENT, out=f)
        _exp_inplace(f)  # exp((2 r - d_ij) / B_ij)
        inv_d = np.divide(st.pair_on[b], np.maximum(d, _EPS, out=d), out=d)  # 0 off the pairs
        dx *= cx[b, :, None]  # -c_i e_i . (x_i - x_j) = c_i d_ij cos phi_ij
        dx += np.multiply(dy, cy[b, :, None], out=dy)
        dx *= inv_d
        dx += 1.0 - c[b, :, None]  # w(phi_ij)
        f *= dx
        f *= inv_d  # coef_ij = w exp(.) / d_ij (A applied below)
        # sum_j coef_ij (x_i - x_j) = x_i sum_j coef_ij - (coef @ x)_i
        out[b] = f.sum(axis=2)[..., None] * pos[b] - f @ pos[b]
    return world.A_ped * out


def cap_speed(vel: np.ndarray, cap: np.ndarray) -> np.ndarray:
    """Scale (B, M, 2) velocities down to at most ``cap`` (B, M) (Helbing & Molnar 1995)."""
    speed = np.sqrt(vel[..., 0] ** 2 + vel[..., 1] ** 2)
    scale = np.minimum(1.0, cap / np.maximum(speed, _EPS))
    return vel * scale[..., None]


def step_pedestrians(
    world: WorldConfig,
    st: PedStatics,
    pos: np.ndarray,
    vel: np.ndarray,
    goal: np.ndarray,
    robot_from: np.ndarray | None,
    robot_to: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray]:
    """Advance pedestrians by one control step with ``world.substeps`` semi-implicit Euler steps.

    v <- cap(v + h a(x, v)); x <- x + h v. The robot moves linearly from ``robot_from`` to
    ``robot_to`` (B, 2) over the step. Returns new (pos, vel), each (B, M, 2).
    """
    h = world.h
    pos = pos.copy()
    for s in range(world.substeps):
        robot_xy = None
        if robot_from is not None:
            robot_xy = robot_from + (s / world.substeps) * (robot_to - robot_from)
        acc = pedestrian_acceleration(world, st, pos, vel, goal, robot_xy)
        vel = cap_speed(vel + h * acc, st.cap) * st.mask[..., None]
        pos += h * vel
    return pos, vel
