"""The demonstrator: a socially compliant receding-horizon planner standing in for the paper's
human teleoperator (paper Sec. IV-A "Data Collection"; docs/protocol.md, Demonstrations).

Every ``replan_period`` it builds, for every active environment, K candidate time-stamped
reference paths over a horizon: a lateral *lane* offset from the route (the line from the robot's
start to its goal; pass left or right at several clearances, hold the current lane, go straight)
combined with a speed (its preferred speed, slower, or waiting). All B*K candidates are rolled
forward together with the privileged pedestrian model (``obs.state`` is the full
:class:`~socialnav_lib.world.sim.SimState`; Social Force pedestrians react to the candidate robot,
driven by the shared :class:`~socialnav_lib.world.sim.CarrotController`) and scored by

    J = w_goal (|p(H) - g| - tol)+ + w_lane |l(H)|                  progress, back to the route
      + sum_t dt [ w_comfort sum_k relu(c - d_k) + w_intimate sum_k relu(d_int - d_k)
                   + w_group relu(R_g + m_g - |p - c_g|) + w_wall relu(m_w - d_wall) ]
      + w_collision [min_t,k d_k < r_robot + m_c] + w_jerk sum_t |dv|^2 / dt
      + w_change (|L - L_prev| + |v - v_prev|) + w_side s relu(-side L) + w_togo J_togo

with d_k = |p - p_k| - r_ped (the metrics' distance), c the style's comfort distance, c_g / R_g
a group's centre and radius, and J_togo the social cost of driving on straight to the goal after
the horizon past the people who hold their place (it makes the planner commit to a detour round
a group early instead of creeping up to it). Costs stop once a candidate is within the goal
tolerance. The best candidate's reference path is returned; the rollout drives the robot with
the same controller. Within ``final_approach`` (the success radius) of its goal the operator
drives straight onto the goal and stops there: the reference is the goal itself (a
demonstration is recorded on until the robot stands on its goal, then for a hold time:
``rollout.Ending``). Deviation from the paper: a planner with foresight of
the true pedestrian model replaces the human; each demonstration draws an operator *style*
(preferred speed, comfort distance, passing side) from its seed so that demonstrations differ.
For speed the candidates are rolled out with a coarser planning step (``plan_dt`` = 0.2 s, one
pedestrian sub-step, vs 0.1 s and two in the world), so the prediction is close, not exact.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields, replace

import numpy as np

from socialnav_lib.core.seeding import rng
from socialnav_lib.world.records import Thresholds
from socialnav_lib.world.sim import (
    CarrotController,
    ReferencePath,
    ScenarioConfig,
    SimState,
    Simulator,
    WorldConfig,
)


@dataclass(frozen=True)
class DemonstratorConfig:
    """Planner constants (ours; tuned so the demonstrations meet the quality bar of
    docs/protocol.md, Demonstrations)."""

    replan_period: float = 0.5
    """Seconds between plans [s] (a multiple of the world's dt)."""
    horizon: float = 6.0
    """Planning horizon H over which candidates are rolled out and scored [s]."""
    plan_dt: float = 0.2
    """Time step of the candidate rollouts [s] (coarser than the world's 0.1 s, for speed)."""
    plan_substeps: int = 1
    """Pedestrian-model sub-steps per planning step."""
    ref_dt: float = 0.2
    """Spacing of the reference path's time stamps [s]."""
    lanes: tuple[float, ...] = (0.0, 1.0, -1.0, 2.0, -2.0, 3.0, -3.0, 4.0, -4.0)
    """Lateral lane offsets L from the route, + = left of the direction of travel [m]."""
    speed_factors: tuple[float, ...] = (1.0, 0.7, 0.35)
    """Candidate speeds as fractions of the preferred speed (waiting, 0, is always added)."""
    ramp: float = 2.5
    """Along-route distance over which a candidate blends into its lane (smoothstep) [m]."""
    taper: float = 3.0
    """Lanes merge back into the route over the last ``taper`` metres before the goal [m]."""
    speed_range: tuple[float, float] = (0.6, 0.75)
    """Style: uniform range of the preferred speed [m/s]."""
    comfort_range: tuple[float, float] = (1.25, 1.6)
    """Style: uniform range of the comfort distance c (on d = centre distance - r_ped) [m]."""
    side_strength_range: tuple[float, float] = (0.3, 1.0)
    """Style: uniform range of the strength of the passing-side preference (side drawn +-1)."""
    intimate_margin: float = 0.7
    """d below which the intimate cost acts [m] (the intimate zone 0.45 m plus a margin)."""
    collision_margin: float = 0.15
    """Margin added to r_robot below which a candidate counts as colliding [m]."""
    group_margin: float = 0.7
    """Margin around a group's radius that the robot keeps out of [m]."""
    wall_margin: float = 0.6
    """Distance from the robot's body to a wall below which the wall cost acts [m]."""
    w_goal: float = 1.0
    """Weight of the distance to the goal at the horizon's end [1/m]."""
    w_lane: float = 0.05
    """Weight of the lateral distance to the route at the horizon's end [1/m]."""
    w_comfort: float = 4.0
    """Weight of comfort-distance intrusion [1/(m s)]."""
    w_intimate: float = 40.0
    """Weight of intimate-zone intrusion [1/(m s)]."""
    w_collision: float = 1000.0
    """Cost of a colliding candidate."""
    w_group: float = 30.0
    """Weight of intrusion into a group's space [1/(m s)]."""
    w_wall: float = 10.0
    """Weight of wall proximity [1/(m s)]."""
    w_jerk: float = 0.05
    """Weight of the squared velocity changes of the rolled-out robot [s/m^2]."""
    w_change: float = 0.3
    """Weight of changing lane [1/m] or speed [s/m] from the previous plan."""
    w_side: float = 0.3
    """Weight of lane offset towards the side the style does not prefer [1/m]."""
    w_togo: float = 0.5
    """Weight of the social cost-to-go beyond the horizon (discounted: the plan can still adapt)."""
    togo_time: float = 8.0
    """Time the cost-to-go looks beyond the horizon [s]."""
    togo_dt: float = 0.5
    """Time step of the cost-to-go samples [s]."""
    final_approach: float = 0.75
    """Within this distance of its goal the operator drives straight onto it: the reference is
    the goal itself, and the shared controller brings the robot to a stop there [m] (the
    success radius; a demonstration ends on the goal, not on the success circle)."""

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, tuple):
                bad = not all(np.isfinite(v)) or (f.name.endswith("_range") and v[0] > v[1])
            else:
                bad = not np.isfinite(v) or v < 0
            if bad or (f.name in ("replan_period", "horizon", "plan_dt", "ref_dt") and v <= 0):
                raise ValueError(f"DemonstratorConfig.{f.name}: invalid value {v!r}")


