"""The simulation's figures: the scenario overview (paper Fig. 2) and the demonstrations."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle

from socialnav_lib.figures import common
from socialnav_lib.world.sim.state import Kind, ScenarioConfig
from socialnav_lib.world.sim.world import WorldConfig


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
        colour = common.KIND_STYLE[Kind(config.ped_kind[k])][0]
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
    0.75 m success circle). Saved atomically at ``common.DPI``; returns ``path``.
    """
    if world.hall is None:
        raise ValueError("world.hall: plot_scenarios needs a walled hall, got None")
    n = len(configs_by_scenario)
    fig = Figure(figsize=(14, _grid_height(n, 4.0)), layout="constrained")
    fig.get_layout_engine().set(hspace=0.1)
    axes = _scenario_axes(fig, n)
    for ax, s in zip(axes, sorted(configs_by_scenario), strict=False):
        config = configs_by_scenario[s]
        common.draw_hall(ax, world)
        robot = None if robot_paths_by_scenario is None else robot_paths_by_scenario[s]
        _draw_robot(ax, config, world, robot)
        _draw_pedestrians(ax, config, np.asarray(paths_by_scenario[s]), world)
        title = f"Scenario {s} (N = {config.n_peds})"
        if titles and s in titles:
            title += f"\n{titles[s]}"
        ax.set_title(title, fontsize=10)
    handles = [
        Line2D([], [], marker="o", ls="-", c=c, mec="k", label=label)
        for c, label in common.KIND_STYLE.values()
    ]
    handles += [
        Line2D([], [], marker="o", ls="", mfc="none", mec="0.3", ms=5, label="position at the end"),
        Line2D([], [], marker="o", ls="", c="k", ms=8, label="robot start"),
        Line2D([], [], marker="*", ls="", c="gold", mec="k", ms=14, label="robot goal (0.75 m)"),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncol=7, frameon=False)
    return common.save_figure(fig, path)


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
        common.draw_hall(ax, world)
        for rec in by_scenario[s]:
            for k in range(rec.n_peds):
                colour = common.KIND_STYLE[Kind(int(rec.ped_kind[k]))][0]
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
        Line2D([], [], c=c, lw=1, label=f"pedestrian: {label}")
        for c, label in common.KIND_STYLE.values()
    ]
    handles.append(Line2D([], [], marker="*", ls="", c="gold", mec="k", ms=12, label="goal"))
    fig.legend(handles=handles, loc="outside lower center", ncol=9, frameon=False)
    return common.save_figure(fig, path)
