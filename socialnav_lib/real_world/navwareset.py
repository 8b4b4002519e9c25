"""5 s windows cut from NavWareSet's robot clips, the robots' limits, and the interaction test.

Issue 12's protocol for the clips of ``navwareset_scenes``, which Table III's NavWareSet rows
use (:class:`NavWareSetSource`):

- **Grid, crowd and goal** as in ``windows`` (the paper's protocol): 5 s at 20 Hz, the nearest
  10 humans within 10 m, goal g = the recorded robot's position at the window's end
  (``windows.make_window``). Window starts are 1 s apart (``WindowConfig.stride``) from each
  clip's start; a window lies wholly inside its clip.
- **Kept windows**: the recorded robot's start-goal distance is at least ``min_travel`` =
  1.5 m (the task's length; the distance travelled on a straight path) and someone is in the
  crowd at some step (a social metric needs a person). At 2 m every HSR window drops out, the
  HSR being slow (issue 12).
- **Robot limits** (:func:`robot_limits`): the simulated robot's v_max and a_max are those of
  the robot that drove the clip (HSR or Jackal), estimated from all of that robot's clips,
  compliant or not (the limits are the machine's, not the behaviour's): the 95th percentile of
  its speed over 0.1 s steps of its track resampled at 10 Hz, and of its acceleration magnitude,
  the change of that speed over 0.5 s (a 0.1 s double difference would amplify the tracking
  noise). A high percentile, not the maximum, so that single tracking glitches do not set them.
- **Interaction windows** (:func:`is_interaction`): a person of the window's crowd enters the
  personal zone (d < 1.2 m, d = centre distance - 0.2 m, ``metrics``) of a robot driving the
  straight line from the window's start to g at the recorded robot's mean speed (its path
  length / 5 s), up to the step it first comes within 0.75 m of g (where an episode ends); the
  entry rule is ``metrics.zone_entries``. Such a robot arrives before 5 s, as its speed is at
  least the start-goal distance / 5 s.
- **Time limit** of a replay episode: 1.5 x the window length (7.5 s;
  :attr:`ClipWindowConfig.time_limit`).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import ClassVar

import numpy as np
from tqdm import tqdm

from socialnav_lib.real_world.navwareset_scenes import (
    ROBOTS,
    SCENE_LABELS,
    fold_split,
    load_clips,
    scene_clips,
    scene_folds,
    scene_label,
)
from socialnav_lib.real_world.readers import Tracks
from socialnav_lib.real_world.windows import (
    Window,
    WindowConfig,
    evenly_spaced,
    make_window,
    resample,
)
from socialnav_lib.world.metrics import zone_entries
from socialnav_lib.world.records import Thresholds, at_goal
from socialnav_lib.world.sim.world import WorldConfig


@dataclass(frozen=True)
class ClipWindowConfig:
    """How windows are cut from the clips and which are kept (module doc)."""

    windows: WindowConfig = field(default_factory=WindowConfig)
    """Grid and crowd: ``duration`` (5 s), ``rate`` (20 Hz), ``n_crowd`` (10), ``crowd_radius``
    (10 m), ``stride`` (1 s between window starts), ``heading_distance``; its drop rules are
    not used here."""
    min_travel: float = 1.5
    """Windows whose recorded robot start-goal distance is below this are dropped [m]."""
    time_factor: float = 1.5
    """Episode time limit = ``time_factor`` x the window length (issue 12)."""

    def __post_init__(self) -> None:
        for name in ("min_travel", "time_factor"):
            if not getattr(self, name) > 0:
                value = getattr(self, name)
                raise ValueError(f"{type(self).__name__}.{name}: expected > 0, got {value}")

    @property
    def time_limit(self) -> float:
        """Episode time limit [s] (7.5 s)."""
        return self.time_factor * self.windows.duration

    @property
    def thresholds(self) -> Thresholds:
        """Metric thresholds of the replay episodes: the default radii and zones, the time limit."""
        return Thresholds(time_limit=self.time_limit)


# --------------------------------------------------------------------------- robot limits


@dataclass(frozen=True)
class RobotLimits:
    """Speed and acceleration limits of one robot, estimated from its recorded clips."""

    robot: str
    """``HSR`` or ``Jackal``."""
    v_max: float
    """Linear speed limit [m/s]: the ``percentile`` of the recorded speed."""
    a_max: float
    """Linear acceleration limit [m/s^2]: the ``percentile`` of the recorded |dv/dt|."""
    n_clips: int
    """Clips the estimate pools."""
    percentile: float
    """Percentile taken [%]."""

    def world(self, n_crowd: int = 10) -> WorldConfig:
        """The replay world of this robot: no walls, ``n_crowd`` pedestrian slots, these v_max
        and a_max; every other constant the simulator's default."""
        return WorldConfig(hall=None, n_max=n_crowd, v_max=self.v_max, a_max=self.a_max)