@dataclass(frozen=True)
class Style:
    """An operator style, drawn per demonstration from ``seeding.rng(config.seed, 'style')``."""

    preferred_speed: float
    """Cruise speed v_pref [m/s]."""
    comfort_distance: float
    """Comfort distance c the operator keeps from people (d = centre distance - r_ped) [m]."""
    passing_side: int
    """Preferred passing side: +1 left, -1 right."""
    side_strength: float
    """Strength of that preference (multiplies w_side)."""


def draw_style(seed: int, cfg: DemonstratorConfig) -> Style:
    """The operator style of the demonstration of scenario configuration ``seed``."""
    gen = rng(seed, "style")
    return Style(
        preferred_speed=float(gen.uniform(*cfg.speed_range)),
        comfort_distance=float(gen.uniform(*cfg.comfort_range)),
        passing_side=int(gen.choice([-1, 1])),
        side_strength=float(gen.uniform(*cfg.side_strength_range)),
    )


def _relu(x: np.ndarray) -> np.ndarray:
    return np.maximum(x, 0.0)


def _norm(v: np.ndarray) -> np.ndarray:
    """Euclidean norm over the last axis (size 2)."""
    return np.sqrt(v[..., 0] ** 2 + v[..., 1] ** 2)


def _centres(onehot: np.ndarray, count: np.ndarray, pos: np.ndarray) -> np.ndarray:
    """(R, G, 2) group centres from membership (R, M, G), counts (R, G), positions (R, M, 2)."""
    total = (onehot[..., None] * pos[:, :, None, :]).sum(axis=1)  # (R, G, 2)
    return total / np.maximum(count, 1.0)[..., None]


