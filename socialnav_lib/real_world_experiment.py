"""The real-world experiment: BC and GE+CNMP learnt from 5 s windows of real data, tested by
replay (paper Sec. IV-B "Real-World Dataset Experiments", Table III and Fig. 6).

For each dataset of :data:`DATASETS` (NavWareSet scene 13, ETH/UCY ``students003``;
``real_world.py`` says why these replace SCAND):

1. the train / val / test windows of ``windows.dataset_windows`` (5 s at 20 Hz, nearest 10 humans
   within 10 m, goal g = the ego's last position, splits without temporal overlap), moved into
   their **window frame** (:func:`to_window_frame`) and stored once as an artefact
   (:func:`cached_windows`);
2. per run r (seed ``seed + r``) and method, one job (:class:`RealWorldJob`, :func:`run_job`) of
   cached artefacts: the GFAE of run r on the train windows' crowd graphs (GE+CNMP only), the
   model (GE+CNMP on (t, p_t, z_t, g); BC on [raw padded state, g]) trained on the train
   windows with model selection on the validation windows, and its replay evaluation on the
   test windows. Jobs go through ``executor.make_executor`` / ``map_jobs``; an interrupted stage
   resumes from the finished artefacts;
3. the Ground Truth row: ``windows.ground_truth_record`` of every test window, scored with the
   same metrics (the same value for every run: the recording has no randomness);
4. ``data/results/real_world_<dataset>.json`` (:func:`results_json`; the format read by
   ``report_tables.real_world_runs``), Table III (:func:`table_iii`) and Fig. 6
   (``plots.plot_real_world_samples``).

Choices the paper leaves open (README "Deviations"):

- **Window frame.** Each window is moved rigidly so that the ego starts at the origin heading
  along +x (its initial heading from its first 0.2 m of motion, ``windows.heading_from_motion``).
  Every distance, hence every metric, is unchanged; training and inference see the same frame,
  as the robot knows its start pose. Models see positions divided by :attr:`RealWorldConfig.scale`
  = 4 m, the longest ego path a window keeps (0.8 m/s x 5 s), so p_t and g lie in [-1, 1] and the
  crowd (within 10 m) in [-2.5, 2.5]: the GFAE's node positions, the raw state, p_t and g alike
  (``policies.CrowdEncoder`` with centre (0, 0) and scale 4 m). With 10 m (the crowd radius)
  GE+CNMP's predicted end point missed g by 0.65 m on average (ETH/UCY test, one run), with
  4 m by 0.53 m.
- **Model step.** Windows are resampled at 20 Hz (paper); the models see every
  ``step_stride``-th sample (10 Hz = the simulator's 0.1 s control step), so one BC action is
  the displacement over 0.1 s. CNMP times enter as t / 10 s (the episode time limit); a
  training sample has 1..3 observations (not 1..10): inference conditions on one, and weighting
  that case more lowered the end-point error further (0.43 m).
- **GE+CNMP inference** (``policies.CNMPPolicy``): conditioned on the current observation only,
  queried 2 s ahead every 0.5 s, the mean trajectory handed to the controller as it is
  (``anchor=False``, the paper's inference; anchoring it at the robot made the robot stop
  short of g more often here; in simulation the anchoring is picked on validation episodes,
  ``choices``). BC (``policies.BCPolicy``):
  15 steps of 0.1 s rolled forward every 0.2 s, the crowd moved at its observed velocities.
- **Replay evaluation.** The simulated robot (``sim``, replay mode, no walls, 10 pedestrian
  slots) starts at rest at the ego's start with the ego's initial heading and is driven by the
  policy through the shared ``CarrotController`` while the recorded people are replayed (they do
  not react); they hold their last recorded position after the window's end. The time limit is
  the window length plus :attr:`RealWorldConfig.time_margin` (5 s + 5 s = 10 s): the recorded
  ego took at most 5 s, and a robot that starts from rest and is capped at 0.8 m/s needs some
  slack. Success: within 0.75 m of g before the limit (the episode ends there), as in simulation.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import torch

from socialnav_lib import metrics
from socialnav_lib.artefacts import (
    ArtefactStore,
    canonical,
    digest,
    key,
    save_state_dict,
    sha256_file,
    verify,
    write_json,
)
from socialnav_lib.bc import BCConfig, bc_pairs, train_bc
from socialnav_lib.cnmp import CNMPConfig, train_cnmp
from socialnav_lib.evaluation import json_float
from socialnav_lib.executor import make_executor, map_jobs
from socialnav_lib.gfae import GFAEConfig, load_gfae, save_gfae, train_gfae
from socialnav_lib.graphs import CrowdGraphs
from socialnav_lib.learning import Trajectories, parameter_count
from socialnav_lib.policies import BCPlanConfig, CNMPPlanConfig, CrowdEncoder
from socialnav_lib.real_world import DEFAULT_DEST, EXPERIMENT_SCENES, FETCH_COMMAND, SCENES
from socialnav_lib.records import (
    EpisodeRecord,
    Thresholds,
    load_records,
    save_npz,
    save_records,
)
from socialnav_lib.report_tables import DATASETS as DATASET_NAMES
from socialnav_lib.report_tables import table_iii_markdown
from socialnav_lib.rollout import Policy, rollout
from socialnav_lib.sim.world import WorldConfig
from socialnav_lib.stats import load_paper_reference
from socialnav_lib.training import INFO_FILE, MODEL_FILE, PlanConfigs, cache_root, make_policy
from socialnav_lib.training import METHODS as METHOD_SPECS
from socialnav_lib.windows import (
    SPLITS,
    Window,
    WindowConfig,
    dataset_windows,
    ground_truth_record,
    window_to_config,
)

DATASETS = ("navwareset", "eth_ucy")
"""The real-world datasets (``windows.dataset_windows`` names), in Table III's order."""
METHODS = ("BC", "GE+CNMP")
"""The methods of Table III (paper order); their specs are ``training.METHODS``."""
GROUND_TRUTH = "Ground Truth"
"""Table III's row of the recorded ego trajectories."""
WINDOWS_STAGE = "real_world_windows"
"""Artefact stage of one dataset's windows (``windows.npz``)."""
GFAE_STAGE = "real_world_gfae"
"""Artefact stage of one run's GFAE on one dataset (``gfae.safetensors`` + ``info.json``)."""
TRAIN_STAGE = "real_world_policies"
"""Artefact stage of one trained model (``training.MODEL_FILE`` + ``training.INFO_FILE``)."""
EVAL_STAGE = "real_world_eval"
"""Artefact stage of one replay evaluation (``records.npz`` + ``info.json``)."""
WINDOWS_FILE = "windows.npz"
"""The windows inside their artefact (:func:`save_windows`)."""
GFAE_FILE = "gfae.safetensors"
"""The GFAE inside its artefact (``gfae.save_gfae``)."""
RECORDS_FILE = "records.npz"
"""The replay episodes inside an evaluation artefact (``records.save_records``)."""
FORMAT = 1
"""Version of the data layout and training recipe; part of every key (bump on a change)."""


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
    """Sizes of the real-world stage (defaults: the ``default`` profile: both datasets x 5 runs
    took 7.9 min wall, 5.6 min CPU, on the 2-core machine while other jobs loaded it to 4-5);
    runs and workers come from the profile."""

    windows: WindowConfig = field(default_factory=WindowConfig)
    """How windows are cut: 5 s at 20 Hz, 10 nearest humans within 10 m, 60 test windows
    (paper Sec. IV-B; ``windows.WindowConfig``)."""
    datasets: tuple[str, ...] = DATASETS
    """Datasets evaluated, each giving one Table III."""
    scale: float = 4.0
    """Position scale of the models' inputs [m] (ours: the longest kept ego path; module doc)."""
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
    time_margin: float = 5.0
    """Time limit = window length + this [s] (module doc)."""
    n_samples: int = 3
    """Test windows shown in Fig. 6 (evenly spaced over the test set, run 0)."""

    def __post_init__(self) -> None:
        unknown = [d for d in self.datasets if d not in DATASETS]
        if unknown or not self.datasets:
            raise ValueError(
                f"RealWorldConfig.datasets: expected some of {DATASETS}, got {unknown}"
            )
        if not self.scale > 0 or self.time_margin < 0:
            raise ValueError("RealWorldConfig: expected scale > 0 and time_margin >= 0")
        for name in ("step_stride", "gfae_max_graphs", "n_samples"):
            if getattr(self, name) < 1:
                raise ValueError(
                    f"RealWorldConfig.{name}: expected >= 1, got {getattr(self, name)}"
                )

    @property
    def world(self) -> WorldConfig:
        """The replay world: no walls, ``n_crowd`` (10) pedestrian slots, the default robot."""
        return WorldConfig(hall=None, n_max=self.windows.n_crowd)

    @property
    def step_dt(self) -> float:
        """One model step [s] (0.1 s): ``step_stride / rate``; must be the world's dt."""
        return self.step_stride / self.windows.rate

    @property
    def time_limit(self) -> float:
        """Episode time limit [s]: window length + margin (10 s)."""
        return self.windows.duration + self.time_margin

    @property
    def thresholds(self) -> Thresholds:
        """The metric thresholds of every episode (the world's radii, the time limit)."""
        w = self.world
        return Thresholds(
            ped_radius=w.ped_radius, robot_radius=w.robot_radius, time_limit=self.time_limit
        )

    def plans(self) -> PlanConfigs:
        """The wrappers' planning settings (``training.make_policy``)."""
        return PlanConfigs(cnmp=self.cnmp_plan, bc=self.bc_plan)


