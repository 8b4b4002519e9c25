"""Real-world replay episodes drawn beside the recorded ones (paper Fig. 6; notebooks/08_real_world.py)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.collections import EllipseCollection, LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle

from socialnav_lib.figures import common
from socialnav_lib.world.records import EpisodeRecord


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
    return common.save_figure(fig, path)
