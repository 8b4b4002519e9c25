"""The real-world experiment: BC and GE+CNMP learnt from 5 s windows of real data and tested by
replay on scenes they never saw, beside two policies that ignore people and the recorded robots
(paper Sec. IV-B "Real-World Dataset Experiments", Table III and Fig. 6).

**Datasets** are window sources (:data:`SOURCES`; one table entry and one module each):

- ``navwareset`` (``clip_windows.NavWareSetSource``): NavWareSet's robot clips of 34 scenes;
  the models learn from the 15 *compliant* scenes (a robot driven with social awareness), 5
  folds by scene; the recorded *non-compliant* robots of the same scenarios are a reference row.
- ``eth_ucy`` (``eth_ucy_windows.EthUcySource``): the five ETH/UCY scenes, one pedestrian of
  each window taken as the ego, leave one scene out.

A source cuts every kept window of every part (scene or scene group) once; the stage moves them
into their window frames (:func:`to_window_frame`) and stores them as one artefact
(:func:`cached_windows`). Run r is fold r: ``source.split(parts, r)`` gives its train, val and
test windows (test: *interaction windows* only, where a person would enter the personal zone of
a robot driving the straight line at the recorded speed; ``clip_windows.is_interaction``), so
the runs' spread includes test-set variation and paired t-tests pair folds.

Per run r and learnt method, one job (:class:`RealWorldJob`, :func:`run_job`) of cached
artefacts: the GFAE of run r on the train windows' crowd graphs (GE+CNMP only), the model
(GE+CNMP on (t, p_t, z_t, g); BC on [raw padded state, g]) trained on the train windows with model
selection on the validation windows, and its replay evaluation on the test windows. Jobs go
through ``executor.run_jobs``; an interrupted stage resumes from the finished
artefacts. The rows that learn nothing are scored in the stage itself (:func:`reference_records`):

- **Straight line** (``reference_policies.StraightLine``): to g at the recorded robot's mean
  speed in that window, ignoring people. A method whose social metrics are no better than this
  has not shown that it learnt social behaviour.
- **Stand still**: the collisions the replay alone causes (replayed people do not react).
- **Ground Truth**: the recorded robot (ego) of each test window, scored with the same metrics;
  **Ground Truth, non-compliant** (NavWareSet): the recorded non-compliant robot of run r's
  reference windows, cut by the same rules.

Results (:func:`results_json`, ``data/results/real_world_<dataset>.json``): per row and metric the
mean over each run's windows, a bootstrap 95 % interval over the windows of all runs
(``stats.bootstrap_interval``), the folds, the scenes' window counts, the robots' limits, the
rules, and for NavWareSet the check the paper cannot make: does the compliant Ground Truth score
better than the non-compliant one (MDTP, PZIC)? Fig. 6's windows are chosen by a rule
(:func:`samples`).

Choices the paper leaves open (README "Deviations"):

- **Replay.** The simulated robot (``sim``, replay mode, no walls, 10 pedestrian slots) starts at
  rest at the ego's start with the ego's initial heading and is driven by the policy through the
  shared ``CarrotController`` while the recorded people are replayed (they do not react); they
  hold their last recorded position after the window's end. Its speed and acceleration limits
  are those of the robot that drove the clip (``info["v_max"]``, ``info["a_max"]``: HSR or
  Jackal, ``clip_windows.robot_limits``; the warehouse robot's for a pedestrian ego). Time limit
  1.5 x the window length (7.5 s). Success: within 0.75 m of g before the limit (the episode
  ends there), as in simulation.
- **Window frame.** Each window is moved rigidly so that the ego starts at the origin heading
  along +x (its initial heading from its first 0.2 m of motion). Every distance, hence every
  metric, is unchanged; training and inference see the same frame, as the robot knows its start
  pose. Models see positions divided by the source's ``scale`` (about the longest ego path a
  window keeps: 6 m NavWareSet, 4 m ETH/UCY), the GFAE's node positions, the raw state, p_t and
  g alike (``policies.CrowdEncoder`` with centre (0, 0)).
- **Model step.** Windows are resampled at 20 Hz (paper); the models see every ``step_stride``-th
  sample (10 Hz = the simulator's 0.1 s control step), so one BC action is the displacement over
  0.1 s. CNMP times enter as t / 10 s; a training sample has 1..3 observations: inference
  conditions on one.
- **Inference.** GE+CNMP (``policies.CNMPPolicy``): conditioned on the current observation only,
  queried 2 s ahead every 0.5 s, the mean trajectory handed to the controller as it is (the
  paper's inference). BC (``policies.BCPolicy``): 15 steps of 0.1 s rolled forward every 0.2 s,
  the crowd moved at its observed velocities.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Protocol

import numpy as np
import torch

from socialnav_lib import executor, metrics
from socialnav_lib.artefacts import (
    ArtefactStore,
    Force,
    canonical,
    digest,
    key,
    reusable,
    save_state_dict,
    sha256_file,
    write_json,
)
from socialnav_lib.bc import BCConfig
from socialnav_lib.clip_windows import NavWareSetSource
from socialnav_lib.cnmp import CNMPConfig
from socialnav_lib.embedding_store import run_seed
from socialnav_lib.eth_ucy_windows import EthUcySource, EthUcyWindowConfig
from socialnav_lib.evaluation import json_float
from socialnav_lib.families import family
from socialnav_lib.families.methods import METHODS as METHOD_SPECS
from socialnav_lib.families.methods import model_config
from socialnav_lib.families.policy import INFO_FILE, MODEL_FILE, PlanConfigs, make_policy
from socialnav_lib.gfae import GFAEConfig, load_gfae, save_gfae, train_gfae
from socialnav_lib.graphs import CrowdGraphs
from socialnav_lib.layout import Layout
from socialnav_lib.learning import Trajectories, parameter_count
from socialnav_lib.policies import BCPlanConfig, CNMPPlanConfig, CrowdEncoder
from socialnav_lib.real_world import DEFAULT_DEST, FETCH_COMMAND
from socialnav_lib.records import (
    RECORDS_FILE,
    EpisodeRecord,
    Thresholds,
    load_records,
    save_npz,
    save_records,
)
from socialnav_lib.reference_policies import StandStill, StraightLine
from socialnav_lib.rollout import Policy, rollout
from socialnav_lib.sim.world import WorldConfig
from socialnav_lib.stats import bootstrap_difference, bootstrap_interval
from socialnav_lib.windows import Window, ground_truth_record, window_to_config

METHODS = ("BC", "GE+CNMP")
"""The learnt methods of Table III (paper order); their specs are in ``families.methods``."""
STRAIGHT_LINE = "Straight line"
"""Table III's row of ``reference_policies.StraightLine`` at the recorded mean speed."""
STAND_STILL = "Stand still"
"""Table III's row of ``reference_policies.StandStill``."""
GROUND_TRUTH = "Ground Truth"
"""Table III's row of the recorded ego trajectories of the test windows."""
REFERENCE_SPLIT = "reference"
"""The split of a source's reference windows (its ``reference`` row: a second recorded robot)."""
WINDOWS_STAGE = "real_world_windows"
"""Artefact stage of one dataset's windows (``windows.npz``)."""
GFAE_STAGE = "real_world_gfae"
"""Artefact stage of one run's GFAE on one dataset (``gfae.safetensors`` + ``info.json``)."""
TRAIN_STAGE = "real_world_policies"
"""Artefact stage of one trained model (``families.policy.MODEL_FILE`` + ``INFO_FILE``)."""
EVAL_STAGE = "real_world_eval"
"""Artefact stage of one replay evaluation (``records.npz`` + ``info.json``)."""
WINDOWS_FILE = "windows.npz"
"""The windows inside their artefact (:func:`save_windows`)."""
GFAE_FILE = "gfae.safetensors"
"""The GFAE inside its artefact (``gfae.save_gfae``)."""
FORMAT = 2
"""Version of the data layout, training recipe and results file; part of every key (bump on a
change)."""
RESULTS_FORMAT = 2
"""``format`` of ``real_world_<dataset>.json`` (2: folds by scene, reference rows, intervals)."""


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
"""Dataset name -> its window source class (default-constructed in :class:`RealWorldConfig`),
in Table III's order."""
DATASETS = tuple(SOURCES)
"""The real-world datasets, in Table III's order."""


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
    """The window sources evaluated (:data:`SOURCES`), each giving one Table III."""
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
    """Test windows shown in Fig. 6 (:func:`samples`)."""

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
        """The wrappers' planning settings (``families.policy.make_policy``)."""
        return PlanConfigs(cnmp=self.cnmp_plan, bc=self.bc_plan)

    @property
    def models(self) -> dict[str, CNMPConfig | BCConfig]:
        """The model config of each family this stage trains
        (``families.methods.model_config``)."""
        return {"cnmp": self.cnmp, "bc": self.bc}


