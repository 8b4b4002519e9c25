"""How well each method fits its demonstrations, open loop (``fit.json``; not in the paper).

Closed-loop metrics mix a model with the controller, the re-planning and a reacting crowd;
this measure asks the model alone how close it comes to what the demonstrator did. On every
held-out (test split) demonstration, conditioned at the steps k of :func:`start_steps` on what
the method would see there (``Family.forecast``, ``socialnav_lib.methods.forecast``), it scores the
Euclidean error [m, world frame] of the predicted robot position against the recorded one at
t_k + tau for tau in :data:`OFFSETS` (0: the conditioning time, for the methods that predict
it). Beside the learned methods three references that need no model (:data:`REFERENCES`):

- "Blind mean path": the sub-scenario's mean training path followed by time (the mean of the
  training demonstrations of the same scenario and N at the same absolute time, each held at
  its end); it ignores the crowd but uses the scenario label, which no method gets;
- "Constant velocity": the recorded velocity at k extrapolated (a sanity floor at short range);
- "Stand still": p_k at every offset.

A run's value is the mean over every (demonstration, start) pair; a cell is the mean, sample
std, min and max of the runs' values (:func:`cells`). The exact protocol is in docs/protocol.md,
Fit to the demonstrations.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import partial

import numpy as np

from socialnav_lib.core.executor import executor_for, map_jobs, one_torch_thread
from socialnav_lib.core.layout import Layout
from socialnav_lib.core.stats import summarise
from socialnav_lib.demos.dataset import Dataset
from socialnav_lib.methods.encoder import CrowdEncoder
from socialnav_lib.methods.forecast import ForecastContext
from socialnav_lib.methods.gfae.model import load_gfae
from socialnav_lib.methods.policy import PlanConfigs, load_model
from socialnav_lib.methods.registry import family
from socialnav_lib.world.records import EpisodeRecord

OFFSETS = (0.0, 1.0, 3.0)
"""The times ahead tau of the scored predictions [s] (0: the conditioning time)."""
EVERY = 1.0
"""Seconds between conditioning steps: t_k = 1, 2, 3, ... s (:func:`start_steps`)."""
BLIND_MEAN_PATH = "Blind mean path"
"""The reference row of the sub-scenario's mean training path (:func:`blind_mean_path`)."""
CONSTANT_VELOCITY = "Constant velocity"
"""The reference row of the recorded velocity extrapolated (:func:`constant_velocity`)."""
STAND_STILL = "Stand still"
"""The reference row of the robot standing where it is (:func:`stand_still`)."""
REFERENCES = (BLIND_MEAN_PATH, CONSTANT_VELOCITY, STAND_STILL)
"""The reference rows that need no model, in the order the report shows them."""
REFERENCE_METHODS = ("Kernel regression",)
"""Trained methods that are references, not contenders (marked so in ``fit.json``)."""

Forecast = Callable[[ForecastContext], np.ndarray]
"""``forecast(context) -> positions (S, O, 2)`` [m], NaN where nothing is predicted."""


def key(offset: float) -> str:
    """The JSON key of an offset [s] (``"0"``, ``"1"``, ``"3"``)."""
    return f"{float(offset):g}"


def start_steps(
    record: EpisodeRecord, end: float, every: float = EVERY, ahead: float = max(OFFSETS)
) -> np.ndarray:
    """(S,) the conditioning steps k of ``record``: t_k = ``every``, 2 ``every``, ... [s] while
    t_k + ``ahead`` <= ``end`` [s] (the demonstration's arrival on its goal, so that every
    target lies on the way there and every method, whatever hold it was trained with, is
    scored on the same steps)."""
    if not (every > 0 and ahead >= 0):
        raise ValueError(f"every / ahead: expected > 0 s and >= 0 s, got {every} / {ahead}")
    dt = float(record.t[1] - record.t[0])
    times = np.arange(every, end - ahead + 1e-9, every)  # (S,) [s]
    return np.rint(times / dt).astype(np.int64)


def errors(positions: np.ndarray, context: ForecastContext) -> np.ndarray:
    """(S, O) the distances [m] of predicted ``positions`` (S, O, 2) to the recorded robot
    positions at t_k + tau; NaN where the prediction is NaN. ValueError on another shape."""
    positions = np.asarray(positions, dtype=np.float64)
    expected = (len(context.starts), len(context.offsets), 2)
    if positions.shape != expected:
        raise ValueError(f"positions: expected shape {expected}, got {positions.shape}")
    return np.linalg.norm(positions - context.recorded(), axis=-1)


def score(forecast: Forecast, contexts: Sequence[ForecastContext]) -> list[np.ndarray]:
    """:func:`errors` (S_i, O) of ``forecast`` on every context."""
    return [errors(forecast(c), c) for c in contexts]


# --- the references ------------------------------------------------------------------------


def stand_still(context: ForecastContext) -> np.ndarray:
    """p_k at every offset (S, O, 2) [m]."""
    p = context.record.robot_pose[context.starts, :2]  # (S, 2)
    return np.repeat(p[:, None], len(context.offsets), axis=1)


