"""ETH/UCY as a window source of the real-world stage: five scenes, leave one scene out.

ETH/UCY has no robot: every window takes one pedestrian as the ego, and the simulated robot,
started at that pedestrian's start, must reach where the pedestrian was 5 s later among the
recorded crowd. The table is built under NavWareSet's rules (``navwareset``), with folds by
scene, as the data allow:

- **Folds** (:data:`GROUPS`): the five standard ETH/UCY scenes ETH, HOTEL, UNIV, ZARA1 and
  ZARA2, one fold each; UNIV is its two recordings ``students001`` and ``students003``. Run r
  tests on scene group r and trains on the other four (leave one scene out, the usual ETH/UCY
  protocol), so no test window shares a scene with a training window.
- **Grid, crowd and goal** as in ``windows`` (the paper's protocol): 5 s at 20 Hz, the nearest
  10 humans within 10 m, g = the ego's position at the window's end. Window starts are 1 s
  apart from each scene's start (``navwareset.window_starts``); a window lies wholly inside
  its scene.
- **Egos**: every pedestrian present for the whole window (the resampling never extrapolates).
  Kept if its start-goal distance is at least ``min_travel`` = 1.5 m (NavWareSet's rule, the
  task's length), at most ``max_ego_speed`` * 5 s = 4 m (``windows.WindowConfig``: the
  simulated robot's v_max = 0.8 m/s must be able to follow the pedestrian), and someone is in
  the crowd at some step (a social metric needs a person). The rules are evaluated on the
  resampled tracks (``windows.kept_egos``) before any window is built.
- **Validation by time inside the training scenes**: a held-out scene per run would leave three
  scenes to train on, so instead the last ``val_fraction`` = 15 % of each scene's time is its
  validation block and the time before it, less a gap of one window length (5 s), its training
  block. A window belongs to a block only if it lies wholly inside it (``info["block"]``:
  ``train``, ``val`` or ``other`` for the windows across the gap); so training and validation
  windows of one scene are at least 5 s apart. Every window of the test group is a test
  candidate, whatever its block.
- **Test windows** are the interaction windows (``navwareset.is_interaction``: someone
  enters the personal zone of the straight-line robot) of the test group, in (scene, time,
  ego) order, ``max_test`` = 150 of them evenly spread (``windows.evenly_spaced``); training
  and validation take every kept window of their blocks, at most ``max_train_per_group`` = 400
  and ``max_val_per_group`` = 80 per group, evenly spread likewise, so that no scene dominates
  and the stage stays short. Windows 1 s apart overlap; the caps also thin them out.
- **Robot**: a pedestrian ego has no robot of its own, so the simulated robot keeps the
  simulator's default limits (``sim.world.WorldConfig``: v_max = 0.8 m/s, a_max = 1 m/s^2).
- **Time limit** of a replay episode: 1.5 x the window length (7.5 s), as for NavWareSet.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import ClassVar

import numpy as np

from socialnav_lib.real_world.navwareset import (
    ClipWindowConfig,
    is_interaction,
    mean_speed,
    window_starts,
)
from socialnav_lib.real_world.readers import SCENES, Tracks, load_scene
from socialnav_lib.real_world.windows import (
    Window,
    WindowConfig,
    build_windows,
    evenly_spaced,
    kept_egos,
)
from socialnav_lib.world.sim.world import WorldConfig

GROUPS: dict[str, tuple[str, ...]] = {
    "eth": ("seq_eth",),
    "hotel": ("seq_hotel",),
    "univ": ("students001", "students003"),
    "zara1": ("crowds_zara01",),
    "zara2": ("crowds_zara02",),
}
"""Scene group (fold) -> its scenes (keys of ``readers.SCENES``); fold r is the r-th group."""

BLOCKS = ("train", "val", "other")
"""Values of a window's ``info["block"]`` (module doc)."""


