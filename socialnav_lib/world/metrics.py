"""Social navigation metrics: pure functions of an :class:`~socialnav_lib.world.records.EpisodeRecord`.

The paper (Sec. IV-A "Evaluation", after Hall 1966) reports IZIC, PZIC, MDTP, collisions,
navigation time and success rate; docs/protocol.md (Metrics) fixes what it leaves open. All
distances are

    d_k(t) = |p_robot(t) - p_k(t)| - r_ped            (SEAN's convention)

measured at every recorded step and only where pedestrian k is present (``ped_present``); the
thresholds come from the record's own :class:`~socialnav_lib.world.records.Thresholds`.

Counting rule for IZIC / PZIC / collisions (an *entry* into ``d < threshold``), per pedestrian:
pedestrian k enters at step t if it is present and inside at t and was not "present and inside"
at t - 1. So a robot passing in and out twice counts 2, a pedestrian that starts inside counts
once, one that appears (``present`` becomes True) inside counts once, and one that is absent
while its held position is inside counts nothing.

The episode ends at the first step where the robot is within ``goal_tolerance`` of its goal (with
``t <= time_limit``), or at the last step with ``t <= time_limit``; steps after that end (present
only if a record was not trimmed by the rollout) are ignored by every metric.

MDTP is the minimum of d_k(t) over the episode's steps and present pedestrians; an episode with
no pedestrian present at any of its steps has none (``nan``, left out of a run's mean and
counted in ``n_mdtp_undefined``), rather than an infinite distance that would make the mean
infinite.

Extras beyond the paper: path length, time in the personal zone, and (for failure analysis)
the closest approach to the goal. The metrics the field's guidelines ask for (Francis et al.,
"Principles and Guidelines for Evaluating Social Robot Navigation Algorithms", ACM THRI 2025;
docs/protocol.md, Metrics): SPL, timeouts, time not moving, speed, acceleration and jerk, the
minimum time to collision, path irregularity, and personal-zone intrusions split by who closed
the distance. Speeds and their derivatives are finite differences of the recorded positions
(the same for a simulated robot and a recorded one).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from socialnav_lib.world.records import (
    RECORDS_FILE,
    EpisodeRecord,
    at_goal,
    by_method_run,
    load_records,
    save_records,
)

MOTION = (
    "speed_mean",
    "speed_peak",
    "acceleration_mean",
    "acceleration_peak",
    "jerk_mean",
    "jerk_peak",
    "path_irregularity",
)
"""The guidelines' metrics of the robot's motion (:func:`kinematics`, :func:`path_irregularity`)."""
METRIC_KEYS = (
    "izic",
    "pzic",
    "mdtp",
    "collisions",
    "navigation_time",
    "success",
    "path_length",
    "personal_zone_time",
    "spl",
    "timeout",
    "time_not_moving",
    "min_ttc",
    "robot_on_person",
    "person_on_robot",
    *MOTION,
)
"""Keys of :func:`episode_metrics` and :func:`aggregate`: the paper's six in the order of its
tables, then ours (path length, personal zone time), then the guidelines' (:data:`GUIDELINES`)."""
GUIDELINES = METRIC_KEYS[METRIC_KEYS.index("spl") :]
"""The metrics of the field's guidelines (Francis et al. 2025; docs/protocol.md, Metrics)."""
PERCENT = ("success", "timeout")
"""Keys whose run value is a percentage of the episodes."""
DEFINED_ONLY = MOTION
"""Keys that an episode may leave undefined (``nan``: too few steps for the derivative, or no
path for the irregularity); a run's mean is over the episodes that define them."""
STOPPED_SPEED = 0.05
"""Below this speed [m/s] the robot is not moving (:func:`time_not_moving`)."""
TTC_HORIZON = 10.0
"""Time to collision counted at most [s]: a pair not on a collision course within it counts
this much (:func:`min_ttc`), so a run's mean stays finite."""


def _goal_distance(rec: EpisodeRecord) -> np.ndarray:
    """(T,) distance of the robot's centre to its goal [m]."""
    return np.linalg.norm(rec.robot_pose[:, :2] - rec.robot_goal[None, :], axis=-1)


def _arrival_index(rec: EpisodeRecord) -> int | None:
    """First step with the robot at its goal (``records.at_goal``: distance <= goal_tolerance)
    and t <= time_limit, or None."""
    th = rec.thresholds
    arrived = at_goal(_goal_distance(rec), th.goal_tolerance) & (rec.t <= th.time_limit)
    return int(np.argmax(arrived)) if arrived.any() else None


