"""Real-world trajectory data: sources, fetch, and readers into one trajectory table per scene.

The paper's real-world test (Sec. IV-B) uses SCAND with DR-SPAAM detections, which are not
obtainable here. docs/protocol.md (Real-world protocol) replaces them with public data:

- **ETH/UCY** (``eth_ucy``): pedestrians seen from above, no robot; one pedestrian of each
  window is taken as the ego agent (``socialnav_lib.real_world.windows``);
- **NavWareSet scene 13** (``navwareset``): a real robot (Toyota HSR) among 5 tracked people,
  250 s at 10 Hz; the robot is the ego agent, as in SCAND;

and **NavWareSet's robot clips** (:data:`TRACKS_DIR`, :func:`read_navwareset_clip`): 481 short
clips of 34 scenes, HSR or Jackal, compliant or not (labels in ``socialnav_lib.real_world.navwareset_scenes``).

Table III uses the clips (``clip_windows.NavWareSetSource``) and five ETH/UCY scenes
(``eth_ucy_windows.EthUcySource``); scene 13's continuous recording is read here but no longer
part of the experiment (its clips are among the non-compliant reference scenes). Every scene in
:data:`SCENES` has a reader and pinned checksums.

Data live in ``data/real_world/`` (never committed), filled by::

    python -m socialnav_lib.real_world fetch --from ../shared/data   # copy from a local folder
    python -m socialnav_lib.real_world fetch --download              # from GitHub, pinned commits

Either way each file's SHA-256 is checked against ``real_world_sources.json`` (repository,
commit, path and checksum of every file, taken from the sources' READMEs).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
import urllib.error
import urllib.request
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from socialnav_lib.core.artefacts import write_bytes
from socialnav_lib.core.layout import Layout

DEFAULT_DEST = str(Layout(Path()).real_world_data)
"""Where the fetched files go, relative to the project root (``Layout.real_world_data``;
ignored by git)."""
DEFAULT_SOURCE_DIR = "../shared/data"
"""Default local folder for ``fetch --from`` (relative to the project root)."""
FETCH_COMMAND = f"python -m socialnav_lib.real_world fetch --from {DEFAULT_SOURCE_DIR}"
"""The command named by every error about missing real-world data."""
SOURCES_FILE = Path(__file__).with_name("sources.json")
"""Pinned sources: repository, commit, path and SHA-256 of every file."""


class FetchError(RuntimeError):
    """A real-world file could not be obtained (no local folder and no network)."""


def _missing(path: Path, what: str) -> FileNotFoundError:
    return FileNotFoundError(
        f"{path}: {what} not found; fill {DEFAULT_DEST}/ first with: {FETCH_COMMAND} "
        "(or: python -m socialnav_lib.real_world fetch --download)"
    )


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
    """The UTF-8 text of data file ``path``; FileNotFoundError naming the fetch command if it is
    missing, ValueError naming the file and the row of the first byte that is not UTF-8."""
    if not path.is_file():
        raise _missing(path, "real-world data file")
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


def read_navwareset(path: str | Path, scene: str = "scene_13") -> Tracks:
    """Read NavWareSet's ``<scene>_robot_and_participants.csv`` (robot pose and 5 people, 10 Hz).

    Header ``timestamp,robot_x,robot_y,robot_yaw_rad,x1,y1,...,x5,y5``; ``timestamp`` in integer
    ns (Unix epoch), positions in m, all in one world frame and on one clock (data README). The
    robot becomes agent id 0 and the ego; participant k becomes agent id k. Every row must have a
    strictly later timestamp than the row before.
    """
    path = Path(path)
    columns = ["timestamp", "robot_x", "robot_y", *(f"{a}{k}" for k in range(1, 6) for a in "xy")]
    rows = _read_fields(path, columns, sep=",", header=True)
    values = _numbers(path, rows, columns)  # (T, 13); checks every field, NaN included
    stamps = _increasing_stamps(path, rows)
    # (T,) s; multiplied, not divided as read_navwareset_clip does, so that the windows of the
    # committed Table III stay bit-identical
    t = (stamps - stamps[0]).astype(np.float64) * 1e-9
    xy = values[:, 1:].reshape(len(rows), 6, 2)  # (T, robot + 5 people, 2)
    return Tracks(
        t=t,
        agent_ids=np.arange(6),
        xy=xy,
        present=np.ones((len(rows), 6), dtype=bool),
        ego=0,
        dataset="navwareset",
        scene=scene,
        source=str(path),
    )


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
    """``navwareset`` or ``eth_ucy``."""
    scene: str
    """Scene name."""
    path: str
    """File path relative to the data root (the same layout as ``../shared/data``)."""
    reader: str
    """``navwareset``, ``eth_ucy`` (4 columns) or ``obsmat``."""
    frames_per_step: int = 10
    """Frame ids per 0.4 s annotation step (ETH/UCY only; 6 for EWAP ``seq_eth``)."""


_ETH = "eth_ucy/all_data"
SCENES: dict[str, SceneSpec] = {
    "scene_13": SceneSpec(
        "navwareset", "scene_13", "navwareset/scene_13/13_robot_and_participants.csv", "navwareset"
    ),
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


def load_scene(name: str, root: str | Path = DEFAULT_DEST, verify: bool = True) -> Tracks:
    """Read scene ``name`` (a key of :data:`SCENES`) from the fetched data under ``root``.

    With ``verify`` the file's SHA-256 is checked against the pinned sources first.
    """
    if name not in SCENES:
        raise ValueError(f"unknown real-world scene {name!r}; expected one of {sorted(SCENES)}")
    spec = SCENES[name]
    path = Path(root) / spec.path
    if not path.is_file():
        raise _missing(path, f"data file of scene {name!r}")
    if verify:
        check_pinned(root, spec.path)
    if spec.reader == "navwareset":
        return read_navwareset(path, scene=name)
    if spec.reader == "obsmat":
        return read_obsmat(path, scene=name, frames_per_step=spec.frames_per_step)
    return read_eth_ucy(path, scene=name, frames_per_step=spec.frames_per_step)


# --------------------------------------------------------------------------- sources and fetch


@dataclass(frozen=True)
class SourceFile:
    """One file of ``data/real_world`` and where it comes from (``real_world_sources.json``)."""

    path: str
    """Path relative to the data root."""
    repo: str
    """GitHub ``owner/name``."""
    commit: str
    """Pinned commit (40 hex digits)."""
    repo_path: str
    """Path inside the repository."""
    sha256: str
    """SHA-256 of the file's bytes (hex)."""
    size: int
    """File size [bytes]."""

    @property
    def url(self) -> str:
        """Raw download URL at the pinned commit."""
        return f"https://raw.githubusercontent.com/{self.repo}/{self.commit}/{self.repo_path}"


