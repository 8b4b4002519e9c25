"""Scenario configurations (one environment each) and the batched simulator state."""

from __future__ import annotations

from dataclasses import dataclass, fields
from enum import IntEnum

import numpy as np

from socialnav_lib.world.sim.world import WorldConfig


class Kind(IntEnum):
    """Pedestrian behaviour (docs/protocol.md, Simulator)."""

    WALKING = 0
    """Walks from its start to its goal at its desired speed, then holds there."""
    STANDING = 1
    """Holds its place (its goal); returns to it when pushed."""
    CONVERSATIONAL = 2
    """Member of a standing group of 2 to 4 on a circle facing its centre; holds its place."""
    WALKING_GROUP = 3
    """Member of a group that walks together, kept together by a cohesion force."""


CONVERSATIONAL_SIZES = (2, 3, 4)
"""Allowed sizes of a conversational group (docs/protocol.md, Simulator)."""
REAL_WORLD_SCENARIO = 0
"""Scenario label of a real-world window (replayed crowd)."""
SCENARIO_LABELS = (REAL_WORLD_SCENARIO, 1, 2, 3, 4)
"""Every scenario label a configuration may carry: a real-world window and the paper's four
scenarios (``scenarios.SCENARIOS``); a new scenario adds its label here."""


def _as_array(owner: object, name: str, dtype: type) -> None:
    """Store field ``name`` of frozen dataclass ``owner`` as a numpy array of ``dtype``."""
    try:
        value = np.asarray(getattr(owner, name), dtype=dtype)
    except (TypeError, ValueError) as exc:
        raise ValueError(
            f"{type(owner).__name__}.{name}: not an array of {dtype.__name__}"
        ) from exc
    object.__setattr__(owner, name, value)


def _check_shape(owner: str, name: str, value: np.ndarray, shape: tuple[int, ...]) -> None:
    if value.shape != shape:
        raise ValueError(f"{owner}.{name}: expected shape {shape}, got {value.shape}")


def _check_finite(owner: str, name: str, value: np.ndarray) -> None:
    if not np.all(np.isfinite(value)):
        raise ValueError(f"{owner}.{name}: holds NaN or inf")


@dataclass(frozen=True, eq=False)
class ReplayTracks:
    """Recorded pedestrians for replay mode: they follow their tracks and do not react."""

    t: np.ndarray
    """(T,) time stamps [s], strictly increasing, t[0] = 0."""
    xy: np.ndarray
    """(T, N, 2) positions [m]; finite everywhere (an absent pedestrian holds its nearest known
    position)."""
    present: np.ndarray
    """(T, N) bool: pedestrian k is in the scene at t."""

    def __post_init__(self) -> None:
        _as_array(self, "t", float)
        _as_array(self, "xy", float)
        _as_array(self, "present", bool)

    def validate(self, n_peds: int) -> None:
        """Raise ValueError naming the field if the tracks are malformed or not for ``n_peds``."""
        T = self.t.shape[0] if self.t.ndim == 1 else -1
        if T < 1:
            raise ValueError(f"ReplayTracks.t: expected shape (T,) with T >= 1, got {self.t.shape}")
        _check_finite("ReplayTracks", "t", self.t)
        if self.t[0] != 0.0 or np.any(np.diff(self.t) <= 0):
            raise ValueError("ReplayTracks.t: expected strictly increasing times with t[0] = 0")
        _check_shape("ReplayTracks", "xy", self.xy, (T, n_peds, 2))
        _check_finite("ReplayTracks", "xy", self.xy)
        _check_shape("ReplayTracks", "present", self.present, (T, n_peds))


