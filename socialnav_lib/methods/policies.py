"""The learned methods behind the one :class:`~socialnav_lib.world.rollout.Policy` interface.

Three wrappers, one per method family, each planning for a batch of B environments at once and
computing only for the environments still running (``obs.active``; finished ones get a cheap
"hold" path):

- :class:`CNMPPolicy` (GE+CNMP and its ablations "lambda = 0" and "raw states"): condition the
  CNMP on the current observation (t, p_t, z_t, g) and hand the mean of the predicted robot
  positions at t + dt .. t + H to the controller (paper Sec. III-D "Inference"), re-planning
  every ``replan_period``.
- :class:`BCPolicy` (BC on [raw state, g], GE+BC on [z, p, g]): roll the one-step model forward
  on its own displacements to build a short reference path (paper Sec. IV-B "Baselines").
- :class:`DiffusionPolicyWrapper` (Diffusion Policy): observation horizon 2, DDIM sampling of
  16 actions, 8 executed before re-planning (Chi et al. 2023).

A :class:`CrowdEncoder` turns an observation's crowd into the state z every model was trained
on: the GFAE embedding of the crowd graph (``graphs.crowd_graphs`` with the training
normalisation ``SIM_CENTRE`` / ``SIM_SCALE``) or the raw padded state (``graphs.raw_states``).
Positions enter the models in the same normalised frame, p_n = (p - centre) / scale.

Choices the paper leaves open (listed in the README "Deviations"; the values Table I uses are
picked on validation episodes, ``socialnav_lib.experiments.choices``):

- CNMP: the plain mean mu(t + k dt) by default (the paper's inference), or anchored at the robot,
  xy(t + k dt) = p_t + mu(t + k dt) - mu(t), so that an error of mu at the conditioning time
  does not make the controller jump (``anchor``); ``n_context`` > 1 adds the last observations
  of the episode (at previous plans) as extra conditioning points (default 1: the current one,
  as in the paper); the re-planning period.
- BC: the crowd is moved by its observed velocities during the forward roll (constant-velocity
  prediction; ``crowd_motion="hold"`` keeps it at its observed positions), and the state is
  re-built (for GE+BC: re-embedded) at every predicted robot position.
- Diffusion Policy: the wrapper is called every control step so it can keep the previous
  observation (T_o = 2 consecutive steps, as in training) and samples a new plan every
  T_a = 8 calls; between samples it returns the same :class:`ReferencePath` object. The path
  holds the predicted positions from the current step to the end of the prediction (the 8
  executed ones and the 7 after them) and is extended linearly for ``extend`` seconds, so that
  the shared controller's carrot (1 s ahead) stays on the prediction while the 8 steps execute.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch

from socialnav_lib.core.seeding import torch_generator
from socialnav_lib.demos.graphs import (
    SIM_CENTRE,
    SIM_SCALE,
    CrowdGraphs,
    crowd_graphs,
    nearest_crowd,
    raw_states,
)
from socialnav_lib.methods.bc.model import BC, bc_rollout_path, bc_state
from socialnav_lib.methods.cnmp.model import CNMP
from socialnav_lib.methods.diffusion.model import DiffusionPolicy, make_schedulers, sample_actions
from socialnav_lib.methods.gfae.model import GFAE, embed
from socialnav_lib.world.rollout import Observation, ReferencePath
from socialnav_lib.world.sim.state import ScenarioConfig
from socialnav_lib.world.sim.world import WorldConfig

__all__ = [
    "BCPlanConfig",
    "BCPolicy",
    "CNMPPlanConfig",
    "CNMPPolicy",
    "CrowdEncoder",
    "DiffusionPlanConfig",
    "DiffusionPolicyWrapper",
    "hold_path",
    "observe_active",
]


class CrowdEncoder:
    """Crowd state z of observations: GFAE embedding (``gfae`` given) or raw padded state.

    ``n_max`` pedestrian slots (the world's; 7 in simulation), positions normalised as
    (p - ``centre``) / ``scale`` exactly as the training graphs (``graphs.graphs_from_records``).
    ``nearest`` = True: observations with more than ``n_max`` pedestrian slots are seen through
    ``graphs.nearest_crowd`` (the ``n_max`` present pedestrians nearest to the robot), so that a
    model trained with N_max = 7 can run in a crowd of 12 (issue 14); with at most ``n_max``
    slots nothing changes. False (default): more slots than ``n_max`` raise a ValueError.
    """

    def __init__(
        self,
        gfae: GFAE | None,
        n_max: int,
        centre: Sequence[float] = SIM_CENTRE,
        scale: float = SIM_SCALE,
        nearest: bool = False,
    ) -> None:
        if gfae is not None and gfae.n_slots != n_max + 1:
            raise ValueError(
                f"gfae: expected a GFAE with n_max + 1 = {n_max + 1} node slots, got {gfae.n_slots}"
            )
        self.gfae, self.n_max, self.nearest = gfae, int(n_max), bool(nearest)
        self.centre = np.asarray(centre, dtype=np.float64)
        self.scale = float(scale)

    @property
    def dim(self) -> int:
        """d, the width of z: the GFAE embedding size, or 2 (n_max + 1) raw coordinates."""
        return self.gfae.cfg.embedding_dim if self.gfae is not None else 2 * (self.n_max + 1)

    def normalise(self, xy: np.ndarray) -> np.ndarray:
        """World positions [m] (..., 2) -> the models' frame (p - centre) / scale."""
        return (np.asarray(xy, dtype=np.float64) - self.centre) / self.scale

    def denormalise(self, xy: np.ndarray) -> np.ndarray:
        """The models' frame (..., 2) -> world positions [m]."""
        return np.asarray(xy, dtype=np.float64) * self.scale + self.centre

    def graphs(self, robot_xy: np.ndarray, ped_xy: np.ndarray, ped_mask: np.ndarray) -> CrowdGraphs:
        """Crowd graphs of G crowds: robot (G, 2), pedestrians (G, M, 2) [m], mask (G, M)
        (M > n_max only with ``nearest``)."""
        if self.nearest:
            ped_xy, ped_mask = nearest_crowd(robot_xy, ped_xy, ped_mask, self.n_max)
        return crowd_graphs(robot_xy, ped_xy, ped_mask, self.n_max, self.centre, self.scale)

    def __call__(
        self, robot_xy: np.ndarray, ped_xy: np.ndarray, ped_mask: np.ndarray
    ) -> np.ndarray:
        """z (G, d) float32 of G crowds (see :meth:`graphs`)."""
        g = self.graphs(robot_xy, ped_xy, ped_mask)
        return embed(self.gfae, g) if self.gfae is not None else raw_states(g)


def hold_path(obs: Observation, n_points: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Times (B, K) = t + dt, ..., t + K dt and positions (B, K, 2) all at the robot: the path
    every wrapper gives a finished (or not yet planned) environment."""
    t = obs.t + dt * np.arange(1, n_points + 1)
    xy = np.repeat(obs.robot_pose[:, None, :2], n_points, axis=1)
    return np.broadcast_to(t, (len(obs.active), n_points)).copy(), xy


def observe_active(
    obs: Observation, encoder: CrowdEncoder
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The environments still running: their indices (n,), crowd states z (n, d) and robot
    positions p (n, 2) in the models' frame, as every wrapper conditions on them (n may be 0)."""
    idx = np.flatnonzero(obs.active)
    if idx.size == 0:
        return idx, np.zeros((0, encoder.dim), dtype=np.float32), np.zeros((0, 2))
    robot = obs.robot_pose[idx, :2]
    z = encoder(robot, obs.ped_pos[idx], obs.ped_mask[idx])  # (n, d)
    return idx, z, encoder.normalise(robot)


def _as_numpy(x: torch.Tensor | np.ndarray) -> np.ndarray:
    return x.detach().cpu().numpy() if torch.is_tensor(x) else np.asarray(x)


@dataclass(frozen=True)
class CNMPPlanConfig:
    """How :class:`CNMPPolicy` queries its CNMP (our choices; the paper gives none)."""

    replan_period: float = 0.5
    """Seconds between plans [s] (the demonstrator's rate)."""
    horizon: float = 3.0
    """H, how far ahead the trajectory is queried [s] (longer than re-plan period + the
    controller's 1 s carrot)."""
    query_dt: float = 0.1
    """Spacing of the query times t + query_dt .. t + H [s]."""
    n_context: int = 1
    """Observations conditioning the CNMP: the current one and the last n_context - 1 of this
    episode (at previous plans). 1 = the paper's inference."""
    anchor: bool = False
    """Shift the predicted path so that it starts at the robot: p_t + mu(t + tau) - mu(t)
    (False: the plain mean mu(t + tau), the paper's inference)."""

    def __post_init__(self) -> None:
        if not (self.replan_period > 0 and self.query_dt > 0 and self.horizon >= self.query_dt):
            raise ValueError(
                "CNMPPlanConfig: expected replan_period, query_dt > 0, horizon >= query_dt"
            )
        if self.n_context < 1:
            raise ValueError(f"CNMPPlanConfig.n_context: expected >= 1, got {self.n_context}")

    @property
    def n_queries(self) -> int:
        """K, the number of query times."""
        return int(round(self.horizon / self.query_dt))


class CNMPPolicy:
    """GE+CNMP (and ablations): mean CNMP trajectory conditioned on the current observation."""

    def __init__(
        self, name: str, model: CNMP, encoder: CrowdEncoder, cfg: CNMPPlanConfig | None = None
    ) -> None:
        if encoder.dim != model.z_dim:
            raise ValueError(
                f"encoder: gives z of width {encoder.dim}, the CNMP expects {model.z_dim}"
            )
        self.name, self.model, self.encoder = name, model.eval(), encoder
        self.cfg = cfg or CNMPPlanConfig()
        self.replan_period = self.cfg.replan_period

    def reset(self, configs: Sequence[ScenarioConfig], world: WorldConfig) -> None:
        """Forget the previous episodes' observations."""
        B, n, d = len(configs), self.cfg.n_context, self.model.z_dim
        self._t = np.zeros((B, n))  # context ring, newest last
        self._p = np.zeros((B, n, 2))
        self._z = np.zeros((B, n, d), dtype=np.float32)
        self._count = np.zeros(B, dtype=int)

    def _remember(self, idx: np.ndarray, t: float, p: np.ndarray, z: np.ndarray) -> None:
        for arr in (self._t, self._p, self._z):
            arr[idx] = np.roll(arr[idx], -1, axis=1)
        self._t[idx, -1], self._p[idx, -1], self._z[idx, -1] = t, p, z
        self._count[idx] = np.minimum(self._count[idx] + 1, self.cfg.n_context)

    @torch.no_grad()
    def plan(self, obs: Observation) -> ReferencePath:
        """Mean trajectory mu(t + k query_dt), k = 1..K, of every active environment."""
        cfg = self.cfg
        K = cfg.n_queries
        t_ref, xy = hold_path(obs, K, cfg.query_dt)
        idx, z, p = observe_active(obs, self.encoder)  # (n,), (n, d), (n, 2)
        if idx.size == 0:
            return ReferencePath(t_ref, xy)
        g = self.encoder.normalise(obs.goal[idx])  # (n, 2)
        self._remember(idx, obs.t, p, z)
        mask = np.arange(cfg.n_context)[None, :] >= cfg.n_context - self._count[idx, None]
        query = obs.t + cfg.query_dt * np.arange(0, K + 1)  # (K + 1,), the first at t itself
        mean, _ = self.model.predict(
            self._t[idx], self._p[idx], self._z[idx], g, np.tile(query, (idx.size, 1)), mask
        )
        mu = _as_numpy(mean).astype(np.float64)  # (n, K + 1, 2)
        offset = p - mu[:, 0] if cfg.anchor else np.zeros_like(p)  # (n, 2), p_t - mu(t)
        xy[idx] = self.encoder.denormalise(mu[:, 1:] + offset[:, None])
        return ReferencePath(t_ref, xy)


@dataclass(frozen=True)
class BCPlanConfig:
    """How :class:`BCPolicy` builds its reference path (our choices)."""

    replan_period: float = 0.2
    """Seconds between plans [s]."""
    steps: int = 15
    """k, model steps rolled forward per plan (k step_dt s of path)."""
    crowd_motion: str = "constant_velocity"
    """Pedestrians during the roll: "constant_velocity" (moved by their observed velocities) or
    "hold" (kept at their observed positions)."""

    def __post_init__(self) -> None:
        if self.crowd_motion not in ("constant_velocity", "hold"):
            raise ValueError(
                f"BCPlanConfig.crowd_motion: expected 'constant_velocity' or 'hold', got "
                f"{self.crowd_motion!r}"
            )
        if self.steps < 1 or not self.replan_period > 0:
            raise ValueError("BCPlanConfig: expected steps >= 1 and replan_period > 0")


class BCPolicy:
    """BC / GE+BC: the path p_1..p_k of the model rolled forward on its own displacements.

    ``include_p``: the state is [z, p, g] (GE+BC) or [z, g] (BC, z the raw state that holds p);
    ``step_dt`` [s] is the demonstrations' step, the time one predicted displacement takes.
    """

    def __init__(
        self,
        name: str,
        model: BC,
        encoder: CrowdEncoder,
        include_p: bool,
        step_dt: float,
        cfg: BCPlanConfig | None = None,
    ) -> None:
        width = encoder.dim + (2 if include_p else 0) + 2
        if width != model.state_dim:
            raise ValueError(
                f"model: expects states of width {model.state_dim}, the encoder gives {width}"
            )
        self.name, self.model, self.encoder = name, model.eval(), encoder
        self.include_p, self.step_dt = bool(include_p), float(step_dt)
        self.cfg = cfg or BCPlanConfig()
        self.replan_period = self.cfg.replan_period

    def reset(self, configs: Sequence[ScenarioConfig], world: WorldConfig) -> None:
        """Nothing to forget: BC is memoryless."""

    def _state_fn(self, obs: Observation, idx: np.ndarray) -> Callable:
        ped, vel, mask = obs.ped_pos[idx], obs.ped_vel[idx], obs.ped_mask[idx]
        moving = self.cfg.crowd_motion == "constant_velocity"
        g = self.encoder.normalise(obs.goal[idx])

        def state(p: torch.Tensor, j: int) -> np.ndarray:  # p (n, 2) normalised, step j
            p_n = _as_numpy(p).astype(np.float64)
            peds = ped + vel * (j * self.step_dt) if moving else ped
            z = self.encoder(self.encoder.denormalise(p_n), peds, mask)
            return bc_state(z, p_n, g, self.include_p)

        return state

    @torch.no_grad()
    def plan(self, obs: Observation) -> ReferencePath:
        """p_1..p_k at t + step_dt .. t + k step_dt for every active environment."""
        k = self.cfg.steps
        t_ref, xy = hold_path(obs, k, self.step_dt)
        idx = np.flatnonzero(obs.active)
        if idx.size == 0:
            return ReferencePath(t_ref, xy)
        p0 = self.encoder.normalise(obs.robot_pose[idx, :2])
        path = bc_rollout_path(self.model, p0, self._state_fn(obs, idx), k)  # (n, k + 1, 2)
        xy[idx] = self.encoder.denormalise(_as_numpy(path)[:, 1:].astype(np.float64))
        return ReferencePath(t_ref, xy)


@dataclass(frozen=True)
class DiffusionPlanConfig:
    """How :class:`DiffusionPolicyWrapper` turns sampled actions into a path (our choices)."""

    extend: float = 1.0
    """Linear extension of the path beyond the predicted actions [s], at the mean velocity of
    the last 4 predicted actions (the controller's carrot looks 1 s ahead)."""

    def __post_init__(self) -> None:
        if self.extend < 0:
            raise ValueError(f"DiffusionPlanConfig.extend: expected >= 0 s, got {self.extend}")


class DiffusionPolicyWrapper:
    """Diffusion Policy: T_o = 2 observations, T_p = 16 sampled actions (DDIM), T_a = 8 executed.

    Called every control step (``replan_period`` = ``step_dt``, the demonstrations' step) so that
    it keeps each environment's previous observation; samples a new plan on the first call and
    then every T_a calls, returning the same path object in between. Noise comes from
    ``torch_generator(seed, 'diffusion', 'sampling')``, restarted at every :meth:`reset`, so the
    same seed gives the same episodes. Observations are the BC states [raw state, g].
    """

    def __init__(
        self,
        name: str,
        model: DiffusionPolicy,
        encoder: CrowdEncoder,
        step_dt: float,
        seed: int,
        cfg: DiffusionPlanConfig | None = None,
    ) -> None:
        if encoder.dim + 2 != model.obs_dim:
            raise ValueError(
                f"model: expects observations of width {model.obs_dim}, the encoder gives "
                f"{encoder.dim + 2}"
            )
        if model.cfg.obs_horizon != 2:
            raise ValueError(
                f"model.cfg.obs_horizon: the wrapper keeps 2 observations, got "
                f"{model.cfg.obs_horizon}"
            )
        self.name, self.model, self.encoder = name, model.eval(), encoder
        self.step_dt, self.seed = float(step_dt), int(seed)
        self.cfg = cfg or DiffusionPlanConfig()
        self.replan_period = self.step_dt
        _, self.scheduler = make_schedulers(model.cfg)

    def reset(self, configs: Sequence[ScenarioConfig], world: WorldConfig) -> None:
        """Restart the noise stream and forget the observations."""
        B = len(configs)
        self._generator = torch_generator(self.seed, "diffusion", "sampling")
        self._prev = np.zeros((B, self.model.obs_dim))
        self._seen = np.zeros(B, dtype=bool)
        self._calls = 0
        self._ref: ReferencePath | None = None

    def _observe(self, obs: Observation, idx: np.ndarray) -> np.ndarray:
        robot = obs.robot_pose[idx, :2]
        z = self.encoder(robot, obs.ped_pos[idx], obs.ped_mask[idx])
        return bc_state(
            z, self.encoder.normalise(robot), self.encoder.normalise(obs.goal[idx]), False
        )

    @torch.no_grad()
    def plan(self, obs: Observation) -> ReferencePath:
        """The current plan; a fresh one (sampled for the active environments) every T_a calls."""
        cfg = self.model.cfg
        idx = np.flatnonzero(obs.active)
        current = self._observe(obs, idx) if idx.size else np.zeros((0, self.model.obs_dim))
        unseen = ~self._seen[idx]
        self._prev[idx[unseen]] = current[unseen]  # before the start: the first state
        self._seen[idx] = True
        due = self._ref is None or self._calls % cfg.action_horizon == 0
        self._calls += 1
        if due:
            self._ref = self._sample(obs, idx, current)
        self._prev[idx] = current
        return self._ref

    def _sample(self, obs: Observation, idx: np.ndarray, current: np.ndarray) -> ReferencePath:
        cfg = self.model.cfg
        n_pred = cfg.pred_horizon - (cfg.obs_horizon - 1)  # actions from the current step on
        n_ext = int(round(self.cfg.extend / self.step_dt))
        t_ref, xy = hold_path(obs, n_pred + n_ext, self.step_dt)
        if idx.size == 0:
            return ReferencePath(t_ref, xy)
        window = np.stack([self._prev[idx], current], axis=1)  # (n, T_o = 2, D)
        actions = _as_numpy(sample_actions(self.model, self.scheduler, window, self._generator))
        a = actions[:, cfg.obs_horizon - 1 :].astype(np.float64)  # (n, n_pred, 2) from now on
        if n_ext:
            v = a[:, -4:].mean(axis=1, keepdims=True)  # (n, 1, 2) per step
            a = np.concatenate([a, np.repeat(v, n_ext, axis=1)], axis=1)
        p0 = self.encoder.normalise(obs.robot_pose[idx, :2])
        xy[idx] = self.encoder.denormalise(p0[:, None] + np.cumsum(a, axis=1))
        return ReferencePath(t_ref, xy)