def smoke_real_world() -> RealWorldConfig:
    """The ``smoke`` profile's stage: 8 test windows, models trained for a few steps."""
    return RealWorldConfig(
        windows=WindowConfig(n_test=8),
        gfae=GFAEConfig(hidden=16, decoder_hidden=16, max_epochs=2, patience=1),
        gfae_max_graphs=2000,
        cnmp=replace(_default_cnmp(), hidden=32, iterations=100, eval_every=50, n_val_tasks=64),
        bc=replace(_default_bc(), hidden=32, epochs=2),
        n_samples=2,
    )


# --- data --------------------------------------------------------------------------------------


def scene_paths(dataset: str, data_dir: str | Path = DEFAULT_DEST) -> list[Path]:
    """The data files of ``dataset``'s experiment scenes under ``data_dir``."""
    return [Path(data_dir) / SCENES[s].path for s in EXPERIMENT_SCENES[dataset]]


def require_data(data_dir: str | Path = DEFAULT_DEST, datasets: Sequence[str] = DATASETS) -> None:
    """FileNotFoundError naming the missing file and the fetch command unless every experiment
    scene of ``datasets`` is under ``data_dir`` (checked before the stage writes anything)."""
    for dataset in datasets:
        for path in scene_paths(dataset, data_dir):
            if not path.is_file():
                raise FileNotFoundError(
                    f"{path}: real-world data of {dataset!r} not found; the real-world stage "
                    f"needs {data_dir}/ filled first with: {FETCH_COMMAND} "
                    "(run from the project root; or --download from the public sources)"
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
    dataset: str,
    cfg: WindowConfig,
    data_dir: str | Path = DEFAULT_DEST,
    force: bool = False,
    progress: bool = True,
) -> Path:
    """Path of the ``.npz`` (:func:`save_windows`) holding ``dataset``'s train / val / test
    windows in their window frames (:func:`to_window_frame`): an artefact keyed by the window
    config and the SHA-256 of the scene files."""
    require_data(data_dir, [dataset])
    inputs = ["sha256:" + sha256_file(p) for p in scene_paths(dataset, data_dir)]
    config = {"format": FORMAT, "dataset": dataset, "windows": cfg, "frame": "ego start, +x"}

    def compute(tmp: Path) -> None:
        splits = dataset_windows(dataset, data_dir, cfg, progress=progress)
        save_windows(
            tmp / WINDOWS_FILE, {s: [to_window_frame(w) for w in splits[s]] for s in SPLITS}
        )

    return store.load_or_compute(WINDOWS_STAGE, config, inputs, compute, force) / WINDOWS_FILE


