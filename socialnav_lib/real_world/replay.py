"""Replay evaluation on real-world windows (paper Sec. IV-B, Table III): a policy drives a
simulated robot among the recorded people of each window, and the rows that learn nothing.

**Replay** (ours; README "Deviations"). The simulated robot (``sim``, replay mode, no walls, 10
pedestrian slots) starts at rest at the ego's start with the ego's initial heading and is driven
by the policy through the shared ``CarrotController`` while the recorded people are replayed
(they do not react); they hold their last recorded position after the window's end. Its speed
and acceleration limits are those of the robot that drove the clip (``info["v_max"]``,
``info["a_max"]``: HSR or Jackal, ``navwareset.robot_limits``; the warehouse robot's for a
pedestrian ego). Success: within 0.75 m of g before the time limit (the episode ends there), as
in simulation.

The rows that learn nothing (:func:`reference_records`):

- **Straight line** (``reference_policies.StraightLine``): to g at the recorded robot's mean
  speed in that window, ignoring people. A method whose social metrics are no better than this
  has not shown that it learnt social behaviour.
- **Stand still**: the collisions the replay alone causes (replayed people do not react).
- **Ground Truth**: the recorded robot (ego) of each test window, scored with the same metrics;
  a source's reference row (NavWareSet: the recorded non-compliant robot) likewise on its
  reference windows.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np

from socialnav_lib.demos.reference_policies import STRAIGHT_LINE, StandStill, StraightLine
from socialnav_lib.real_world.store import REFERENCE_SPLIT
from socialnav_lib.real_world.windows import Window, ground_truth_record, window_to_config
from socialnav_lib.world import metrics
from socialnav_lib.world.records import EpisodeRecord, Thresholds
from socialnav_lib.world.rollout import Policy, rollout
from socialnav_lib.world.sim.world import WorldConfig

STAND_STILL = "Stand still"
"""Table III's row of ``reference_policies.StandStill``."""
GROUND_TRUTH = "Ground Truth"
"""Table III's row of the recorded ego trajectories of the test windows."""


def replay_world(window: Window, n_crowd: int = 10) -> WorldConfig:
    """The replay world of ``window``: no walls, ``n_crowd`` pedestrian slots, the speed and
    acceleration limits of the robot that drove it (``info["v_max"]``, ``info["a_max"]``)."""
    for k in ("v_max", "a_max"):
        if k not in window.info:
            raise ValueError(f"window {window.scene}@{window.t_start:.2f}s: info lacks {k!r}")
    return WorldConfig(
        hall=None, n_max=n_crowd, v_max=window.info["v_max"], a_max=window.info["a_max"]
    )


def thresholds(time_limit: float) -> Thresholds:
    """The metric thresholds of every replay episode: the world's radii, ``time_limit``."""
    w = WorldConfig()
    return Thresholds(ped_radius=w.ped_radius, robot_radius=w.robot_radius, time_limit=time_limit)


def evaluate_policy(
    policy_for: Callable[[Sequence[Window]], Policy],
    windows: Sequence[Window],
    time_limit: float,
    n_crowd: int = 10,
    progress: bool = False,
) -> list[EpisodeRecord]:
    """One replay episode per window (module doc), the windows of one robot stepped together
    with the policy ``policy_for(those windows)``: the robot starts at rest at the ego's start
    with its initial heading and drives through the shared carrot controller among the replayed
    people until it is within 0.75 m of g or ``time_limit``. One record per window, in order."""
    groups: dict[tuple, list[int]] = {}
    for i, w in enumerate(windows):
        groups.setdefault((w.info.get("v_max"), w.info.get("a_max")), []).append(i)
    out: list = [None] * len(windows)
    for idx in groups.values():
        mine = [windows[i] for i in idx]
        records = rollout(
            replay_world(mine[0], n_crowd),
            [window_to_config(w) for w in mine],
            policy_for(mine),
            time_limit=time_limit,
            progress=progress,
        )
        for i, rec in zip(idx, records, strict=True):
            out[i] = rec
    return out


def ground_truth_records(windows: Sequence[Window], time_limit: float) -> list[EpisodeRecord]:
    """The recorded ego of each window as an episode record every control step, ended at its
    arrival within 0.75 m of g, with the stage's thresholds."""
    th = thresholds(time_limit)
    return [ground_truth_record(w, WorldConfig().dt, th) for w in windows]


def straight_line(windows: Sequence[Window]) -> StraightLine:
    """:class:`StraightLine` at each window's recorded mean speed (``info["mean_speed"]``)."""
    return StraightLine([w.info["mean_speed"] for w in windows], name=STRAIGHT_LINE)


def reference_records(
    split: Mapping[str, Sequence[Window]],
    time_limit: float,
    reference: str | None = None,
    n_crowd: int = 10,
) -> dict[str, list[EpisodeRecord]]:
    """The rows of one run that learn nothing, from its ``split``: Straight line and Stand still
    replayed on the test windows, the Ground Truth of the test windows, and, named
    ``reference`` when given, the Ground Truth of the ``store.REFERENCE_SPLIT``
    windows."""
    test = split["test"]
    out = {
        STRAIGHT_LINE: evaluate_policy(straight_line, test, time_limit, n_crowd),
        STAND_STILL: evaluate_policy(lambda ws: StandStill(STAND_STILL), test, time_limit, n_crowd),
        GROUND_TRUTH: ground_truth_records(test, time_limit),
    }
    if reference is not None:
        out[reference] = ground_truth_records(split[REFERENCE_SPLIT], time_limit)
    return out


def window_values(records: Sequence[EpisodeRecord]) -> dict[str, np.ndarray]:
    """Per metric of ``metrics.METRIC_KEYS``, one value per episode as a run's mean counts it
    (``metrics.aggregate``): success and timeout in % (0 or 100), navigation time nan unless
    successful, MDTP nan without a pedestrian (and the metrics of ``metrics.DEFINED_ONLY`` nan
    where an episode leaves them undefined; a bootstrap interval leaves nan out)."""
    rows = [metrics.episode_metrics(r) for r in records]
    out = {k: np.array([row[k] for row in rows], dtype=float) for k in metrics.METRIC_KEYS}
    ok = out["success"] > 0
    for k in metrics.PERCENT:
        out[k] = 100.0 * out[k]
    out["navigation_time"] = np.where(ok, out["navigation_time"], np.nan)
    return out


__all__ = [
    "GROUND_TRUTH",
    "STAND_STILL",
    "STRAIGHT_LINE",
    "evaluate_policy",
    "ground_truth_records",
    "reference_records",
    "replay_world",
    "straight_line",
    "thresholds",
    "window_values",
]
