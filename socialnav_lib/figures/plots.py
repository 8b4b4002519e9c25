"""Figures of the replication. Every function draws on its own matplotlib ``Figure`` (no pyplot
global state, Agg rendering) and writes the file atomically (temp file, then ``os.replace``).
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.collections import EllipseCollection, LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Rectangle

from socialnav_lib.core.artefacts import atomic_path
from socialnav_lib.world.records import EpisodeRecord
from socialnav_lib.world.sim.state import Kind, ScenarioConfig
from socialnav_lib.world.sim.world import WorldConfig

KIND_STYLE = {
    Kind.WALKING: ("tab:blue", "walking"),
    Kind.STANDING: ("tab:red", "standing"),
    Kind.CONVERSATIONAL: ("tab:green", "conversational group"),
    Kind.WALKING_GROUP: ("tab:purple", "walking group"),
}
"""Colour and legend label of each pedestrian kind."""
DPI = 150
"""Resolution of saved figures [dots per inch]."""


def save_figure(fig: Figure, path: str | Path) -> Path:
    """Save ``fig`` to ``path`` atomically (format from the suffix); returns the path."""
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=DPI, format=path.suffix.lstrip(".") or "png", bbox_inches="tight")
    return path


def _draw_hall(ax, world: WorldConfig) -> None:
    x0, y0, x1, y1 = world.hall
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, lw=3, ec="0.3"))
    ax.set_xlim(x0 - 0.3, x1 + 0.3)
    ax.set_ylim(y0 - 0.3, y1 + 0.3)
    ax.set_aspect("equal")


def _draw_robot(ax, config: ScenarioConfig, world: WorldConfig, robot_path=None) -> None:
    (sx, sy), (gx, gy) = config.robot_start, config.robot_goal
    ax.plot([sx, gx], [sy, gy], ls=":", c="k", lw=1, alpha=0.6)
    if robot_path is not None and np.ptp(robot_path[:, 0]) > 0.1:
        ax.plot(robot_path[:, 0], robot_path[:, 1], c="k", lw=1.5, alpha=0.7)
    ax.add_patch(Circle((sx, sy), world.robot_radius, fc="k", ec="k", zorder=5))
    ax.annotate("", (sx + 0.9, sy), (sx, sy), arrowprops={"arrowstyle": "->", "lw": 1.5})
    ax.plot(gx, gy, marker="*", ms=16, c="gold", mec="k", zorder=5)
    ax.add_patch(Circle((gx, gy), 0.75, fill=False, ls="--", ec="k", lw=0.8))


def _draw_pedestrians(ax, config: ScenarioConfig, path: np.ndarray, world: WorldConfig) -> None:
    """Bodies at t = 0, paths (T, N, 2), an arrow at the middle of each moving path."""
    r = world.ped_radius
    for k in range(config.n_peds):
        colour = KIND_STYLE[Kind(config.ped_kind[k])][0]
        xy = path[:, k]
        ax.add_patch(Circle(xy[0], r, fc=colour, ec="k", lw=0.6, alpha=0.9, zorder=4))
        travel = np.linalg.norm(np.diff(xy, axis=0), axis=1)
        if travel.sum() < 0.5:
            continue
        ax.plot(xy[:, 0], xy[:, 1], c=colour, lw=1.2, alpha=0.8)
        ax.plot(*xy[-1], marker="o", ms=4, mfc="none", mec=colour)
        cum = np.cumsum(travel)
        i = int(np.searchsorted(cum, 0.5 * cum[-1]))
        j = int(np.searchsorted(cum, cum[i] + 0.6))
        j = min(j, len(xy) - 1)
        ax.annotate("", xy[j], xy[i], arrowprops={"arrowstyle": "-|>", "color": colour, "lw": 1.2})
    for g in np.unique(config.ped_group[config.ped_group >= 0]):
        members = config.ped_group == g
        if config.ped_kind[members][0] == Kind.CONVERSATIONAL:
            centre = config.ped_start[members].mean(axis=0)
            radius = np.linalg.norm(config.ped_start[members] - centre, axis=1).max() + r + 0.15
            ax.add_patch(Circle(centre, radius, fill=False, ls="--", ec="tab:green", lw=0.8))
            for p in config.ped_start[members]:  # facing the centre
                d = (centre - p) / np.linalg.norm(centre - p)
                ax.plot(*np.stack([p, p + 0.35 * d]).T, c="k", lw=0.8, zorder=5)
        else:
            ax.plot(*path[0, members].T, c="tab:purple", lw=2, alpha=0.6, zorder=3)


GRID_COLUMNS = 2
"""Panels per row of the per-scenario figures (the paper's four scenarios make a 2 x 2 grid)."""


def _scenario_axes(fig: Figure, n_panels: int) -> np.ndarray:
    """(n_rows * GRID_COLUMNS,) axes of a grid with one panel per scenario, as many rows as the
    ``n_panels`` scenarios need (a fifth scenario adds a row, it is never dropped); panels
    beyond ``n_panels`` are hidden, the bottom panel of each column gets the x label and the
    first column the y label."""
    if n_panels < 1:
        raise ValueError(f"n_panels: expected at least one scenario to draw, got {n_panels}")
    n_rows = -(-n_panels // GRID_COLUMNS)  # ceil
    axes = np.asarray(fig.subplots(n_rows, GRID_COLUMNS, squeeze=False)).ravel()
    for ax in axes[n_panels:]:
        ax.set_axis_off()
    for ax in axes[:n_panels][-GRID_COLUMNS:]:
        ax.set_xlabel("x [m]")
    for ax in axes[::GRID_COLUMNS]:
        ax.set_ylabel("y [m]")
    return axes


def _grid_height(n_panels: int, row_height: float) -> float:
    """Figure height [in] of a scenario grid: ``row_height`` per row of GRID_COLUMNS panels."""
    return row_height * -(-n_panels // GRID_COLUMNS)


def plot_scenarios(
    world: WorldConfig,
    configs_by_scenario: Mapping[int, ScenarioConfig],
    paths_by_scenario: Mapping[int, np.ndarray],
    path: str | Path,
    titles: Mapping[int, str] | None = None,
    robot_paths_by_scenario: Mapping[int, np.ndarray] | None = None,
) -> Path:
    """The scenario overview (paper Fig. 2): one panel per scenario, two per row (a 2 x 2 grid
    for the paper's four scenarios; more scenarios add rows).

    ``paths_by_scenario[s]`` is the (T, N, 2) pedestrian paths of ``configs_by_scenario[s]``
    (e.g. from ``scenarios.preview_paths``); ``robot_paths_by_scenario[s]`` (T, 2) optionally the
    robot's. Shows the hall walls; pedestrians coloured by kind at t = 0 (filled) with their
    paths, walking direction and last position (open); conversational groups' circles (ticks:
    facing direction); the robot's start (black disc, heading arrow) and goal (star, dashed
    0.75 m success circle). Saved atomically at ``DPI``; returns ``path``.
    """
    if world.hall is None:
        raise ValueError("world.hall: plot_scenarios needs a walled hall, got None")
    n = len(configs_by_scenario)
    fig = Figure(figsize=(14, _grid_height(n, 4.0)), layout="constrained")
    fig.get_layout_engine().set(hspace=0.1)
    axes = _scenario_axes(fig, n)
    for ax, s in zip(axes, sorted(configs_by_scenario), strict=False):
        config = configs_by_scenario[s]
        _draw_hall(ax, world)
        robot = None if robot_paths_by_scenario is None else robot_paths_by_scenario[s]
        _draw_robot(ax, config, world, robot)
        _draw_pedestrians(ax, config, np.asarray(paths_by_scenario[s]), world)
        title = f"Scenario {s} (N = {config.n_peds})"
        if titles and s in titles:
            title += f"\n{titles[s]}"
        ax.set_title(title, fontsize=10)
    handles = [
        Line2D([], [], marker="o", ls="-", c=c, mec="k", label=label)
        for c, label in KIND_STYLE.values()
    ]
    handles += [
        Line2D([], [], marker="o", ls="", mfc="none", mec="0.3", ms=5, label="position at the end"),
        Line2D([], [], marker="o", ls="", c="k", ms=8, label="robot start"),
        Line2D([], [], marker="*", ls="", c="gold", mec="k", ms=14, label="robot goal (0.75 m)"),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncol=7, frameon=False)
    return save_figure(fig, path)


# --- Demonstrations (notebooks/02_demonstrations.py) ---------------------------------------

ROBOT_COLOUR = "black"
"""Colour of the robot's paths in :func:`plot_demonstrations` (no pedestrian kind's colour)."""
N_STYLES = {4: ":", 5: "-.", 6: "--", 7: "-"}
"""Line style of the robot paths of demonstrations with N pedestrians."""


def plot_demonstrations(world: WorldConfig, records, path: str | Path) -> Path:
    """All demonstrations, one panel per scenario (two per row): the robot's paths (in
    :data:`ROBOT_COLOUR`, the line style by the number of pedestrians N, :data:`N_STYLES`) over
    every demonstration's pedestrian paths (thin, coloured by kind;
    standing and conversational people as dots at their places). Saved atomically; returns
    ``path``. ``records`` are :class:`~socialnav_lib.world.records.EpisodeRecord` objects."""
    if world.hall is None:
        raise ValueError("world.hall: plot_demonstrations needs a walled hall, got None")
    by_scenario: dict[int, list] = {}
    for rec in records:
        by_scenario.setdefault(int(rec.scenario), []).append(rec)
    fig = Figure(figsize=(14, _grid_height(len(by_scenario), 3.8)), layout="constrained")
    axes = _scenario_axes(fig, len(by_scenario))
    for ax, s in zip(axes, sorted(by_scenario), strict=False):
        _draw_hall(ax, world)
        for rec in by_scenario[s]:
            for k in range(rec.n_peds):
                colour = KIND_STYLE[Kind(int(rec.ped_kind[k]))][0]
                xy = rec.ped_pos[:, k][rec.ped_present[:, k]]
                if np.linalg.norm(np.diff(xy, axis=0), axis=1).sum() < 0.5:
                    ax.plot(*xy[0], "o", ms=3, c=colour, alpha=0.35)
                else:
                    ax.plot(xy[:, 0], xy[:, 1], c=colour, lw=0.5, alpha=0.25)
        for rec in by_scenario[s]:
            xy = rec.robot_pose[:, :2]
            style = N_STYLES.get(rec.n_peds, "-")
            ax.plot(xy[:, 0], xy[:, 1], c=ROBOT_COLOUR, ls=style, lw=1.0, alpha=0.7, zorder=3)
        goal = by_scenario[s][0].robot_goal
        ax.add_patch(Circle(goal, 0.75, fill=False, ls="--", ec="k", lw=0.8))
        ax.plot(*goal, marker="*", ms=14, c="gold", mec="k", zorder=5)
        ax.set_title(f"Scenario {s}: {len(by_scenario[s])} demonstrations", fontsize=10)
    handles = [
        Line2D([], [], c=ROBOT_COLOUR, ls=ls, lw=1.5, label=f"robot, N = {n}")
        for n, ls in N_STYLES.items()
    ]
    handles += [
        Line2D([], [], c=c, lw=1, label=f"pedestrian: {label}") for c, label in KIND_STYLE.values()
    ]
    handles.append(Line2D([], [], marker="*", ls="", c="gold", mec="k", ms=12, label="goal"))
    fig.legend(handles=handles, loc="outside lower center", ncol=9, frameon=False)
    return save_figure(fig, path)


# --- Closed-loop episodes: snapshots (paper Fig. 3) and animations --------------------------

TRAIL_SECONDS = 2.0
"""Length of the pedestrians' trails in snapshots and animations [s]."""
MAX_GIF_FRAMES = 150
"""Default frame budget of :func:`save_episode_gif` (sets its default stride)."""


def _episode_view(ax, world: WorldConfig, record: EpisodeRecord) -> None:
    """The hall (walls, limits), or without walls (replay) the box around the episode."""
    if world.hall is not None:
        _draw_hall(ax, world)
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
    colours = [KIND_STYLE[Kind(int(record.ped_kind[j]))][0] for j in here]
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
        for c, label in KIND_STYLE.values()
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
    2 s, the robot (disc with heading tick) with its path so far, the time in its title. Saved atomically at ``DPI``; returns ``path``.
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
    return save_figure(fig, path)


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


SCENARIO_COLOURS = {1: "tab:blue", 2: "tab:orange", 3: "tab:green", 4: "tab:red"}
"""Colour of each scenario's states in the t-SNE figure."""


def plot_tsne(
    raw_2d: np.ndarray,
    gfae_2d: np.ndarray,
    scenario: np.ndarray,
    path: str | Path,
    titles: Sequence[str] = ("Raw state space", "Graph embedding space (GFAE)"),
    notes: Sequence[str] | None = None,
) -> Path:
    """Paper Fig. 5: two t-SNE maps side by side, ``raw_2d`` (P, 2) of the raw padded states
    (left) and ``gfae_2d`` (P, 2) of the GFAE embeddings of the same states (right), each point
    coloured by its ``scenario`` (P,). ``notes`` (one line per panel, e.g. clustering scores)
    go under the titles. Saved atomically; returns ``path``."""
    raw_2d, gfae_2d, scenario = np.asarray(raw_2d), np.asarray(gfae_2d), np.asarray(scenario)
    P = len(scenario)
    if raw_2d.shape != (P, 2) or gfae_2d.shape != (P, 2):
        raise ValueError(
            f"raw_2d / gfae_2d: expected shape ({P}, 2), got {raw_2d.shape} / {gfae_2d.shape}"
        )
    fig = Figure(figsize=(11, 5.2), layout="constrained")
    axes = fig.subplots(1, 2)
    order = np.random.default_rng(0).permutation(P)  # fixed draw order: no colour on top
    colours = np.array([SCENARIO_COLOURS.get(int(s), "tab:gray") for s in scenario])
    for i, (ax, xy) in enumerate(zip(axes, (raw_2d, gfae_2d), strict=True)):
        ax.scatter(xy[order, 0], xy[order, 1], c=colours[order], s=4, alpha=0.7, linewidths=0)
        title = titles[i] + (f"\n{notes[i]}" if notes is not None else "")
        ax.set_title(title, fontsize=10)
        ax.set_xticks([])
        ax.set_yticks([])
    handles = [
        Line2D([], [], marker="o", ls="", c=c, label=f"scenario {s}")
        for s, c in SCENARIO_COLOURS.items()
        if (scenario == s).any()
    ]
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), frameon=False)
    return save_figure(fig, path)


# --- Real-world samples (paper Fig. 6; notebooks/08_real_world.py) --------------------------


def _time_coloured_path(ax, t: np.ndarray, xy: np.ndarray, cmap: str, t_max: float, lw: float):
    """``xy`` (T, 2) as a line whose colour goes from dark (t = 0) to light (t = ``t_max``)."""
    from matplotlib import colormaps

    segments = np.stack([xy[:-1], xy[1:]], axis=1)  # (T - 1, 2 points, 2)
    shade = 0.95 - 0.6 * np.clip(t[:-1] / t_max, 0.0, 1.0)  # 0.95 (dark) .. 0.35 (light)
    ax.add_collection(LineCollection(segments, colors=colormaps[cmap](shade), lw=lw, zorder=4))


def plot_real_world_samples(
    windows: Sequence,
    records: Mapping[str, Sequence[EpisodeRecord]],
    path: str | Path,
    title: str | None = None,
    ped_every: float = 0.5,
    margin: float = 1.5,
) -> Path:
    """Paper Fig. 6: one row per sample window, one column per method (the keys of
    ``records``, in order; ``records[m][i]`` is method m's replay episode on ``windows[i]``, a
    ``windows.Window``). Each panel shows the window's recorded pedestrians as circles (radius
    r_ped) every ``ped_every`` s, the recorded ego trajectory (the Ground Truth) in orange and
    the method's trajectory in blue; circles and lines go from dark to light with time (one time
    scale for the whole figure). The goal g is a star with its 0.75 m success circle, the start
    a black dot; the panel title gives the episode's outcome, MDTP and collisions. The view is
    the box around both trajectories and g plus ``margin`` m. Saved atomically; returns ``path``.
    """
    from matplotlib import colormaps

    from socialnav_lib.world.metrics import episode_metrics

    methods = list(records)
    n = len(windows)
    if n == 0 or not methods:
        raise ValueError("windows / records: expected at least one window and one method")
    for m in methods:
        if len(records[m]) != n:
            raise ValueError(f"records[{m!r}]: expected {n} episodes (one per window)")
    t_max = max(
        [float(w.t[-1]) for w in windows] + [float(r.t[-1]) for m in methods for r in records[m]]
    )
    fig = Figure(figsize=(4.4 * len(methods), 3.7 * n), layout="constrained")
    axes = fig.subplots(n, len(methods), squeeze=False)
    greys = colormaps["Greys"]
    for i, w in enumerate(windows):
        every = max(1, int(round(ped_every / float(w.t[1] - w.t[0]))))
        steps = np.arange(0, len(w.t), every)
        for j, m in enumerate(methods):
            ax, rec = axes[i, j], records[m][i]
            th = rec.thresholds
            k, s = np.nonzero(w.peds_present[steps])  # (circles,) step index, slot
            shade = 0.9 - 0.8 * np.clip(w.t[steps][k] / t_max, 0.0, 1.0)  # dark .. light
            d = 2 * th.ped_radius * np.ones(len(k))
            ax.add_collection(
                EllipseCollection(
                    d,
                    d,
                    np.zeros(len(k)),
                    units="xy",
                    offsets=w.peds_xy[steps][k, s],
                    offset_transform=ax.transData,
                    facecolors=greys(shade),
                    edgecolors="0.2",
                    linewidths=0.4,
                    alpha=0.85,
                    zorder=2,
                )
            )
            _time_coloured_path(ax, w.t, w.ego_xy, "Oranges", t_max, lw=2.2)
            _time_coloured_path(ax, rec.t, rec.robot_pose[:, :2], "Blues", t_max, lw=2.2)
            gx, gy = w.goal
            ax.plot(gx, gy, marker="*", ms=13, c="gold", mec="k", zorder=6)
            ax.add_patch(Circle((gx, gy), th.goal_tolerance, fill=False, ls="--", ec="k", lw=0.7))
            ax.plot(*w.ego_xy[0], marker="o", ms=5, c="k", zorder=6)
            pts = np.concatenate([w.ego_xy, rec.robot_pose[:, :2], w.goal[None]])
            lo, hi = pts.min(axis=0) - margin, pts.max(axis=0) + margin
            half = 0.5 * max(hi - lo)
            mid = 0.5 * (lo + hi)
            ax.set_xlim(mid[0] - half, mid[0] + half)
            ax.set_ylim(mid[1] - half, mid[1] + half)
            ax.set_aspect("equal")
            ax.tick_params(labelsize=7)
            e = episode_metrics(rec)
            outcome = "success" if e["success"] else "no success"
            ax.set_title(
                f"{m}: {outcome}, MDTP {e['mdtp']:.2f} m, {int(e['collisions'])} coll.",
                fontsize=9,
            )
            if j == 0:
                ax.set_ylabel(f"Sample {i + 1}\ny [m] (window frame)", fontsize=8)
            if i == n - 1:
                ax.set_xlabel("x [m] (window frame)", fontsize=8)
    handles = [
        Line2D([], [], c=colormaps["Oranges"](0.8), lw=2.2, label="Ground Truth (recorded ego)"),
        Line2D([], [], c=colormaps["Blues"](0.8), lw=2.2, label="method (replay episode)"),
        Line2D([], [], marker="o", ls="", mfc="0.5", mec="0.2", label="pedestrians"),
        Line2D([], [], marker="*", ls="", ms=11, c="gold", mec="k", label="goal g (0.75 m)"),
    ]
    note = f"time: dark -> light (0 to {t_max:.1f} s); pedestrians every {ped_every:g} s"
    fig.legend(handles=handles, loc="outside lower center", ncol=4, frameon=False, title=note)
    if title:
        fig.suptitle(title)
    return save_figure(fig, path)


# --- Cost against crowd size (benchmarks/bench_scaling.py) ---------------------------------


COST_EXPONENT = "k: cost ~ N^k (least-squares fit in log-log)"
"""The legend title of :func:`plot_cost_scaling`: what the exponent k of each line is."""


def plot_cost_scaling(costs: Mapping[str, Mapping], path: str | Path) -> Path:
    """Log-log cost against size, one panel per entry of ``costs`` (as
    ``benchmarks/bench_scaling.py`` writes them): {"title", "size" (x label), "unit" (y label),
    "sizes" (S,), "cost": {implementation: (S,) costs}, "exponent": {implementation: k}}. One
    line per implementation, labelled with its growth exponent k (cost ~ N^k,
    ``stats.growth_exponent``). Saved atomically; returns ``path``."""
    if not costs:
        raise ValueError("costs: expected at least one panel")
    fig = Figure(figsize=(4.6 * len(costs), 4.0), layout="constrained")
    axes = fig.subplots(1, len(costs), squeeze=False)[0]
    for ax, (name, panel) in zip(axes, costs.items(), strict=True):
        sizes = np.asarray(panel["sizes"], dtype=float)
        for impl, values in panel["cost"].items():
            values = np.asarray(values, dtype=float)
            if values.shape != sizes.shape:
                raise ValueError(
                    f"costs[{name!r}]['cost'][{impl!r}]: expected {sizes.size} values (one per "
                    f"size), got {values.size}"
                )
            label = f"{impl} (k = {panel['exponent'][impl]:.2f})"
            ax.plot(sizes, values, marker="o", lw=1.5, label=label)
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
        ax.set_xticks(sizes, [f"{s:g}" for s in sizes])
        ax.set_xlabel(panel["size"])
        ax.set_ylabel(panel["unit"])
        ax.set_title(panel["title"], fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, title=COST_EXPONENT, title_fontsize=8)
    return save_figure(fig, path)


# --- Navigation against crowd size (issue 14; notebooks/09_crowd_scaling.py) ------------------

CROWD_PANELS = (
    ("success", "Success rate (%)"),
    ("collisions", "Collisions"),
    ("izic", "IZIC"),
    ("pzic", "PZIC"),
    ("mdtp", "MDTP (m)"),
)
"""Metric key and axis label of each panel of :func:`plot_crowd_scaling`."""
METHOD_COLOURS = {
    "BC": "tab:blue",
    "Diffusion Policy": "tab:orange",
    "GE+BC": "tab:green",
    "GE+CNMP": "tab:red",
}
"""Colour of each Table I method."""


BAND_LABEL = "band: lowest to highest run"
"""Legend entry of the shaded band around each mean line of the crowd-size figures."""


def sizes_label(results: Mapping, trained: Sequence[int]) -> str:
    """Legend entry of the shaded crowd sizes (Table I's, ``results["paper_ns"]``), saying which
    sizes the models were trained on (``trained``)."""
    paper = results["paper_ns"]
    if sorted(trained) == sorted(paper):
        return f"training range (N = {min(paper)}..{max(paper)})"
    return f"Table I's sizes (N = {min(paper)}..{max(paper)}); trained on N = {min(trained)}..{max(trained)}"


def _crowd_legend(ax, source, results: Mapping, trained: Sequence[int], **kwargs) -> None:
    """A legend on ``ax`` of the lines of ``source`` (an axes), the band and the shaded sizes
    (:func:`sizes_label`)."""
    handles, labels = source.get_legend_handles_labels()
    handles += [
        Rectangle((0, 0), 1, 1, color="0.5", alpha=0.3),
        Rectangle((0, 0), 1, 1, color="0.9"),
    ]
    labels += [BAND_LABEL, sizes_label(results, trained)]
    ax.legend(handles, labels, frameon=False, **kwargs)


def _shade_paper_sizes(ax, results: Mapping) -> None:
    paper = results["paper_ns"]
    ax.axvspan(min(paper) - 0.5, max(paper) + 0.5, color="0.9", zorder=0)


def plot_crowd_scaling(
    results: Mapping, path: str | Path, trained: Sequence[int] | None = None
) -> Path:
    """Each metric of :data:`CROWD_PANELS` against crowd size N, one line per method (mean over
    runs, band from the lowest to the highest run) and the demonstrator dashed, from the
    ``crowd_scaling.json`` contents ``results`` (``crowd_scaling.crowd_summary``). Table I's crowd
    sizes (``results["paper_ns"]``) are shaded, the legend saying which sizes the models were
    ``trained`` on (default: those). The success axis spans 0..100 %. Saved atomically; returns
    ``path``."""
    methods = results["methods"]
    fig = Figure(figsize=(13, 7.5), layout="constrained")
    axes = fig.subplots(2, 3).ravel()
    trained = results["paper_ns"] if trained is None else trained
    for ax, (metric, label) in zip(axes, CROWD_PANELS, strict=False):
        for name, row in methods.items():
            ns = sorted(int(n) for n in row["per_n"])
            runs = np.array(
                [[np.nan if v is None else v for v in row["per_n"][str(n)][metric]] for n in ns]
            )  # (len(ns), n_runs)
            colour = METHOD_COLOURS.get(name, "tab:gray")
            ax.plot(ns, np.nanmean(runs, axis=1), "o-", ms=3, c=colour, label=name)
            ax.fill_between(
                ns, np.nanmin(runs, axis=1), np.nanmax(runs, axis=1), color=colour, alpha=0.15, lw=0
            )
        demo = results["demonstrator"]["per_n"]
        ns = sorted(int(n) for n in demo)
        values = [np.nan if demo[str(n)][metric] is None else demo[str(n)][metric] for n in ns]
        ax.plot(ns, values, "s--", ms=3, c="black", label="Demonstrator")
        _shade_paper_sizes(ax, results)
        ax.set_xlabel("pedestrians N")
        ax.set_ylabel(label)
        ax.set_xticks(results["ns"])
        ax.tick_params(axis="x", labelsize=8)
        if metric == "success":
            ax.set_ylim(-2, 102)  # the same axis in both crowd figures
    axes[-1].axis("off")
    _crowd_legend(axes[-1], axes[0], results, trained, loc="center")
    view = re.sub(r" \(\w+\(.*\)\)$", "", results["view"])  # no code name in the title
    fig.suptitle(f"Navigation against crowd size: the models seeing {view}")
    return save_figure(fig, path)


POOLING_COLOURS = {"mean": "tab:blue", "max": "tab:red", "attention": "tab:green"}
"""Line colour of each GFAE pooling."""


def plot_gfae_mse_by_n(results: Mapping, path: str | Path) -> Path:
    """The test reconstruction MSE of the N_max = 30 GFAEs against crowd size N, one line per
    pooling (mean over runs, band from the lowest to the highest run), from way (b)'s results
    (``crowd_retraining.json``: ``gfae_mse.poolings``; trained on every N shown, Table I's sizes
    shaded). Saved atomically; returns ``path``."""
    fig = Figure(figsize=(6.5, 4.2), layout="constrained")
    ax = fig.subplots()
    for pooling, by_n in results["gfae_mse"]["poolings"].items():
        ns = sorted(int(n) for n in by_n)
        runs = np.array([by_n[str(n)] for n in ns], dtype=float)  # (len(ns), n_runs)
        colour = POOLING_COLOURS.get(pooling, "tab:gray")
        ax.plot(ns, runs.mean(axis=1), "o-", ms=3, c=colour, label=pooling)
        ax.fill_between(ns, runs.min(axis=1), runs.max(axis=1), color=colour, alpha=0.15, lw=0)
    _shade_paper_sizes(ax, results)
    ax.set_xlabel("pedestrians N")
    ax.set_ylabel("test reconstruction MSE (normalised positions)")
    ax.set_xticks(results["ns"])
    ax.set_yscale("log")
    _crowd_legend(ax, ax, results, results["ns"], title="pooling")
    ax.set_title("GFAE with N_max = 30 (TransformerConv), against crowd size")
    return save_figure(fig, path)
