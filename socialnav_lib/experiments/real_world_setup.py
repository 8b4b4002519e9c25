"""The real-world experiment's setup: its sizes (:class:`RealWorldConfig`) and how the models
see a window (:func:`window_graphs`, :func:`window_trajectories`); the jobs and the experiment
that use them are ``experiments.real_world``.

Choices the paper leaves open (README "Deviations"; the replay and the window frame are
documented in ``real_world.replay`` and ``real_world.store``):

- **Time limit** 1.5 x the window length (7.5 s), each source's ``time_limit``.
- **Scale.** Models see positions divided by the source's ``scale`` (about the longest ego path
  a window keeps: 6 m NavWareSet, 4 m ETH/UCY), the GFAE's node positions, the raw state, p_t and
  g alike (``encoder.CrowdEncoder`` with centre (0, 0)).
- **Model step.** Windows are resampled at 20 Hz (paper); the models see every ``step_stride``-th
  sample (10 Hz = the simulator's 0.1 s control step), so one BC action is the displacement over
  0.1 s. CNMP times enter as t / 10 s; a training sample has 1..3 observations: inference
  conditions on one.
- **Inference.** GE+CNMP (``cnmp.policy.CNMPPolicy``): conditioned on the current observation
  only, queried 2 s ahead every 0.5 s, the mean trajectory handed to the controller as it is (the
  paper's inference). BC (``bc.policy.BCPolicy``): 15 steps of 0.1 s rolled forward every 0.2 s,
  the crowd moved at its observed velocities.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from socialnav_lib.demos.graphs import CrowdGraphs
from socialnav_lib.methods.bc.model import BCConfig
from socialnav_lib.methods.bc.policy import BCPlanConfig
from socialnav_lib.methods.cnmp.model import CNMPConfig
from socialnav_lib.methods.cnmp.policy import CNMPPlanConfig
from socialnav_lib.methods.encoder import CrowdEncoder
from socialnav_lib.methods.gfae.model import GFAEConfig
from socialnav_lib.methods.learning import Trajectories
from socialnav_lib.methods.policy import PlanConfigs
from socialnav_lib.real_world.eth_ucy import EthUcySource, EthUcyWindowConfig
from socialnav_lib.real_world.navwareset import NavWareSetSource
from socialnav_lib.real_world.store import SOURCES, WINDOW_RATE, WindowSource
from socialnav_lib.real_world.windows import Window

__all__ = [
    "RealWorldConfig",
    "crowd_encoder",
    "smoke_real_world",
    "window_graphs",
    "window_trajectories",
]


def _default_gfae() -> GFAEConfig:
    return GFAEConfig(hidden=32, decoder_hidden=32, batch_size=256, max_epochs=12, patience=4)


def _default_cnmp() -> CNMPConfig:
    return CNMPConfig(
        hidden=64,
        n_max_obs=3,
        iterations=2000,
        eval_every=250,
        n_val_tasks=256,
        batch_size=32,
        lr=1e-3,
        time_horizon=10.0,
    )


def _default_bc() -> BCConfig:
    return BCConfig(hidden=64, batch_size=256, lr=1e-3, epochs=6)


@dataclass(frozen=True)
class RealWorldConfig:
    """Sizes of the real-world stage (defaults: the ``default`` profile); runs and workers come
    from the profile."""

    sources: tuple = field(default_factory=lambda: tuple(cls() for cls in SOURCES.values()))
    """The window sources evaluated (``real_world.store.SOURCES``), each giving one Table
    III."""
    n_crowd: int = 10
    """Crowd slots of a window (paper: the nearest 10 humans); the replay world's ``n_max``."""
    step_stride: int = 2
    """20 Hz window samples per model step (2: 10 Hz = the 0.1 s control step; ours)."""
    gfae: GFAEConfig = field(default_factory=_default_gfae)
    """GFAE (TransformerConv + max pooling, the paper's choice) sized for the stage's budget."""
    gfae_max_graphs: int = 6000
    """At most this many training graphs (evenly spaced over the train windows' model steps) per
    GFAE training; validation graphs likewise (ours, for the time budget)."""
    cnmp: CNMPConfig = field(default_factory=_default_cnmp)
    """GE+CNMP (lambda = 1, 5-layer MLPs, width 64, 2000 steps) sized for the budget; times
    normalised by 10 s; 1..3 observations per training sample (module doc)."""
    bc: BCConfig = field(default_factory=_default_bc)
    """BC (5-layer MLP) sized for the budget; model selection on the validation windows."""
    cnmp_plan: CNMPPlanConfig = field(
        default_factory=lambda: CNMPPlanConfig(replan_period=0.5, horizon=2.0, anchor=False)
    )
    """GE+CNMP inference: condition on the current observation, query 2 s ahead every 0.5 s,
    the mean trajectory as it is (module doc)."""
    bc_plan: BCPlanConfig = field(default_factory=BCPlanConfig)
    """BC inference: roll the model 15 steps (1.5 s) forward every 0.2 s."""
    n_samples: int = 3
    """Test windows shown in Fig. 6 (``real_world_results.samples``)."""

    def __post_init__(self) -> None:
        names = [getattr(s, "name", None) for s in self.sources]
        if not names or None in names or len(set(names)) != len(names):
            raise ValueError(
                f"RealWorldConfig.sources: expected distinct named window sources, got {names}"
            )
        for name in ("n_crowd", "step_stride", "gfae_max_graphs", "n_samples"):
            if getattr(self, name) < 1:
                raise ValueError(
                    f"RealWorldConfig.{name}: expected >= 1, got {getattr(self, name)}"
                )

    @property
    def datasets(self) -> tuple[str, ...]:
        """The names of :attr:`sources`, in order."""
        return tuple(s.name for s in self.sources)

    def source(self, dataset: str) -> WindowSource:
        """The source named ``dataset``; ValueError naming the configured ones if absent."""
        for s in self.sources:
            if s.name == dataset:
                return s
        raise ValueError(f"dataset {dataset!r}: expected one of {self.datasets}")

    @property
    def step_dt(self) -> float:
        """One model step [s] (0.1 s at 20 Hz): ``step_stride`` / 20 Hz."""
        return self.step_stride / WINDOW_RATE

    def plans(self) -> PlanConfigs:
        """The wrappers' planning settings (``methods.policy.make_policy``)."""
        return PlanConfigs(cnmp=self.cnmp_plan, bc=self.bc_plan)

    @property
    def models(self) -> dict[str, CNMPConfig | BCConfig]:
        """The model config of each family this stage trains
        (``table.model_config``)."""
        return {"cnmp": self.cnmp, "bc": self.bc}