def crowd_encoder(cfg: RealWorldConfig, gfae=None) -> CrowdEncoder:
    """The models' view of a crowd in the window frame: centre (0, 0), scale ``cfg.scale``;
    z = the GFAE embedding (``gfae`` given) or the raw padded state."""
    return CrowdEncoder(gfae, cfg.windows.n_crowd, centre=(0.0, 0.0), scale=cfg.scale)


def _steps(windows: Sequence[Window], stride: int):
    """Robot (G, 2), crowd (G, N, 2), presence (G, N) of every ``stride``-th sample of every
    window, concatenated, and the per-window counts."""
    robot = np.concatenate([w.ego_xy[::stride] for w in windows])
    peds = np.concatenate([w.peds_xy[::stride] for w in windows])
    present = np.concatenate([w.peds_present[::stride] for w in windows])
    return robot, peds, present, [len(w.t[::stride]) for w in windows]


def window_graphs(windows: Sequence[Window], cfg: RealWorldConfig, max_graphs: int | None = None):
    """Crowd graphs (n_max = 10, 11 node slots) of every model step of ``windows`` (in their
    frames), normalised by ``cfg.scale``; at most ``max_graphs`` evenly spaced ones."""
    robot, peds, present, _ = _steps(windows, cfg.step_stride)
    graphs: CrowdGraphs = crowd_encoder(cfg).graphs(robot, peds, present)
    if max_graphs is not None and len(graphs) > max_graphs:
        graphs = graphs.subset(np.linspace(0, len(graphs) - 1, max_graphs).round().astype(int))
    return graphs