def load_sources(path: str | Path | None = None) -> list[SourceFile]:
    """The pinned source files listed in ``path`` (default :data:`SOURCES_FILE`)."""
    data = json.loads(Path(path or SOURCES_FILE).read_text(encoding="utf-8"))
    return [SourceFile(**entry) for entry in data["files"]]


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _check_digest(origin: str | Path, data: bytes, source: SourceFile) -> None:
    got = _sha256(data)
    if got != source.sha256:
        raise ValueError(
            f"{origin}: SHA-256 {got} does not match the pinned {source.sha256} of "
            f"{source.repo}@{source.commit[:12]}:{source.repo_path}; "
            "the file is not the published one"
        )


def check_pinned(root: str | Path, rel: str, sources: dict[str, SourceFile] | None = None) -> None:
    """Check that ``root/rel`` has the SHA-256 pinned for ``rel`` (``sources``: path -> entry,
    default :func:`load_sources`); ValueError naming the file if it is not pinned or differs."""
    sources = sources if sources is not None else {s.path: s for s in load_sources()}
    if rel not in sources:
        raise ValueError(f"{rel}: no pinned checksum in {SOURCES_FILE.name}")
    path = Path(root) / rel
    _check_digest(path, path.read_bytes(), sources[rel])


def _download(url: str, timeout: float = 30.0) -> bytes:
    """The bytes at ``url`` (urllib; raises OSError / URLError on network failure)."""
    with urllib.request.urlopen(url, timeout=timeout) as response:  # noqa: S310 (https only)
        return response.read()


