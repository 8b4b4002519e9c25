"""The simulated warehouse: hall, time step, body radii, Social Force constants, robot limits.

Pedestrians follow the Social Force Model (SFM) in the circular specification of Helbing et al.
(2000), with the constants of Helbing & Molnar (1995) where that paper gives them:

    dv_i/dt = (v0_i e_i - v_i) / tau                                   driving force
              + sum_j w(phi_ij) A exp((r_ij - d_ij) / B) n_ij          other pedestrians
              + w(phi_iR) A_robot exp((r_iR - d_iR) / B_robot) n_iR    the robot (another body)
              + sum_W A_wall exp((r_i - d_iW) / B_wall) n_iW           the four walls
              + f_i^group                                              walking-group cohesion

with r_ij the sum of the two radii, d_ij the centre distance, n_ij the unit vector from j to i and
w(phi) = lambda + (1 - lambda) (1 + cos phi) / 2 the field-of-view weight (Helbing et al. 2005),
phi the angle between i's walking direction e_i and the direction to j. Members of one group
repel each other with the short range B_group instead of B. A pedestrian that holds a place
(standing, conversational, or a walker within arrive_radius of its goal) has desired velocity
hold_gain * (place - x_i), capped at hold_speed, instead of v0 e_i, and no walking direction
(w = 1: it reacts to bodies all around). Speeds are capped at speed_cap_factor * v0.

References:
    Helbing, D. & Molnar, P. (1995). Social force model for pedestrian dynamics. Phys. Rev. E 51.
    Helbing, D., Farkas, I. & Vicsek, T. (2000). Simulating dynamical features of escape panic.
        Nature 407.
    Helbing, D., Buzna, L., Johansson, A. & Werner, T. (2005). Self-organized pedestrian crowd
        dynamics. Transportation Science 39(1).
    Moussaid, M., Perozo, N., Garnier, S., Helbing, D. & Theraulaz, G. (2010). The walking
        behaviour of pedestrian social groups and its impact on crowd dynamics. PLoS ONE 5(4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

MAX_BODY_RADIUS = 1.0
"""Largest body radius accepted for a pedestrian or the robot [m]. A person's body radius is
about 0.2 to 0.3 m (Helbing & Molnar 1995 use 0.3 m) and an indoor service robot's well under
1 m; a larger value is a unit or diameter mistake (``ped_radius=3.0`` would fill a third of the
10 m hall's width)."""


@dataclass(frozen=True)
class WorldConfig:
    """Everything about the simulated world that is not a particular scenario."""

    hall: tuple[float, float, float, float] | None = (0.0, 0.0, 22.0, 10.0)
    """(x_min, y_min, x_max, y_max) of the walled hall [m]; None = no walls (replay of real data).
    22 x 10 m gives the robot an ~18 m route along +x (docs/protocol.md, Simulator)."""
    dt: float = 0.1
    """Control step [s] (docs/protocol.md, Simulator)."""
    substeps: int = 2
    """Semi-implicit Euler sub-steps of the pedestrian model per control step (h = dt/substeps)."""
    n_max: int = 7
    """Pedestrian slots M per environment (7 in simulation, 10 for real data; docs/protocol.md,
    Simulator)."""
    ped_radius: float = 0.2
    """Pedestrian body radius r_i [m] (docs/protocol.md, Simulator); at most MAX_BODY_RADIUS."""
    robot_radius: float = 0.25
    """Robot body radius r_R [m] (docs/protocol.md, Simulator); at most MAX_BODY_RADIUS."""
    tau: float = 0.5
    """Relaxation time of the driving force [s] (Helbing & Molnar 1995)."""
    A_ped: float = 7.0
    """Pedestrian-pedestrian repulsion strength A [m/s^2]: V0/sigma = 2.1 m^2/s^2 / 0.3 m, the
    peak of -grad V of Helbing & Molnar (1995), used in the circular form of Helbing et al. 2000."""
    B_ped: float = 0.3
    """Pedestrian-pedestrian repulsion range B [m]: sigma of Helbing & Molnar (1995)."""
    B_group: float = 0.08
    """Repulsion range between members of the same group [m]: the short body range B of Helbing
    et al. (2000), so that members keep close and only avoid overlapping (Moussaid et al. 2010)."""
    A_robot: float = 7.0
    """Robot-on-pedestrian repulsion strength [m/s^2]: the robot is another body (= A_ped)."""
    B_robot: float = 0.3
    """Robot-on-pedestrian repulsion range [m] (= B_ped)."""
    A_wall: float = 5.0
    """Wall repulsion strength [m/s^2] (Helbing et al. 2005)."""
    B_wall: float = 0.1
    """Wall repulsion range [m] (Helbing et al. 2005)."""
    lambda_fov: float = 0.5
    """Field-of-view anisotropy lambda in [0, 1]: weight of a body right behind (1 in front); a
    smooth form (Helbing et al. 2005) of Helbing & Molnar's out-of-view weight c = 0.5."""
    speed_cap_factor: float = 1.3
    """Speed cap as a multiple of the desired speed: |v| <= 1.3 v0 (Helbing & Molnar 1995)."""
    arrive_radius: float = 0.3
    """A walker closer than this to its goal holds there like a standing pedestrian [m] (ours)."""
    hold_gain: float = 2.0
    """Holding a place: desired velocity = hold_gain * (place - position) [1/s] (ours; with
    tau = 0.5 s a damped spring of natural frequency 2 rad/s and damping ratio 0.5)."""
    hold_speed: float = 0.5
    """Cap of the desired speed while holding a place [m/s] (ours); the speed cap of a holding
    pedestrian is speed_cap_factor * max(v0, hold_speed)."""
    group_cohesion: float = 3.0
    """Walking-group attraction to the group centroid [m/s^2] (beta_2 of Moussaid et al. 2010,
    as in PySocialForce's group_coherence_force)."""
    group_cohesion_dist: float = 1.0
    """Distance to the centroid beyond which the attraction acts [m]; it ramps up linearly over
    the next metre (a continuous version of Moussaid et al.'s threshold)."""
    v_max: float = 0.8
    """Robot linear speed limit [m/s]; v in [0, v_max], no reversing (docs/protocol.md, Simulator)."""
    omega_max: float = 1.5
    """Robot angular speed limit [rad/s] (docs/protocol.md, Simulator)."""
    a_max: float = 1.0
    """Robot linear acceleration limit [m/s^2] (ours: a typical indoor differential drive)."""
    alpha_max: float = 3.0
    """Robot angular acceleration limit [rad/s^2] (ours)."""

    def __post_init__(self) -> None:
        self.validate()

    @property
    def h(self) -> float:
        """Pedestrian-model sub-step [s]."""
        return self.dt / self.substeps

    def validate(self) -> None:
        """Raise ValueError naming the first field that holds a nonsensical value."""
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "hall":
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"WorldConfig.{f.name}: expected a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"WorldConfig.{f.name}: expected a finite number, got {value}")
        positive = ("dt", "ped_radius", "robot_radius", "tau", "B_ped", "B_group", "B_robot")
        positive += ("B_wall", "hold_gain", "v_max", "omega_max", "a_max", "alpha_max")
        for name in positive:
            if getattr(self, name) <= 0:
                raise ValueError(f"WorldConfig.{name}: expected > 0, got {getattr(self, name)}")
        non_negative = ("A_ped", "A_robot", "A_wall", "arrive_radius", "hold_speed")
        for name in non_negative + ("group_cohesion", "group_cohesion_dist"):
            if getattr(self, name) < 0:
                raise ValueError(f"WorldConfig.{name}: expected >= 0, got {getattr(self, name)}")
        for name in ("ped_radius", "robot_radius"):
            if getattr(self, name) > MAX_BODY_RADIUS:
                raise ValueError(
                    f"WorldConfig.{name}: expected a body radius <= {MAX_BODY_RADIUS} m, got "
                    f"{getattr(self, name)}"
                )
        for name in ("substeps", "n_max"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"WorldConfig.{name}: expected an integer >= 1, got {value!r}")
        if not 0.0 <= self.lambda_fov <= 1.0:
            raise ValueError(f"WorldConfig.lambda_fov: expected in [0, 1], got {self.lambda_fov}")
        if self.speed_cap_factor < 1.0:
            raise ValueError(
                f"WorldConfig.speed_cap_factor: expected >= 1, got {self.speed_cap_factor}"
            )
        if self.hall is not None:
            if len(self.hall) != 4 or not all(math.isfinite(float(v)) for v in self.hall):
                raise ValueError(
                    f"WorldConfig.hall: expected 4 finite numbers (x_min, y_min, x_max, y_max) "
                    f"or None, got {self.hall!r}"
                )
            x0, y0, x1, y1 = self.hall
            width = 2 * (self.robot_radius + self.ped_radius)
            if x1 - x0 <= width or y1 - y0 <= width:
                raise ValueError(
                    f"WorldConfig.hall: expected x_max > x_min and y_max > y_min, wider than the "
                    f"robot and a pedestrian side by side ({width} m), got {self.hall!r}"
                )