def speed_and_acceleration(
    tracks: Tracks, step: float = 0.1, span: float = 0.5
) -> tuple[np.ndarray, np.ndarray]:
    """The ego's speeds [m/s] over ``step`` s of its track resampled every ``step`` s, and its
    acceleration magnitudes [m/s^2], the change of that speed over ``span`` s."""
    if tracks.ego is None:
        raise ValueError(f"{tracks.source}: no ego agent (expected a robot clip)")
    n = int(tracks.duration / step + 1e-9) + 1
    grid = np.minimum(step * np.arange(n), tracks.duration)  # (G,) s, inside the clip
    xy, present = resample(tracks, grid)
    ego = xy[present[:, tracks.ego], tracks.ego]  # (G', 2)
    v = np.linalg.norm(np.diff(ego, axis=0), axis=-1) / step  # (G' - 1,)
    m = max(1, round(span / step))
    return v, np.abs(v[m:] - v[:-m]) / (m * step)


def robot_limits(robot: str, clips: Sequence[Tracks], percentile: float = 95.0) -> RobotLimits:
    """:class:`RobotLimits` of ``robot`` from its ``clips`` (module doc): the ``percentile`` of
    the pooled speeds and acceleration magnitudes (:func:`speed_and_acceleration`)."""
    if not clips:
        raise ValueError(f"robot_limits({robot!r}): expected at least one clip")
    v, a = zip(*(speed_and_acceleration(c) for c in clips), strict=True)
    v_max = float(np.percentile(np.concatenate(v), percentile))
    a_max = float(np.percentile(np.concatenate(a), percentile))
    if not (v_max > 0 and a_max > 0):
        raise ValueError(
            f"robot_limits({robot!r}): expected positive limits from {len(clips)} clips, got "
            f"v_max = {v_max} m/s, a_max = {a_max} m/s^2"
        )
    return RobotLimits(robot, v_max, a_max, len(clips), percentile)


# --------------------------------------------------------------------------- windows


def window_starts(duration: float, config: WindowConfig) -> np.ndarray:
    """Starts [s], ``config.stride`` apart from 0, of the windows wholly inside a clip of
    ``duration`` [s] (the last window sample at or before the clip's last time)."""
    starts = config.stride * np.arange(int(duration / config.stride + 1e-9) + 1)
    return starts[starts + config.times[-1] <= duration]


def travel(window: Window) -> float:
    """The recorded robot's start-goal distance [m]."""
    return float(np.linalg.norm(window.goal - window.ego_xy[0]))


def mean_speed(window: Window) -> float:
    """The recorded robot's mean speed [m/s]: its path length over the window's length."""
    path = np.sum(np.linalg.norm(np.diff(window.ego_xy, axis=0), axis=-1))
    return float(path / (window.t[-1] - window.t[0]))


def straight_line_path(window: Window, speed: float) -> np.ndarray:
    """(T, 2) positions [m], on the window's grid, of a robot leaving the start at t = 0 on the
    straight line to g at ``speed`` [m/s] and standing on g once there."""
    start, goal = window.ego_xy[0], window.goal
    dist = np.linalg.norm(goal - start)
    frac = np.minimum(1.0, speed * (window.t - window.t[0]) / max(dist, 1e-9))  # (T,)
    return start + frac[:, None] * (goal - start)


