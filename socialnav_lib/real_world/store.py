"""The windows of the real-world experiment (paper Sec. IV-B, Table III): where they come from,
their frame, and how they are stored.

**Datasets** are window sources (:data:`SOURCES`; one table entry and one module each):

- ``navwareset`` (``navwareset.NavWareSetSource``): NavWareSet's robot clips of 34 scenes;
  the models learn from the 15 *compliant* scenes (a robot driven with social awareness), 5
  folds by scene; the recorded *non-compliant* robots of the same scenarios are a reference row.
- ``eth_ucy`` (``eth_ucy.EthUcySource``): the five ETH/UCY scenes, one pedestrian of
  each window taken as the ego, leave one scene out.

A source cuts every kept window of every part (scene or scene group) once; the stage moves them
into their window frames (:func:`to_window_frame`) and stores them as one artefact
(:func:`cached_windows`). Run r is fold r: ``source.split(parts, r)`` gives its train, val and
test windows (test: *interaction windows* only, where a person would enter the personal zone of
a robot driving the straight line at the recorded speed; ``navwareset.is_interaction``).

**Window frame** (ours; README "Deviations"). Each window is moved rigidly so that the ego
starts at the origin heading along +x (its initial heading from its first 0.2 m of motion).
Every distance, hence every metric, is unchanged; training and inference see the same frame, as
the robot knows its start pose.

The data are read from a fetched data folder given explicitly (the stage's: the repository's,
``fetch.DEFAULT_DEST``, filled by ``python -m socialnav_lib.real_world fetch``);
:func:`require_data` names that folder and the fetch command when a file is missing.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Protocol

import numpy as np

from socialnav_lib.core.artefacts import ArtefactStore, Force
from socialnav_lib.core.atomic import sha256_file
from socialnav_lib.real_world.eth_ucy import EthUcySource
from socialnav_lib.real_world.fetch import missing_error
from socialnav_lib.real_world.navwareset import NavWareSetSource
from socialnav_lib.real_world.windows import Window
from socialnav_lib.world.records import save_npz

REFERENCE_SPLIT = "reference"
"""The split of a source's reference windows (its ``reference`` row: a second recorded robot)."""
WINDOWS_KIND = "real_world_windows"
"""Artefact kind of one dataset's windows (``windows.npz``)."""
WINDOWS_FILE = "windows.npz"
"""The windows inside their artefact (:func:`save_windows`)."""
WINDOW_RATE = 20.0
"""The windows' sampling rate [Hz] (paper: 20 Hz; every source's ``WindowConfig.rate``)."""


class WindowSource(Protocol):
    """A real-world dataset of Table III: how its windows are cut and split into folds."""

    name: str
    """Key of :data:`SOURCES` and of ``real_world_<name>.json``."""
    title: str
    """Printed name."""
    scale: float
    """Position scale of the models' inputs [m]."""
    n_folds: int
    """Folds; run r is fold r."""
    reference: str | None
    """Name of the reference row (a second recorded robot, its windows the split
    :data:`REFERENCE_SPLIT`), or None."""
    time_limit: float
    """Episode time limit [s]."""
    config: object
    """Its window rules: ``windows`` (a ``windows.WindowConfig``) and ``min_travel`` [m]."""
    fold_rule: str
    """One sentence on how runs are split into folds (printed in the report)."""

    def input_files(self, root: str | Path) -> list[Path]:
        """The data files the windows are cut from (their SHA-256 key the windows)."""

    def parts(self, root: str | Path, progress: bool) -> dict[str, list[Window]]:
        """Every kept window of every part, world frame; ``info`` holds ``scene``, ``part``,
        ``robot``, ``v_max``, ``a_max``, ``mean_speed`` and ``interaction``."""

    def split(self, parts: Mapping[str, list[Window]], r: int) -> dict[str, list[Window]]:
        """Run r's ``train``, ``val``, ``test`` (and :data:`REFERENCE_SPLIT`) windows."""

    def fold_info(self, parts: Mapping[str, list[Window]], r: int) -> dict:
        """Run r's scene names per split (``train_scenes``, ...)."""


SOURCES: dict[str, type] = {"navwareset": NavWareSetSource, "eth_ucy": EthUcySource}
"""Dataset name -> its window source class (default-constructed in
``experiments.real_world.RealWorldConfig``), in Table III's order."""


def require_data(data_dir: str | Path, sources: Sequence = ()) -> None:
    """FileNotFoundError naming the missing file and the fetch command unless every input file
    of ``sources`` (default: every dataset's) is under ``data_dir`` (checked before the stage
    writes anything)."""
    for source in sources or [cls() for cls in SOURCES.values()]:
        for path in source.input_files(data_dir):
            if not Path(path).is_file():
                raise missing_error(path, f"real-world data of {source.name!r}", data_dir)