def fetch(
    dest: str | Path = DEFAULT_DEST,
    source_dir: str | Path | None = None,
    *,
    progress: bool = True,
) -> list[Path]:
    """Fill ``dest`` with every pinned real-world file and verify its SHA-256.

    Files come from ``source_dir`` (same layout, e.g. ``../shared/data``) when given, else are
    downloaded from ``raw.githubusercontent.com`` at the pinned commits. A file already in
    ``dest`` with the right checksum is kept. Nothing is written unless its checksum matches
    (ValueError naming the file otherwise); writes are atomic. Returns the files' paths.
    """
    dest = Path(dest)
    if source_dir is not None and not Path(source_dir).is_dir():
        raise FileNotFoundError(
            f"{source_dir}: source folder not found; pass the folder holding navwareset/, "
            "navwareset_tracks/ and eth_ucy/ with --from DIR, or download with --download"
        )
    written = []
    for src in tqdm(load_sources(), desc="fetch real-world data", disable=not progress):
        target = dest / src.path
        if target.is_file() and _sha256(target.read_bytes()) == src.sha256:
            written.append(target)
            continue
        if source_dir is not None:
            origin: str | Path = Path(source_dir) / src.path
            if not Path(origin).is_file():
                raise FileNotFoundError(f"{origin}: source file not found (needed for {src.path})")
            data = Path(origin).read_bytes()
        else:
            origin = src.url
            try:
                data = _download(src.url)
            except (OSError, urllib.error.URLError) as exc:
                raise FetchError(
                    f"could not download {src.url} ({exc}). Without network, copy the files "
                    f"from a local folder instead: {FETCH_COMMAND} (the --from option names "
                    "the folder holding navwareset/, navwareset_tracks/ and eth_ucy/)"
                ) from exc
        _check_digest(origin, data, src)
        write_bytes(target, data)
        written.append(target)
    return written


def verify(root: str | Path = DEFAULT_DEST) -> None:
    """Check that every pinned file is under ``root`` with its checksum (raise otherwise)."""
    for src in load_sources():
        path = Path(root) / src.path
        if not path.is_file():
            raise _missing(path, "real-world data file")
        _check_digest(path, path.read_bytes(), src)


def main(argv: Sequence[str] | None = None) -> int:
    """CLI: ``python -m socialnav_lib.real_world fetch [--from DIR | --download] [--dest DIR]``."""
    parser = argparse.ArgumentParser(prog="python -m socialnav_lib.real_world")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("fetch", help="copy or download the real-world data, verify checksums")
    p.add_argument(
        "--from",
        dest="source_dir",
        default=DEFAULT_SOURCE_DIR,
        help=f"local folder holding the data folders, e.g. eth_ucy/ (default {DEFAULT_SOURCE_DIR})",
    )
    p.add_argument(
        "--download",
        action="store_true",
        help="download from GitHub at the pinned commits instead of copying",
    )
    p.add_argument("--dest", default=DEFAULT_DEST, help=f"target folder (default {DEFAULT_DEST})")
    sub.add_parser("verify", help="check the fetched files' checksums").add_argument(
        "--dest", default=DEFAULT_DEST
    )
    args = parser.parse_args(argv)
    try:
        if args.command == "verify":
            verify(args.dest)
            print(f"{args.dest}: all {len(load_sources())} files present with pinned checksums")
            return 0
        paths = fetch(args.dest, None if args.download else args.source_dir)
    except (FetchError, FileNotFoundError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(f"wrote {len(paths)} verified files under {args.dest}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
