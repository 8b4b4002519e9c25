"""Real-world trajectory data read into one trajectory table per scene (:class:`Tracks`).

The paper's real-world test (Sec. IV-B) uses SCAND with DR-SPAAM detections, which are not
obtainable here. docs/protocol.md (Real-world protocol) replaces them with public data, fetched
and checked by ``fetch``:

- **ETH/UCY** (:func:`read_eth_ucy`, :func:`read_obsmat`; the scenes of :data:`SCENES`):
  pedestrians seen from above, no robot; one pedestrian of each window is taken as the ego agent
  (``socialnav_lib.real_world.windows``);
- **NavWareSet's robot clips** (:data:`TRACKS_DIR`, :func:`read_navwareset_clip`): 481 short
  clips of 34 scenes, a real robot (HSR or Jackal) among tracked people, compliant or not
  (labels in ``socialnav_lib.real_world.navwareset_scenes``); the robot is the ego agent, as in
  SCAND.

Table III uses the clips (``navwareset.NavWareSetSource``) and five ETH/UCY scenes
(``eth_ucy.EthUcySource``). Every scene in :data:`SCENES` has a reader and pinned checksums.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from socialnav_lib.real_world.fetch import DEFAULT_DEST, check_pinned, missing_error

# --------------------------------------------------------------------------- trajectory table


@dataclass(frozen=True)
class Tracks:
    """All agents of one recorded scene on one time axis (T samples, A agents)."""

    t: np.ndarray
    """(T,) time [s] since the scene's first sample, strictly increasing, t[0] = 0."""
    agent_ids: np.ndarray
    """(A,) int, the agents' ids in the source file (NavWareSet: 0 = robot, 1..5 participants)."""
    xy: np.ndarray
    """(T, A, 2) position [m] in the scene's world frame; NaN where the agent is not present."""
    present: np.ndarray
    """(T, A) bool, the agent was recorded at that sample."""
    ego: int | None
    """Column of the ego agent (the robot, NavWareSet), or None (ETH/UCY: chosen per window)."""
    dataset: str
    """Dataset name, ``navwareset`` or ``eth_ucy``."""
    scene: str
    """Scene name, e.g. ``scene_13`` or ``students003``."""
    source: str
    """File the table was read from."""

    def __post_init__(self) -> None:
        T, A = len(self.t), len(self.agent_ids)
        own = f"{self.source}: Tracks"  # every error names the file the table was read from
        if np.ndim(self.t) != 1 or T < 2:
            raise ValueError(
                f"{own}.t: expected at least 2 distinct time samples (a track needs a motion), "
                f"got shape {np.shape(self.t)}"
            )
        if self.t[0] != 0.0 or not np.all(np.diff(self.t) > 0):
            raise ValueError(f"{own}.t: expected strictly increasing times starting at 0")
        for name, shape in (("xy", (T, A, 2)), ("present", (T, A))):
            if np.shape(getattr(self, name)) != shape:
                got = np.shape(getattr(self, name))
                raise ValueError(f"{own}.{name}: expected shape {shape}, got {got}")
        if not np.all(np.isfinite(self.xy[self.present])):
            raise ValueError(f"{own}.xy: non-finite position where present")
        if self.ego is not None and not 0 <= self.ego < A:
            raise ValueError(f"{own}.ego: expected a column in 0..{A - 1} or None, got {self.ego}")

    @property
    def duration(self) -> float:
        """Recorded time span [s]."""
        return float(self.t[-1])


def _table(t: np.ndarray, ids: np.ndarray, xy: np.ndarray, **meta) -> Tracks:
    """Build a :class:`Tracks` from long rows (time, agent id, x, y); times shifted to start at 0."""
    times, ti = np.unique(t, return_inverse=True)
    agents, ai = np.unique(ids, return_inverse=True)
    table = np.full((len(times), len(agents), 2), np.nan)
    present = np.zeros((len(times), len(agents)), dtype=bool)
    table[ti, ai] = xy
    present[ti, ai] = True
    return Tracks(t=times - times[0], agent_ids=agents, xy=table, present=present, **meta)


def _number(path: Path, row: int, column: str, text: str) -> float:
    """Parse one field; ValueError naming file, 1-based row and column if not a finite number."""
    try:
        value = float(text)
    except ValueError:
        raise ValueError(
            f"{path}, row {row}, column {column!r}: {text!r} is not a number"
        ) from None
    if not math.isfinite(value):
        raise ValueError(f"{path}, row {row}, column {column!r}: {text!r} is not finite (NaN/inf)")
    return value


