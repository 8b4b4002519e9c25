"""Score a trained real-world checkpoint on your own folder of robot clips.

::

    python -m socialnav_lib.score_clips --checkpoint data/cache/real_world_policies/<key> \\
        --clips my_clips/ --robot HSR [--out scores.json] [--all-windows]
    python -m socialnav_lib.score_clips --list [PROJECT]

``--checkpoint`` is a training artefact of the real-world stage: its folder
``real_world_policies/<key>`` (or the ``model.safetensors`` in it) holding the checkpoint and
its sidecar ``model.json``; a GE+CNMP checkpoint finds its run's GFAE in the same cache, or take
``--gfae``. ``--list`` prints every such artefact of a project folder (default ``.``) with its
method, dataset, fold and the scenes it learnt from. The checkpoint is read and checked (a
simulation checkpoint or a GFAE is refused, saying what it is) before any window is cut, and a
warning says when it learnt from another dataset than NavWareSet or from the clips' own scene.
``--clips`` holds clips in either NavWareSet CSV format (``readers.read_navwareset_clip``;
README, Data and licences). The windows are cut by the rules of Table III
(``navwareset``: 5 s at 20 Hz, the robot travels at least 1.5 m, interaction windows only
unless ``--all-windows``), the simulated robot gets the speed and acceleration limits of
``--robot`` estimated from these clips (``navwareset.robot_limits``; or ``--v-max`` /
``--a-max``), and the checkpoint, the Straight line, Stand still and the recorded robot (Ground
Truth) are scored by replay with the same metrics as Table III: the mean over windows and a
bootstrap 95 % interval. Prints the table; ``--out`` also writes it as JSON (atomically).
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from socialnav_lib.core.artefacts import read_json_object
from socialnav_lib.core.atomic import write_json
from socialnav_lib.core.layout import Layout
from socialnav_lib.core.results import RealWorld
from socialnav_lib.core.stats import bootstrap_interval
from socialnav_lib.experiments.evaluation import json_float
from socialnav_lib.experiments.real_world import GFAE_FILE, GFAE_KIND, TRAIN_KIND
from socialnav_lib.experiments.real_world_setup import RealWorldConfig
from socialnav_lib.methods.gfae.model import load_gfae
from socialnav_lib.methods.policy import MODEL_FILE, make_policy, read_info
from socialnav_lib.real_world.navwareset import (
    ClipWindowConfig,
    clip_windows,
    interaction_windows,
    robot_limits,
)
from socialnav_lib.real_world.navwareset_scenes import ROBOTS, scene_label
from socialnav_lib.real_world.readers import read_navwareset_clip
from socialnav_lib.real_world.replay import evaluate_policy, reference_records, window_values
from socialnav_lib.real_world.store import to_window_frame
from socialnav_lib.real_world.windows import Window
from socialnav_lib.world.metrics import aggregate

COLUMNS = ("mdtp", "collisions", "success", "pzic", "izic", "navigation_time", "path_length")
"""The metrics printed (Table III's columns)."""


CLIPS_DATASET = "navwareset"
"""The dataset whose clip format ``--clips`` reads."""
PASS = f"pass a {TRAIN_KIND}/<key> folder of a project's cache (list them: --list PROJECT)"
"""What every refusal of ``--checkpoint`` says to do."""


def read_checkpoint(path: str | Path) -> tuple[Path, dict]:
    """(the artefact folder, its checkpoint's info) of the real-world policy ``path``: the
    folder or its ``model.safetensors``. FileNotFoundError or ValueError, saying what ``path``
    is and what to pass, for a missing path, a GFAE artefact, a folder without a checkpoint, a
    damaged checkpoint (``checkpoints.read_info``) or a simulation checkpoint."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"--checkpoint {path}: does not exist; {PASS}")
    folder = path.parent if path.is_file() else path
    if path.is_file() and path.name != MODEL_FILE and path.name != GFAE_FILE:
        raise ValueError(f"--checkpoint {path}: a file, not a policy artefact; {PASS}")
    if (folder / GFAE_FILE).is_file():
        raise ValueError(
            f"--checkpoint {path}: a GFAE ({GFAE_KIND} artefact), not a policy; give it as "
            f"--gfae if the policy's own is not found, and {PASS}"
        )
    if not (folder / MODEL_FILE).is_file():
        raise FileNotFoundError(f"--checkpoint {path}: no {MODEL_FILE} in it; {PASS}")
    info = read_info(folder)
    if "dataset" not in info:
        raise ValueError(
            f"--checkpoint {path}: a simulation checkpoint ({info.get('method')} trained on the "
            "simulated warehouse's demonstrations); score_clips scores the real-world stage's "
            f"policies: {PASS}"
        )
    return folder, info


def learnt_scenes(folder: Path, info: dict) -> list[str] | None:
    """The scenes the checkpoint at ``folder`` learnt from (its fold's train and validation
    scenes, from ``real_world_<dataset>.json`` of the project whose cache holds it), or None when
    that file is not there."""
    layout = Layout.of_cache(folder.parent.parent)
    path = None if layout is None else layout.results(RealWorld.file_of(info["dataset"]))
    if path is None or not path.is_file():
        return None
    folds = [f for f in read_json_object(path).get("folds", []) if f.get("run") == info["fold"]]
    scenes = [s for f in folds for s in (*f["train_scenes"], *f["val_scenes"])]
    return list(dict.fromkeys(scenes)) if folds else None  # a scene split into train and val once


def clip_scene(folder: str | Path) -> str:
    """The scene name of a clips folder: ``scene_NN`` for NavWareSet's ``NN_poses`` folders, the
    folder's name otherwise."""
    name = Path(folder).name
    match = re.fullmatch(r"(\d+)_poses", name)
    if match:
        try:
            return scene_label(int(match[1])).name
        except ValueError:  # not a NavWareSet scene number
            pass
    return name


def warnings(info: dict, scenes: list[str] | None, clips: str | Path) -> list[str]:
    """What a user should know before reading the scores of a checkpoint with ``info`` (which
    learnt from ``scenes``, None: unknown) on the clips folder ``clips``."""
    out = []
    if info["dataset"] != CLIPS_DATASET:
        out.append(
            f"the checkpoint learnt from {info['dataset']!r} windows, the clips are "
            f"{CLIPS_DATASET} robot clips: the scores are across datasets"
        )
    scene = clip_scene(clips)
    if scenes is not None and scene in scenes:
        out.append(
            f"the clips' scene {scene} is one the checkpoint learnt from (fold {info['fold']}): "
            "the scores are not on unseen scenes"
        )
    return out


def list_checkpoints(project: str | Path) -> list[str]:
    """One line per real-world policy artefact of ``project``'s cache: the path ``--checkpoint``
    takes, method, dataset, fold and the scenes it learnt from (sorted by dataset, fold,
    method)."""
    root = Layout(project).cache / TRAIN_KIND
    rows = []
    for model in sorted(root.glob(f"*/{MODEL_FILE}")):
        folder, info = read_checkpoint(model.parent)
        scenes = learnt_scenes(folder, info)
        learnt = "unknown (no results file)" if scenes is None else ", ".join(scenes)
        key = (info["dataset"], info["fold"], info["method"])
        rows.append((key, f"{folder}  {info['method']}  {info['dataset']}  fold "
                          f"{info['fold']}  learnt from: {learnt}"))  # fmt: skip
    return [line for _, line in sorted(rows)]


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


def gfae_path(checkpoint: Path, info: dict, gfae: str | Path | None) -> Path | None:
    """The GFAE file a checkpoint with ``info`` needs (``gfae``, a GFAE artefact or its file,
    or by default the one its info names in the same cache), None for a method without one;
    FileNotFoundError naming it when it is not there."""
    if info["crowd"] != "gfae":
        return None
    path = Path(gfae) if gfae else checkpoint.parent.parent / info.get("gfae_artefact", "?")
    path = path / GFAE_FILE if path.is_dir() else path
    if not path.is_file():
        raise FileNotFoundError(
            f"{path}: the GFAE of {info['method']} (checkpoint {checkpoint}) not found; "
            f"pass --gfae <its {GFAE_KIND} artefact>"
        )
    return path


def score(
    checkpoint: str | Path,
    windows: Sequence[Window],
    time_limit: float = ClipWindowConfig().time_limit,
    gfae: str | Path | None = None,
    n_crowd: int = 10,
) -> dict:
    """{row: {metric: {"mean", "interval"}}} for the checkpoint's method, Straight line, Stand
    still and Ground Truth on ``windows``, plus ``n_windows``."""
    checkpoint, info = read_checkpoint(checkpoint)
    path = gfae_path(checkpoint, info, gfae)
    encoder = None if path is None else load_gfae(path)[0]
    policy = make_policy(checkpoint, encoder, RealWorldConfig().plans())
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
    p.add_argument("--checkpoint", help=f"a {TRAIN_KIND} artefact folder (see --list)")
    p.add_argument("--clips", help="a folder of NavWareSet-format *.csv clips")
    p.add_argument("--robot", choices=ROBOTS, help="the robot that drove them")
    p.add_argument("--gfae", help="the GFAE artefact of a GE+CNMP checkpoint (default: found)")
    p.add_argument("--v-max", type=float, help="speed limit [m/s] (default: from the clips)")
    p.add_argument("--a-max", type=float, help="acceleration limit [m/s^2] (default: clips)")
    p.add_argument("--all-windows", action="store_true", help="not only interaction windows")
    p.add_argument("--out", help="also write the scores to this JSON file")
    p.add_argument(
        "--list",
        nargs="?",
        const=".",
        metavar="PROJECT",
        help="list the real-world checkpoints of PROJECT's cache (default .) and exit",
    )
    a = p.parse_args(argv)
    if a.list is not None:
        lines = list_checkpoints(a.list)
        none = (
            f"no {TRAIN_KIND} artefact under {a.list}: the real-world stage makes them "
            f"(python -m socialnav_lib.pipeline --only real_world --out-dir {a.list}, or the "
            "whole nox -s replicate)"
        )
        print("\n".join(lines) if lines else none)
        return 0
    missing = [f"--{n}" for n in ("checkpoint", "clips", "robot") if getattr(a, n) is None]
    if missing:
        p.error(f"the following arguments are required: {', '.join(missing)} (or --list)")
    try:
        folder, info = read_checkpoint(a.checkpoint)  # both checked before windows are cut
        gfae_path(folder, info, a.gfae)
        windows = clip_folder_windows(
            a.clips, a.robot, v_max=a.v_max, a_max=a.a_max, all_windows=a.all_windows
        )
        for line in warnings(info, learnt_scenes(folder, info), a.clips):
            print(f"warning: {line}", file=sys.stderr)
        scores = score(folder, windows, gfae=a.gfae)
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
