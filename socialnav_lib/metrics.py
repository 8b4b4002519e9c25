"""Social navigation metrics: pure functions of an :class:`~socialnav_lib.records.EpisodeRecord`.

The paper (Sec. IV-A "Evaluation", after Hall 1966) reports IZIC, PZIC, MDTP, collisions,
navigation time and success rate; docs/protocol.md (Metrics) fixes what it leaves open. All
distances are

    d_k(t) = |p_robot(t) - p_k(t)| - r_ped            (SEAN's convention)

measured at every recorded step and only where pedestrian k is present (``ped_present``); the
thresholds come from the record's own :class:`~socialnav_lib.records.Thresholds`.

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
the closest approach to the goal.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from socialnav_lib.records import EpisodeRecord, at_goal

METRIC_KEYS = (
    "izic",
    "pzic",
    "mdtp",
    "collisions",
    "navigation_time",
    "success",
    "path_length",
    "personal_zone_time",
)
"""Keys of :func:`episode_metrics` and :func:`aggregate`, in the order of the paper's tables."""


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


def episode_metrics(rec: EpisodeRecord) -> dict[str, float]:
    """All metrics of one episode, keyed by :data:`METRIC_KEYS` (success as 0.0 / 1.0)."""
    th = rec.thresholds
    d, present = distances(rec)
    i = _arrival_index(rec)
    return {
        "izic": float(zone_entries(d, present, th.intimate)),
        "pzic": float(zone_entries(d, present, th.personal)),
        "mdtp": _min_distance(d, present),
        "collisions": float(zone_entries(d, present, th.robot_radius)),
        "navigation_time": float("nan") if i is None else float(rec.t[i] - rec.t[0]),
        "success": float(i is not None),
        "path_length": path_length(rec),
        "personal_zone_time": _time_inside(d, present, rec.t, th.personal),
    }


def aggregate(records: Sequence[EpisodeRecord]) -> dict[str, float]:
    """One run's values for the tables (docs/protocol.md, Statistics): means over its episodes.

    ``success`` is a percentage; ``navigation_time`` is averaged over successful episodes only
    (``nan`` if none succeeded); ``mdtp`` over the episodes that have one (a pedestrian present
    at some step; ``nan`` if none has), and then ``n_mdtp_undefined`` counts the episodes left
    out (the key is present only when that count is > 0); every other key is the plain mean over
    episodes. ``n_episodes`` is added.
    """
    if len(records) == 0:
        raise ValueError("aggregate: records is empty; expected at least one EpisodeRecord")
    rows = [episode_metrics(r) for r in records]
    table = {k: np.array([row[k] for row in rows], dtype=float) for k in METRIC_KEYS}
    out = {k: float(np.mean(v)) for k, v in table.items()}
    ok = table["success"] > 0
    out["success"] = 100.0 * float(np.mean(ok))
    out["navigation_time"] = (
        float(np.mean(table["navigation_time"][ok])) if ok.any() else float("nan")
    )
    defined = ~np.isnan(table["mdtp"])
    if not defined.all():
        out["mdtp"] = float(np.mean(table["mdtp"][defined])) if defined.any() else float("nan")
        out["n_mdtp_undefined"] = float(np.count_nonzero(~defined))
    out["n_episodes"] = float(len(records))
    return out


def aggregate_by(
    records: Sequence[EpisodeRecord], key: str = "scenario"
) -> dict[int, dict[str, float]]:
    """:func:`aggregate` per value of a record attribute (e.g. per scenario or per ``n_peds``)."""
    groups: dict[int, list[EpisodeRecord]] = {}
    for r in records:
        groups.setdefault(int(getattr(r, key)), []).append(r)
    return {k: aggregate(v) for k, v in sorted(groups.items())}
