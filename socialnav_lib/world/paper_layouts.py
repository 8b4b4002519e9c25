"""The nominal layouts of the paper's four social scenarios (Fig. 2), N = 4..7 pedestrians, and
the pieces every layout is made of (walkers, walking groups, standing people, conversations).

The robot drives along +x through the 22 x 10 m hall from ``ROBOT_START`` = (2, 5) to
``ROBOT_GOAL`` = (20, 5) (route 18 m), heading 0. Its start and goal are fixed (no noise; the
protocol allows either, docs/protocol.md, Scenarios), so configurations differ by the pedestrians
only. The robot's right is -y. ``scenarios.make_config`` adds the noise (``SIGMA``) to the
nominal places given here.

| scenario (paper Fig. 2)                        | N=4        | N=5         | N=6         | N=7             |
|------------------------------------------------|------------|-------------|-------------|-----------------|
| 1 pass oncoming walkers, standing on the right | 2 W + 2 S  | 3 W + 2 S   | 3 W + 3 S   | 4 W + 3 S       |
| 2 pass a conversational group, then walkers    | C2 + 2 W   | C3 + 2 W    | C3 + 3 W    | C4 + 3 W        |
| 3 cross / pass groups, standing on the left    | S + G2 + W | S + G2 + G2 | S + G3 + G2 | S + G3 + G2 + W |
| 4 overtake slow walkers, group on the left     | C2 + 2 w   | C3 + 2 w    | C3 + 3 w    | C4 + 3 w        |

W: walker (``Kind.WALKING``, 0.9-1.3 m/s); w: slow walker ahead going +x (``Kind.WALKING``,
0.3-0.45 m/s, slower than the robot's 0.6-0.8 m/s); S: standing; Ck: conversational group of k on
a circle facing its centre; Gk: walking group of k abreast (0.8-1.1 m/s).
1: walkers head-on, in the lanes left of the route and between the route and the standing
   people, who stand at y = 3.5 (1.5 m right of the route) at x = 7.5, 10, 12.5.
2: a pair / circle centred on the route at x = 5, then one walker oncoming and two crossing the
   route diagonally, one from each side.
3: one person standing 0.9 m left of the route at x = 11, a walking group crossing the route
   diagonally, a second group (and a walker) oncoming.
4: slow walkers ahead near the route (y = 4.3..5.8 where they are overtaken) and a
   conversational group centred at (13, 7.2) on the left.

Timing: everybody starts at t = 0. A walker's nominal start lies on its line through its
*meeting point* such that at its class's mid speed it is there when a robot driving straight at
``ROBOT_SPEED`` = 0.6 m/s is (start = meet - u v_mid (x_meet - 2) / 0.6); where that start would
leave the hall it is moved along the line to the inner margin (the walker meets the robot a
little earlier). As the hall is 22 m long and walkers are 2 to 4 times faster than the robot,
oncoming and crossing walkers meet it at robot x ~ 5..10 m; slow walkers are overtaken at
x ~ 9..15 m.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from socialnav_lib.world.sim.state import Kind

SIGMA = 0.2
"""Std of the Gaussian noise on every pedestrian start and goal [m] (paper Sec. IV-A)."""
ROBOT_START = (2.0, 5.0)
"""Robot start [m] (fixed)."""
ROBOT_GOAL = (20.0, 5.0)
"""Robot goal [m] (fixed)."""
ROBOT_SPEED = 0.6
"""Robot speed assumed for the pedestrians' timing [m/s] (the demonstrator drives 0.6-0.8)."""
WALK_SPEED = (0.9, 1.3)
"""Desired speed range of walkers [m/s] (normal walking)."""
GROUP_SPEED = (0.8, 1.1)
"""Desired speed range of walking groups [m/s] (groups walk slower; Moussaid et al. 2010)."""
SLOW_SPEED = (0.3, 0.45)
"""Desired speed range of the slow walkers of scenario 4 [m/s] (slower than the robot)."""
CONVERSATION_RADIUS = {2: 0.5, 3: 0.6, 4: 0.7}
"""Circle radius of a conversational group by size [m]."""
GROUP_SPACING = 0.9
"""Side-by-side spacing of walking-group members [m] (abreast; Moussaid et al. 2010)."""
ROW_SPACING = 1.2
"""Distance between the rows of a larger walking group, one behind the other [m] (crowds of
scenario 3; ours, wider than GROUP_SPACING so that the noise rarely makes them overlap)."""
WALL_MARGIN = 0.9
"""Nominal places keep this distance from the walls [m] (noise then rarely pushes them out)."""


@dataclass(frozen=True)
class NominalPed:
    """One pedestrian of a nominal layout, before noise."""

    kind: Kind
    """Behaviour."""
    start: tuple[float, float]
    """Nominal start [m] (for standing kinds: the place)."""
    goal: tuple[float, float]
    """Nominal goal [m] (for standing kinds: equal to start)."""
    speed: tuple[float, float]
    """(low, high) of the uniform desired-speed draw [m/s]; (0, 0) for standing kinds."""
    group: int
    """Group id (>= 0 for group kinds, -1 otherwise)."""
    role: str
    """What it is for in the scenario (e.g. "oncoming", "standing right")."""