@dataclass(frozen=True)
class EthUcyWindowConfig(ClipWindowConfig):
    """How ETH/UCY windows are cut, kept, blocked and capped (module doc): NavWareSet's rules
    (``min_travel``, ``time_factor``, :attr:`time_limit`, :attr:`thresholds`) and more."""

    windows: WindowConfig = field(default_factory=WindowConfig)
    """Grid and crowd: ``duration`` (5 s), ``rate`` (20 Hz), ``n_crowd`` (10), ``crowd_radius``
    (10 m), ``stride`` (1 s between window starts), ``heading_distance``, and ``max_ego_speed``
    (0.8 m/s: start-goal distance at most ``max_ego_speed * duration``); its
    ``min_displacement`` is not used here."""
    val_fraction: float = 0.15
    """Fraction of each scene's time, at its end, that is the validation block."""
    max_train_per_group: int = 400
    """Training windows taken per scene group at most (evenly spread)."""
    max_val_per_group: int = 80
    """Validation windows taken per scene group at most (evenly spread)."""
    max_test: int = 150
    """Test windows taken from the test group at most (evenly spread)."""
    max_kept_per_group: int = 1000
    """Kept windows stored per scene group at most (evenly spread in (scene, time, ego) order,
    before the blocks and caps above): UNIV alone has about 5,000, which would make the
    windows artefact about 150 MB."""

    def __post_init__(self) -> None:
        super().__post_init__()  # min_travel, time_factor > 0
        if not self.min_travel <= self.max_travel:
            raise ValueError(
                f"EthUcyWindowConfig.min_travel: expected <= max_ego_speed * duration = "
                f"{self.max_travel} m, got {self.min_travel}"
            )
        if not 0 < self.val_fraction < 1:
            raise ValueError(
                f"EthUcyWindowConfig.val_fraction: expected in (0, 1), got {self.val_fraction}"
            )
        for name in ("max_train_per_group", "max_val_per_group", "max_test", "max_kept_per_group"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(
                    f"EthUcyWindowConfig.{name}: expected an integer >= 1, got {value!r}"
                )

    @property
    def max_travel(self) -> float:
        """Largest kept ego start-goal distance [m] (4 m)."""
        return self.windows.max_ego_speed * self.windows.duration


def block_of(t_start: float, scene_duration: float, config: EthUcyWindowConfig) -> str:
    """``train``, ``val`` or ``other``: the block (module doc) that holds the whole window
    starting at ``t_start`` [s] in a scene lasting ``scene_duration`` [s]."""
    val_start = (1.0 - config.val_fraction) * scene_duration
    if t_start >= val_start:
        return "val"
    if t_start + config.windows.duration <= val_start - config.windows.duration:
        return "train"
    return "other"


def pedestrian_windows(
    tracks: Tracks,
    part: str,
    config: EthUcyWindowConfig = EthUcyWindowConfig(),
    progress: bool = False,
) -> list[Window]:
    """The kept windows of one ETH/UCY scene read into ``tracks``, each with a kept pedestrian as
    the ego (module doc), world frame, in (time, ego) order.

    ``info``: ``scene``, ``part`` (the scene group), ``robot`` (``pedestrian``), ``v_max`` and
    ``a_max`` of the simulated robot [m/s], [m/s^2], ``mean_speed`` (recorded ego path length /
    window length) [m/s], ``interaction`` and ``block``.
    """
    cfg = config.windows
    keys = [
        (float(t0), int(e))
        for t0 in window_starts(tracks.duration, cfg)
        for e in kept_egos(tracks, float(t0), cfg, config.min_travel)
    ]
    world = WorldConfig()
    out = []
    for w in build_windows(tracks, keys, cfg, progress=progress):
        info = {
            "scene": tracks.scene,
            "part": part,
            "robot": "pedestrian",
            "v_max": world.v_max,
            "a_max": world.a_max,
            "mean_speed": mean_speed(w),
            "interaction": is_interaction(w, config.thresholds),
            "block": block_of(w.t_start, tracks.duration, config),
        }
        out.append(replace(w, info=info))
    return out


def _in_order(windows: Sequence[Window]) -> list[Window]:
    """``windows`` in (scene, time, ego) order."""
    return sorted(windows, key=lambda w: (w.scene, w.t_start, w.ego_id))


@dataclass(frozen=True)
class EthUcySource:
    """The ETH/UCY window source of the real-world stage (module doc; one fold per group)."""

    config: EthUcyWindowConfig = field(default_factory=EthUcyWindowConfig)
    """Window rules, blocks and caps."""

    name: ClassVar[str] = "eth_ucy"
    title: ClassVar[str] = "ETH/UCY (5 scenes, leave one scene out)"
    scale: ClassVar[float] = 4.0
    """Model position scale [m]."""
    n_folds: ClassVar[int] = len(GROUPS)
    reference: ClassVar[str | None] = None
    """No second recorded row: ETH/UCY has no non-compliant counterpart."""
    fold_rule: ClassVar[str] = (
        "leave one scene group out (eth, hotel, univ, zara1, zara2): run r tests on group r and "
        "trains on the other four, validating on the last 15 % of each training scene's time"
    )

    @property
    def time_limit(self) -> float:
        """Episode time limit [s] (7.5 s)."""
        return self.config.time_limit

    def input_files(self, root: str | Path) -> list[Path]:
        """The scene files under the data folder ``root`` that the windows are cut from."""
        return [Path(root) / SCENES[s].path for scenes in GROUPS.values() for s in scenes]

    def parts(self, root: str | Path, progress: bool = True) -> dict:
        """``{group: its kept windows}`` (:func:`pedestrian_windows` of each of its scenes, read
        from the data folder ``root``, at most ``max_kept_per_group`` evenly spread), every group
        of :data:`GROUPS`."""
        return {
            group: evenly_spaced(
                _in_order(
                    [
                        w
                        for s in scenes
                        for w in pedestrian_windows(
                            load_scene(s, root), group, self.config, progress
                        )
                    ]
                ),
                self.config.max_kept_per_group,
            )
            for group, scenes in GROUPS.items()
        }

    def _check(self, parts: dict, r: int) -> str:
        """The test group of run ``r``; ValueError if ``r`` or the groups of ``parts`` are off."""
        if set(parts) != set(GROUPS):
            raise ValueError(f"parts: expected the groups {list(GROUPS)}, got {list(parts)}")
        if not (isinstance(r, (int, np.integer)) and 0 <= r < self.n_folds):
            raise ValueError(f"run r: expected an integer in 0..{self.n_folds - 1}, got {r!r}")
        return list(GROUPS)[r]

    def split(self, parts: dict, r: int) -> dict[str, list[Window]]:
        """Run ``r``'s windows (module doc): ``train`` and ``val``, the train- and val-block
        windows of the other groups (at most ``max_train_per_group`` / ``max_val_per_group``
        each, evenly spread), and ``test``, at most ``max_test`` interaction windows of group r
        evenly spread; every list in (group, scene, time, ego) order."""
        test_group, cfg = self._check(parts, r), self.config
        out: dict[str, list[Window]] = {"train": [], "val": []}
        for group in GROUPS:
            if group == test_group:
                continue
            ws = _in_order(parts[group])
            for block, cap in (("train", cfg.max_train_per_group), ("val", cfg.max_val_per_group)):
                out[block] += evenly_spaced([w for w in ws if w.info["block"] == block], cap)
        test = [w for w in _in_order(parts[test_group]) if w.info["interaction"]]
        out["test"] = evenly_spaced(test, cfg.max_test)
        return out

    def fold_info(self, parts: dict, r: int) -> dict:
        """Scene names of run ``r``: training and validation share the other groups' scenes
        (blocks of their time), the test scenes are group r's; no reference scenes."""
        test_group = self._check(parts, r)
        others = [s for g, scenes in GROUPS.items() if g != test_group for s in scenes]
        return {
            "run": r,
            "train_scenes": others,
            "val_scenes": list(others),
            "test_scenes": list(GROUPS[test_group]),
            "reference_scenes": [],
        }
