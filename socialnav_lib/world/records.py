"""Episode records: everything that happened in one episode, and their storage.

An :class:`EpisodeRecord` is what the metrics (``socialnav_lib.world.metrics``) are pure functions of.
It carries its own thresholds, so a record scored later is scored as it was defined.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from socialnav_lib.core.atomic import atomic_path


@dataclass(frozen=True)
class Thresholds:
    """Distances and limits that define the metrics (paper Sec. IV-A "Evaluation";
    docs/protocol.md, Metrics).

    Every value must be finite and > 0, with ``intimate <= personal``; ValueError naming the
    field otherwise.
    """

    ped_radius: float = 0.2
    """Pedestrian body radius r_ped [m]; d_k = |p_robot - p_k| - r_ped (SEAN's convention)."""
    robot_radius: float = 0.25
    """Robot body radius r_robot [m]; a collision is an entry into d_k < r_robot."""
    intimate: float = 0.45
    """Intimate zone (Hall 1966) [m]; IZIC counts entries into d_k < intimate."""
    personal: float = 1.2
    """Personal zone (Hall 1966) [m]; PZIC counts entries into d_k < personal."""
    goal_tolerance: float = 0.75
    """Success radius around the goal [m] (paper: 0.75 m)."""
    time_limit: float = 60.0
    """Episode time limit [s]."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
                raise ValueError(f"Thresholds.{f.name}: expected a number, got {value!r}")
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"Thresholds.{f.name}: expected a finite value > 0, got {value}")
        if not self.intimate <= self.personal:
            raise ValueError(
                f"Thresholds.intimate: expected <= personal ({self.personal} m; the intimate "
                f"zone lies inside the personal one), got {self.intimate}"
            )


def at_goal(distance: np.ndarray, radius: float) -> np.ndarray:
    """Which distances to the goal [m] count as arrived: ``distance <= radius`` (a robot exactly
    on the radius has arrived). The one arrival rule: ``metrics`` (success, navigation time,
    the episode's end) and ``rollout.Ending`` (when an episode stops) both use it."""
    return np.asarray(distance) <= radius


_PER_STEP = ("t", "robot_pose", "robot_vel", "ped_pos", "ped_vel", "ped_present")
"""The per-step arrays of a record (first axis T)."""
_ARRAYS = (
    "t",
    "robot_pose",
    "robot_vel",
    "ped_pos",
    "ped_vel",
    "ped_present",
    "ped_kind",
    "robot_goal",
)


@dataclass(frozen=True)
class EpisodeRecord:
    """One episode, sampled every control step.

    T is the number of recorded steps (the episode ends at success or at the time limit),
    N the number of pedestrians of this episode.
    """

    t: np.ndarray
    """(T,) time [s], t[0] = 0."""
    robot_pose: np.ndarray
    """(T, 3) robot x [m], y [m], heading [rad]."""
    robot_vel: np.ndarray
    """(T, 2) robot linear [m/s] and angular [rad/s] velocity."""
    ped_pos: np.ndarray
    """(T, N, 2) pedestrian positions [m]."""
    ped_vel: np.ndarray
    """(T, N, 2) pedestrian velocities [m/s]."""
    ped_present: np.ndarray
    """(T, N) bool: pedestrian k is in the scene at step t (always True in simulation)."""
    ped_kind: np.ndarray
    """(N,) int, ``socialnav_lib.world.sim.Kind`` values."""
    robot_goal: np.ndarray
    """(2,) goal position [m]."""
    scenario: int
    """Scenario 1..4 (0 for a real-world window)."""
    n_peds: int
    """N, the number of pedestrians."""
    seed: int
    """Seed of the scenario configuration."""
    method: str
    """Name of the policy that drove the robot."""
    thresholds: Thresholds = field(default_factory=Thresholds)
    """Metric thresholds of this episode."""
    info: dict = field(default_factory=dict)
    """Small JSON-serialisable extras (e.g. the demonstrator's style)."""

    def __post_init__(self) -> None:
        T = len(self.t)
        N = int(self.n_peds)
        expected = {
            "robot_pose": (T, 3),
            "robot_vel": (T, 2),
            "ped_pos": (T, N, 2),
            "ped_vel": (T, N, 2),
            "ped_present": (T, N),
            "ped_kind": (N,),
            "robot_goal": (2,),
        }
        if np.ndim(self.t) != 1 or T < 1:
            raise ValueError(
                f"EpisodeRecord.t: expected shape (T,) with T >= 1, got {np.shape(self.t)}"
            )
        for name, shape in expected.items():
            got = np.shape(getattr(self, name))
            if got != shape:
                raise ValueError(f"EpisodeRecord.{name}: expected shape {shape}, got {got}")

    @property
    def duration(self) -> float:
        """Recorded time span [s]."""
        return float(self.t[-1] - self.t[0])

    def head(self, n_steps: int) -> EpisodeRecord:
        """The record of its first ``n_steps`` steps (all of it if it is shorter)."""
        if n_steps < 1:
            raise ValueError(f"n_steps: expected >= 1, got {n_steps}")
        cut = {name: getattr(self, name)[:n_steps] for name in _PER_STEP}
        return replace(self, **cut)


def save_npz(path: str | Path, arrays: dict[str, np.ndarray]) -> Path:
    """Write ``arrays`` to one compressed ``.npz`` file, atomically; returns the path."""
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)
    return Path(path)


def save_records(path: str | Path, records: list[EpisodeRecord]) -> None:
    """Write ``records`` to one ``.npz`` file, atomically (write to a temp file, then rename)."""
    arrays: dict[str, np.ndarray] = {}
    meta = []
    for i, rec in enumerate(records):
        for name in _ARRAYS:
            arrays[f"{i}/{name}"] = np.asarray(getattr(rec, name))
        meta.append(
            {
                "scenario": int(rec.scenario),
                "n_peds": int(rec.n_peds),
                "seed": int(rec.seed),
                "method": rec.method,
                "thresholds": asdict(rec.thresholds),
                "info": rec.info,
            }
        )
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode("utf-8"), dtype=np.uint8)
    save_npz(path, arrays)