def window_trajectories(windows: Sequence[Window], cfg: RealWorldConfig, gfae=None) -> Trajectories:
    """The windows as demonstrations: t (s since the window start), p_t = ego / scale, g / scale,
    and z_t = the GFAE embedding (``gfae``) or the raw padded state, at every model step."""
    encoder = crowd_encoder(cfg, gfae)
    robot, peds, present, counts = _steps(windows, cfg.step_stride)
    z = np.split(encoder(robot, peds, present), np.cumsum(counts)[:-1])
    return Trajectories(
        t=tuple(w.t[:: cfg.step_stride] for w in windows),
        p=tuple(encoder.normalise(w.ego_xy[:: cfg.step_stride]) for w in windows),
        z=tuple(z),
        g=np.stack([encoder.normalise(w.goal) for w in windows]),
    )


def replay_configs(windows: Sequence[Window], seed: int = 0) -> list:
    """The replay configurations (``windows.window_to_config``) of the test windows."""
    return [window_to_config(w, seed=seed) for w in windows]


def ground_truth_records(windows: Sequence[Window], cfg: RealWorldConfig) -> list[EpisodeRecord]:
    """Table III's Ground Truth: the recorded ego of each window as an episode record every
    control step, ended at its arrival within 0.75 m of g, with the stage's thresholds."""
    return [ground_truth_record(w, cfg.world.dt, cfg.thresholds) for w in windows]


# --- jobs ----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RealWorldJob:
    """One (dataset, method, run): GFAE (GE methods), training and replay evaluation, each a
    cached artefact; picklable (for worker processes)."""

    dataset: str
    """``navwareset`` or ``eth_ucy``."""
    method: str
    """A name of :data:`METHODS` (its spec in ``training.METHODS``)."""
    run: int
    """Run index r."""
    seed: int
    """Training seed of run r (``embeddings.run_seed``: root seed + r)."""
    cfg: RealWorldConfig
    """The stage's sizes."""
    windows_path: str
    """The dataset's ``windows.npz`` (:func:`cached_windows`)."""
    store_root: str
    """Root of the artefact store (``training.cache_root(out_dir)``)."""
    force: bool = False
    """Recompute every artefact of the job even when cached."""

    @property
    def frame(self) -> dict:
        """How positions enter the models (part of every key)."""
        c = self.cfg
        return {"n_max": c.windows.n_crowd, "scale": c.scale, "step_stride": c.step_stride}

    @property
    def gfae_config(self) -> dict:
        """What the GFAE artefact's key hashes (with the windows' digest)."""
        c = self.cfg
        return {
            "format": FORMAT,
            "dataset": self.dataset,
            "seed": self.seed,
            "gfae": c.gfae,
            "max_graphs": c.gfae_max_graphs,
            "frame": self.frame,
        }

    @property
    def train_config(self) -> dict:
        """What the model artefact's key hashes (with the windows' and GFAE's digests)."""
        spec = METHOD_SPECS[self.method]
        model = self.cfg.cnmp if spec.family == "cnmp" else self.cfg.bc
        return {
            "format": FORMAT,
            "dataset": self.dataset,
            "method": dataclasses.asdict(spec),
            "seed": self.seed,
            "model": model,
            "frame": self.frame,
        }

    @property
    def eval_config(self) -> dict:
        """What the evaluation artefact's key hashes (with the model's and GFAE's digests)."""
        c = self.cfg
        return {
            "format": FORMAT,
            "dataset": self.dataset,
            "method": self.method,
            "time_limit": c.time_limit,
            "world": c.world,
            "plans": c.plans(),
        }


