"""What every figure shares: the pedestrian kinds' colours, the hall, and the atomic save.

Every figure function (``simulation``, ``episodes``, ``embeddings``, ``real_world``, ``crowd``)
draws on its own matplotlib ``Figure`` (no pyplot global state, Agg rendering) and writes the
file atomically (temp file, then ``os.replace``): a figure through :func:`save_figure`, called
as ``common.save_figure`` so that patching that one name catches every figure (the tests do);
an animation through ``core.atomic.atomic_path``.
"""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from socialnav_lib.core.atomic import atomic_path
from socialnav_lib.world.sim.state import Kind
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


def draw_hall(ax, world: WorldConfig) -> None:
    """The hall's walls on ``ax`` (grey rectangle), the view just around them, equal axes."""
    x0, y0, x1, y1 = world.hall
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, lw=3, ec="0.3"))
    ax.set_xlim(x0 - 0.3, x1 + 0.3)
    ax.set_ylim(y0 - 0.3, y1 + 0.3)
    ax.set_aspect("equal")