def is_interaction(window: Window, thresholds: Thresholds | None = None) -> bool:
    """Whether someone of the window's crowd enters the personal zone of the straight-line robot
    at the recorded mean speed before it comes within the goal tolerance of g (module doc);
    ``thresholds`` default to ``records.Thresholds()``."""
    thresholds = thresholds or Thresholds()
    path = straight_line_path(window, mean_speed(window))  # (T, 2)
    to_goal = np.linalg.norm(path - window.goal, axis=-1)  # (T,)
    arrived = np.flatnonzero(at_goal(to_goal, thresholds.goal_tolerance))
    end = arrived[0] + 1 if len(arrived) else len(path)
    d = np.linalg.norm(path[:end, None] - window.peds_xy[:end], axis=-1) - thresholds.ped_radius
    return zone_entries(d, window.peds_present[:end], thresholds.personal) > 0


def keep_clip_window(window: Window, config: ClipWindowConfig = ClipWindowConfig()) -> bool:
    """The keep rule (module doc): travel >= ``min_travel`` and someone in the crowd."""
    return travel(window) >= config.min_travel and bool(window.peds_present.any())


def clip_windows(tracks: Tracks, config: ClipWindowConfig = ClipWindowConfig()) -> list[Window]:
    """The kept windows of one clip, in time order. ``info`` holds the clip's file name
    (``clip``), the recorded mean speed [m/s] (``mean_speed``) and ``interaction``."""
    out = []
    for t0 in window_starts(tracks.duration, config.windows):
        w = make_window(tracks, tracks.ego, float(t0), config.windows)
        if keep_clip_window(w, config):
            info = {
                "clip": Path(tracks.source).name,
                "mean_speed": mean_speed(w),
                "interaction": is_interaction(w, config.thresholds),
            }
            out.append(replace(w, info=info))
    return out


def load_scene_windows(
    scene: int,
    root: str | Path,
    config: ClipWindowConfig = ClipWindowConfig(),
) -> list[Window]:
    """The kept windows of every clip of NavWareSet scene ``scene`` (its number), read from the
    data folder ``root``, clip by clip."""
    return [w for clip in load_clips(scene, root) for w in clip_windows(clip, config)]


def scene_window_counts(
    scenes: Iterable[int] | None,
    root: str | Path,
    config: ClipWindowConfig = ClipWindowConfig(),
    progress: bool = True,
) -> dict[int, dict]:
    """Per scene of ``scenes`` (None: all 34), read from the data folder ``root``: its label's
    robot, scenario and behaviour, and the numbers of its clips, kept windows and interaction
    windows among them."""
    out = {}
    todo = list(SCENE_LABELS if scenes is None else scenes)
    for n in tqdm(todo, desc="clip windows", disable=not progress):
        label, ws = scene_label(n), load_scene_windows(n, root, config)
        out[n] = {
            "robot": label.robot,
            "scenario": label.scenario,
            "compliant": label.compliant,
            "clips": len(scene_clips(n, root)),
            "kept": len(ws),
            "interaction": sum(bool(w.info["interaction"]) for w in ws),
        }
    return out


# --------------------------------------------------------------------------- the Table III source


def interaction_windows(windows: Iterable[Window]) -> list[Window]:
    """The windows flagged as interaction windows (``info["interaction"]``), in order."""
    return [w for w in windows if w.info["interaction"]]


def capped(windows: list[Window], n: int | None) -> list[Window]:
    """At most ``n`` of ``windows``, evenly spaced in their order (all of them for None)."""
    return list(windows) if n is None else evenly_spaced(windows, n)