WINDOW_RATE = 20.0
"""The windows' sampling rate [Hz] (paper: 20 Hz; every source's ``WindowConfig.rate``)."""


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


# --- data --------------------------------------------------------------------------------------


def require_data(data_dir: str | Path = DEFAULT_DEST, sources: Sequence = ()) -> None:
    """FileNotFoundError naming the missing file and the fetch command unless every input file
    of ``sources`` (default: every dataset's) is under ``data_dir`` (checked before the stage
    writes anything)."""
    for source in sources or [cls() for cls in SOURCES.values()]:
        for path in source.input_files(data_dir):
            if not Path(path).is_file():
                raise FileNotFoundError(
                    f"{path}: real-world data of {source.name!r} not found; the real-world "
                    f"stage needs {data_dir}/ filled first with: {FETCH_COMMAND} (run from the "
                    "project root; or --download from the public sources)"
                )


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
    of one list share their shapes (one :class:`~socialnav_lib.windows.WindowConfig`)."""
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
    data_dir: str | Path = DEFAULT_DEST,
    force: Force = False,
    progress: bool = True,
) -> Path:
    """Path of the ``.npz`` (:func:`save_windows`) holding every part of ``source`` (its kept
    windows in their window frames, :func:`to_window_frame`): an artefact keyed by the source
    (its settings) and the SHA-256 of its input files."""
    require_data(data_dir, [source])
    inputs = ["sha256:" + sha256_file(p) for p in source.input_files(data_dir)]
    config = {"format": FORMAT, "dataset": source.name, "source": source, "frame": "ego start, +x"}

    def compute(tmp: Path) -> None:
        parts = source.parts(data_dir, progress)
        save_windows(
            tmp / WINDOWS_FILE, {p: [to_window_frame(w) for w in ws] for p, ws in parts.items()}
        )

    return store.load_or_compute(WINDOWS_STAGE, config, inputs, compute, force) / WINDOWS_FILE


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


# --- replay --------------------------------------------------------------------------------------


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
    ``reference`` when given, the Ground Truth of the :data:`REFERENCE_SPLIT` windows."""
    test = split["test"]
    out = {
        STRAIGHT_LINE: evaluate_policy(straight_line, test, time_limit, n_crowd),
        STAND_STILL: evaluate_policy(lambda ws: StandStill(STAND_STILL), test, time_limit, n_crowd),
        GROUND_TRUTH: ground_truth_records(test, time_limit),
    }
    if reference is not None:
        out[reference] = ground_truth_records(split[REFERENCE_SPLIT], time_limit)
    return out