class Demonstrator:
    """Socially compliant receding-horizon planner (a :class:`~socialnav_lib.world.rollout.Policy`)."""

    name = "Demonstrations"

    def __init__(self, cfg: DemonstratorConfig | None = None, controller_lookahead: float = 1.0):
        """``controller_lookahead`` must be that of the rollout's CarrotController [s]."""
        self.cfg = cfg or DemonstratorConfig()
        self.replan_period = self.cfg.replan_period
        self.controller_lookahead = controller_lookahead
        self.tolerance = Thresholds().goal_tolerance

    def reset(self, configs: Sequence[ScenarioConfig], world: WorldConfig) -> None:
        """Draw every environment's style and set up the planning world."""
        if world.hall is None:
            raise ValueError("world.hall: the demonstrator plans in a walled hall, got None")
        cfg = self.cfg
        self.configs = list(configs)
        self.world = world
        self.plan_world = replace(world, dt=cfg.plan_dt, substeps=cfg.plan_substeps)
        self.controller = CarrotController(self.plan_world, lookahead=self.controller_lookahead)
        self.styles = [draw_style(int(c.seed), cfg) for c in self.configs]
        self._v_pref = np.array([s.preferred_speed for s in self.styles])  # (B,)
        self._comfort = np.array([s.comfort_distance for s in self.styles])
        self._side = np.array([s.passing_side * s.side_strength for s in self.styles])
        self._origin = np.array([c.robot_start for c in self.configs])  # (B, 2) route frame
        self._goal = np.array([c.robot_goal for c in self.configs])  # (B, 2)
        route = self._goal - self._origin
        self._length = np.linalg.norm(route, axis=1)  # (B,) route length s_g
        self._u = route / np.maximum(self._length, 1e-9)[:, None]  # (B, 2) along the route
        self._n = np.stack([-self._u[:, 1], self._u[:, 0]], axis=1)  # (B, 2) to the left
        self._prev = np.stack([np.zeros(len(configs)), self._v_pref], axis=1)  # (B, 2) (L, v)
        self._sims: dict[tuple[int, ...], Simulator] = {}

    def episode_info(self, b: int) -> dict:
        """The style of environment b, for its record's ``info``."""
        return {"style": asdict(self.styles[b])}

    def _candidates(self, idx: np.ndarray, l0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Lane offsets L and speeds v of the K candidates, each (A, K) for the A envs ``idx``."""
        cfg = self.cfg
        lanes = np.array(cfg.lanes)
        f = np.array(cfg.speed_factors)
        # (lane x speed), (hold current lane x speed), wait
        L_grid = np.concatenate([np.repeat(lanes, len(f)), np.full(len(f), np.nan), [np.nan]])
        f_grid = np.concatenate([np.tile(f, len(lanes)), f, [0.0]])  # (K,)
        L = np.where(np.isnan(L_grid)[None], l0[:, None], np.nan_to_num(L_grid)[None])
        v = f_grid[None] * self._v_pref[idx, None]
        return L, v

    @property
    def _tau(self) -> np.ndarray:
        """(J,) reference time stamps relative to now: the horizon plus the carrot's lookahead."""
        end = self.cfg.horizon + self.controller_lookahead + 0.5
        return np.arange(0.0, end + 1e-9, self.cfg.ref_dt)

    def _paths(self, idx, s0, l0, L, v, t0) -> tuple[np.ndarray, np.ndarray]:
        """Reference time stamps (J,) and positions (A, K, J, 2) of the candidates."""
        cfg = self.cfg
        tau = self._tau
        s_g = self._length[idx, None, None]  # (A, 1, 1)
        s = np.minimum(s0[:, None, None] + v[..., None] * tau, s_g)  # (A, K, J)
        s = np.maximum(s, s0[:, None, None])  # never backwards (a robot past its goal holds)
        ramp = np.clip(s_g[:, 0, 0] - s0, 1e-3, cfg.ramp)[:, None, None]  # done by the goal
        blend = np.clip((s - s0[:, None, None]) / ramp, 0.0, 1.0)
        blend = blend * blend * (3.0 - 2.0 * blend)  # smoothstep
        lane = L[..., None] * np.clip((s_g - s) / cfg.taper, 0.0, 1.0)  # lanes merge at the goal
        lat = l0[:, None, None] + (lane - l0[:, None, None]) * blend  # (A, K, J)
        xy = (
            self._origin[idx, None, None]
            + s[..., None] * self._u[idx, None, None]
            + lat[..., None] * self._n[idx, None, None]
        )  # (A, K, J, 2)
        x0, y0, x1, y1 = self.world.hall
        m = self.world.robot_radius + 0.05  # keep the reference inside the hall
        return t0 + tau, np.clip(xy, [x0 + m, y0 + m], [x1 - m, y1 - m])

    def _simulator(self, idx: np.ndarray) -> Simulator:
        key = tuple(int(i) for i in idx)
        if key not in self._sims:
            self._sims[key] = Simulator(self.plan_world, [self.configs[i] for i in idx])
        return self._sims[key]

    def _social_rate(self, p, ped, mask, comfort, groups) -> np.ndarray:
        """Social cost rate [1/s] of robot positions p (R, 2) among pedestrians ped (R, M, 2):
        comfort and intimate intrusion, and intrusion into a group's space."""
        cfg, w = self.cfg, self.world
        d = np.where(mask, _norm(p[:, None] - ped) - w.ped_radius, np.inf)  # (R, M)
        rate = cfg.w_comfort * _relu(comfort[:, None] - d).sum(1)
        rate += cfg.w_intimate * _relu(cfg.intimate_margin - d).sum(1)
        onehot, count, radius = groups
        if onehot.shape[2]:
            gd = _norm(p[:, None] - _centres(onehot, count, ped))  # (R, G)
            rate += cfg.w_group * _relu(radius - gd).sum(1)
        return rate

    def _groups(self, st: SimState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Group membership one-hot (R, M, G), member counts (R, G) and keep-out radius (R, G):
        the largest member distance from the group's centre plus ``group_margin``."""
        gid = np.where(st.ped_mask, st.ped_group, -1)
        G = int(gid.max()) + 1 if gid.size and gid.max() >= 0 else 0
        onehot = (gid[:, :, None] == np.arange(G)[None, None]).astype(float)  # (R, M, G)
        count = onehot.sum(axis=1)  # (R, G)
        spread = _norm(st.ped_pos[:, :, None] - _centres(onehot, count, st.ped_pos)[:, None])
        radius = np.max(spread * onehot, axis=1) + self.cfg.group_margin  # (R, G)
        return onehot, count, np.where(count >= 2, radius, -np.inf)  # a "group" of 1 is none

    def _cost_to_go(self, st: SimState, goal, v_pref, comfort, groups) -> np.ndarray:
        """Social cost J_togo of driving on from the horizon's end straight to the goal at v_pref
        (for ``togo_time`` seconds or until the goal tolerance) past the people who hold their
        place (standing, conversational): it values a way round them before the horizon ends."""
        cfg = self.cfg
        n = int(round(cfg.togo_time / cfg.togo_dt))
        ahead = np.arange(1, n + 1) * cfg.togo_dt  # (S,) seconds after the horizon
        p = st.robot_pose[:, :2]
        to_goal = goal - p  # (R, 2)
        dist = np.linalg.norm(to_goal, axis=1, keepdims=True)  # (R, 1)
        arrive = np.maximum(dist - self.tolerance, 0.0)  # the episode ends at the tolerance
        step = np.minimum(v_pref[:, None] * ahead, arrive)  # (R, S)
        q = p[:, None] + step[..., None] * to_goal[:, None] / np.maximum(dist, 1e-9)[..., None]
        R, S = q.shape[:2]
        rep = lambda a: np.repeat(a, S, axis=0)  # noqa: E731  (R, ...) -> (R*S, ...)
        rate = self._social_rate(
            q.reshape(R * S, 2),
            rep(st.ped_pos),
            rep(st.ped_mask & (st.ped_speed == 0.0)),  # people who hold their place
            rep(comfort),
            tuple(rep(g) for g in groups),
        )
        moving = np.diff(step, axis=1, prepend=0.0) > 0  # (R, S) samples until the arrival
        return cfg.w_togo * cfg.togo_dt * (rate.reshape(R, S) * moving).sum(1)

    def _score(self, idx, sub: SimState, ref_t, xy, L, v) -> np.ndarray:
        """(A, K) cost of every candidate, from a joint rollout of the A*K candidates."""
        cfg, w = self.cfg, self.world
        A, K, J, _ = xy.shape
        kk = lambda a: np.repeat(a[idx], K, axis=0)  # noqa: E731  per-env value -> (A*K, ...)
        comfort, goal = kk(self._comfort), kk(self._goal)
        st = sub.repeat(K)  # (A*K, ...) env a -> rows a*K .. a*K+K-1
        ref = ReferencePath(t=np.broadcast_to(ref_t, (A * K, J)), xy=xy.reshape(A * K, J, 2))
        sim = self._simulator(idx)
        groups = self._groups(st)
        x0, y0, x1, y1 = w.hall
        cost = np.zeros(A * K)
        d_min = np.full(A * K, np.inf)
        dt = cfg.plan_dt
        running = np.ones(A * K, dtype=bool)  # not yet within the goal tolerance
        for _ in range(int(round(cfg.horizon / dt))):
            new = sim.step(st, self.controller.command(st, ref))
            p = new.robot_pose[:, :2]  # (A*K, 2)
            running &= _norm(p - goal) >= self.tolerance
            d = _norm(p[:, None] - new.ped_pos) - w.ped_radius  # (A*K, M)
            d = np.where(new.ped_mask & running[:, None], d, np.inf)
            d_min = np.minimum(d_min, np.min(d, axis=1))
            rate = self._social_rate(p, new.ped_pos, new.ped_mask, comfort, groups)
            wall = np.minimum.reduce([p[:, 0] - x0, x1 - p[:, 0], p[:, 1] - y0, y1 - p[:, 1]])
            rate += cfg.w_wall * _relu(cfg.wall_margin + w.robot_radius - wall)
            dv = new.robot_vel - st.robot_vel
            rate += cfg.w_jerk * (dv[:, 0] ** 2 + 0.1 * dv[:, 1] ** 2) / dt**2
            cost += dt * rate * running
            st = new
        p = st.robot_pose[:, :2]
        lat_end = np.einsum("rc,rc->r", p - kk(self._origin), kk(self._n))
        dist = np.maximum(np.linalg.norm(p - goal, axis=1) - self.tolerance, 0.0)
        cost += cfg.w_goal * dist + cfg.w_lane * np.abs(lat_end)
        cost += cfg.w_collision * (d_min < w.robot_radius + cfg.collision_margin)
        cost += self._cost_to_go(st, goal, kk(self._v_pref), comfort, groups)
        cost = cost.reshape(A, K)
        prev = self._prev[idx]
        cost += cfg.w_change * (np.abs(L - prev[:, :1]) + np.abs(v - prev[:, 1:]))
        return cost + cfg.w_side * _relu(-self._side[idx, None] * L)

    def plan(self, obs) -> ReferencePath:
        """The best candidate's reference path for every active environment that is not yet
        within ``final_approach`` of its goal; the goal itself for those that are (others:
        hold in place)."""
        state = obs.state
        B = state.n_envs
        tau = self._tau
        ref_t = np.broadcast_to(state.t + tau, (B, len(tau))).copy()
        ref_xy = np.repeat(state.robot_pose[:, None, :2], len(tau), axis=1)  # hold in place
        to_goal = np.linalg.norm(state.robot_pose[:, :2] - self._goal, axis=1)  # (B,)
        final = obs.active & (to_goal < self.cfg.final_approach)
        ref_xy[final] = self._goal[final, None]  # drive straight onto the goal and stop
        idx = np.flatnonzero(obs.active & ~final)
        if len(idx):
            rel = state.robot_pose[idx, :2] - self._origin[idx]
            s0 = np.einsum("bc,bc->b", rel, self._u[idx])  # (A,) along the route
            l0 = np.einsum("bc,bc->b", rel, self._n[idx])  # (A,) left of the route
            L, v = self._candidates(idx, l0)
            t_c, xy = self._paths(idx, s0, l0, L, v, state.t)
            sub = SimState(state.t, *(getattr(state, f.name)[idx] for f in fields(state)[1:]))
            cost = self._score(idx, sub, t_c, xy, L, v)
            best = np.argmin(cost, axis=1)  # (A,)
            rows = np.arange(len(idx))
            ref_xy[idx] = xy[rows, best]
            self._prev[idx] = np.stack([L[rows, best], v[rows, best]], axis=1)
        return ReferencePath(t=ref_t, xy=ref_xy)