def smoke_real_world() -> RealWorldConfig:
    """The ``smoke`` profile's stage: a few windows per run, models trained for a few steps."""
    return RealWorldConfig(
        sources=(
            NavWareSetSource(max_train=60, max_test=8),
            EthUcySource(
                replace(
                    EthUcyWindowConfig(), max_train_per_group=15, max_val_per_group=5, max_test=8
                )
            ),
        ),
        gfae=GFAEConfig(hidden=16, decoder_hidden=16, max_epochs=2, patience=1),
        gfae_max_graphs=2000,
        cnmp=replace(_default_cnmp(), hidden=32, iterations=100, eval_every=50, n_val_tasks=64),
        bc=replace(_default_bc(), hidden=32, epochs=2),
        n_samples=2,
    )


# --- the models' view of a window ----------------------------------------------------------------


def crowd_encoder(scale: float, n_crowd: int, gfae=None) -> CrowdEncoder:
    """The models' view of a crowd in the window frame: centre (0, 0), positions / ``scale``;
    z = the GFAE embedding (``gfae`` given) or the raw padded state of ``n_crowd`` slots."""
    return CrowdEncoder(gfae, n_crowd, centre=(0.0, 0.0), scale=scale)


def _steps(windows: Sequence[Window], stride: int):
    """Robot (G, 2), crowd (G, N, 2), presence (G, N) of every ``stride``-th sample of every
    window, concatenated, and the per-window counts."""
    robot = np.concatenate([w.ego_xy[::stride] for w in windows])
    peds = np.concatenate([w.peds_xy[::stride] for w in windows])
    present = np.concatenate([w.peds_present[::stride] for w in windows])
    return robot, peds, present, [len(w.t[::stride]) for w in windows]


def window_graphs(
    windows: Sequence[Window], cfg: RealWorldConfig, scale: float, max_graphs: int | None = None
) -> CrowdGraphs:
    """Crowd graphs (``cfg.n_crowd`` + 1 node slots) of every model step of ``windows`` (in their
    frames), positions / ``scale``; at most ``max_graphs`` evenly spaced ones."""
    robot, peds, present, _ = _steps(windows, cfg.step_stride)
    graphs = crowd_encoder(scale, cfg.n_crowd).graphs(robot, peds, present)
    if max_graphs is not None and len(graphs) > max_graphs:
        graphs = graphs.subset(np.linspace(0, len(graphs) - 1, max_graphs).round().astype(int))
    return graphs


def window_trajectories(
    windows: Sequence[Window], cfg: RealWorldConfig, scale: float, gfae=None
) -> Trajectories:
    """The windows as demonstrations: t (s since the window start), p_t = ego / scale, g / scale,
    and z_t = the GFAE embedding (``gfae``) or the raw padded state, at every model step."""
    encoder = crowd_encoder(scale, cfg.n_crowd, gfae)
    robot, peds, present, counts = _steps(windows, cfg.step_stride)
    z = np.split(encoder(robot, peds, present), np.cumsum(counts)[:-1])
    return Trajectories(
        t=tuple(w.t[:: cfg.step_stride] for w in windows),
        p=tuple(encoder.normalise(w.ego_xy[:: cfg.step_stride]) for w in windows),
        z=tuple(z),
        g=np.stack([encoder.normalise(w.goal) for w in windows]),
    )