# --- jobs ----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RealWorldJob:
    """One (dataset, method, run): GFAE (GE methods), training and replay evaluation on fold r,
    each a cached artefact; picklable (for worker processes)."""

    dataset: str
    """A name of :data:`SOURCES`."""
    method: str
    """A name of :data:`METHODS` (its spec in ``families.methods.METHODS``)."""
    run: int
    """Run index r = the test fold."""
    seed: int
    """Training seed of run r (``embedding_store.run_seed``: 1000 x root seed + r)."""
    cfg: RealWorldConfig
    """The stage's sizes."""
    windows_path: str
    """The dataset's ``windows.npz`` (:func:`cached_windows`)."""
    store_root: str
    """Root of the artefact store (``Layout.cache``)."""
    force: Force = False
    """Recompute every artefact of the job even when cached (a Unix time: those made before)."""

    @property
    def source(self) -> WindowSource:
        """The dataset's window source."""
        return self.cfg.source(self.dataset)

    @property
    def cost(self) -> int:
        """The method family's cost rank (``executor.run_jobs`` submits the costly first)."""
        return family(METHOD_SPECS[self.method].family).cost

    def cached(self) -> bool:
        """Whether every artefact of the job exists, verifies and is kept under ``force``
        (:func:`artefacts.reusable`; then :func:`run_job` only reads)."""
        store = ArtefactStore(self.store_root)
        try:
            inputs = [digest(Path(self.windows_path).parent)]
            if METHOD_SPECS[self.method].crowd == "gfae":
                g = store.path_for(GFAE_STAGE, key(self.gfae_config, inputs))
                if not reusable(g, self.force):
                    return False
                inputs.append(digest(g))
            t = store.path_for(TRAIN_STAGE, key(self.train_config, inputs))
            if not reusable(t, self.force):
                return False
            e = store.path_for(EVAL_STAGE, key(self.eval_config, [digest(t)] + inputs[1:]))
            return reusable(e, self.force)
        except (FileNotFoundError, ValueError):
            return False

    @property
    def frame(self) -> dict:
        """How positions enter the models (part of every key)."""
        c = self.cfg
        return {"n_max": c.n_crowd, "scale": self.source.scale, "step_stride": c.step_stride}

    @property
    def gfae_config(self) -> dict:
        """What the GFAE artefact's key hashes (with the windows' digest)."""
        c = self.cfg
        return {
            "format": FORMAT,
            "dataset": self.dataset,
            "source": self.source,
            "fold": self.run,
            "seed": self.seed,
            "gfae": c.gfae,
            "max_graphs": c.gfae_max_graphs,
            "frame": self.frame,
        }

    @property
    def train_config(self) -> dict:
        """What the model artefact's key hashes (with the windows' and GFAE's digests)."""
        spec = METHOD_SPECS[self.method]
        model = model_config(spec, self.cfg.models)
        return {
            "format": FORMAT,
            "dataset": self.dataset,
            "source": self.source,
            "fold": self.run,
            "method": dataclasses.asdict(spec),
            "seed": self.seed,
            "model": model,
            "frame": self.frame,
        }

    @property
    def eval_config(self) -> dict:
        """What the evaluation artefact's key hashes (with the model's and GFAE's digests)."""
        return {
            "format": FORMAT,
            "dataset": self.dataset,
            "source": self.source,
            "fold": self.run,
            "method": self.method,
            "time_limit": self.source.time_limit,
            "n_crowd": self.cfg.n_crowd,
            "plans": self.cfg.plans(),
        }