def _read_text(path: Path) -> str:
    """The UTF-8 text of data file ``path``; FileNotFoundError naming the fetch command (into
    the repository's data folder, ``fetch.DEFAULT_DEST``) if it is missing, ValueError naming the
    file and the row of the first byte that is not UTF-8."""
    if not path.is_file():
        raise missing_error(path, "real-world data file", DEFAULT_DEST)
    data = path.read_bytes()
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        row = data[: exc.start].count(b"\n") + 1
        raise ValueError(
            f"{path}, row {row}: not UTF-8 text (byte {exc.start}: {exc.reason}); expected a "
            "plain-text table"
        ) from None


def _read_fields(path: Path, columns: Sequence[str], sep: str | None, header: bool) -> list:
    """Rows of a text table as ``(line_number, fields)``, the fields ordered as ``columns``.

    With ``header`` the first line names the columns (comma separated) and must hold all of
    ``columns``; without, the rows have exactly ``len(columns)`` fields. ``sep=None`` splits on
    any whitespace. Line numbers are 1-based; empty lines are skipped.
    """
    rows = []
    order, n_expected = list(range(len(columns))), len(columns)
    for line_no, line in enumerate(_read_text(path).splitlines(), start=1):
        if header and line_no == 1:
            names = [c.strip() for c in line.strip().split(",")]
            lacking = [c for c in columns if c not in names]
            if lacking:
                raise ValueError(f"{path}, row 1: header lacks columns {lacking}; got {names}")
            order, n_expected = [names.index(c) for c in columns], len(names)
            continue
        if not line.strip():
            continue
        fields = line.strip().split(sep) if sep else line.split()
        if len(fields) != n_expected:
            raise ValueError(
                f"{path}, row {line_no}: expected {n_expected} columns, got {len(fields)}"
            )
        rows.append((line_no, [fields[i].strip() for i in order]))
    if not rows:
        raise ValueError(f"{path}: no data rows")
    return rows


def _numbers(path: Path, rows: list, columns: Sequence[str]) -> np.ndarray:
    """(R, len(columns)) float array of ``rows`` from :func:`_read_fields`, each field checked."""
    return np.array(
        [
            [_number(path, line_no, c, s) for c, s in zip(columns, f, strict=True)]
            for line_no, f in rows
        ]
    )


def _stamps_ns(rows: list) -> np.ndarray:
    """(R,) int64 Unix time stamps [ns] of ``rows`` whose first field is the (checked) timestamp.

    Nanosecond stamps exceed float64's exact integer range: they stay integers, and times are
    taken as integer differences."""
    return np.array([int(f[0]) if f[0].isdigit() else int(float(f[0])) for _, f in rows])


def _not_later(path: Path, row: int, stamp: int, previous: int) -> None:
    """Raise the ValueError of a time stamp that does not come after the one before it."""
    raise ValueError(
        f"{path}, row {row}, column 'timestamp': {stamp} is not later than the previous row's "
        f"{previous} (time must increase)"
    )


def _increasing_stamps(path: Path, rows: list) -> np.ndarray:
    """:func:`_stamps_ns` of ``rows``, each strictly later than the one before (ValueError
    naming the file, row and column otherwise)."""
    stamps = _stamps_ns(rows)
    for k in range(1, len(rows)):
        if stamps[k] <= stamps[k - 1]:
            _not_later(path, rows[k][0], stamps[k], stamps[k - 1])
    return stamps


TRACKS_DIR = "navwareset_tracks"
"""Folder of NavWareSet's robot clips under the data root: ``NN_poses/*.csv``, 34 scenes."""
_ROBOT_POSE = ("robot_x", "robot_y", "robot_yaw_rad")
LONG_COLUMNS = ("timestamp", "x", "y", "column", *_ROBOT_POSE)
"""Header of the long clip format: one row per tracked participant (``column`` 1..5) and time."""
WIDE_COLUMNS = ("timestamp", *_ROBOT_POSE, *(f"{a}{k}" for k in range(1, 6) for a in "xy"))
"""Header of the wide clip format: one row per time stamp, all five participants."""


def _clip_format(path: Path) -> str:
    """``long`` or ``wide``, told by the header (row 1) of clip ``path``; ValueError if neither."""
    lines = _read_text(path).splitlines()
    names = [c.strip() for c in lines[0].split(",")] if lines else []
    if "column" in names:
        return "long"
    if "x1" in names:
        return "wide"
    raise ValueError(
        f"{path}, row 1: header {names} is neither NavWareSet clip format; expected "
        f"{','.join(LONG_COLUMNS)} or {','.join(WIDE_COLUMNS)}"
    )


def _robot_pose_agrees(path: Path, rows: list, values: np.ndarray, first: np.ndarray) -> None:
    """ValueError naming the row and column where a long clip's robot position differs from the
    one in the first row of the same time stamp (``first``: (R,) index of that row)."""
    for c, name in ((4, "robot_x"), (5, "robot_y")):
        bad = np.flatnonzero(values[:, c] != values[first, c])
        if len(bad):
            k = bad[0]
            raise ValueError(
                f"{path}, row {rows[k][0]}, column {name!r}: {values[k, c]:g} differs from "
                f"row {rows[first[k]][0]}'s {values[first[k], c]:g} at the same timestamp"
            )