@dataclass(frozen=True, eq=False)
class ScenarioConfig:
    """One environment: its pedestrians, the robot's start and goal (and optionally replay tracks).

    Arrays are converted to numpy on construction; :meth:`validate` checks them against a world.
    """

    scenario: int
    """Scenario 1..4 (0 for a real-world window): one of :data:`SCENARIO_LABELS`."""
    ped_kind: np.ndarray
    """(N,) int, :class:`Kind` values."""
    ped_start: np.ndarray
    """(N, 2) start positions [m]."""
    ped_goal: np.ndarray
    """(N, 2) goals [m]; standing and conversational pedestrians: their place."""
    ped_speed: np.ndarray
    """(N,) desired speed v0 [m/s], >= 0 (0 for standing and conversational)."""
    ped_group: np.ndarray
    """(N,) int group id, -1 = none (required >= 0 for group kinds, -1 for the others)."""
    robot_start: np.ndarray
    """(2,) robot start position [m]."""
    robot_heading: float
    """Robot start heading [rad]."""
    robot_goal: np.ndarray
    """(2,) robot goal [m]."""
    seed: int = 0
    """The seed this configuration was drawn with (metadata)."""
    replay: ReplayTracks | None = None
    """Recorded tracks (replay mode) or None (reactive Social Force pedestrians)."""

    def __post_init__(self) -> None:
        for name in ("ped_kind", "ped_group"):
            _as_array(self, name, np.int64)
        for name in ("ped_start", "ped_goal", "ped_speed", "robot_start", "robot_goal"):
            _as_array(self, name, float)

    @property
    def n_peds(self) -> int:
        """N, the number of pedestrians."""
        return int(self.ped_kind.shape[0]) if self.ped_kind.ndim == 1 else -1

    def validate(self, world: WorldConfig) -> None:
        """Raise ValueError naming the field if this configuration does not fit ``world``."""
        own = "ScenarioConfig"
        N = self.n_peds
        label = self.scenario
        if (
            not isinstance(label, (int, np.integer))
            or isinstance(label, bool)
            or label not in SCENARIO_LABELS
        ):
            raise ValueError(
                f"{own}.scenario: expected a label in {SCENARIO_LABELS}, got {self.scenario!r}"
            )
        if self.ped_kind.ndim != 1:
            raise ValueError(f"{own}.ped_kind: expected shape (N,), got {self.ped_kind.shape}")
        if not 1 <= N <= world.n_max:
            raise ValueError(f"{own}.ped_kind: N = {N} pedestrians, expected 1..{world.n_max}")
        shapes = {"ped_start": (N, 2), "ped_goal": (N, 2), "ped_speed": (N,), "ped_group": (N,)}
        shapes.update({"robot_start": (2,), "robot_goal": (2,)})
        for name, shape in shapes.items():
            _check_shape(own, name, getattr(self, name), shape)
        for name in ("ped_start", "ped_goal", "ped_speed", "robot_start", "robot_goal"):
            _check_finite(own, name, getattr(self, name))
        if not np.isfinite(self.robot_heading):
            raise ValueError(
                f"{own}.robot_heading: expected a finite angle, got {self.robot_heading}"
            )
        if np.any(self.ped_speed < 0):
            raise ValueError(f"{own}.ped_speed: expected >= 0, got {self.ped_speed.tolist()}")
        if not np.all(np.isin(self.ped_kind, [int(k) for k in Kind])):
            raise ValueError(f"{own}.ped_kind: expected Kind values 0..3, got {self.ped_kind}")
        self._validate_groups()
        if world.hall is not None:
            x0, y0, x1, y1 = world.hall
            for name in ("ped_start", "ped_goal", "robot_start", "robot_goal"):
                xy = getattr(self, name).reshape(-1, 2)
                inside = (xy[:, 0] >= x0) & (xy[:, 0] <= x1) & (xy[:, 1] >= y0) & (xy[:, 1] <= y1)
                if not np.all(inside):
                    raise ValueError(
                        f"{own}.{name}: position {xy[~inside][0].tolist()} is outside the hall "
                        f"{world.hall}"
                    )
        if self.replay is not None:
            self.replay.validate(N)
        else:
            self._validate_no_overlap(world)

    def _validate_no_overlap(self, world: WorldConfig) -> None:
        """Reactive pedestrians start with no two bodies overlapping (centre distance at least
        the sum of the radii), the robot's included: a Social Force between coincident bodies
        has no direction. Replayed crowds are recorded data and are not checked."""
        gaps = np.linalg.norm(self.ped_start[:, None] - self.ped_start[None], axis=-1)  # (N, N)
        i, j = np.nonzero(np.triu(gaps < 2 * world.ped_radius, k=1))
        if len(i):
            raise ValueError(
                f"ScenarioConfig.ped_start: pedestrians {i[0]} and {j[0]} start "
                f"{gaps[i[0], j[0]]:.3f} m apart, expected >= 2 ped_radius = "
                f"{2 * world.ped_radius} m (bodies must not overlap)"
            )
        to_robot = np.linalg.norm(self.ped_start - self.robot_start, axis=-1)  # (N,)
        clearance = world.ped_radius + world.robot_radius
        if np.any(to_robot < clearance):
            k = int(np.argmin(to_robot))
            raise ValueError(
                f"ScenarioConfig.robot_start: {to_robot[k]:.3f} m from pedestrian {k}'s start, "
                f"expected >= ped_radius + robot_radius = {clearance} m (bodies must not overlap)"
            )

    def _validate_groups(self) -> None:
        kind, group = self.ped_kind, self.ped_group
        grouped = (kind == Kind.CONVERSATIONAL) | (kind == Kind.WALKING_GROUP)
        if np.any(group < -1) or np.any(grouped & (group < 0)) or np.any(~grouped & (group >= 0)):
            raise ValueError(
                "ScenarioConfig.ped_group: expected ids >= 0 for CONVERSATIONAL and WALKING_GROUP "
                f"pedestrians and -1 for the others, got {group.tolist()} for kinds {kind.tolist()}"
            )
        for g in np.unique(group[group >= 0]):
            members = kind[group == g]
            if np.any(members != members[0]):
                raise ValueError(f"ScenarioConfig.ped_group: group {g} mixes kinds {members}")
            if members[0] == Kind.CONVERSATIONAL and len(members) not in CONVERSATIONAL_SIZES:
                raise ValueError(
                    f"ScenarioConfig.ped_group: conversational group {g} has {len(members)} "
                    f"members, expected {CONVERSATIONAL_SIZES}"
                )
            if members[0] == Kind.WALKING_GROUP and len(members) < 2:
                raise ValueError(f"ScenarioConfig.ped_group: walking group {g} has 1 member")