def _train_gfae(job: RealWorldJob, split: dict, tmp: Path, progress: bool) -> None:
    cfg, scale = job.cfg, job.source.scale
    train = window_graphs(split["train"], cfg, scale, cfg.gfae_max_graphs)
    val = window_graphs(split["val"], cfg, scale, cfg.gfae_max_graphs)
    start = time.perf_counter()
    model, hist = train_gfae(cfg.gfae, train, val, job.seed, progress=progress)
    save_gfae(tmp / GFAE_FILE, model, cfg.gfae)
    info = {
        "seconds": round(time.perf_counter() - start, 2),
        "best_val_loss": hist["best_val_loss"],
        "n_epochs": hist["n_epochs"],
        "n_graphs": len(train),
        "parameter_count": parameter_count(model),
    }
    (tmp / INFO_FILE).write_text(json.dumps(info, indent=1, sort_keys=True))


def _train_model(
    job: RealWorldJob, split: dict, gfae_entry: Path | None, tmp: Path, progress: bool
) -> None:
    """Train the job's model on the train windows (validation windows for selection) and
    write the checkpoint with the ``info.json`` that ``families.policy.make_policy`` reads (and
    ``gfae_artefact``, the GFAE's folder relative to the store root, for GE methods)."""
    gfae = None if gfae_entry is None else load_gfae(Path(gfae_entry) / GFAE_FILE)[0]
    cfg, spec, scale = job.cfg, METHOD_SPECS[job.method], job.source.scale
    crowd = gfae if spec.crowd == "gfae" else None
    train = window_trajectories(split["train"], cfg, scale, crowd)
    val = window_trajectories(split["val"], cfg, scale, crowd)
    model_cfg = model_config(spec, cfg.models)
    start = time.perf_counter()
    fam = family(spec.family)
    model, hist, extra = fam.train(model_cfg, train, val, spec.include_p, job.seed, progress)
    info = {
        "method": job.method,
        "family": spec.family,
        "crowd": spec.crowd,
        "dataset": job.dataset,
        "run": job.run,
        "fold": job.run,
        "seed": job.seed,
        "model_config": canonical(model_cfg),
        "n_max": cfg.n_crowd,
        "centre": [0.0, 0.0],
        "scale": scale,
        "step_dt": cfg.step_dt,
        "n_train_windows": len(split["train"]),
        "n_val_windows": len(split["val"]),
        "parameter_count": parameter_count(model),
        "seconds": round(time.perf_counter() - start, 2),
        "best_val_loss": hist.best_val_loss,
        "best_step": hist.best_step,
        "history": dataclasses.asdict(hist),
        "gfae_artefact": None if gfae_entry is None else f"{GFAE_STAGE}/{Path(gfae_entry).name}",
    } | extra
    save_state_dict(tmp / MODEL_FILE, model.state_dict(), job.train_config)
    (tmp / INFO_FILE).write_text(json.dumps(info, indent=1, sort_keys=True))