def nominal_walker(meet, goal, speed, role, hall, kind=Kind.WALKING, group=-1, extent=0.0):
    """A walker timed to be at ``meet`` when the straight-line robot is there (module doc).

    Its line runs from the start through ``meet`` to ``goal``; the start lies v_mid t_meet before
    ``meet``, or at the hall's inner margin (+ ``extent``, a group's half width) if closer.
    """
    meet, goal = np.asarray(meet, float), np.asarray(goal, float)
    u = (goal - meet) / np.linalg.norm(goal - meet)  # walking direction
    back = 0.5 * sum(speed) * (meet[0] - ROBOT_START[0]) / ROBOT_SPEED
    lo = np.array(hall[:2]) + WALL_MARGIN + extent
    hi = np.array(hall[2:]) - WALL_MARGIN - extent
    # largest s <= back with meet - s u inside [lo, hi] (meet itself is inside)
    with np.errstate(divide="ignore", invalid="ignore"):
        limits = np.where(u > 0, (meet - lo) / u, np.where(u < 0, (meet - hi) / u, np.inf))
    start = meet - min(back, float(np.min(limits))) * u
    return NominalPed(kind, tuple(start), tuple(goal), speed, group, role)


def nominal_walking_group(meet, goal, size, group, role, hall, rows=1):
    """``size`` members in ``rows`` rows of size / rows abreast (perpendicular to the walking
    direction; later rows ROW_SPACING behind the first), one speed draw."""
    offsets = (np.arange(size // rows) - (size // rows - 1) / 2) * GROUP_SPACING
    extent = max(offsets[-1], (rows - 1) * ROW_SPACING)
    centre = nominal_walker(meet, goal, GROUP_SPEED, role, hall, Kind.WALKING_GROUP, group, extent)
    u = np.subtract(goal, meet) / np.linalg.norm(np.subtract(goal, meet))
    normal = np.array([-u[1], u[0]])
    shifts = [o * normal - r * ROW_SPACING * u for r in range(rows) for o in offsets]
    return [
        dataclasses.replace(centre, start=tuple(centre.start + d), goal=tuple(centre.goal + d))
        for d in shifts
    ]


def nominal_standing(place, role):
    """One standing person at ``place`` [m] (start = goal, no speed)."""
    return NominalPed(Kind.STANDING, tuple(place), tuple(place), (0.0, 0.0), -1, role)


def nominal_conversation(centre, size, group, role):
    """``size`` members on a circle around ``centre``, first at 90 deg (left), evenly spaced."""
    r = CONVERSATION_RADIUS[size]
    angles = np.pi / 2 + 2 * np.pi * np.arange(size) / size + (np.pi / 4 if size == 4 else 0)
    places = np.asarray(centre) + r * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    return [
        NominalPed(Kind.CONVERSATIONAL, tuple(p), tuple(p), (0.0, 0.0), group, role) for p in places
    ]


# Nominal layouts: (meeting point, goal) of each walker, places of the standing ones, in the
# order in which they are added as N grows (module doc table).


def _scenario_1(n, hall):
    n_walk, n_stand = {4: (2, 2), 5: (3, 2), 6: (3, 3), 7: (4, 3)}[n]
    walkers = [
        ((7.8, 5.1), (0.9, 5.1)),  # head-on
        ((7.0, 6.3), (0.9, 6.3)),  # on the robot's left
        ((6.0, 4.2), (0.9, 3.8)),  # between the route and the standing people
        ((9.5, 7.3), (0.9, 7.3)),  # far left lane (starts at the far wall)
    ]
    standing = [(7.5, 3.5), (10.0, 3.6), (12.5, 3.5)]
    peds = [nominal_walker(m, g, WALK_SPEED, "oncoming", hall) for m, g in walkers[:n_walk]]
    return peds + [nominal_standing(p, "standing right") for p in standing[:n_stand]]


def _scenario_2(n, hall):
    size, n_walk = {4: (2, 2), 5: (3, 2), 6: (3, 3), 7: (4, 3)}[n]
    walkers = [
        ((9.0, 5.6), (0.9, 7.6), "oncoming"),
        ((7.5, 5.0), (1.5, 1.5), "crossing"),
        ((8.5, 5.0), (1.5, 8.5), "crossing"),
    ]
    peds = nominal_conversation((5.0, 5.0), size, 0, "conversational group")
    return peds + [nominal_walker(m, g, WALK_SPEED, role, hall) for m, g, role in walkers[:n_walk]]


def _scenario_3(n, hall):
    crossing, oncoming, walker = {4: (2, 0, 1), 5: (2, 2, 0), 6: (3, 2, 0), 7: (3, 2, 1)}[n]
    peds = [nominal_standing((11.0, 5.9), "standing left")]
    peds += nominal_walking_group((6.5, 5.0), (1.5, 1.3), crossing, 0, "crossing group", hall)
    if oncoming:
        peds += nominal_walking_group((9.0, 4.9), (0.9, 6.8), oncoming, 1, "oncoming group", hall)
    if walker:
        peds.append(nominal_walker((8.0, 4.3), (0.9, 3.4), WALK_SPEED, "oncoming", hall))
    return peds


def _scenario_4(n, hall):
    size, n_slow = {4: (2, 2), 5: (3, 2), 6: (3, 3), 7: (4, 3)}[n]
    slow = [((10.5, 5.07), (21.1, 5.0)), ((13.0, 4.3), (21.1, 4.0)), ((14.5, 5.8), (21.1, 6.2))]
    peds = nominal_conversation((13.0, 7.2), size, 0, "conversational group left")
    return peds + [nominal_walker(m, g, SLOW_SPEED, "slow ahead", hall) for m, g in slow[:n_slow]]


_LAYOUTS = {1: _scenario_1, 2: _scenario_2, 3: _scenario_3, 4: _scenario_4}


def paper_layout(scenario: int, n: int, hall: tuple[float, float, float, float]) -> list:
    """The nominal :class:`NominalPed` of the paper's sub-scenario (``scenario``, ``n``), n in
    4..7 (module doc table), in the walled ``hall`` (x0, y0, x1, y1) [m]; the placement is
    checked by ``scenarios.nominal_layout``."""
    return _LAYOUTS[scenario](n, hall)
