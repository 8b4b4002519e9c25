"""The batched 2D warehouse simulator: Social Force pedestrians and a differential-drive robot.

- :mod:`~socialnav_lib.world.sim.world`: :class:`WorldConfig`, the hall, time step, radii, Social
  Force constants and robot limits, each with its source.
- :mod:`~socialnav_lib.world.sim.state`: :class:`Kind`, :class:`ScenarioConfig` (one environment),
  :class:`ReplayTracks`, :class:`SimState` (B environments x M pedestrian slots).
- :mod:`~socialnav_lib.world.sim.social_force`: batched Social Force accelerations.
- :mod:`~socialnav_lib.world.sim.robot`: unicycle step with velocity and acceleration limits.
- :mod:`~socialnav_lib.world.sim.controller`: :class:`ReferencePath`, :class:`CarrotController`.
- :mod:`~socialnav_lib.world.sim.simulator`: :class:`Simulator` (reset / step, reactive and replay).
"""

from __future__ import annotations

from socialnav_lib.world.sim.controller import CarrotController, ReferencePath
from socialnav_lib.world.sim.robot import limit_command, unicycle_step, wrap_angle
from socialnav_lib.world.sim.simulator import Simulator
from socialnav_lib.world.sim.social_force import (
    fov_weight,
    ped_statics,
    pedestrian_acceleration,
    repulsion_magnitude,
    step_pedestrians,
)
from socialnav_lib.world.sim.state import Kind, ReplayTracks, ScenarioConfig, SimState
from socialnav_lib.world.sim.world import WorldConfig

__all__ = [
    "CarrotController",
    "Kind",
    "ReferencePath",
    "ReplayTracks",
    "ScenarioConfig",
    "SimState",
    "Simulator",
    "WorldConfig",
    "fov_weight",
    "limit_command",
    "ped_statics",
    "pedestrian_acceleration",
    "repulsion_magnitude",
    "step_pedestrians",
    "unicycle_step",
    "wrap_angle",
]