def _long_clip(path: Path, rows: list, values: np.ndarray) -> tuple:
    """Long rows (t [s], agent id, xy [m]) of a long-format clip, checked: participant ids
    1..5, time stamps never decreasing and increasing for each participant, one robot position
    per time stamp. The robot (id 0) takes its position from each time stamp's first row."""
    stamps, latest = _stamps_ns(rows), {}  # participant -> its last time stamp
    for k, (line_no, _) in enumerate(rows):
        pid = values[k, 3]
        if pid not in range(1, 6):
            raise ValueError(
                f"{path}, row {line_no}, column 'column': {pid:g} is not a participant id 1..5"
            )
        if k and stamps[k] < stamps[k - 1]:
            _not_later(path, line_no, stamps[k], stamps[k - 1])
        if latest.get(pid) == stamps[k]:
            raise ValueError(
                f"{path}, row {line_no}, column 'timestamp': participant {pid:g} twice at "
                f"timestamp {stamps[k]}"
            )
        latest[pid] = stamps[k]
    _, first, group = np.unique(stamps, return_index=True, return_inverse=True)
    _robot_pose_agrees(path, rows, values, first[group])
    t = (stamps - stamps[0]) / 1e9  # (R,) s; exact division: 5e9 ns is exactly 5.0 s
    ids = np.r_[np.zeros(len(first)), values[:, 3]].astype(np.int64)
    return np.r_[t[first], t], ids, np.r_[values[first, 4:6], values[:, 1:3]]


def _wide_clip(path: Path, rows: list, values: np.ndarray) -> tuple:
    """Long rows (t [s], agent id, xy [m]) of a wide-format clip; time stamps must increase."""
    stamps = _increasing_stamps(path, rows)
    n = len(rows)
    xy = np.concatenate([values[:, 1:3], values[:, 4:]], axis=1)  # (T, 12): robot, x1, y1, ...
    ids = np.broadcast_to(np.arange(6), (n, 6)).ravel()
    return np.repeat((stamps - stamps[0]) / 1e9, 6), ids, xy.reshape(n * 6, 2)


def read_navwareset_clip(path: str | Path, scene: str | None = None) -> Tracks:
    """Read one NavWareSet robot clip (``navwareset_tracks/NN_poses/track_*.csv``), either format.

    The format is told by the header (:data:`LONG_COLUMNS` or :data:`WIDE_COLUMNS`; data
    README). ``timestamp`` is Unix time [ns], positions are in m in one world frame; the yaw is
    checked but not kept. The robot becomes agent id 0 and the ego, participant k agent id k
    (long format: only the participants the clip tracks). Times are seconds from the clip's
    first time stamp (integer differences divided by 1e9). ``scene`` defaults to the folder's
    name. Malformed files raise ValueError naming the file, the 1-based row and the column.
    """
    path = Path(path)
    fmt = _clip_format(path)
    columns = LONG_COLUMNS if fmt == "long" else WIDE_COLUMNS
    rows = _read_fields(path, columns, sep=",", header=True)
    values = _numbers(path, rows, columns)  # (R, len(columns)), every field checked
    t, ids, xy = (_long_clip if fmt == "long" else _wide_clip)(path, rows, values)
    meta = dict(ego=0, dataset="navwareset", scene=scene or path.parent.name, source=str(path))
    return _table(t, ids, xy, **meta)


def _read_frames(path: Path, columns: Sequence[str], sep: str | None) -> np.ndarray:
    """(R, len(columns)) rows of an ETH/UCY file, checked: integer pedestrian ids, frames
    non-decreasing, no pedestrian twice in a frame."""
    rows = _read_fields(path, columns, sep=sep, header=False)
    a = _numbers(path, rows, columns)
    seen: set[tuple[float, float]] = set()
    for k, (line_no, _) in enumerate(rows):
        frame, ped = a[k, 0], a[k, 1]
        if ped != round(ped):
            raise ValueError(
                f"{path}, row {line_no}, column 'ped': {ped:g} is not an integer pedestrian id"
            )
        if k and frame < a[k - 1, 0]:
            raise ValueError(
                f"{path}, row {line_no}: frame {frame:g} comes after frame {a[k - 1, 0]:g} "
                "(time must not decrease)"
            )
        if (frame, ped) in seen:
            raise ValueError(f"{path}, row {line_no}: pedestrian {ped:g} twice in frame {frame:g}")
        seen.add((frame, ped))
    return a


