"""An open-loop check of GE+CNMP's mean trajectory: does it end on the goal?

Closed-loop success mixes the model with the controller, the re-planning and the crowd. This
check asks the model alone: conditioned on one observation (t_c, p_t, z_t, g) of a held-out
demonstration, taken at a fraction (20 %, 50 %, 80 %) of the time the demonstration needs to
stop on its goal, where does the predicted mean path mu(t) go? Per demonstration and fraction:

- ``end``: the distance of mu at the demonstration's last recorded time (its arrival plus the
  hold it was trained with) to the goal [m];
- ``after``: the same ``AFTER`` seconds later (does the mean stay on the goal, or drift on?);
- ``closest``: the closest approach of mu to the goal over [t_c, end + ``AFTER``] [m];
- ``within``: whether ``end`` is inside the success radius (0.75 m).

A model trained on demonstrations that stop on the success circle (as this project's first
dataset did) fails it: its mean path passes the goal about 0.7 m short and drives on.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from socialnav_lib.core.layout import Layout
from socialnav_lib.demos.dataset import Dataset
from socialnav_lib.demos.embedding_store import crowd_states
from socialnav_lib.methods.cnmp.model import CNMP
from socialnav_lib.methods.policy import load_model
from socialnav_lib.world.records import EpisodeRecord, Thresholds
from socialnav_lib.world.rollout import Ending

FRACTIONS = (0.2, 0.5, 0.8)
"""Conditioning times as fractions of the time to the arrival on the goal."""
AFTER = 10.0
"""Seconds after the demonstration's end at which the drift (``after``) is measured [s]."""
QUERY_DT = 0.1
"""Spacing of the query times of the mean path [s]."""
KEYS = ("end", "after", "closest", "within")
"""Per-demonstration values of :func:`mean_path_check`."""


def mean_path_check(
    model: CNMP,
    records: Sequence[EpisodeRecord],
    zs: Sequence[np.ndarray],
    ending: Ending,
    centre: Sequence[float],
    scale: float,
    fractions: Sequence[float] = FRACTIONS,
) -> list[dict]:
    """One row {scenario, n_peds, seed, fraction, end, after, closest, within} per record and
    fraction (module doc). ``zs`` are the crowd states the model was trained on (one (T_i, d)
    array per record), positions enter as (p - ``centre``) / ``scale``; the arrival is
    ``ending``'s (the record's end if it never arrives)."""
    if len(zs) != len(records):
        raise ValueError(f"zs: expected one array per record ({len(records)}), got {len(zs)}")
    centre = np.asarray(centre, dtype=np.float64)
    radius = Thresholds().goal_tolerance
    rows = []
    for rec, z in zip(records, zs, strict=True):
        arrival = ending.arrival_index(rec)
        last = len(rec.t) - 1 if arrival is None else arrival
        query = np.arange(0.0, rec.t[-1] + AFTER + 1e-9, QUERY_DT)  # (Q,) from t = 0 on
        i_end = int(np.argmin(np.abs(query - rec.t[-1])))
        p = (rec.robot_pose[:, :2] - centre) / scale  # (T, 2)
        g = (rec.robot_goal - centre) / scale  # (2,)
        for f in fractions:
            k = int(round(f * last))
            mean, _ = model.predict(
                rec.t[k].reshape(1, 1),
                p[k].reshape(1, 1, 2),
                z[k][None, None],
                g[None],
                query[None],
            )
            xy = mean[0].numpy().astype(np.float64) * scale + centre  # (Q, 2) world frame
            d = np.linalg.norm(xy - rec.robot_goal, axis=1)
            ahead = query >= rec.t[k] - 1e-9
            rows.append(
                {
                    "scenario": int(rec.scenario),
                    "n_peds": int(rec.n_peds),
                    "seed": int(rec.seed),
                    "fraction": float(f),
                    "end": float(d[i_end]),
                    "after": float(d[-1]),
                    "closest": float(d[ahead].min()),
                    "within": bool(d[i_end] <= radius),
                }
            )
    return rows


def open_loop_summary(rows_by_run: Mapping[int, Sequence[Mapping]]) -> dict:
    """``{"per_scenario": {scenario: {fraction: {end, after, closest, within}}}, "n_runs",
    "n_demos"}``: means over runs and demonstrations (``within`` in %), scenarios and
    fractions as strings (JSON keys)."""
    rows = [r for run in rows_by_run.values() for r in run]
    if not rows:
        raise ValueError("rows_by_run: expected at least one row, got none")
    out: dict[str, dict[str, dict[str, float]]] = {}
    for s in sorted({r["scenario"] for r in rows}):
        for f in sorted({r["fraction"] for r in rows}):
            sel = [r for r in rows if r["scenario"] == s and r["fraction"] == f]
            cell = {k: float(np.mean([float(r[k]) for r in sel])) for k in KEYS}
            cell["within"] *= 100.0
            out.setdefault(str(s), {})[f"{f:g}"] = cell
    first = next(iter(rows_by_run.values()))
    return {
        "per_scenario": out,
        "n_runs": len(rows_by_run),
        "n_demos": len({(r["scenario"], r["n_peds"], r["seed"]) for r in first}),
        "after_seconds": AFTER,
    }


def check_checkpoints(
    results: Sequence[Mapping], layout: Layout, dataset: Dataset, split: str = "test"
) -> dict:
    """:func:`open_loop_summary` of :func:`mean_path_check` of the CNMP checkpoints ``results``
    (``training.run_training`` results, one per run) on the ``split`` demonstrations, each
    cut at the hold its checkpoint was trained with, on the crowd states it was trained on
    (run r's embeddings of ``layout``, or raw states). Returns the ``open_loop.json``
    contents (``results.OpenLoop``): the summary and ``method``."""
    rows = {}
    for r in results:
        model, info = load_model(r["artefact"])
        if info["family"] != "cnmp":
            raise ValueError(f"{r['artefact']}: expected a CNMP checkpoint, got {info['family']}")
        records = dataset.with_hold(float(info.get("hold", 0.0)))
        zs = crowd_states(info["crowd"], layout, info["run"], dataset, info["n_max"])
        idx = dataset.split[split]
        rows[int(info["run"])] = mean_path_check(
            model,
            [records[i] for i in idx],
            [zs[i][: len(records[i].t)] for i in idx],
            dataset.ending,
            info["centre"],
            info["scale"],
        )
    return open_loop_summary(rows) | {"method": results[0]["method"] if results else None}