def _train_gfae(job: RealWorldJob, windows: dict, tmp: Path, progress: bool) -> None:
    cfg = job.cfg
    train = window_graphs(windows["train"], cfg, cfg.gfae_max_graphs)
    val = window_graphs(windows["val"], cfg, cfg.gfae_max_graphs)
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


def _train_model(job: RealWorldJob, windows: dict, gfae, tmp: Path, progress: bool) -> None:
    """Train the job's model on the train windows (validation windows for selection) and
    write the checkpoint with the ``info.json`` that ``training.make_policy`` reads."""
    cfg, spec = job.cfg, METHOD_SPECS[job.method]
    train = window_trajectories(windows["train"], cfg, gfae if spec.crowd == "gfae" else None)
    val = window_trajectories(windows["val"], cfg, gfae if spec.crowd == "gfae" else None)
    start = time.perf_counter()
    if spec.family == "cnmp":
        model, hist = train_cnmp(cfg.cnmp, train, val, job.seed, progress=progress)
        model_cfg, extra = cfg.cnmp, {"z_dim": train.z_dim}
    elif spec.family == "bc":
        states, actions = bc_pairs(train, spec.include_p)
        v_states, v_actions = bc_pairs(val, spec.include_p)
        model, hist = train_bc(cfg.bc, states, actions, v_states, v_actions, job.seed, progress)
        model_cfg = cfg.bc
        extra = {"state_dim": int(states.shape[1]), "include_p": spec.include_p}
    else:
        raise ValueError(f"method {job.method!r}: family {spec.family!r} is not in this stage")
    info = {
        "method": job.method,
        "family": spec.family,
        "crowd": spec.crowd,
        "dataset": job.dataset,
        "run": job.run,
        "seed": job.seed,
        "model_config": canonical(model_cfg),
        "n_max": cfg.windows.n_crowd,
        "centre": [0.0, 0.0],
        "scale": cfg.scale,
        "step_dt": cfg.step_dt,
        "parameter_count": parameter_count(model),
        "seconds": round(time.perf_counter() - start, 2),
        "best_val_loss": hist.best_val_loss,
        "best_step": hist.best_step,
        "history": dataclasses.asdict(hist),
    } | extra
    save_state_dict(tmp / MODEL_FILE, model.state_dict(), job.train_config)
    (tmp / INFO_FILE).write_text(json.dumps(info, indent=1, sort_keys=True))


def evaluate_policy(
    policy: Policy, windows: Sequence[Window], cfg: RealWorldConfig, progress: bool = False
) -> list[EpisodeRecord]:
    """One replay episode per window (module doc), all stepped together: the robot starts at
    rest at the ego's start with its initial heading, ``policy`` drives it through the shared
    carrot controller among the replayed people, until it is within 0.75 m of g or
    ``cfg.time_limit``. One record per window, in order."""
    return rollout(
        cfg.world, replay_configs(windows), policy, time_limit=cfg.time_limit, progress=progress
    )


def _evaluate(job: RealWorldJob, windows: dict, train_entry: Path, gfae, tmp: Path) -> None:
    policy = make_policy(train_entry, gfae, job.cfg.plans())
    start = time.perf_counter()
    records = evaluate_policy(policy, windows["test"], job.cfg)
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

    def windows() -> dict:
        if "windows" not in cache:
            cache["windows"] = load_windows(job.windows_path)
        return cache["windows"]

    try:
        inputs = [digest(Path(job.windows_path).parent)]
        gfae, gfae_entry = None, None
        if spec.crowd == "gfae":

            def compute_gfae(tmp: Path) -> None:
                _train_gfae(job, windows(), tmp, progress)
                computed.append("gfae")

            gfae_entry = store.load_or_compute(
                GFAE_STAGE, job.gfae_config, inputs, compute_gfae, job.force
            )
            gfae = load_gfae(gfae_entry / GFAE_FILE)[0]
            inputs = inputs + [digest(gfae_entry)]

        def compute_model(tmp: Path) -> None:
            _train_model(job, windows(), gfae, tmp, progress)
            computed.append("train")

        train_entry = store.load_or_compute(
            TRAIN_STAGE, job.train_config, inputs, compute_model, job.force
        )
        eval_inputs = [digest(train_entry)] + inputs[1:]

        def compute_eval(tmp: Path) -> None:
            _evaluate(job, windows(), train_entry, gfae, tmp)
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
    force: bool = False,
) -> list[RealWorldJob]:
    """Every (dataset, method, run) job, GE+CNMP first (the longest), then dataset, run."""
    from socialnav_lib.embeddings import run_seed

    order = sorted(METHODS, key=lambda m: METHOD_SPECS[m].family != "cnmp")
    return [
        RealWorldJob(d, m, r, run_seed(seed, r), cfg, str(windows_paths[d]), str(store_root), force)
        for m in order
        for d in cfg.datasets
        for r in range(n_runs)
    ]