@dataclass(frozen=True)
class NavWareSetSource:
    """NavWareSet's robot clips as a Table III dataset (the source contract of
    ``experiments.real_world``): parts are scenes, run r tests on fold r of the compliant scenes
    (``navwareset_scenes.fold_split``), and the reference row is the recorded non-compliant
    robot of fold r of the non-compliant scenes, dealt to folds by the same rule.

    Training and validation use every kept window of their scenes; the test and reference sets
    only the interaction windows (module doc)."""

    config: ClipWindowConfig = field(default_factory=ClipWindowConfig)
    """How windows are cut and kept."""
    scale: float = 6.0
    """Position scale of the models' inputs [m]: about the longest Jackal path of a window
    (1.07 m/s x 5 s = 5.4 m), so p_t and g lie in [-1, 1]."""
    max_train: int | None = None
    """At most this many training (and validation) windows per run, evenly spaced (None: all)."""
    max_test: int | None = None
    """At most this many test (and reference) windows per run, evenly spaced (None: all)."""

    name: ClassVar[str] = "navwareset"
    title: ClassVar[str] = "NavWareSet (15 compliant scenes, 5 folds by scene)"
    n_folds: ClassVar[int] = 5
    reference: ClassVar[str | None] = "Ground Truth, non-compliant"
    fold_rule: ClassVar[str] = (
        "5 folds of the 15 compliant scenes, stratified by robot and scenario; run r tests on "
        "fold r and trains on the others less one validation scene per robot; the "
        "non-compliant scenes are dealt to 5 folds by the same rule for the reference row"
    )

    @property
    def time_limit(self) -> float:
        """Episode time limit [s] (7.5 s)."""
        return self.config.time_limit

    def input_files(self, root: str | Path) -> list[Path]:
        """Every clip file of the 34 scenes under the data folder ``root``."""
        return [p for n in SCENE_LABELS for p in scene_clips(n, root)]

    def parts(self, root: str | Path, progress: bool = True) -> dict:
        """{scene name: its kept windows} for every scene with one, read from the data folder
        ``root``; each window's info adds
        ``scene``, ``part``, ``robot``, ``scenario``, ``compliant`` and its robot's ``v_max``
        and ``a_max`` (:func:`robot_limits` over that robot's clips)."""
        clips = {
            n: load_clips(n, root)
            for n in tqdm(SCENE_LABELS, "NavWareSet clips", disable=not progress)
        }
        limits = {
            robot: robot_limits(
                robot, [c for n, cs in clips.items() if SCENE_LABELS[n].robot == robot for c in cs]
            )
            for robot in ROBOTS
        }
        out = {}
        for n, scene_clips_ in clips.items():
            lab, lim = SCENE_LABELS[n], limits[SCENE_LABELS[n].robot]
            extra = {
                "scene": lab.name,
                "part": lab.name,
                "robot": lab.robot,
                "scenario": lab.scenario,
                "compliant": lab.compliant,
                "v_max": lim.v_max,
                "a_max": lim.a_max,
            }
            ws = [w for c in scene_clips_ for w in clip_windows(c, self.config)]
            if ws:
                out[lab.name] = [replace(w, info=w.info | extra) for w in ws]
        return out

    def _scenes(self, r: int) -> dict[str, tuple[int, ...]]:
        split = fold_split(r, scene_folds(self.n_folds))
        non_compliant = tuple(n for n, lab in SCENE_LABELS.items() if not lab.compliant)
        reference = scene_folds(self.n_folds, non_compliant)[r]
        return {"train": split.train, "val": split.val, "test": split.test, "reference": reference}

    def split(self, parts: dict, r: int) -> dict[str, list[Window]]:
        """Run ``r``'s windows: ``train`` / ``val`` (kept windows of those scenes), ``test``
        (interaction windows of fold r) and ``reference`` (interaction windows of fold r of
        the non-compliant scenes), each capped evenly."""
        scenes = self._scenes(r)

        def take(name: str) -> list[Window]:
            return [w for n in scenes[name] for w in parts.get(scene_label(n).name, [])]

        return {
            "train": capped(take("train"), self.max_train),
            "val": capped(take("val"), self.max_train),
            "test": capped(interaction_windows(take("test")), self.max_test),
            "reference": capped(interaction_windows(take("reference")), self.max_test),
        }

    def fold_info(self, parts: dict, r: int) -> dict:
        """Run ``r``'s scene names: ``train_scenes``, ``val_scenes``, ``test_scenes``,
        ``reference_scenes``."""
        return {"run": r} | {
            f"{k}_scenes": [scene_label(n).name for n in v] for k, v in self._scenes(r).items()
        }