def _end(rec: EpisodeRecord) -> int:
    """Number of steps that belong to the episode (up to and including arrival / time limit)."""
    i = _arrival_index(rec)
    if i is not None:
        return i + 1
    return max(1, int(np.count_nonzero(rec.t <= rec.thresholds.time_limit)))


def distances(rec: EpisodeRecord) -> tuple[np.ndarray, np.ndarray]:
    """d_k(t) = |p_robot(t) - p_k(t)| - r_ped and the presence mask, over the episode's steps.

    Returns ``(d, present)``, both (T_e, N), T_e = steps up to the episode's end.
    """
    e = _end(rec)
    rel = rec.robot_pose[:e, None, :2] - rec.ped_pos[:e]  # (T_e, N, 2)
    d = np.linalg.norm(rel, axis=-1) - rec.thresholds.ped_radius  # (T_e, N)
    return d, np.asarray(rec.ped_present[:e], dtype=bool)


def zone_entries(d: np.ndarray, present: np.ndarray, threshold: float) -> int:
    """Number of entries into ``d < threshold`` summed over pedestrians (rule in the module doc).

    ``d`` and ``present`` are (T, N); a step counts as an entry where the pedestrian is present and
    inside and was not present-and-inside one step earlier (before t = 0 counts as outside).
    """
    inside = present & (d < threshold)  # (T, N)
    before = np.zeros_like(inside)
    before[1:] = inside[:-1]
    return int(np.count_nonzero(inside & ~before))


def izic(rec: EpisodeRecord) -> int:
    """Intimate Zone Intrusion Count: entries into d_k < 0.45 m (``thresholds.intimate``)."""
    d, present = distances(rec)
    return zone_entries(d, present, rec.thresholds.intimate)


def pzic(rec: EpisodeRecord) -> int:
    """Personal Zone Intrusion Count: entries into d_k < 1.2 m (``thresholds.personal``)."""
    d, present = distances(rec)
    return zone_entries(d, present, rec.thresholds.personal)


def collisions(rec: EpisodeRecord) -> int:
    """Collisions: entries into d_k < r_robot (bodies touch); a collision does not end an episode."""
    d, present = distances(rec)
    return zone_entries(d, present, rec.thresholds.robot_radius)


def _min_distance(d: np.ndarray, present: np.ndarray) -> float:
    """min of ``d`` (T, N) where ``present``; ``nan`` if nobody is present at any step."""
    return float(np.min(d, where=present, initial=np.inf)) if present.any() else float("nan")


def mdtp(rec: EpisodeRecord) -> float:
    """Minimum Distance To Pedestrians [m]: min of d_k(t) over steps and present pedestrians.

    An episode in which no pedestrian is present at any of its steps has no MDTP: ``nan``
    (:func:`aggregate` leaves it out of the run's mean and counts it).
    """
    d, present = distances(rec)
    return _min_distance(d, present)


def success(rec: EpisodeRecord) -> bool:
    """The robot comes within ``goal_tolerance`` (0.75 m) of its goal at a step with t <= time_limit."""
    return _arrival_index(rec) is not None


def navigation_time(rec: EpisodeRecord) -> float:
    """Time of the first arrival [s] (t - t[0]); ``nan`` if the episode is not successful."""
    i = _arrival_index(rec)
    return float("nan") if i is None else float(rec.t[i] - rec.t[0])


def path_length(rec: EpisodeRecord) -> float:
    """Length of the robot's polyline path [m] until the episode's end (extra, not in the paper)."""
    xy = rec.robot_pose[: _end(rec), :2]
    return float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=-1)))


NEAR_MISS = 2.0
"""A failed episode whose :func:`closest_goal_approach` is below this [m] is a near miss."""


def closest_goal_approach(rec: EpisodeRecord) -> float:
    """Smallest distance of the robot's centre to its goal until the episode's end [m] (extra:
    how far a failed episode missed the goal by)."""
    return float(np.min(_goal_distance(rec)[: _end(rec)]))


def _time_inside(d: np.ndarray, present: np.ndarray, t: np.ndarray, threshold: float) -> float:
    """Seconds with min_k d_k < threshold; step i counts t[i+1] - t[i], the last step 0."""
    inside = np.any(present & (d < threshold), axis=1)  # (T_e,)
    return float(np.sum(np.diff(t[: len(inside)])[inside[:-1]]))


def personal_zone_time(rec: EpisodeRecord) -> float:
    """Seconds with min_k d_k < personal (1.2 m) over present pedestrians (extra, not in the paper).

    Step i contributes the interval t[i+1] - t[i] when it is inside; the last step contributes 0.
    """
    d, present = distances(rec)
    return _time_inside(d, present, rec.t, rec.thresholds.personal)