def _evaluate(job: RealWorldJob, split: dict, train_entry: Path, gfae, tmp: Path) -> None:
    policy = make_policy(train_entry, gfae, job.cfg.plans())
    start = time.perf_counter()
    records = evaluate_policy(
        lambda ws: policy, split["test"], job.source.time_limit, job.cfg.n_crowd
    )
    save_records(tmp / RECORDS_FILE, records)
    seconds = round(time.perf_counter() - start, 2)
    (tmp / INFO_FILE).write_text(json.dumps({"seconds": seconds, "episodes": len(records)}))


def run_job(job: RealWorldJob, progress: bool = False) -> dict:
    """Run (or reuse) the job's artefacts: GFAE (GE methods) -> model -> replay evaluation.

    Returns {dataset, method, run, seed, train_artefact, eval_artefact, gfae_artefact,
    parameter_count, train_seconds, eval_seconds, computed (the stages done now)}. One torch
    thread (jobs run in parallel processes, one core each)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    store = ArtefactStore(job.store_root)
    spec = METHOD_SPECS[job.method]
    cache: dict = {}
    computed: list[str] = []

    def split() -> dict:
        if "split" not in cache:
            cache["split"] = job.source.split(load_windows(job.windows_path), job.run)
        return cache["split"]

    try:
        inputs = [digest(Path(job.windows_path).parent)]
        gfae, gfae_entry = None, None
        if spec.crowd == "gfae":

            def compute_gfae(tmp: Path) -> None:
                _train_gfae(job, split(), tmp, progress)
                computed.append("gfae")

            gfae_entry = store.load_or_compute(
                GFAE_STAGE, job.gfae_config, inputs, compute_gfae, job.force
            )
            gfae = load_gfae(gfae_entry / GFAE_FILE)[0]
            inputs = inputs + [digest(gfae_entry)]

        def compute_model(tmp: Path) -> None:
            _train_model(job, split(), gfae_entry, tmp, progress)
            computed.append("train")

        train_entry = store.load_or_compute(
            TRAIN_STAGE, job.train_config, inputs, compute_model, job.force
        )
        eval_inputs = [digest(train_entry)] + inputs[1:]

        def compute_eval(tmp: Path) -> None:
            _evaluate(job, split(), train_entry, gfae, tmp)
            computed.append("eval")

        eval_entry = store.load_or_compute(
            EVAL_STAGE, job.eval_config, eval_inputs, compute_eval, job.force
        )
    finally:
        torch.set_num_threads(threads)
    info = json.loads((train_entry / INFO_FILE).read_text())
    eval_info = json.loads((eval_entry / INFO_FILE).read_text())
    return {
        "dataset": job.dataset,
        "method": job.method,
        "run": job.run,
        "seed": job.seed,
        "gfae_artefact": None if gfae_entry is None else str(gfae_entry),
        "train_artefact": str(train_entry),
        "eval_artefact": str(eval_entry),
        "parameter_count": info["parameter_count"],
        "train_seconds": info["seconds"],
        "eval_seconds": eval_info["seconds"],
        "computed": computed,
    }


def make_jobs(
    cfg: RealWorldConfig,
    windows_paths: Mapping[str, str | Path],
    store_root: str | Path,
    n_runs: int,
    seed: int = 0,
    force: Force = False,
) -> list[RealWorldJob]:
    """Every (dataset, method, run) job, GE+CNMP first (the longest), then dataset, run;
    ValueError if ``n_runs`` exceeds a source's folds."""
    for s in cfg.sources:
        if not 1 <= n_runs <= s.n_folds:
            raise ValueError(
                f"n_runs: expected 1..{s.n_folds} (the folds of {s.name}), got {n_runs}"
            )
    order = sorted(METHODS, key=lambda m: -family(METHOD_SPECS[m].family).cost)
    return [
        RealWorldJob(d, m, r, run_seed(seed, r), cfg, str(windows_paths[d]), str(store_root), force)
        for m in order
        for d in cfg.datasets
        for r in range(n_runs)
    ]


