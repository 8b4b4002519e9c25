"""Figures of the replication. Every function draws on its own matplotlib ``Figure`` (no pyplot
global state, Agg rendering) and writes the file atomically (temp file, then ``os.replace``).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Rectangle

from socialnav_lib.sim.state import Kind, ScenarioConfig
from socialnav_lib.sim.world import WorldConfig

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
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    os.close(fd)
    os.chmod(tmp, 0o644)  # mkstemp makes 0600; a figure is readable by all
    try:
        fig.savefig(tmp, dpi=DPI, format=path.suffix.lstrip(".") or "png", bbox_inches="tight")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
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


def plot_scenarios(
    world: WorldConfig,
    configs_by_scenario: Mapping[int, ScenarioConfig],
    paths_by_scenario: Mapping[int, np.ndarray],
    path: str | Path,
    titles: Mapping[int, str] | None = None,
    robot_paths_by_scenario: Mapping[int, np.ndarray] | None = None,
) -> Path:
    """The scenario overview (paper Fig. 2): one panel per scenario in a 2 x 2 grid.

    ``paths_by_scenario[s]`` is the (T, N, 2) pedestrian paths of ``configs_by_scenario[s]``
    (e.g. from ``scenarios.preview_paths``); ``robot_paths_by_scenario[s]`` (T, 2) optionally the
    robot's. Shows the hall walls; pedestrians coloured by kind at t = 0 (filled) with their
    paths, walking direction and last position (open); conversational groups' circles (ticks:
    facing direction); the robot's start (black disc, heading arrow) and goal (star, dashed
    0.75 m success circle). Saved atomically at ``DPI``; returns ``path``.
    """
    if world.hall is None:
        raise ValueError("world.hall: plot_scenarios needs a walled hall, got None")
    fig = Figure(figsize=(14, 8.0), layout="constrained")
    fig.get_layout_engine().set(hspace=0.1)
    axes = fig.subplots(2, 2).ravel()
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
    for ax in axes[len(configs_by_scenario) :]:
        ax.set_axis_off()
    for ax in axes[2:]:
        ax.set_xlabel("x [m]")
    for ax in axes[::2]:
        ax.set_ylabel("y [m]")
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