def spl(rec: EpisodeRecord) -> float:
    """Success weighted by path length (Anderson et al. 2018): S l / max(p, l), S 1 on success
    else 0, p the path length until the episode's end, l the shortest path to success: the
    straight line from the start to the success circle, max(|p_0 - g| - goal_tolerance, 0)
    (the hall has no inner obstacles, nor has the replay); 1 on success when l = p = 0."""
    if not success(rec):
        return 0.0
    shortest = max(float(_goal_distance(rec)[0]) - rec.thresholds.goal_tolerance, 0.0)
    longest = max(path_length(rec), shortest)
    return 1.0 if longest == 0 else shortest / longest


def timeout(rec: EpisodeRecord) -> bool:
    """The episode did not arrive and its record lasts until the time limit (to within half a
    step); a record that stops earlier without arriving (a recording's end) is no timeout."""
    if success(rec):
        return False
    step = float(rec.t[1] - rec.t[0]) if len(rec.t) > 1 else 0.0
    return bool(rec.t[_end(rec) - 1] >= rec.thresholds.time_limit - 0.5 * step)


def _derivatives(rec: EpisodeRecord) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Finite differences of the robot's positions until the episode's end: (interval
    durations (T_e - 1,) [s], velocity (T_e - 1, 2) [m/s], acceleration (T_e - 2, 2) [m/s^2],
    jerk (T_e - 3, 2) [m/s^3]), each difference over the times of the values it differences
    (velocities at the intervals' midpoints, and so on)."""
    e = _end(rec)
    t, xy = rec.t[:e], rec.robot_pose[:e, :2]
    out, times, values = [np.diff(t)], t, xy
    for _ in range(3):
        dt = np.diff(times)
        values = np.diff(values, axis=0) / np.where(dt > 0, dt, np.nan)[:, None]
        times = 0.5 * (times[1:] + times[:-1])
        out.append(values)
    return out[0], out[1], out[2], out[3]


def _mean_peak(x: np.ndarray) -> tuple[float, float]:
    """(mean, max) of the norms of the vectors ``x`` (K, 2); (nan, nan) when K = 0."""
    n = np.linalg.norm(x, axis=-1)
    return (float(np.mean(n)), float(np.max(n))) if n.size else (float("nan"), float("nan"))


def time_not_moving(rec: EpisodeRecord) -> float:
    """Seconds in which the robot moves slower than :data:`STOPPED_SPEED` (each interval
    between two steps counts its duration when its speed is below), until the episode's end:
    the hold on the goal after an arrival is not part of the episode, so it never counts."""
    dt, vel, _, _ = _derivatives(rec)
    return float(np.sum(dt[np.linalg.norm(vel, axis=-1) < STOPPED_SPEED]))


def kinematics(rec: EpisodeRecord) -> dict[str, float]:
    """Mean and peak speed [m/s], acceleration [m/s^2] and jerk [m/s^3] of the robot until the
    episode's end (norms of :func:`_derivatives`; the mean over intervals; nan with too few
    steps for the derivative)."""
    _, vel, acc, jerk = _derivatives(rec)
    out = {}
    for name, x in (("speed", vel), ("acceleration", acc), ("jerk", jerk)):
        out[f"{name}_mean"], out[f"{name}_peak"] = _mean_peak(x)
    return out


def min_ttc(rec: EpisodeRecord) -> float:
    """Minimum time to collision [s] over the episode's steps and present pedestrians, each pair
    moving on at constant velocity (the robot's v along its heading, the pedestrian's recorded
    velocity): the least tau >= 0 with |p_k - p_robot + tau (v_k - v_robot)| <= r_robot + r_ped
    (0 while the bodies touch), capped at :data:`TTC_HORIZON` (also where no pair is on a
    collision course, and without a pedestrian)."""
    e, th = _end(rec), rec.thresholds
    pose, v = rec.robot_pose[:e], rec.robot_vel[:e, 0]
    v_robot = v[:, None] * np.stack([np.cos(pose[:, 2]), np.sin(pose[:, 2])], axis=1)  # (T, 2)
    r = rec.ped_pos[:e] - pose[:, None, :2]  # (T, N, 2)
    w = rec.ped_vel[:e] - v_robot[:, None]  # (T, N, 2)
    a, b = np.sum(w * w, -1), 2.0 * np.sum(r * w, -1)
    c = np.sum(r * r, -1) - (th.robot_radius + th.ped_radius) ** 2
    disc = b * b - 4.0 * a * c
    closing = (a > 0) & (b < 0) & (disc >= 0)
    root = (-b - np.sqrt(np.where(closing, disc, 0.0))) / np.where(closing, 2.0 * a, 1.0)
    tau = np.where(c <= 0, 0.0, np.where(closing, root, np.inf))
    tau = np.where(np.asarray(rec.ped_present[:e], bool), tau, np.inf)
    return float(min(np.min(tau, initial=np.inf), TTC_HORIZON))


def path_irregularity(rec: EpisodeRecord) -> float:
    """Total turning per metre [rad/m]: the sum of |change of heading| between steps (wrapped
    to (-pi, pi]; turning on the spot counts) over the path length, until the episode's end;
    nan without a path."""
    length = path_length(rec)
    if not length > 0:
        return float("nan")
    turn = np.diff(rec.robot_pose[: _end(rec), 2])
    return float(np.sum(np.abs(np.angle(np.exp(1j * turn)))) / length)


def intrusions_by_who(rec: EpisodeRecord) -> tuple[int, int]:
    """(robot-on-person, person-on-robot) personal-zone intrusions: each entry counted by
    :func:`pzic` goes to whoever closed more of the distance over the step into it (the robot's
    move with the person held, against the person's move with the robot held; a tie to the
    robot); an entry without a step before it (at the start, or where the person appears
    inside) goes to the person. The two sum to PZIC."""
    d, present = distances(rec)
    inside = present & (d < rec.thresholds.personal)  # (T_e, N)
    before = np.zeros_like(inside)
    before[1:] = inside[:-1]
    steps, peds = np.nonzero(inside & ~before)
    robot = rec.robot_pose[: len(d), :2]
    robot_on_person = 0
    for t, k in zip(steps, peds, strict=True):
        if t == 0 or not present[t - 1, k]:
            continue
        was = np.linalg.norm(robot[t - 1] - rec.ped_pos[t - 1, k])
        by_robot = was - np.linalg.norm(robot[t] - rec.ped_pos[t - 1, k])
        by_person = was - np.linalg.norm(robot[t - 1] - rec.ped_pos[t, k])
        robot_on_person += bool(by_robot >= by_person)
    return robot_on_person, len(steps) - robot_on_person


_MEMO = "_episode_metrics"
"""The attribute under which :func:`episode_metrics` keeps a record's metrics."""


def episode_metrics(rec: EpisodeRecord) -> dict[str, float]:
    """All metrics of one episode, keyed by :data:`METRIC_KEYS` (success as 0.0 / 1.0);
    computed once per record object and kept on it (a record is immutable, and a summary asks
    for the same episode's metrics several times: overall, per scenario, per window)."""
    memo = rec.__dict__.get(_MEMO)
    if memo is None:
        memo = _episode_metrics(rec)
        object.__setattr__(rec, _MEMO, memo)  # frozen dataclass: not a field, not compared
    return dict(memo)


def _episode_metrics(rec: EpisodeRecord) -> dict[str, float]:
    """:func:`episode_metrics`, computed."""
    th = rec.thresholds
    d, present = distances(rec)
    i = _arrival_index(rec)
    out = {
        "izic": float(zone_entries(d, present, th.intimate)),
        "pzic": float(zone_entries(d, present, th.personal)),
        "mdtp": _min_distance(d, present),
        "collisions": float(zone_entries(d, present, th.robot_radius)),
        "navigation_time": float("nan") if i is None else float(rec.t[i] - rec.t[0]),
        "success": float(i is not None),
        "path_length": path_length(rec),
        "personal_zone_time": _time_inside(d, present, rec.t, th.personal),
        "spl": spl(rec),
        "timeout": float(timeout(rec)),
        "time_not_moving": time_not_moving(rec),
        **kinematics(rec),
        "min_ttc": min_ttc(rec),
        "path_irregularity": path_irregularity(rec),
    }
    out["robot_on_person"], out["person_on_robot"] = (float(n) for n in intrusions_by_who(rec))
    return {k: out[k] for k in METRIC_KEYS}


EPISODE_FIELDS = ("scenario", "n_peds", "seed")
"""The record attributes an :func:`episode_row` names its episode by."""


def episode_row(rec: EpisodeRecord) -> dict[str, float]:
    """:func:`episode_metrics` of ``rec`` and the attributes of :data:`EPISODE_FIELDS` (ints): what
    :func:`aggregate_rows` needs of an episode, computed once (rollout artefacts keep them)."""
    return {k: int(getattr(rec, k)) for k in EPISODE_FIELDS} | episode_metrics(rec)


def aggregate(records: Sequence[EpisodeRecord]) -> dict[str, float]:
    """:func:`aggregate_rows` of the records' :func:`episode_row` s."""
    return aggregate_rows([episode_row(r) for r in records])


def aggregate_rows(rows: Sequence[Mapping[str, float]]) -> dict[str, float]:
    """One run's values for the tables (docs/protocol.md, Statistics): means over its episodes'
    :func:`episode_row` s (or any mappings holding :data:`METRIC_KEYS`).

    ``success`` and ``timeout`` are percentages; the keys of :data:`DEFINED_ONLY` are averaged
    over the episodes that define them; ``navigation_time`` is averaged over successful
    episodes only (``nan`` if none succeeded); ``mdtp`` over the episodes that have one (a pedestrian present
    at some step; ``nan`` if none has), and then ``n_mdtp_undefined`` counts the episodes left
    out (the key is present only when that count is > 0); every other key is the plain mean over
    episodes. ``n_episodes`` is added.
    """
    if len(rows) == 0:
        raise ValueError("aggregate: no episodes (rows is empty); expected at least one")
    table = {k: np.array([row[k] for row in rows], dtype=float) for k in METRIC_KEYS}
    out = {k: float(np.mean(v)) for k, v in table.items()}
    for k in DEFINED_ONLY:
        defined = np.isfinite(table[k])
        out[k] = float(np.mean(table[k][defined])) if defined.any() else float("nan")
    for k in PERCENT:
        out[k] = 100.0 * out[k]
    ok = table["success"] > 0
    out["navigation_time"] = (
        float(np.mean(table["navigation_time"][ok])) if ok.any() else float("nan")
    )
    defined = ~np.isnan(table["mdtp"])
    if not defined.all():
        out["mdtp"] = float(np.mean(table["mdtp"][defined])) if defined.any() else float("nan")
        out["n_mdtp_undefined"] = float(np.count_nonzero(~defined))
    out["n_episodes"] = float(len(rows))
    return out


def aggregate_by(
    records: Sequence[EpisodeRecord], key: str = "scenario"
) -> dict[int, dict[str, float]]:
    """:func:`aggregate` per value of a record attribute (e.g. per scenario or per ``n_peds``)."""
    return aggregate_rows_by([episode_row(r) for r in records], key)


def aggregate_rows_by(
    rows: Sequence[Mapping[str, float]], key: str = "scenario"
) -> dict[int, dict[str, float]]:
    """:func:`aggregate_rows` per value of a field of :data:`EPISODE_FIELDS`."""
    groups: dict[int, list[Mapping[str, float]]] = {}
    for row in rows:
        groups.setdefault(int(row[key]), []).append(row)
    return {k: aggregate_rows(v) for k, v in sorted(groups.items())}


ROWS_FILE = "episode_metrics.json"
"""The :func:`episode_row` s of a rollout artefact's records, beside its :data:`RECORDS_FILE`."""


def save_rollout(directory: str | Path, records: Sequence[EpisodeRecord]) -> None:
    """Write ``records`` (:data:`RECORDS_FILE`) and their :func:`episode_row` s
    (:data:`ROWS_FILE`) into a rollout artefact's (temporary) ``directory``; the rows are
    computed here, in the worker that rolled out, so that a summary reads them instead of
    loading and measuring every episode again."""
    directory = Path(directory)
    save_records(directory / RECORDS_FILE, list(records))
    rows = [episode_row(r) for r in records]
    (directory / ROWS_FILE).write_text(json.dumps(rows))  # NaN kept (Python's JSON)


def rollout_rows(directory: str | Path) -> list[dict[str, float]]:
    """The :func:`episode_row` s of a rollout artefact (:func:`save_rollout`), in the order of
    its records; computed from its records where it has no :data:`ROWS_FILE`."""
    path = Path(directory) / ROWS_FILE
    if not path.is_file():
        return [episode_row(r) for r in load_records(Path(directory) / RECORDS_FILE)]
    rows = json.loads(path.read_text())
    if not isinstance(rows, list) or any(
        not isinstance(r, dict) or {*METRIC_KEYS, *EPISODE_FIELDS} - set(r) for r in rows
    ):
        raise ValueError(f"{path}: expected a list of episode rows with {METRIC_KEYS}")
    return rows


def rows_by_method_run(results) -> dict[str, list[list[dict[str, float]]]]:
    """``records.by_method_run`` of the episode rows (:func:`rollout_rows`) of rollout job
    results, grouped as ``records.records_by_method_run`` groups the records."""
    return by_method_run(results, rollout_rows)
