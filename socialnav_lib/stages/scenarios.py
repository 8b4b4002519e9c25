"""Stage scenarios (notebook 01): the four social scenarios of the paper's Fig. 2.

One configuration of each scenario with ``n_peds`` pedestrians, the first of the demonstration
seed range (``scenarios.config_seed`` index 0), and the pedestrians' paths over ``duration``
seconds in the simulator while the robot stands at its start (or drives straight at
``robot_speed``). Writes ``layout.figure("scenarios.png")``; no results file.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from socialnav_lib.core.artefacts import Force
from socialnav_lib.core.layout import Layout
from socialnav_lib.experiments.profiles import Profile
from socialnav_lib.figures.simulation import plot_scenarios
from socialnav_lib.world import scenarios
from socialnav_lib.world.sim import Kind

FIGURE = "scenarios.png"
"""File name of the figure under ``layout.figures``."""


@dataclass(frozen=True)
class ScenariosFigure:
    """What stage scenarios drew."""

    figure: Path
    """The written figure (``layout.figure(FIGURE)``)."""
    seeds: dict[int, int]
    """Scenario -> configuration seed of the shown configuration."""
    kinds: dict[int, tuple[str, ...]]
    """Scenario -> each pedestrian's kind (``sim.Kind`` names, lower case), in pedestrian
    order."""


def run(
    profile: Profile,
    layout: Layout,
    seed: int = 0,
    force: Force = False,
    n_peds: int = 7,
    duration: float = 30.0,
    robot_speed: float = 0.0,
) -> ScenariosFigure:
    """Draw Fig. 2 for ``n_peds`` pedestrians (4..7) over ``duration`` seconds [s], the robot
    standing (``robot_speed`` = 0) or driving straight at ``robot_speed`` [m/s]. ``seed`` is in
    ``profile`` already (its demonstration seed range); ``force`` is unused: the figure is cheap
    and always redrawn."""
    world = profile.world
    seeds = {
        s: scenarios.config_seed(s, n_peds, 0, profile.demos.seed_base) for s in scenarios.SCENARIOS
    }
    configs = {s: scenarios.make_config(s, n_peds, seeds[s], world) for s in scenarios.SCENARIOS}
    kinds = {s: tuple(Kind(k).name.lower() for k in c.ped_kind) for s, c in configs.items()}
    for s, c in configs.items():
        print(f"scenario {s} (seed {c.seed}): {', '.join(kinds[s])}")
    ped_paths, robot_paths = scenarios.preview_paths(
        list(configs.values()), world, duration=duration, robot_speed=robot_speed
    )
    written = plot_scenarios(
        world,
        configs,
        dict(zip(configs, ped_paths, strict=True)),
        layout.figure(FIGURE),
        titles=scenarios.SCENARIO_TITLES,
        robot_paths_by_scenario=dict(zip(configs, robot_paths, strict=True)),
    )
    print(f"wrote {written.resolve()}")
    return ScenariosFigure(written, seeds, kinds)
