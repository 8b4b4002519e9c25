"""Closed-loop episodes drawn: snapshots (paper Fig. 3) and animated GIFs."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.collections import EllipseCollection, LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle

from socialnav_lib.core.atomic import atomic_path
from socialnav_lib.figures import common
from socialnav_lib.world.records import EpisodeRecord
from socialnav_lib.world.sim.state import Kind
from socialnav_lib.world.sim.world import WorldConfig

TRAIL_SECONDS = 2.0
"""Length of the pedestrians' trails in snapshots and animations [s]."""
MAX_GIF_FRAMES = 150
"""Default frame budget of :func:`save_episode_gif` (sets its default stride)."""


def _episode_view(ax, world: WorldConfig, record: EpisodeRecord) -> None:
    """The hall (walls, limits), or without walls (replay) the box around the episode."""
    if world.hall is not None:
        common.draw_hall(ax, world)
        return
    pts = [record.robot_pose[:, :2], record.robot_goal[None], record.ped_pos[record.ped_present]]
    pts = np.concatenate(pts)  # (P, 2)
    (x0, y0), (x1, y1) = pts.min(axis=0) - 1.0, pts.max(axis=0) + 1.0
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")


def _draw_episode_static(ax, world: WorldConfig, record: EpisodeRecord) -> None:
    """What does not move in an episode: the hall (or view box) and the goal (star, dashed
    success circle)."""
    _episode_view(ax, world, record)
    goal, tol = record.robot_goal, record.thresholds.goal_tolerance
    ax.add_patch(Circle(goal, tol, fill=False, ls="--", ec="k", lw=0.7))
    ax.plot(*goal, marker="*", ms=10, c="gold", mec="k", mew=0.6, zorder=5)


def _episode_artists(
    ax, world: WorldConfig, record: EpisodeRecord, k: int, trail_s: float = TRAIL_SECONDS
) -> list:
    """Add step ``k`` of an episode record to ``ax``; returns the artists added: the robot's
    path so far and its body (black disc with a heading tick), every present pedestrian (disc
    coloured by kind) with its trail over the last ``trail_s`` seconds. Collections, and no
    autoscaling, keep this cheap enough for one call per animation frame."""
    th = record.thresholds
    k0 = max(0, k - int(round(trail_s / world.dt)))
    here = np.flatnonzero(record.ped_present[k])
    colours = [common.KIND_STYLE[Kind(int(record.ped_kind[j]))][0] for j in here]
    trails = [record.ped_pos[k0 : k + 1, j][record.ped_present[k0 : k + 1, j]] for j in here]
    d = 2 * th.ped_radius
    bodies = EllipseCollection(
        d, d, 0.0, units="xy", offsets=record.ped_pos[k, here], offset_transform=ax.transData,
        facecolors=colours, edgecolors="k", linewidths=0.5, zorder=4,
    )  # fmt: skip
    x, y, yaw = record.robot_pose[k]
    tick = np.array([np.cos(yaw), np.sin(yaw)]) * th.robot_radius
    artists = [
        ax.add_collection(
            LineCollection(trails, colors=colours, lw=1.3, alpha=0.6, zorder=3), autolim=False
        ),
        ax.add_collection(bodies, autolim=False),
        ax.add_patch(Circle((x, y), th.robot_radius, fc="k", ec="k", zorder=6)),
    ]
    path = record.robot_pose[: k + 1, :2]  # (k + 1, 2)
    lines = [
        (path[:, 0], path[:, 1], {"c": "k", "lw": 1.1, "alpha": 0.75, "zorder": 3}),
        ([x, x + 1.8 * tick[0]], [y, y + 1.8 * tick[1]], {"c": "k", "lw": 1.5, "zorder": 6}),
        ([x, x + tick[0]], [y, y + tick[1]], {"c": "w", "lw": 1.0, "zorder": 7}),
    ]
    for xs, ys, style in lines:
        artists += ax.plot(xs, ys, scalex=False, scaley=False, **style)
    return artists


def _episode_legend(fig, ncol: int) -> None:
    """The legend shared by snapshots: kinds, robot and its path, trails, goal."""
    handles = [
        Line2D([], [], marker="o", ls="-", c=c, mec="k", label=label)
        for c, label in common.KIND_STYLE.values()
    ]
    handles += [
        Line2D([], [], marker="o", ls="-", c="k", ms=7, label="robot and its path so far"),
        Line2D(
            [], [], ls="-", c="0.5", lw=1.3, label=f"pedestrian trail (last {TRAIL_SECONDS:g} s)"
        ),
        Line2D([], [], marker="*", ls="", c="gold", mec="k", ms=12, label="goal (0.75 m)"),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncol=ncol, frameon=False)