def load_records(path: str | Path) -> list[EpisodeRecord]:
    """Read records written by :func:`save_records`; ValueError naming the file and field if bad."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such episode-record file")
    try:
        with np.load(path, allow_pickle=False) as data:
            contents = {k: data[k] for k in data.files}
    except Exception as exc:  # truncated or not an npz
        raise ValueError(f"{path}: not a readable episode-record file ({exc})") from exc
    if "meta" not in contents:
        raise ValueError(f"{path}: missing field 'meta'")
    meta = json.loads(contents["meta"].tobytes().decode("utf-8"))
    known = {f.name for f in fields(Thresholds)}
    records = []
    for i, m in enumerate(meta):
        missing = [n for n in _ARRAYS if f"{i}/{n}" not in contents]
        if missing:
            raise ValueError(f"{path}: record {i} is missing field '{missing[0]}'")
        arrays = {n: contents[f"{i}/{n}"] for n in _ARRAYS}
        for n in ("t", "robot_pose", "robot_vel", "ped_pos", "ped_vel", "robot_goal"):
            if not np.all(np.isfinite(arrays[n])):
                raise ValueError(f"{path}: record {i} field '{n}' holds NaN or inf")
        try:
            records.append(
                EpisodeRecord(
                    **arrays,
                    scenario=m["scenario"],
                    n_peds=m["n_peds"],
                    seed=m["seed"],
                    method=m["method"],
                    thresholds=Thresholds(
                        **{k: v for k, v in m["thresholds"].items() if k in known}
                    ),
                    info=m["info"],
                )
            )
        except ValueError as exc:
            raise ValueError(f"{path}: record {i}: {exc}") from exc
    return records


RECORDS_FILE = "records.npz"
"""The file of the episode records inside a rollout artefact (an evaluation or a demonstrator
job's) and inside a demonstration dataset directory (``dataset.save_dataset``)."""


def by_method_run(results, read: Callable[[Path], list]) -> dict[str, list[list]]:
    """{method: [what ``read`` gives of run 0's artefacts, run 1's, ...]} of rollout job results
    (dicts with ``method``, ``run`` and ``artefact``, read as ``read(Path(artefact))``); the
    lists of several results of one (method, run), e.g. one per crowd size, are joined in the
    order of ``results``."""
    out: dict[str, dict[int, list]] = {}
    for r in results:
        runs = out.setdefault(r["method"], {})
        runs.setdefault(int(r["run"]), []).extend(read(Path(r["artefact"])))
    return {m: [runs[k] for k in sorted(runs)] for m, runs in out.items()}


def records_by_method_run(results) -> dict[str, list[list[EpisodeRecord]]]:
    """:func:`by_method_run` of the records (:data:`RECORDS_FILE`) of rollout job results."""
    return by_method_run(results, lambda entry: load_records(entry / RECORDS_FILE))
