"""The nominal layouts of the crowds beyond the paper's (N = 8, 10, 12 and dense N = 20, 30;
issue 14), on which no model was trained.

The sub-scenarios are ``scenarios.CROWD_SUB_SCENARIOS`` (seeds from
``seeding.CROWD_SEED_BASE``). Each is the N = 7 layout of ``paper_layouts`` plus people of the
scenario's own roles (``CROWD_COUNTS``; in scenario 3 the crossing group grows, walking in pairs
abreast, one pair behind the other):

| scenario | N=8             | N=10            | N=12            | N=20                       | N=30                                |
|----------|-----------------|-----------------|-----------------|----------------------------|-------------------------------------|
| 1        | 5 W + 3 S       | 7 W + 3 S       | 9 W + 3 S       | 13 W + 7 S                 | 15 W + 15 S                         |
| 2        | C4 + 4 W        | C4 + 6 W        | C4 + 8 W        | 2 C4 + 12 W                | 5 C4 + 10 W                         |
| 3        | S + G4 + G2 + W | S + G6 + G2 + W | S + G8 + G2 + W | 3 S + G8 + G2 + G3 + 4 W   | 9 S + G8 + G2 + G3 + 2 G2x + 4 W    |
| 4        | C4 + 4 w        | C4 + 6 w        | C4 + 8 w        | 2 C4 + 12 w                | 4 C4 + 14 w                         |

1: more oncoming walkers (in waves meeting the robot at x = 6, 7.5, 9 in lanes across the hall)
   and, dense, more standing people right of the route (rows at y = 3.5, 2.3, 1.1).
2: more walkers, oncoming and crossing alternately; dense, more conversational groups of 4 (on
   either side of the route).
3: a larger crossing group; dense, oncoming groups of 3 (G3), pairs crossing from the right to
   the left (G2x), people standing left of the route (y = 7.1, 8.3) and oncoming walkers.
4: more slow walkers ahead (lanes across the hall, overtaken at x = 9.5 .. 16.5); dense, more
   conversational groups of 4 left of the route.
The added people are taken in order from candidate places and skipped where closer than
``CROWD_SEPARATION`` (1.2 m, more than ``scenarios.NOMINAL_SEPARATION``) to somebody already
placed, so a dense crowd is spread out rather than packed; the placement checks
(``scenarios``) are the same for all N. A world holding them needs
``WorldConfig(n_max=scenarios.CROWD_N_MAX)`` (30 slots).
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np

from socialnav_lib.world.paper_layouts import (
    ROBOT_GOAL,
    ROBOT_START,
    SIGMA,
    SLOW_SPEED,
    WALK_SPEED,
    WALL_MARGIN,
    NominalPed,
    nominal_conversation,
    nominal_standing,
    nominal_walker,
    nominal_walking_group,
    paper_layout,
)

CROWD_SEPARATION = 1.2
"""The added people's nominal places keep this distance from everybody's [m] (more than
``scenarios.NOMINAL_SEPARATION``, so that the noise of a dense crowd rarely needs a redraw)."""
LANE_SPACING = 1.3
"""Spacing of the added walkers' lanes and goal columns [m] (CROWD_SEPARATION + 0.1)."""
CROWD_COUNTS = {
    1: {8: (1, 0), 10: (3, 0), 12: (5, 0), 20: (9, 4), 30: (11, 12)},
    2: {8: (0, 1), 10: (0, 3), 12: (0, 5), 20: (4, 9), 30: (16, 7)},
    3: {8: (4, 0, 0, 0), 10: (6, 0, 0, 0), 12: (8, 0, 0, 0), 20: (8, 3, 3, 2), 30: (8, 7, 3, 8)},
    4: {8: (0, 1), 10: (0, 3), 12: (0, 5), 20: (4, 9), 30: (12, 11)},
}
"""People added to the N = 7 layout per crowd sub-scenario (module doc table), by
scenario: 1 (oncoming walkers, standing right), 2 and 4 (members of extra conversational groups of
4, walkers), 3 (size of the crossing group, members of extra walking groups: oncoming G3 then
crossing G2x, oncoming walkers, standing left); each role is added in this order."""


