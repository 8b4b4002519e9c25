"""5 s real-world windows as in the paper's SCAND protocol (Sec. IV-B; docs/protocol.md,
Real-world protocol).

A window is 5 s of one ego agent (NavWareSet: the robot; ETH/UCY: one pedestrian) and the
crowd around it, resampled to 20 Hz, with the goal g = the ego's position at the window's end.
Choices the paper leaves open, made here:

- **Resampling**: linear interpolation in time of every agent's track; an agent is present at a
  query time only between two of its recorded samples (no extrapolation), so the positions at the
  original time stamps are kept exactly. A window has ``round(duration * rate) + 1`` = 101
  samples, t = 0, 0.05, ..., 5 s, so the goal is its last sample.
- **Crowd**: at each 20 Hz step, the nearest ``n_crowd`` = 10 present humans other than the ego
  within ``crowd_radius`` = 10 m, as a replay of recorded tracks sees them. They fill 10 slots
  with a presence mask; a human keeps its slot while it stays in the crowd, a newcomer takes the
  lowest slot that was also empty one step before (so a slot changes person only across an
  absent step, where that is possible), and ``peds_id`` records who is in each slot. Absent
  slots hold the slot's nearest known position (records.py convention); a slot never used holds
  the ego's start.
- **Drop rules** (:func:`kept_egos`, :func:`keep_window`): the ego's start-goal distance is
  below ``min_displacement`` or above ``max_ego_speed`` * 5 s (faster than the simulated robot
  could follow: pedestrian egos only), or nobody is in the crowd at any step (no social metric is
  defined). An ETH/UCY ego must be present for the whole window. The window sources of Table III
  (``navwareset``, ``eth_ucy``) set the minimum to 1.5 m and add their own rules
  (interaction windows, folds by scene).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from tqdm import tqdm

from socialnav_lib.real_world.readers import Tracks
from socialnav_lib.world.records import EpisodeRecord, Thresholds


@dataclass(frozen=True)
class WindowConfig:
    """How windows are cut from a scene (defaults: the paper's protocol where it has one)."""

    duration: float = 5.0
    """Window length [s] (paper: 5 s)."""
    rate: float = 20.0
    """Resampling rate [Hz] (paper: 20 Hz)."""
    n_crowd: int = 10
    """Crowd slots, the nearest humans kept (paper: 10)."""
    crowd_radius: float = 10.0
    """Only humans within this distance of the ego join the crowd [m] (paper: 10 m)."""
    min_displacement: float = 1.0
    """Windows whose ego start-goal distance is below this are dropped [m] (ours)."""
    stride: float = 1.0
    """Spacing of window starts [s] (ours)."""
    max_ego_speed: float = 0.8
    """Windows whose ego start-goal distance exceeds ``max_ego_speed * duration`` are dropped
    [m/s] (ours: the robot's v_max, docs/protocol.md, Simulator, so the robot can reach g in the
    window's time)."""
    heading_distance: float = 0.2
    """The ego's initial heading points to its first sample this far from the start [m]."""

    def __post_init__(self) -> None:
        for name in ("duration", "rate", "crowd_radius", "stride", "max_ego_speed"):
            if not getattr(self, name) > 0:
                raise ValueError(f"WindowConfig.{name}: expected > 0, got {getattr(self, name)}")
        if abs(self.duration * self.rate - round(self.duration * self.rate)) > 1e-9:
            raise ValueError("WindowConfig.duration * rate: expected a whole number of samples")
        if self.n_crowd < 1:
            raise ValueError(f"WindowConfig.n_crowd: expected >= 1, got {self.n_crowd}")

    @property
    def n_steps(self) -> int:
        """Samples per window, both ends included (101 for 5 s at 20 Hz)."""
        return round(self.duration * self.rate) + 1

    @property
    def times(self) -> np.ndarray:
        """(n_steps,) sample times from the window start [s]."""
        return np.arange(self.n_steps) / self.rate


@dataclass(frozen=True)
class Window:
    """One 5 s window: the ego's recorded path and its crowd, on a 20 Hz grid (T samples)."""

    t: np.ndarray
    """(T,) time since the window start [s], t[0] = 0, step 1/rate."""
    ego_xy: np.ndarray
    """(T, 2) recorded ego position [m]."""
    ego_heading0: float
    """Initial heading from the ego's initial motion [rad]."""
    peds_xy: np.ndarray
    """(T, n_crowd, 2) crowd positions [m]; absent slots hold their nearest known position."""
    peds_present: np.ndarray
    """(T, n_crowd) bool, the slot holds one of the nearest humans within the radius."""
    peds_id: np.ndarray
    """(T, n_crowd) int, source agent id in each slot, -1 where empty."""
    goal: np.ndarray
    """(2,) goal g = ego position at the window's end [m]."""
    dataset: str
    """``navwareset`` or ``eth_ucy``."""
    scene: str
    """Scene name."""
    t_start: float
    """Window start on the scene's time axis [s]."""
    ego_id: int
    """Source agent id of the ego (NavWareSet robot: 0)."""
    info: dict = field(default_factory=dict)
    """Small extras (e.g. the split)."""

    @property
    def n_peds(self) -> int:
        """Slots used at least once (slots fill from 0, so these are slots 0..n_peds-1)."""
        used = np.flatnonzero(self.peds_present.any(axis=0))
        return int(used[-1]) + 1 if len(used) else 0


def resample(tracks: Tracks, t_query: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Linear interpolation of every agent's track at times ``t_query`` (Q,) [s].

    Returns ``xy`` (Q, A, 2), NaN where absent, and ``present`` (Q, A): an agent is present at a
    query time if it is recorded at both neighbouring samples (or at the sample itself when the
    time is a sample time). At a sample time the recorded position is returned exactly.
    """
    t, xy, pres = tracks.t, tracks.xy, tracks.present
    tq = np.asarray(t_query, dtype=np.float64)
    inside = (tq >= t[0]) & (tq <= t[-1])
    i = np.clip(np.searchsorted(t, tq, side="right") - 1, 0, len(t) - 2)  # left neighbour
    w = np.clip((tq - t[i]) / (t[i + 1] - t[i]), 0.0, 1.0)[:, None]  # (Q, 1)
    p0, p1 = pres[i], pres[i + 1]  # (Q, A)
    present = inside[:, None] & ((p0 & p1) | (p0 & (w == 0)) | (p1 & (w == 1)))
    x0, x1 = np.nan_to_num(xy[i]), np.nan_to_num(xy[i + 1])  # (Q, A, 2)
    out = (1.0 - w[..., None]) * x0 + w[..., None] * x1  # exact at w = 0 and w = 1
    out[~present] = np.nan
    return out, present


def _assign_slots(chosen: list[list[int]], n: int) -> np.ndarray:
    """(T, n) agent column in each slot per step (-1 empty), identities kept (module doc)."""
    rows: list[list[int]] = []
    prev: dict[int, int] = {}  # agent -> slot at the previous step
    prev_used = [False] * n
    for agents in chosen:  # agents nearest first
        if rows and len(agents) == len(prev) and all(a in prev for a in agents):
            rows.append(rows[-1])  # same people as one step before: same slots
            continue
        cur = {a: prev[a] for a in agents if a in prev}
        taken = set(cur.values())
        for a in agents:
            if a not in cur:
                free = [s for s in range(n) if s not in taken]
                quiet = [s for s in free if not prev_used[s]]
                cur[a] = (quiet or free)[0]
                taken.add(cur[a])
        row = [-1] * n
        for a, s in cur.items():
            row[s] = a
        rows.append(row)
        prev, prev_used = cur, [a >= 0 for a in row]
    return np.array(rows, dtype=np.int64).reshape(len(chosen), n)


def _hold_nearest(xy: np.ndarray, present: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """(T, N, 2) copy of ``xy`` where absent entries take the slot's nearest present sample."""
    out = xy.copy()
    steps = np.arange(len(xy))
    for s in range(xy.shape[1]):
        known = np.flatnonzero(present[:, s])
        if not len(known):
            out[:, s] = fallback
            continue
        j = np.clip(np.searchsorted(known, steps, side="right") - 1, 0, len(known) - 1)
        before = known[j]  # last known sample at or before each step (or the first one)
        after = known[np.minimum(j + 1, len(known) - 1)]  # the next known sample
        nearest = np.where(np.abs(after - steps) < np.abs(before - steps), after, before)
        out[:, s] = xy[nearest, s]
    return out


def select_crowd(
    ego_xy: np.ndarray, xy: np.ndarray, present: np.ndarray, n_crowd: int, radius: float
) -> np.ndarray:
    """Slots of the nearest ``n_crowd`` present agents within ``radius`` of the ego, per step.

    ``ego_xy`` (T, 2), ``xy`` (T, A, 2) and ``present`` (T, A) of the other agents (the ego
    excluded). Returns the (T, n_crowd) agent column in each slot, -1 where empty.
    """
    d = np.linalg.norm(np.nan_to_num(xy) - ego_xy[:, None, :], axis=-1)  # (T, A)
    d = np.where(present & (d <= radius), d, np.inf)
    order = np.argsort(d, axis=1, kind="stable")[:, :n_crowd]  # (T, <= n_crowd), nearest first
    ok = np.isfinite(np.take_along_axis(d, order, axis=1))
    chosen = [
        [a for a, f in zip(r, m, strict=True) if f]
        for r, m in zip(order.tolist(), ok.tolist(), strict=True)
    ]
    return _assign_slots(chosen, n_crowd)


def heading_from_motion(ego_xy: np.ndarray, min_distance: float) -> float:
    """Heading [rad] from the start to the ego's first sample at least ``min_distance`` away.

    Falls back to the direction of the last sample, and to 0 if the ego never moves.
    """
    rel = ego_xy - ego_xy[0]
    far = np.flatnonzero(np.linalg.norm(rel, axis=-1) >= min_distance)
    k = far[0] if len(far) else len(ego_xy) - 1
    return float(math.atan2(rel[k, 1], rel[k, 0])) if np.any(rel[k]) else 0.0


def _window_from(
    tracks: Tracks,
    xy: np.ndarray,
    present: np.ndarray,
    ego: int,
    t_start: float,
    config: WindowConfig,
) -> Window:
    """Window of column ``ego`` from all agents resampled on the window's grid (T, A, 2), (T, A)."""
    if not present[:, ego].all():
        raise ValueError(
            f"{tracks.scene}: ego {tracks.agent_ids[ego]} is not present over the whole window "
            f"[{t_start:.2f}, {t_start + config.duration:.2f}] s"
        )
    ego_xy = xy[:, ego]
    others = np.flatnonzero((np.arange(xy.shape[1]) != ego) & present.any(axis=0))
    cols = select_crowd(
        ego_xy, xy[:, others], present[:, others], config.n_crowd, config.crowd_radius
    )
    used = cols >= 0  # (T, n_crowd)
    agent = np.r_[others, 0][np.where(used, cols, len(others))]  # (T, n_crowd) column in tracks
    peds = np.where(used[..., None], xy[np.arange(len(xy))[:, None], agent], np.nan)
    return Window(
        t=config.times,
        ego_xy=ego_xy,
        ego_heading0=heading_from_motion(ego_xy, config.heading_distance),
        peds_xy=_hold_nearest(peds, used, ego_xy[0]),
        peds_present=used,
        peds_id=np.where(used, tracks.agent_ids[agent], -1),
        goal=ego_xy[-1].copy(),
        dataset=tracks.dataset,
        scene=tracks.scene,
        t_start=float(t_start),
        ego_id=int(tracks.agent_ids[ego]),
    )


def make_window(
    tracks: Tracks, ego: int, t_start: float, config: WindowConfig = WindowConfig()
) -> Window:
    """The window of agent column ``ego`` starting at ``t_start`` [s] on the scene's time axis."""
    xy, present = resample(tracks, t_start + config.times)  # (T, A, 2), (T, A)
    return _window_from(tracks, xy, present, ego, t_start, config)


def _keep(
    displacement: np.ndarray,
    has_crowd: np.ndarray,
    config: WindowConfig,
    min_displacement: float | None = None,
) -> np.ndarray:
    """The drop rules (module doc) on start-goal distances [m] and crowd flags, elementwise;
    ``min_displacement`` [m] replaces ``config.min_displacement`` when given."""
    lo = config.min_displacement if min_displacement is None else min_displacement
    hi = config.max_ego_speed * config.duration
    return (displacement >= lo) & (displacement <= hi) & has_crowd


def keep_window(window: Window, config: WindowConfig = WindowConfig()) -> bool:
    """Whether ``window`` passes the drop rules of the module doc."""
    displacement = np.linalg.norm(window.goal - window.ego_xy[0])
    return bool(_keep(displacement, window.peds_present.any(), config))


def kept_egos(
    tracks: Tracks,
    t_start: float,
    config: WindowConfig = WindowConfig(),
    min_displacement: float | None = None,
) -> np.ndarray:
    """Columns, in order, of the egos whose window starting at ``t_start`` [s] passes the drop
    rules (module doc), evaluated on the resampled tracks without building the windows.

    Egos: the scene's ego, or (ETH/UCY) every agent present for the whole window.
    ``min_displacement`` [m] replaces ``config.min_displacement`` when given.
    """
    xy, present = resample(tracks, t_start + config.times)  # (T, A, 2), (T, A)
    egos = np.flatnonzero(present.all(axis=0))
    if tracks.ego is not None:
        egos = egos[egos == tracks.ego]
    seen = np.flatnonzero(present.any(axis=0))
    rel = np.nan_to_num(xy[:, seen, None]) - xy[:, None, egos]  # (T, A_seen, E, 2)
    near = present[:, seen, None] & (np.linalg.norm(rel, axis=-1) <= config.crowd_radius)
    near &= seen[:, None] != egos[None, :]  # not the ego itself
    disp = np.linalg.norm(xy[-1, egos] - xy[0, egos], axis=-1)  # (E,)
    return egos[_keep(disp, near.any(axis=(0, 1)), config, min_displacement)]


def build_windows(
    tracks: Tracks,
    keys: list[tuple[float, int]],
    config: WindowConfig = WindowConfig(),
    split: str | None = None,
    progress: bool = False,
) -> list[Window]:
    """The windows of ``keys`` (``(t_start, ego column)`` pairs, e.g. from :func:`kept_egos`),
    resampling once per start time."""
    out, cache = [], {}
    for t0, ego in tqdm(keys, desc=f"{tracks.scene} windows", disable=not progress):
        if t0 not in cache:
            cache = {t0: resample(tracks, t0 + config.times)}
        window = _window_from(tracks, *cache[t0], ego, t0, config)
        out.append(replace(window, info={"split": split}) if split else window)
    return out


def evenly_spaced(items: list, n: int) -> list:
    """``n`` of ``items`` at evenly spaced positions of the list (all of them if fewer)."""
    if len(items) <= n:
        return list(items)
    return [items[i] for i in np.linspace(0, len(items) - 1, n).round().astype(int)]


def window_to_config(window: Window, seed: int = 0):
    """The simulator's replay configuration of ``window`` (a ``sim.ScenarioConfig``).

    The recorded crowd is replayed (``ReplayTracks``, slots 0..n_peds-1); the robot starts at the
    ego's start with the heading of its initial motion and must reach g. The pedestrian fields
    are metadata in replay (kind WALKING, start/goal = first/last held position, speed = mean
    recorded speed while present, no group).
    """
    from socialnav_lib.world.sim import (  # lazy: sim is optional here
        Kind,
        ReplayTracks,
        ScenarioConfig,
    )

    n = window.n_peds
    if n < 1:
        raise ValueError(f"window {window.scene}@{window.t_start:.2f}s: no pedestrian in the crowd")
    xy, present = window.peds_xy[:, :n], window.peds_present[:, :n]  # (T, N, 2), (T, N)
    speed = np.linalg.norm(_velocity(window.t, xy, window.peds_id[:, :n]), axis=-1)  # (T, N)
    mean_speed = np.where(
        present.any(0), (speed * present).sum(0) / np.maximum(present.sum(0), 1), 0
    )
    return ScenarioConfig(
        scenario=0,
        ped_kind=np.full(n, int(Kind.WALKING)),
        ped_start=xy[0].copy(),
        ped_goal=xy[-1].copy(),
        ped_speed=mean_speed,
        ped_group=np.full(n, -1),
        robot_start=window.ego_xy[0].copy(),
        robot_heading=float(window.ego_heading0),
        robot_goal=window.goal.copy(),
        seed=seed,
        replay=ReplayTracks(t=window.t.copy(), xy=xy.copy(), present=present.copy()),
    )


def _velocity(t: np.ndarray, xy: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """(T, N, 2) finite-difference velocity [m/s]; 0 where the slot's person is not the same
    (or absent, id -1) on the neighbouring samples used."""
    prev = np.r_[0, np.arange(len(t) - 1)]  # central differences, one-sided at the ends
    nxt = np.r_[np.arange(1, len(t)), len(t) - 1]
    same = (ids[prev] == ids) & (ids[nxt] == ids) & (ids >= 0)  # (T, N)
    v = (xy[nxt] - xy[prev]) / (t[nxt] - t[prev])[:, None, None]
    return np.where(same[..., None], v, 0.0)


def ground_truth_record(
    window: Window, dt: float = 0.1, thresholds: Thresholds | None = None
) -> EpisodeRecord:
    """The recorded ego trajectory as an :class:`EpisodeRecord` ("Ground Truth", Table III).

    Sampled every ``dt`` (the simulator's control step, a multiple of 1/rate) like a simulated
    episode, and ended, as a rollout ends, at the first step within ``goal_tolerance`` of g.
    Heading is the direction of motion (held while the ego moves slower than 0.05 m/s), velocity
    (v, omega) from finite differences.
    """
    th = thresholds or Thresholds()
    every = dt / (window.t[1] - window.t[0])
    if abs(every - round(every)) > 1e-6 or round(every) < 1:
        raise ValueError(f"ground_truth_record: dt = {dt} s is not a multiple of the window step")
    ids = window.peds_id[:, : window.n_peds]
    ego_v = _velocity(window.t, window.ego_xy[:, None], np.zeros((len(window.t), 1), int))[:, 0]
    heading = np.empty(len(window.t))
    heading[0] = window.ego_heading0
    for k in range(1, len(window.t)):
        moving = np.linalg.norm(ego_v[k]) > 0.05
        heading[k] = math.atan2(ego_v[k, 1], ego_v[k, 0]) if moving else heading[k - 1]
    heading = np.unwrap(heading)
    omega = np.gradient(heading, window.t)
    rows = np.arange(0, len(window.t), round(every))
    arrived = np.flatnonzero(
        np.linalg.norm(window.ego_xy[rows] - window.goal, axis=-1) <= th.goal_tolerance
    )
    rows = rows[: arrived[0] + 1] if len(arrived) else rows
    n = window.n_peds
    return EpisodeRecord(
        t=window.t[rows] - window.t[0],
        robot_pose=np.c_[window.ego_xy[rows], heading[rows]],
        robot_vel=np.c_[np.linalg.norm(ego_v[rows], axis=-1), omega[rows]],
        ped_pos=window.peds_xy[rows, :n],
        ped_vel=_velocity(window.t, window.peds_xy[:, :n], ids)[rows],
        ped_present=window.peds_present[rows, :n],
        ped_kind=np.zeros(n, dtype=np.int64),
        robot_goal=window.goal.copy(),
        scenario=0,
        n_peds=n,
        seed=0,
        method="Ground Truth",
        thresholds=th,
        info={
            "dataset": window.dataset,
            "scene": window.scene,
            "t_start": window.t_start,
            "ego_id": window.ego_id,
        },
    )