@dataclass
class SimState:
    """State of B environments with M = world.n_max pedestrian slots each.

    Masked slots (``ped_mask`` False) exert and feel no force; in simulation they sit at the
    origin with zero velocity, in replay they hold their nearest known position.
    """

    t: float
    """Time [s], common to all environments."""
    ped_pos: np.ndarray
    """(B, M, 2) pedestrian positions [m]."""
    ped_vel: np.ndarray
    """(B, M, 2) pedestrian velocities [m/s]."""
    ped_mask: np.ndarray
    """(B, M) bool: a real pedestrian (present now, in replay)."""
    ped_goal: np.ndarray
    """(B, M, 2) goals / places [m]."""
    ped_speed: np.ndarray
    """(B, M) desired speeds v0 [m/s]."""
    ped_kind: np.ndarray
    """(B, M) int, :class:`Kind` values."""
    ped_group: np.ndarray
    """(B, M) int group ids, -1 = none."""
    robot_pose: np.ndarray
    """(B, 3) robot x [m], y [m], heading [rad]."""
    robot_vel: np.ndarray
    """(B, 2) robot v [m/s], omega [rad/s]."""
    robot_goal: np.ndarray
    """(B, 2) robot goal [m]."""

    @property
    def n_envs(self) -> int:
        """B, the number of environments."""
        return int(self.robot_pose.shape[0])

    @property
    def n_slots(self) -> int:
        """M, the pedestrian slots per environment."""
        return int(self.ped_mask.shape[1])

    def copy(self) -> SimState:
        """A deep copy (all arrays copied)."""
        return SimState(
            t=self.t, **{f.name: getattr(self, f.name).copy() for f in fields(self)[1:]}
        )

    def repeat(self, k: int) -> SimState:
        """Each environment repeated k times: env b -> rows b*k .. b*k+k-1, shapes (B*k, ...)."""
        if not isinstance(k, (int, np.integer)) or k < 1:
            raise ValueError(f"SimState.repeat: k must be an integer >= 1, got {k!r}")
        arrays = {f.name: np.repeat(getattr(self, f.name), k, axis=0) for f in fields(self)[1:]}
        return SimState(t=self.t, **arrays)