def run_jobs(
    jobs: Sequence[RealWorldJob],
    workers: int = 2,
    address: str | None = None,
    progress: bool = True,
) -> list[dict]:
    """:func:`run_job` of every job in job order (``executor.run_jobs``: fully cached jobs are
    read here, the others install each artefact as it is done, so an interrupted stage
    resumes)."""
    return executor.run_jobs(jobs, run_job, workers, address, "real-world jobs", progress)


# --- the stage -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class DatasetOutcome:
    """What the stage produced for one dataset."""

    dataset: str
    """A name of :data:`SOURCES`."""
    source: WindowSource
    """Its window source."""
    parts: dict
    """{part: its kept windows}, in their window frames."""
    splits: list
    """Per run r, ``source.split(parts, r)``."""
    records: dict
    """{row: [episode records of run 0, run 1, ...]}, one record per test (or reference) window
    of that run."""
    jobs: list
    """The :func:`run_job` results of this dataset."""

    @property
    def rows(self) -> list[str]:
        """Table III's rows present, in order."""
        order = [*METHODS, STRAIGHT_LINE, STAND_STILL, GROUND_TRUTH, self.source.reference]
        return [r for r in order if r in self.records]


def run_experiment(
    cfg: RealWorldConfig,
    layout: Layout,
    data_dir: str | Path = DEFAULT_DEST,
    n_runs: int = 5,
    seed: int = 0,
    workers: int = 2,
    address: str | None = None,
    force: Force = False,
    progress: bool = True,
) -> dict[str, DatasetOutcome]:
    """The whole stage except writing results: windows, jobs of every dataset together (so the
    workers stay busy), the rows that learn nothing. Writes only into the artefact cache
    ``layout.cache``; FileNotFoundError naming the fetch command first if the
    data are missing."""
    require_data(data_dir, cfg.sources)
    if abs(cfg.step_dt - WorldConfig().dt) > 1e-9:
        raise ValueError(
            f"RealWorldConfig.step_stride: a model step of {cfg.step_dt} s must equal the "
            f"control step dt = {WorldConfig().dt} s"
        )
    store = ArtefactStore(layout.cache)
    paths = {s.name: cached_windows(store, s, data_dir, force, progress) for s in cfg.sources}
    jobs = make_jobs(cfg, paths, store.root, n_runs, seed, force)
    done = run_jobs(jobs, workers, address, progress)
    out = {}
    for source in cfg.sources:
        d = source.name
        parts = load_windows(paths[d])
        splits = [source.split(parts, r) for r in range(n_runs)]
        mine = sorted((r for r in done if r["dataset"] == d), key=lambda r: (r["method"], r["run"]))
        records: dict[str, list] = {}
        for r in mine:
            records.setdefault(r["method"], []).append(
                load_records(Path(r["eval_artefact"]) / RECORDS_FILE)
            )
        for split in splits:
            for row, recs in reference_records(
                split, source.time_limit, source.reference, cfg.n_crowd
            ).items():
                records.setdefault(row, []).append(recs)
        out[d] = DatasetOutcome(d, source, parts, splits, records, mine)
    return out


# --- results -------------------------------------------------------------------------------------


def window_values(records: Sequence[EpisodeRecord]) -> dict[str, np.ndarray]:
    """Per metric of ``metrics.METRIC_KEYS``, one value per episode as a run's mean counts it
    (``metrics.aggregate``): success in % (0 or 100), navigation time nan unless successful,
    MDTP nan without a pedestrian."""
    rows = [metrics.episode_metrics(r) for r in records]
    out = {k: np.array([row[k] for row in rows], dtype=float) for k in metrics.METRIC_KEYS}
    ok = out["success"] > 0
    out["success"] = 100.0 * ok
    out["navigation_time"] = np.where(ok, out["navigation_time"], np.nan)
    return out