def plot_snapshots(
    world: WorldConfig,
    records_by_scenario: Mapping[int, EpisodeRecord],
    path: str | Path,
    times: Sequence[float] | None = None,
    n_cols: int = 5,
) -> Path:
    """Qualitative snapshots of closed-loop episodes (paper Fig. 3): one row per scenario, time
    from left to right.

    ``records_by_scenario[s]`` is one episode of scenario s (e.g. of GE+CNMP). Without
    ``times`` a row shows ``n_cols`` instants evenly spread from t = 0 to the end of its episode;
    with ``times`` (seconds, one per column) every row shows those, clamped to its episode's
    end. Each panel: the hall and goal, the pedestrians (by kind) with their trails of the last
    2 s, the robot (disc with heading tick) with its path so far, the time in its title. Saved atomically at ``common.DPI``; returns ``path``.
    """
    if not records_by_scenario:
        raise ValueError("records_by_scenario: expected at least one record, got none")
    if times is not None:
        times = np.asarray(times, dtype=float)
        if times.ndim != 1 or times.size < 1 or not np.all(np.isfinite(times)):
            raise ValueError(f"times: expected a non-empty 1-D sequence of seconds, got {times}")
        n_cols = times.size
    if n_cols < 1:
        raise ValueError(f"n_cols: expected >= 1, got {n_cols}")
    rows = sorted(records_by_scenario)
    fig = Figure(figsize=(3.6 * n_cols, 1.85 * len(rows) + 0.6), layout="constrained")
    axes = np.asarray(fig.subplots(len(rows), n_cols, squeeze=False, sharex=True, sharey=True))
    for i, s in enumerate(rows):
        rec = records_by_scenario[s]
        at = np.linspace(rec.t[0], rec.t[-1], n_cols) if times is None else times
        steps = np.clip(np.searchsorted(rec.t, at - 1e-9), 0, len(rec.t) - 1)
        for ax, k in zip(axes[i], steps, strict=True):
            _draw_episode_static(ax, world, rec)
            _episode_artists(ax, world, rec, int(k))
            ax.set_title(f"t = {rec.t[k]:.1f} s", loc="left", fontsize=8, pad=2)
            ax.tick_params(labelsize=7)
        axes[i, 0].set_ylabel(f"Scenario {s}, N = {rec.n_peds}\ny [m]", fontsize=9)
    for ax in axes[-1]:
        ax.set_xlabel("x [m]", fontsize=8)
    method = records_by_scenario[rows[0]].method
    fig.suptitle(f"{method}: closed-loop episodes, time from left to right", fontsize=11)
    _episode_legend(fig, ncol=7 if n_cols >= 4 else 4)
    return common.save_figure(fig, path)


def _save_gif(frames: list, path: str | Path, fps: int) -> Path:
    """Write PIL ``frames`` as a looping GIF at ``fps``, atomically; returns the path."""
    path = Path(path)
    with atomic_path(path) as tmp:
        frames[0].save(
            tmp,
            format="GIF",
            save_all=True,
            append_images=frames[1:],
            duration=max(1, round(1000 / fps)),
            loop=0,
            optimize=True,
        )
    return path


def save_episode_gif(
    world: WorldConfig,
    record: EpisodeRecord,
    path: str | Path,
    fps: int = 10,
    stride: int | None = None,
    dpi: int = 72,
) -> Path:
    """An animated GIF of one episode record: hall, goal, robot with its heading and path so far,
    pedestrians coloured by kind with 2 s trails, and the time.

    Each frame: the static part (:func:`_draw_episode_static`) drawn once, then the moving
    artists of that step (:func:`_episode_artists`) blitted onto it. Every ``stride``-th control step (and the last) is one frame shown for 1/fps s; the default
    stride keeps at most ``MAX_GIF_FRAMES`` frames (a 60 s episode: every 5th step, 5 x real
    time at 10 fps). Rendered with Agg at ``dpi`` and quantised to one shared palette, so the
    file stays small (about 1 MB for 60 s); written atomically with pillow; returns ``path``.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from PIL import Image

    T = len(record.t)
    stride = max(1, -(-T // MAX_GIF_FRAMES)) if stride is None else int(stride)
    if fps < 1 or stride < 1 or dpi < 10:
        raise ValueError(
            f"fps / stride / dpi: expected >= 1 / >= 1 / >= 10, got {fps} / {stride} / {dpi}"
        )
    fig = Figure(figsize=(6.4, 3.4), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.08, 0.12, 0.9, 0.78))
    _draw_episode_static(ax, world, record)
    title = f"{record.method}: scenario {record.scenario}, N = {record.n_peds}, seed {record.seed}"
    ax.set_title(title, loc="left", fontsize=9)
    clock = fig.text(0.98, 0.94, "", ha="right", va="bottom", fontsize=9)
    canvas.draw()  # the static part once; every frame blits onto a copy of it
    background = canvas.copy_from_bbox(fig.bbox)
    frames = []
    for k in sorted({*range(0, T, stride), T - 1}):
        canvas.restore_region(background)
        clock.set_text(f"t = {record.t[k]:.1f} s")
        artists = _episode_artists(ax, world, record, k) + [clock]
        for artist in artists:
            ax.draw_artist(artist)
        rgba = Image.frombuffer("RGBA", canvas.get_width_height(), canvas.buffer_rgba())
        frames.append(rgba.convert("RGB"))
        for artist in artists[:-1]:
            artist.remove()
    # One palette for all frames (no colour flicker), from the first, middle and last frames.
    w, h = frames[0].size
    sample = Image.new("RGB", (w, 3 * h))
    for i, frame in enumerate((frames[0], frames[len(frames) // 2], frames[-1])):
        sample.paste(frame, (0, i * h))
    palette = sample.quantize(colors=64, dither=Image.Dither.NONE)
    frames = [f.quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
    return _save_gif(frames, path, fps)