def read_eth_ucy(
    path: str | Path, scene: str | None = None, frames_per_step: int = 10, step_s: float = 0.4
) -> Tracks:
    """Read a 4-column ETH/UCY file (``frame ped x y``, TAB separated, m; Social GAN format).

    Time is ``(frame - first frame) * step_s / frames_per_step``: one annotation step of 10 frame
    ids is 0.4 s (2.5 Hz) by the format's convention. That is right for the UCY scenes and
    ``biwi_hotel`` but not for ``biwi_eth``, whose rows were resampled onto the 10-frame grid from
    6-frame steps (about 1.67x too fast); read ``original_ewap/seq_eth/obsmat.txt`` with
    :func:`read_obsmat` instead.
    """
    path = Path(path)
    a = _read_frames(path, ["frame", "ped", "x", "y"], sep="\t")
    t = a[:, 0] * (step_s / frames_per_step)
    meta = dict(ego=None, dataset="eth_ucy", scene=scene or path.stem, source=str(path))
    return _table(t, a[:, 1].astype(np.int64), a[:, 2:4], **meta)


def read_obsmat(
    path: str | Path, scene: str | None = None, frames_per_step: int = 6, step_s: float = 0.4
) -> Tracks:
    """Read an original EWAP ``obsmat.txt`` (ETH ``seq_eth`` / ``seq_hotel``), whitespace separated.

    Columns ``frame ped pos_x pos_z pos_y v_x v_z v_y`` (m, m/s, world frame); the 2D position is
    (pos_x, pos_y), pos_z is unused. Timing: ``info.txt`` says "annotation was done at 2.5 fps,
    that is with a timestep of 0.4 seconds", and OpenTraj's ``loader_eth`` takes the annotation
    step in frame numbers (fps = step * 2.5): one step is 6 frame numbers in ``seq_eth`` and 10 in
    ``seq_hotel``; time is ``(frame - first frame) * step_s / frames_per_step``.
    """
    path = Path(path)
    cols = ["frame", "ped", "pos_x", "pos_z", "pos_y", "v_x", "v_z", "v_y"]
    a = _read_frames(path, cols, sep=None)
    t = a[:, 0] * (step_s / frames_per_step)
    meta = dict(ego=None, dataset="eth_ucy", scene=scene or path.parent.name, source=str(path))
    return _table(t, a[:, 1].astype(np.int64), a[:, [2, 4]], **meta)


# --------------------------------------------------------------------------- scenes


@dataclass(frozen=True)
class SceneSpec:
    """Where a scene's file lies under ``data/real_world`` and how to read it."""

    dataset: str
    """``eth_ucy`` (NavWareSet is read clip by clip, ``navwareset_scenes``)."""
    scene: str
    """Scene name."""
    path: str
    """File path relative to the data root (the layout of the fetched ``data/real_world``)."""
    reader: str
    """``eth_ucy`` (4 columns, :func:`read_eth_ucy`) or ``obsmat`` (:func:`read_obsmat`)."""
    frames_per_step: int = 10
    """Frame ids per 0.4 s annotation step (ETH/UCY only; 6 for EWAP ``seq_eth``)."""


_ETH = "eth_ucy/all_data"
SCENES: dict[str, SceneSpec] = {
    "seq_eth": SceneSpec(
        "eth_ucy",
        "seq_eth",
        "eth_ucy/original_ewap/seq_eth/obsmat.txt",
        "obsmat",
        frames_per_step=6,
    ),
    "seq_hotel": SceneSpec(
        "eth_ucy",
        "seq_hotel",
        "eth_ucy/original_ewap/seq_hotel/obsmat.txt",
        "obsmat",
        frames_per_step=10,
    ),
    **{
        name: SceneSpec("eth_ucy", name, f"{_ETH}/{name}.txt", "eth_ucy")
        for name in (
            "crowds_zara01",
            "crowds_zara02",
            "crowds_zara03",
            "students001",
            "students003",
            "uni_examples",
        )
    },
}
"""Readable scenes. ``biwi_eth``/``biwi_hotel`` 4-column files are left out: their EWAP
originals (``seq_eth``, ``seq_hotel``) carry the right timing."""


def load_scene(name: str, root: str | Path, verify: bool = True) -> Tracks:
    """Read scene ``name`` (a key of :data:`SCENES`) from the fetched data folder ``root``.

    With ``verify`` the file's SHA-256 is checked against the pinned sources first.
    """
    if name not in SCENES:
        raise ValueError(f"unknown real-world scene {name!r}; expected one of {sorted(SCENES)}")
    spec = SCENES[name]
    path = Path(root) / spec.path
    if not path.is_file():
        raise missing_error(path, f"data file of scene {name!r}", root)
    if verify:
        check_pinned(root, spec.path)
    if spec.reader == "obsmat":
        return read_obsmat(path, scene=name, frames_per_step=spec.frames_per_step)
    return read_eth_ucy(path, scene=name, frames_per_step=spec.frames_per_step)