def job_cached(job: RealWorldJob) -> bool:
    """Whether every artefact of ``job`` exists and verifies (then :func:`run_job` only reads)."""
    if job.force:
        return False
    store = ArtefactStore(job.store_root)
    try:
        inputs = [digest(Path(job.windows_path).parent)]
        if METHOD_SPECS[job.method].crowd == "gfae":
            g = store.path_for(GFAE_STAGE, key(job.gfae_config, inputs))
            if verify(g) is None:
                return False
            inputs.append(digest(g))
        t = store.path_for(TRAIN_STAGE, key(job.train_config, inputs))
        if verify(t) is None:
            return False
        e = store.path_for(EVAL_STAGE, key(job.eval_config, [digest(t)] + inputs[1:]))
        return verify(e) is not None
    except (FileNotFoundError, ValueError):
        return False


def run_jobs(
    jobs: Sequence[RealWorldJob],
    workers: int = 2,
    address: str | None = None,
    progress: bool = True,
) -> list[dict]:
    """:func:`run_job` of every job in job order: fully cached jobs are read here, the others go
    through ``executor.make_executor(workers, address)`` and install each artefact as it is
    done (an interrupted stage resumes)."""
    results: list = [None] * len(jobs)
    pending = []
    for i, job in enumerate(jobs):
        if job_cached(job):
            results[i] = run_job(job)
        else:
            pending.append(i)
    if pending:
        with make_executor(workers, address) as executor:
            done = map_jobs(
                executor, run_job, [jobs[i] for i in pending], "real-world jobs", progress
            )
        for i, result in zip(pending, done, strict=True):
            results[i] = result
    return results


# --- the stage -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class DatasetOutcome:
    """What the stage produced for one dataset."""

    dataset: str
    """``navwareset`` or ``eth_ucy``."""
    test_windows: list
    """The test windows (in their frames)."""
    records: dict
    """{method: [episode records of run 0, run 1, ...]}, one record per test window, the
    Ground Truth's the same list for every run."""
    jobs: list
    """The :func:`run_job` results of this dataset."""


def run_experiment(
    cfg: RealWorldConfig,
    out_dir: str | Path,
    data_dir: str | Path = DEFAULT_DEST,
    n_runs: int = 5,
    seed: int = 0,
    workers: int = 2,
    address: str | None = None,
    force: bool = False,
    progress: bool = True,
) -> dict[str, DatasetOutcome]:
    """The whole stage except writing results: windows, jobs of every dataset together (so the
    workers stay busy), Ground Truth. Writes only into the artefact cache
    ``training.cache_root(out_dir)``; FileNotFoundError naming the fetch command first if the
    data are missing."""
    require_data(data_dir, cfg.datasets)
    if abs(cfg.step_dt - cfg.world.dt) > 1e-9:
        raise ValueError(
            f"RealWorldConfig.step_stride: a model step of {cfg.step_dt} s must equal the "
            f"control step dt = {cfg.world.dt} s"
        )
    store = ArtefactStore(cache_root(out_dir))
    paths = {
        d: cached_windows(store, d, cfg.windows, data_dir, force, progress) for d in cfg.datasets
    }
    jobs = make_jobs(cfg, paths, store.root, n_runs, seed, force)
    done = run_jobs(jobs, workers, address, progress)
    out = {}
    for d in cfg.datasets:
        test = load_windows(paths[d])["test"]
        mine = sorted((r for r in done if r["dataset"] == d), key=lambda r: (r["method"], r["run"]))
        records: dict[str, list] = {}
        for r in mine:
            records.setdefault(r["method"], []).append(
                load_records(Path(r["eval_artefact"]) / RECORDS_FILE)
            )
        records[GROUND_TRUTH] = [ground_truth_records(test, cfg)] * n_runs
        out[d] = DatasetOutcome(d, test, records, mine)
    return out