def to_window_frame(window: Window) -> Window:
    """``window`` moved rigidly into its frame: ego start at (0, 0), initial heading along +x.

    p' = R(-theta_0) (p - p_0) for the ego, the crowd and g; ``ego_heading0`` becomes 0 and
    ``info`` keeps ``frame_origin`` (p_0) and ``frame_heading`` (theta_0). Distances are kept.
    """
    origin, theta = window.ego_xy[0].copy(), float(window.ego_heading0)
    c, s = np.cos(theta), np.sin(theta)
    rot = np.array([[c, s], [-s, c]])  # R(-theta): world -> frame

    def move(xy: np.ndarray) -> np.ndarray:
        return (np.asarray(xy, dtype=np.float64) - origin) @ rot.T

    info = dict(window.info) | {"frame_origin": origin.tolist(), "frame_heading": theta}
    return replace(
        window,
        ego_xy=move(window.ego_xy),
        peds_xy=move(window.peds_xy),
        goal=move(window.goal),
        ego_heading0=0.0,
        info=info,
    )


_WINDOW_ARRAYS = ("t", "ego_xy", "peds_xy", "peds_present", "peds_id", "goal")


def save_windows(path: str | Path, windows: Mapping[str, Sequence[Window]]) -> None:
    """Write named lists of windows (e.g. the splits) to one ``.npz``, atomically. The windows
    of one list share their shapes (one :class:`~socialnav_lib.real_world.windows.WindowConfig`)."""
    arrays, meta = {}, {}
    for name, ws in windows.items():
        if not ws:
            raise ValueError(f"windows[{name!r}]: expected at least one window")
        for a in _WINDOW_ARRAYS:
            arrays[f"{name}/{a}"] = np.stack([getattr(w, a) for w in ws])
        arrays[f"{name}/ego_heading0"] = np.array([w.ego_heading0 for w in ws])
        arrays[f"{name}/t_start"] = np.array([w.t_start for w in ws])
        arrays[f"{name}/ego_id"] = np.array([w.ego_id for w in ws], dtype=np.int64)
        meta[name] = [{"dataset": w.dataset, "scene": w.scene, "info": w.info} for w in ws]
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode("utf-8"), dtype=np.uint8)
    save_npz(path, arrays)


def load_windows(path: str | Path) -> dict[str, list[Window]]:
    """Read what :func:`save_windows` wrote; ValueError naming the file and field if bad."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such windows file")
    with np.load(path, allow_pickle=False) as data:
        contents = {k: data[k] for k in data.files}
    if "meta" not in contents:
        raise ValueError(f"{path}: missing field 'meta'")
    meta = json.loads(contents["meta"].tobytes().decode("utf-8"))
    out = {}
    for name, entries in meta.items():
        fields_ = (*_WINDOW_ARRAYS, "ego_heading0", "t_start", "ego_id")
        missing = [f for f in fields_ if f"{name}/{f}" not in contents]
        if missing:
            raise ValueError(f"{path}: windows {name!r} lack field {missing[0]!r}")
        get = {f: contents[f"{name}/{f}"] for f in fields_}
        out[name] = [
            Window(
                t=get["t"][i],
                ego_xy=get["ego_xy"][i],
                ego_heading0=float(get["ego_heading0"][i]),
                peds_xy=get["peds_xy"][i],
                peds_present=get["peds_present"][i].astype(bool),
                peds_id=get["peds_id"][i],
                goal=get["goal"][i],
                dataset=e["dataset"],
                scene=e["scene"],
                t_start=float(get["t_start"][i]),
                ego_id=int(get["ego_id"][i]),
                info=e["info"],
            )
            for i, e in enumerate(entries)
        ]
    return out


def cached_windows(
    store: ArtefactStore,
    source: WindowSource,
    data_dir: str | Path,
    force: Force = False,
    progress: bool = True,
) -> Path:
    """Path of the ``.npz`` (:func:`save_windows`) holding every part of ``source`` (its kept
    windows in their window frames, :func:`to_window_frame`): an artefact keyed by the source
    (its settings) and the SHA-256 of its input files."""
    require_data(data_dir, [source])
    inputs = ["sha256:" + sha256_file(p) for p in source.input_files(data_dir)]
    config = {"dataset": source.name, "source": source, "frame": "ego start, +x"}

    def compute(tmp: Path) -> None:
        parts = source.parts(data_dir, progress)
        save_windows(
            tmp / WINDOWS_FILE, {p: [to_window_frame(w) for w in ws] for p, ws in parts.items()}
        )

    return store.load_or_compute(WINDOWS_KIND, config, inputs, compute, force) / WINDOWS_FILE


__all__ = [
    "REFERENCE_SPLIT",
    "SOURCES",
    "WINDOWS_FILE",
    "WINDOWS_KIND",
    "WINDOW_RATE",
    "WindowSource",
    "cached_windows",
    "load_windows",
    "require_data",
    "save_windows",
    "to_window_frame",
]