def _pooled(per_run: Sequence[Sequence[EpisodeRecord]]) -> dict[str, np.ndarray]:
    return window_values([rec for recs in per_run for rec in recs])


_EPS = 1e-9  # a difference of floating-point noise is none
GROUND_TRUTH_CHECK = {"mdtp": True, "pzic": False}
"""The metrics of the compliant-vs-non-compliant check -> whether higher is better."""


def ground_truth_check(outcome: DatasetOutcome) -> dict | None:
    """Does the compliant Ground Truth score better than the reference (non-compliant) one?
    Per metric of :data:`GROUND_TRUTH_CHECK`: both means over the windows of all runs, their
    difference (compliant - non-compliant) with its bootstrap 95 % interval
    (``stats.bootstrap_difference``), and ``better``: the interval lies wholly on the good
    side of 0. None when the source has no reference row."""
    ref = outcome.source.reference
    if ref is None:
        return None
    a, b = _pooled(outcome.records[GROUND_TRUTH]), _pooled(outcome.records[ref])
    out = {}
    for k, higher in GROUND_TRUTH_CHECK.items():
        diff, (lo, hi) = bootstrap_difference(a[k], b[k])
        out[k] = {
            "compliant": json_float(np.nanmean(a[k])),
            "non_compliant": json_float(np.nanmean(b[k])),
            "difference": json_float(diff),
            "interval": [json_float(lo), json_float(hi)],
            "better": bool(lo > _EPS if higher else hi < -_EPS),
        }
    return out


def _scenes(parts: Mapping[str, Sequence[Window]]) -> dict[str, dict]:
    out: dict[str, dict] = {}
    for ws in parts.values():
        for w in ws:
            s = out.setdefault(
                w.info["scene"],
                {
                    "robot": w.info["robot"],
                    "scenario": w.info.get("scenario"),
                    "compliant": w.info.get("compliant"),
                    "kept": 0,
                    "interaction": 0,
                },
            )
            s["kept"] += 1
            s["interaction"] += int(bool(w.info["interaction"]))
    return dict(sorted(out.items()))


def _robots(parts: Mapping[str, Sequence[Window]]) -> dict[str, dict]:
    return {
        w.info["robot"]: {"v_max": w.info["v_max"], "a_max": w.info["a_max"]}
        for ws in parts.values()
        for w in ws
    }


def _rules(source: WindowSource) -> dict:
    c = source.config
    th = thresholds(source.time_limit)
    return {
        "window_length": c.windows.duration,
        "rate": c.windows.rate,
        "stride": c.windows.stride,
        "n_crowd": c.windows.n_crowd,
        "crowd_radius": c.windows.crowd_radius,
        "min_travel": c.min_travel,
        "time_limit": source.time_limit,
        "personal_zone": th.personal,
        "folds": source.fold_rule,
    }