# The added people: taken in order from candidate lists (below), skipping any closer than
# CROWD_SEPARATION to someone already placed (module doc).


def _is_clear(new: list[NominalPed], peds: list[NominalPed]) -> bool:
    """``new`` (one person or a whole group) keeps CROWD_SEPARATION from every start (goal) of
    ``peds`` and CROWD_SEPARATION + SIGMA from the robot's start and goal."""
    robot = np.array([ROBOT_START, ROBOT_GOAL])  # (2, 2)
    for field in ("start", "goal"):
        pts = np.array([getattr(p, field) for p in new])  # (k, 2)
        if np.linalg.norm(pts[:, None] - robot[None], axis=-1).min() < CROWD_SEPARATION + SIGMA:
            return False
        if peds:
            old = np.array([getattr(p, field) for p in peds])  # (N, 2)
            if np.linalg.norm(pts[:, None] - old[None], axis=-1).min() < CROWD_SEPARATION:
                return False
    return True


def _add_clear(peds: list[NominalPed], candidates, count: int, what: str) -> None:
    """Append ``count`` people from ``candidates`` (lists: one person or a group) to ``peds``."""
    for new in candidates:
        if count == 0:
            return
        if len(new) <= count and _is_clear(new, peds):
            peds.extend(new)
            count -= len(new)
    if count:
        raise ValueError(f"nominal layout: {count} more {what} do not fit at CROWD_SEPARATION")


def _lanes(hall, offset: float = 0.0) -> list[float]:
    """y of the lanes across the hall from 1.1 + ``offset``, LANE_SPACING apart, that keep
    WALL_MARGIN from the far wall [m]."""
    ys = 1.1 + offset + LANE_SPACING * np.arange(7)
    return [float(y) for y in ys if y <= hall[3] - WALL_MARGIN]


def _oncoming_walkers(hall, meets=(6.0, 7.5, 9.0), goals=(0.9, 2.2, 3.5)):
    """Oncoming walkers in waves: meeting the robot at x = ``meets[w]``, going to x = ``goals[w]``
    in lanes across the hall (every other wave shifted half a lane)."""
    for w, (mx, gx) in enumerate(zip(meets, goals, strict=True)):  # starts at x 13.3, 17.6, 21.1
        for y in _lanes(hall, LANE_SPACING / 2 * (w % 2)):
            yield [nominal_walker((mx, y), (gx, y), WALK_SPEED, "oncoming", hall)]


def _crossing_walkers(hall):
    """Walkers crossing the route diagonally, alternately from the right and from the left."""
    for mx in (7.0, 8.3, 9.6, 10.9, 12.2, 13.5, 14.8, 16.1):
        for gy in (1.1, 8.9):
            yield [nominal_walker((mx, 5.0), (mx - 5.5, gy), WALK_SPEED, "crossing", hall)]


def _slow_walkers(hall):
    """Slow walkers ahead going +x in lanes across the hall, overtaken at x = 9.5 .. 16.5."""
    for mx, gx in ((9.5, 21.1), (13.0, 19.8), (16.5, 18.5)):
        for y in _lanes(hall):
            yield [nominal_walker((mx, y), (gx, y), SLOW_SPEED, "slow ahead", hall)]


def _standing_right():
    """Standing people right of the route (rows at y = 3.5, 2.3, 1.1)."""
    for y in (3.5, 2.3, 1.1):
        for x in (8.75, 11.25, 13.75, 15.0, 16.25, 17.5, 7.5, 10.0, 12.5, 18.75, 6.25, 5.0):
            yield [nominal_standing((x, y), "standing right")]


def _conversations(centres, role):
    """Conversational groups of 4 at ``centres`` (group ids from 100; renumbered later)."""
    for i, centre in enumerate(centres):
        yield nominal_conversation(centre, 4, 100 + i, role)


LEFT_CENTRES = ((8.5, 7.6), (17.5, 7.6), (10.8, 8.6), (13.2, 7.6))
"""Centres of the added conversational groups left of the route [m] (scenarios 2 and 4)."""
RIGHT_CENTRES = ((10.8, 2.2), (15.5, 2.2), (19.0, 2.2))
"""Centres of the added conversational groups right of the route [m] (scenario 2)."""


