"""Score a trained real-world checkpoint on your own folder of robot clips.

::

    python -m socialnav_lib.score_clips --checkpoint data/cache/real_world_policies/<key> \\
        --clips my_clips/ --robot HSR [--out scores.json] [--all-windows]

``--checkpoint`` is a training artefact of the real-world stage (``model.safetensors`` and
its sidecar ``model.json``; a GE+CNMP checkpoint finds its run's GFAE in the same cache, or take
``--gfae``). ``--clips`` holds clips in either NavWareSet CSV format
(``real_world.read_navwareset_clip``). The windows are cut by the rules of Table III
(``clip_windows``: 5 s at 20 Hz, the robot travels at least 1.5 m, interaction windows only
unless ``--all-windows``), the simulated robot gets the speed and acceleration limits of
``--robot`` estimated from these clips (``clip_windows.robot_limits``; or ``--v-max`` /
``--a-max``), and the checkpoint, the Straight line, Stand still and the recorded robot (Ground
Truth) are scored by replay with the same metrics as Table III: the mean over windows and a
bootstrap 95 % interval. Prints the table; ``--out`` also writes it as JSON (atomically).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from socialnav_lib.artefacts import write_json
from socialnav_lib.clip_windows import (
    ClipWindowConfig,
    clip_windows,
    interaction_windows,
    robot_limits,
)
from socialnav_lib.evaluation import json_float
from socialnav_lib.families.policy import make_policy, read_info
from socialnav_lib.gfae import load_gfae
from socialnav_lib.metrics import aggregate
from socialnav_lib.navwareset_scenes import ROBOTS
from socialnav_lib.real_world import read_navwareset_clip
from socialnav_lib.real_world_experiment import GFAE_FILE, RealWorldConfig
from socialnav_lib.real_world_replay import evaluate_policy, reference_records, window_values
from socialnav_lib.real_world_windows import to_window_frame
from socialnav_lib.stats import bootstrap_interval
from socialnav_lib.windows import Window

COLUMNS = ("mdtp", "collisions", "success", "pzic", "izic", "navigation_time", "path_length")
"""The metrics printed (Table III's columns)."""


def clip_folder_windows(
    folder: str | Path,
    robot: str,
    config: ClipWindowConfig = ClipWindowConfig(),  # noqa: B008
    v_max: float | None = None,
    a_max: float | None = None,
    all_windows: bool = False,
) -> list[Window]:
    """The scored windows of every ``*.csv`` clip in ``folder`` (sorted by name), in their
    window frames, each with the robot's limits in its info; FileNotFoundError naming the
    folder if it has no clip, ValueError if no window passes the rules."""
    paths = sorted(Path(folder).glob("*.csv"))
    if not paths:
        raise FileNotFoundError(f"{folder}: no clip (*.csv) to score")
    if robot not in ROBOTS:
        raise ValueError(f"--robot: expected one of {ROBOTS}, got {robot!r}")
    clips = [read_navwareset_clip(p, scene=Path(folder).name) for p in paths]
    limits = robot_limits(robot, clips)
    extra = {
        "robot": robot,
        "v_max": limits.v_max if v_max is None else v_max,
        "a_max": limits.a_max if a_max is None else a_max,
    }
    windows = [
        to_window_frame(replace(w, info=w.info | extra | {"scene": w.scene}))
        for c in clips
        for w in clip_windows(c, config)
    ]
    chosen = windows if all_windows else interaction_windows(windows)
    if not chosen:
        kind = "window" if all_windows else "interaction window"
        raise ValueError(
            f"{folder}: no {kind} in {len(paths)} clips (the robot must travel at least "
            f"{config.min_travel} m in {config.windows.duration:g} s)"
        )
    return chosen


def _gfae_of(checkpoint: Path, info: dict, gfae: str | Path | None):
    if info["crowd"] != "gfae":
        return None
    path = Path(gfae) if gfae else checkpoint.parent.parent / info.get("gfae_artefact", "?")
    path = path / GFAE_FILE if path.is_dir() else path
    if not path.is_file():
        raise FileNotFoundError(
            f"{path}: the GFAE of {info['method']} (checkpoint {checkpoint}) not found; "
            "pass --gfae <its real_world_gfae artefact>"
        )
    return load_gfae(path)[0]


def score(
    checkpoint: str | Path,
    windows: Sequence[Window],
    time_limit: float = ClipWindowConfig().time_limit,
    gfae: str | Path | None = None,
    n_crowd: int = 10,
) -> dict:
    """{row: {metric: {"mean", "interval"}}} for the checkpoint's method, Straight line, Stand
    still and Ground Truth on ``windows``, plus ``n_windows``."""
    checkpoint = Path(checkpoint)
    info = read_info(checkpoint)  # FileNotFoundError / ValueError name the checkpoint's file
    policy = make_policy(checkpoint, _gfae_of(checkpoint, info, gfae), RealWorldConfig().plans())
    rows = {info["method"]: evaluate_policy(lambda ws: policy, windows, time_limit, n_crowd)}
    rows |= reference_records({"test": list(windows)}, time_limit, n_crowd=n_crowd)
    out: dict = {"n_windows": len(windows)}
    for row, records in rows.items():
        means, pooled = aggregate(records), window_values(records)
        out[row] = {
            k: {
                "mean": json_float(means[k]),
                "interval": [json_float(x) for x in bootstrap_interval(pooled[k])],
            }
            for k in COLUMNS
        }
    return out


def markdown(scores: dict) -> str:
    """The scores as a markdown table: mean [95 % interval] per row and metric."""
    rows = [r for r in scores if r != "n_windows"]
    lines = ["| Row | " + " | ".join(COLUMNS) + " |", "|---" * (len(COLUMNS) + 1) + "|"]
    for r in rows:
        cells = []
        for k in COLUMNS:
            c = scores[r][k]
            lo, hi = c["interval"]
            cells.append("n/a" if c["mean"] is None else f"{c['mean']:.2f} [{lo:.2f}, {hi:.2f}]")
        lines.append(f"| {r} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """The command line (module doc)."""
    p = argparse.ArgumentParser(prog="python -m socialnav_lib.score_clips", description=__doc__)
    p.add_argument("--checkpoint", required=True, help="a real_world_policies artefact folder")
    p.add_argument("--clips", required=True, help="a folder of NavWareSet-format *.csv clips")
    p.add_argument("--robot", required=True, choices=ROBOTS, help="the robot that drove them")
    p.add_argument("--gfae", help="the GFAE artefact of a GE+CNMP checkpoint (default: found)")
    p.add_argument("--v-max", type=float, help="speed limit [m/s] (default: from the clips)")
    p.add_argument("--a-max", type=float, help="acceleration limit [m/s^2] (default: clips)")
    p.add_argument("--all-windows", action="store_true", help="not only interaction windows")
    p.add_argument("--out", help="also write the scores to this JSON file")
    a = p.parse_args(argv)
    try:
        windows = clip_folder_windows(
            a.clips, a.robot, v_max=a.v_max, a_max=a.a_max, all_windows=a.all_windows
        )
        scores = score(a.checkpoint, windows, gfae=a.gfae)
    except (FileNotFoundError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"{scores['n_windows']} windows from {a.clips}\n")
    print(markdown(scores))
    if a.out:
        print(f"wrote {write_json(a.out, scores)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