def constant_velocity(context: ForecastContext) -> np.ndarray:
    """p_k + tau v_k (cos theta_k, sin theta_k) (S, O, 2) [m]: the recorded linear velocity at
    k along the recorded heading."""
    pose = context.record.robot_pose[context.starts]  # (S, 3)
    v = context.record.robot_vel[context.starts, 0]  # (S,) [m/s]
    heading = np.stack([np.cos(pose[:, 2]), np.sin(pose[:, 2])], axis=-1)  # (S, 2)
    return pose[:, None, :2] + context.offsets[None, :, None] * (v[:, None] * heading)[:, None]


def blind_mean_path(train: Sequence[EpisodeRecord]) -> Forecast:
    """The forecast of the sub-scenario's mean path: at absolute time t, the mean of the robot
    positions of the ``train`` demonstrations of the same scenario and N at t, each held at its
    last position after its end. ValueError naming the sub-scenario when it has none."""
    by_sub: dict[tuple[int, int], list[tuple[np.ndarray, float]]] = {}
    for rec in train:
        path = (rec.robot_pose[:, :2], float(rec.t[1] - rec.t[0]))
        by_sub.setdefault((int(rec.scenario), int(rec.n_peds)), []).append(path)

    def forecast(context: ForecastContext) -> np.ndarray:
        rec = context.record
        sub = (int(rec.scenario), int(rec.n_peds))
        if sub not in by_sub:
            raise ValueError(f"train: no demonstration of scenario {sub[0]} with N = {sub[1]}")
        times = context.times  # (S, O) [s]
        paths = [
            xy[np.clip(np.rint(times / dt).astype(np.int64), 0, len(xy) - 1)]
            for xy, dt in by_sub[sub]
        ]
        return np.mean(paths, axis=0)  # (S, O, 2)

    return forecast


# --- the summary over runs -------------------------------------------------------------------


def run_means(
    errs: Sequence[np.ndarray], scenarios: Sequence[int], offsets: Sequence[float]
) -> dict:
    """One run's values: ``{"overall": {tau: mean error}, "per_scenario": {"<s>": {tau: ...}}}``,
    means over every (demonstration, start) pair (of scenario s), None where the method
    predicts nothing; ``errs`` (S_i, O) and ``scenarios`` one per demonstration."""
    if len(errs) != len(scenarios):
        raise ValueError(
            f"scenarios: expected one per demonstration ({len(errs)}), got {len(scenarios)}"
        )

    def means(sel: Sequence[np.ndarray]) -> dict:
        e = np.concatenate(sel) if sel else np.zeros((0, len(offsets)))  # (sum S_i, O)
        defined = np.isfinite(e)
        return {
            key(o): float(e[defined[:, j], j].mean()) if defined[:, j].any() else None
            for j, o in enumerate(offsets)
        }

    per = {
        str(s): means([e for e, x in zip(errs, scenarios, strict=True) if x == s])
        for s in sorted(set(scenarios))
    }
    return {"overall": means(list(errs)), "per_scenario": per}


def _cell(values: Sequence[float | None]) -> dict | None:
    """{"runs", "mean", "std" (sample, null for one run), "min", "max"} of one value per run
    (the undefined ones left out); None when none is defined."""
    x = [float(v) for v in values if v is not None]
    if not x:
        return None
    mean, std = summarise(x)
    return {
        "runs": x,
        "mean": mean,
        "std": None if np.isnan(std) else std,
        "min": min(x),
        "max": max(x),
    }


def cells(runs: Sequence[Mapping]) -> dict:
    """The cells of one method over its runs' :func:`run_means`: ``{"overall": {tau: cell},
    "per_scenario": {"<s>": {tau: cell}}}`` (a cell: :func:`_cell`, None where undefined)."""
    first = runs[0]

    def over(get: Callable[[Mapping], Mapping]) -> dict:
        return {k: _cell([get(r).get(k) for r in runs]) for k in get(first)}

    per = {s: over(lambda r, s=s: r["per_scenario"][s]) for s in first["per_scenario"]}
    return {"overall": over(lambda r: r["overall"]), "per_scenario": per}


# --- the measure on trained checkpoints -------------------------------------------------------


@dataclass(frozen=True)
class FitJob:
    """The fit of one checkpoint (:func:`fit_job`); picklable (for worker processes)."""

    artefact: str
    """The checkpoint's directory (a ``training.run_training`` result's ``artefact``)."""
    gfae: str | None
    """The checkpoint of its run's GFAE (``Layout.gfae``), None on raw states."""
    plan: PlanConfigs
    """Its method's planning settings (the picked ones)."""
    contexts: tuple[ForecastContext, ...]
    """The held-out demonstrations cut at its hold, conditioned at :func:`start_steps`."""