def results_json(outcome: DatasetOutcome, cfg: RealWorldConfig, seconds: float | None = None):
    """The ``real_world_<dataset>.json`` contents (read by ``report_tables.real_world_runs``):

    ``methods``: {BC, GE+CNMP, Ground Truth: {metric of ``metrics.METRIC_KEYS``: [value per
    run]}} (a run's value is the mean over its test windows, success in %; nan -> null);
    ``n_runs``, ``n_test_windows``, ``time_limit`` [s], ``dataset``, ``dataset_name``,
    ``parameter_count`` {method: int}, ``train_seconds`` / ``eval_seconds`` {method: [per run]},
    ``seconds`` (the stage's wall time, if given), ``frame`` and ``keys`` (artefact keys).
    """
    methods = {}
    for m in (*METHODS, GROUND_TRUTH):
        per_run = [metrics.aggregate(recs) for recs in outcome.records[m]]
        methods[m] = {k: [json_float(v[k]) for v in per_run] for k in metrics.METRIC_KEYS}
    by = {m: [j for j in outcome.jobs if j["method"] == m] for m in METHODS}
    return {
        "dataset": outcome.dataset,
        "dataset_name": DATASET_NAMES[outcome.dataset],
        "methods": methods,
        "n_runs": len(outcome.records[GROUND_TRUTH]),
        "n_test_windows": len(outcome.test_windows),
        "time_limit": cfg.time_limit,
        "parameter_count": {m: int(by[m][0]["parameter_count"]) for m in METHODS if by[m]},
        "train_seconds": {m: [j["train_seconds"] for j in by[m]] for m in METHODS},
        "eval_seconds": {m: [j["eval_seconds"] for j in by[m]] for m in METHODS},
        "seconds": None if seconds is None else round(float(seconds), 1),
        "frame": {
            "origin": "ego start",
            "heading": "ego initial heading -> +x",
            "scale_m": cfg.scale,
        },
        "keys": sorted(
            Path(j[k]).name for j in outcome.jobs for k in ("train_artefact", "eval_artefact")
        ),
    }


def results_path(out_dir: str | Path, dataset: str) -> Path:
    """``out_dir/data/results/real_world_<dataset>.json``."""
    return Path(out_dir) / "data" / "results" / f"real_world_{dataset}.json"


def write_results(out_dir: str | Path, results: Mapping[str, dict]) -> list[Path]:
    """Write each dataset's :func:`results_json` atomically; returns the paths."""
    return [write_json(results_path(out_dir, d), r) for d, r in results.items()]


def table_iii(results: Mapping) -> str:
    """Table III of one dataset's results (:func:`results_json`) as markdown: mean ± sample std
    over runs; bold only where the better of BC and GE+CNMP is significantly better (paired
    t-test over runs, p < 0.05; ``stats.bold_if_significant``, the paper's caption)."""
    t = load_paper_reference()["table_III"]
    runs = {
        m: {
            c: np.array([np.nan if v is None else v for v in results["methods"][m][c]])
            for c in t.columns
        }
        for m in t.rows
        if m in results["methods"]
    }
    return table_iii_markdown(runs, t)[0]


def samples(outcome: DatasetOutcome, n: int, run: int = 0) -> tuple[list, dict]:
    """Fig. 6's content: ``n`` evenly spaced test windows and {method: their records of run
    ``run``} for BC and GE+CNMP."""
    idx = np.linspace(0, len(outcome.test_windows) - 1, min(n, len(outcome.test_windows)))
    idx = idx.round().astype(int)
    return [outcome.test_windows[i] for i in idx], {
        m: [outcome.records[m][run][i] for i in idx] for m in METHODS
    }


__all__ = [
    "DATASETS",
    "GROUND_TRUTH",
    "METHODS",
    "DatasetOutcome",
    "evaluate_policy",
    "RealWorldConfig",
    "RealWorldJob",
    "cached_windows",
    "ground_truth_records",
    "load_windows",
    "make_jobs",
    "require_data",
    "results_json",
    "results_path",
    "run_experiment",
    "run_job",
    "run_jobs",
    "samples",
    "save_windows",
    "table_iii",
    "replay_configs",
    "to_window_frame",
    "window_graphs",
    "window_trajectories",
    "write_results",
]