def _mixed_walkers(hall):
    """Oncoming and crossing walkers alternately (scenario 2)."""
    pairs = zip(_oncoming_walkers(hall), _crossing_walkers(hall), strict=False)
    return (w for pair in pairs for w in pair)


def _standing_left():
    """Standing people left of the route (rows at y = 7.1, 8.3)."""
    for y in (7.1, 8.3):
        for x in (13.5, 16.0, 18.5, 8.5, 6.0, 11.0, 20.0, 3.5, 4.75, 7.25, 9.75, 12.25, 14.75):
            yield [nominal_standing((x, y), "standing left")]


def _oncoming_groups(hall):
    """Oncoming walking groups of 3 abreast in a lane on each side of the route, in waves
    starting at x ~ 9.8, 13.6, 17.5 (group ids from 100; renumbered later)."""
    waves = ((5.0, 3.6), (6.5, 2.3), (8.0, 1.0))  # (meeting x, goal x)
    for i, ((mx, gx), y) in enumerate(itertools.product(waves, (2.0, 8.0))):
        yield nominal_walking_group((mx, y), (gx, y), 3, 100 + i, "oncoming group", hall)


def _crossing_groups(hall):
    """Pairs crossing the route diagonally from the right to the left (group ids from 200)."""
    for i, mx in enumerate((8.0, 9.5, 11.0, 12.5, 14.0, 15.5)):
        yield nominal_walking_group((mx, 5.0), (mx - 4.5, 8.7), 2, 200 + i, "crossing group", hall)


def _grown_scenario_3(crossing, hall):
    """Scenario 3's N = 7 layout with a crossing group of ``crossing`` members, in pairs abreast
    one behind the other (4 abreast would leave the hall)."""
    peds = [nominal_standing((11.0, 5.9), "standing left")]
    rows = crossing // 2
    peds += nominal_walking_group((6.5, 5.0), (1.5, 1.3), crossing, 0, "crossing group", hall, rows)
    peds += nominal_walking_group((9.0, 4.9), (0.9, 6.8), 2, 1, "oncoming group", hall)
    peds.append(nominal_walker((8.0, 4.3), (0.9, 3.4), WALK_SPEED, "oncoming", hall))
    return peds


def _crowd_roles(scenario, hall):
    """(what, candidates) of the people added to a crowd of ``scenario``, in CROWD_COUNTS order."""
    if scenario == 1:
        return [
            ("oncoming walkers", _oncoming_walkers(hall)),
            ("standing right", _standing_right()),
        ]
    if scenario == 2:
        groups = _conversations(LEFT_CENTRES + RIGHT_CENTRES, "conversational group")
        return [("conversational group members", groups), ("walkers", _mixed_walkers(hall))]
    if scenario == 3:
        groups = itertools.chain(_oncoming_groups(hall), _crossing_groups(hall))
        return [
            ("walking-group members", groups),
            ("oncoming walkers", _oncoming_walkers(hall)),
            ("standing left", _standing_left()),
        ]
    groups = _conversations(LEFT_CENTRES, "conversational group left")
    return [("conversational group members", groups), ("slow walkers", _slow_walkers(hall))]


def crowd_layout(scenario: int, n: int, hall: tuple[float, float, float, float]) -> list:
    """The people of crowd sub-scenario (scenario, n): the N = 7 layout (scenario 3: its crossing
    group grown) plus CROWD_COUNTS[scenario][n] people of each role, group ids renumbered."""
    counts = CROWD_COUNTS[scenario][n]
    if scenario == 3:
        peds, counts = _grown_scenario_3(counts[0], hall), counts[1:]
    else:
        peds = paper_layout(scenario, 7, hall)
    for (what, candidates), count in zip(_crowd_roles(scenario, hall), counts, strict=True):
        _add_clear(peds, candidates, count, what)
    return _renumbered(peds)


def _renumbered(peds: list[NominalPed]) -> list[NominalPed]:
    """Group ids 0, 1, ... in order of first appearance (candidates' ids may skip)."""
    ids: dict[int, int] = {}
    for p in peds:
        if p.group >= 0:
            ids.setdefault(p.group, len(ids))
    return [dataclasses.replace(p, group=ids.get(p.group, -1)) for p in peds]