def fit_job(job: FitJob) -> dict:
    """One checkpoint's ``{"method", "family", "run", "hold", "means"}`` (:func:`run_means`
    over ``job.contexts``) and its ``seconds``."""
    t0 = time.perf_counter()
    model, info = load_model(job.artefact)
    fam = family(info["family"])
    gfae = load_gfae(job.gfae)[0] if info["crowd"] == "gfae" else None
    encoder = CrowdEncoder(gfae, info["n_max"], info["centre"], info["scale"])
    forecast = partial(fam.forecast, model, encoder, info, job.plan.for_family(fam.name))
    scenarios = [int(c.record.scenario) for c in job.contexts]
    offsets = tuple(float(o) for o in job.contexts[0].offsets)
    return {
        "method": info["method"],
        "family": fam.name,
        "run": int(info["run"]),
        "hold": float(info.get("hold", 0.0)),
        "means": run_means(score(forecast, job.contexts), scenarios, offsets),
        "seconds": time.perf_counter() - t0,
    }


def fit_checkpoints(
    results: Sequence[Mapping],
    layout: Layout,
    dataset: Dataset,
    plans: Mapping[str, PlanConfigs],
    split: str = "test",
    offsets: Sequence[float] = OFFSETS,
    every: float = EVERY,
    workers: int = 1,
    progress: bool = True,
) -> dict:
    """The fit of every checkpoint of ``results`` (``training.run_training`` results) whose
    family has a ``forecast``, planning with ``plans[method]`` (its picked settings), and of the
    references, on the ``split`` demonstrations (each cut at the hold its checkpoint was
    trained with, conditioned at :func:`start_steps`), on the crowd state it was trained on
    (run r's GFAE, ``layout.gfae``, or raw states). The checkpoints are :func:`fit_job` s on
    ``workers`` (``executor.executor_for``; 0 or 1: in this process), each on one torch thread
    (the small models' calls are several times slower on two threads of a shared machine).
    Returns the ``fit.json`` contents (``results.Fit``)."""
    start = time.perf_counter()
    offsets = tuple(float(o) for o in offsets)
    arrived = dataset.with_hold(0.0)  # each demonstration cut at its arrival on the goal
    steps = {
        i: start_steps(arrived[i], float(arrived[i].t[-1]), every, max(offsets))
        for i in dataset.split[split]
    }
    kept = [i for i in dataset.split[split] if steps[i].size]
    scenarios = [int(dataset.records[i].scenario) for i in kept]
    by_hold: dict[float, tuple[ForecastContext, ...]] = {}

    def contexts(hold: float) -> tuple[ForecastContext, ...]:
        if hold not in by_hold:
            records = dataset.with_hold(hold)
            by_hold[hold] = tuple(
                ForecastContext(records[i], steps[i], np.array(offsets)) for i in kept
            )
        return by_hold[hold]

    rows: dict[str, list[tuple[int, float | None, dict]]] = {}  # (run, hold, run_means)
    seconds: dict[str, float] = {}
    references = {
        BLIND_MEAN_PATH: blind_mean_path([arrived[i] for i in dataset.split["train"]]),
        CONSTANT_VELOCITY: constant_velocity,
        STAND_STILL: stand_still,
    }
    for name, forecast in references.items():
        t0 = time.perf_counter()
        rows[name] = [(0, None, run_means(score(forecast, contexts(0.0)), scenarios, offsets))]
        seconds[name] = time.perf_counter() - t0
    todo = [r for r in results if family(r["family"]).forecast is not None]
    jobs = []
    for r in todo:  # a result holds its checkpoint's info (``training.train_job``)
        gfae = str(layout.gfae(int(r["run"]))) if r["crowd"] == "gfae" else None
        hold = float(r.get("hold", 0.0))
        jobs.append(FitJob(str(r["artefact"]), gfae, plans[r["method"]], contexts(hold)))
    with one_torch_thread(), executor_for(workers) as executor:
        done = map_jobs(executor, fit_job, jobs, "fit to the demonstrations", progress)
    families = {}
    for d in done:
        rows.setdefault(d["method"], []).append((d["run"], d["hold"], d["means"]))
        families[d["method"]] = d["family"]
        seconds[d["method"]] = seconds.get(d["method"], 0.0) + d["seconds"]
    methods = {}
    for name, entries in rows.items():
        entries = sorted(entries, key=lambda e: e[0])
        methods[name] = {
            "reference": name in references or name in REFERENCE_METHODS,
            "family": families.get(name),
            "runs": [e[0] for e in entries] if name in families else None,
            "holds": [e[1] for e in entries] if name in families else None,
            "seconds": round(seconds[name], 2),
        } | cells([e[2] for e in entries])
    n_starts = {s: 0 for s in sorted(set(scenarios))}
    for i, s in zip(kept, scenarios, strict=True):
        n_starts[s] += len(steps[i])
    return {
        "every": every,
        "methods": methods,
        "n_demos": len(kept),
        "n_runs": len({int(r["run"]) for r in todo}),
        "n_starts": sum(n_starts.values()),
        "offsets": list(offsets),
        "scenarios": {
            str(s): {"demos": scenarios.count(s), "starts": n} for s, n in n_starts.items()
        },
        "seconds": round(time.perf_counter() - start, 1),
        "split": split,
    }