def results_json(
    outcome: DatasetOutcome, cfg: RealWorldConfig, seconds: float | None = None
) -> dict:
    """The ``real_world_<dataset>.json`` contents (format 2; read by the report's Table III):

    ``rows``; ``methods`` {row: {metric: [mean over run r's windows, per run]}} (success in %,
    nan -> null); ``intervals`` {row: {metric: [lo, hi]}} (bootstrap 95 % of the mean over the
    windows of all runs); ``n_windows`` {row: [per run]}; ``folds`` (scenes and window counts per
    run); ``scenes`` (kept and interaction windows per scene); ``robots`` (limits); ``rules``;
    ``ground_truth_check`` (sources with a reference row); ``n_runs``, ``n_test_windows`` (all
    runs), ``time_limit``, ``parameter_count``, ``train_seconds`` / ``eval_seconds`` {method:
    [per run]}, ``seconds`` (the stage's wall time, if given), ``frame`` and ``keys``.
    """
    source = outcome.source
    methods, intervals = {}, {}
    for row in outcome.rows:
        per_run = [metrics.aggregate(recs) for recs in outcome.records[row]]
        methods[row] = {k: [json_float(v[k]) for v in per_run] for k in metrics.METRIC_KEYS}
        pooled = _pooled(outcome.records[row])
        intervals[row] = {
            k: [json_float(x) for x in bootstrap_interval(pooled[k])] for k in metrics.METRIC_KEYS
        }
    by = {m: [j for j in outcome.jobs if j["method"] == m] for m in METHODS}
    counts = {
        k: [len(s.get(k, ())) for s in outcome.splits]
        for k in ("train", "val", "test", REFERENCE_SPLIT)
    }
    folds = [
        source.fold_info(outcome.parts, r) | {f"n_{k}": v[r] for k, v in counts.items()}
        for r in range(len(outcome.splits))
    ]
    out = {
        "format": RESULTS_FORMAT,
        "dataset": outcome.dataset,
        "dataset_name": source.title,
        "rows": outcome.rows,
        "methods": methods,
        "intervals": intervals,
        "n_windows": {row: [len(recs) for recs in outcome.records[row]] for row in outcome.rows},
        "folds": folds,
        "scenes": _scenes(outcome.parts),
        "robots": _robots(outcome.parts),
        "rules": _rules(source),
        "n_runs": len(outcome.splits),
        "n_test_windows": int(sum(counts["test"])),
        "time_limit": source.time_limit,
        "parameter_count": {m: int(by[m][0]["parameter_count"]) for m in METHODS if by[m]},
        "train_seconds": {m: [j["train_seconds"] for j in by[m]] for m in METHODS},
        "eval_seconds": {m: [j["eval_seconds"] for j in by[m]] for m in METHODS},
        "seconds": None if seconds is None else round(float(seconds), 1),
        "frame": {
            "origin": "ego start",
            "heading": "ego initial heading -> +x",
            "scale_m": source.scale,
        },
        "keys": sorted(
            Path(j[k]).name for j in outcome.jobs for k in ("train_artefact", "eval_artefact")
        ),
    }
    check = ground_truth_check(outcome)
    if check is not None:
        out["ground_truth_check"] = check
    return out


def results_path(layout: Layout, dataset: str) -> Path:
    """The results file of ``dataset`` (``real_world_<dataset>.json``) under ``layout``."""
    return layout.results(f"real_world_{dataset}.json")


def write_results(layout: Layout, results: Mapping[str, dict]) -> list[Path]:
    """Write each dataset's :func:`results_json` atomically; returns the paths."""
    return [write_json(results_path(layout, d), r) for d, r in results.items()]


# --- Fig. 6 --------------------------------------------------------------------------------------

SAMPLE_RULE = (
    "run 0's test windows where the Straight line enters the intimate zone (IZIC > 0), first "
    "by time (scene, clip, start); if too few, then those where it enters the personal zone, "
    "then the others"
)
"""How Fig. 6's windows are chosen (:func:`samples`)."""
SAMPLE_ROWS = (*METHODS, STRAIGHT_LINE)
"""Fig. 6's columns."""


def samples(outcome: DatasetOutcome, n: int, run: int = 0) -> tuple[list, dict]:
    """Fig. 6's content by :data:`SAMPLE_RULE`: ``n`` test windows of run ``run`` and {row:
    their records} for the rows of :data:`SAMPLE_ROWS`."""
    test = outcome.splits[run]["test"]
    straight = outcome.records[STRAIGHT_LINE][run]

    def rank(i: int) -> tuple:
        w, rec = test[i], straight[i]
        tier = 0 if metrics.izic(rec) > 0 else 1 if metrics.pzic(rec) > 0 else 2
        return tier, w.info["scene"], w.info.get("clip", ""), w.t_start

    idx = sorted(range(len(test)), key=rank)[:n]
    return [test[i] for i in idx], {
        m: [outcome.records[m][run][i] for i in idx] for m in SAMPLE_ROWS
    }


__all__ = [
    "DATASETS",
    "GROUND_TRUTH",
    "METHODS",
    "SOURCES",
    "STAND_STILL",
    "STRAIGHT_LINE",
    "DatasetOutcome",
    "RealWorldConfig",
    "RealWorldJob",
    "WindowSource",
    "cached_windows",
    "evaluate_policy",
    "ground_truth_check",
    "ground_truth_records",
    "load_windows",
    "make_jobs",
    "reference_records",
    "replay_world",
    "require_data",
    "results_json",
    "results_path",
    "run_experiment",
    "run_job",
    "run_jobs",
    "samples",
    "save_windows",
    "to_window_frame",
    "window_graphs",
    "window_trajectories",
    "window_values",
    "write_results",
]
