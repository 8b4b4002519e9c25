"""The paper's four social scenarios (Fig. 2) with sub-scenarios of N = 4..7 pedestrians, and
crowds beyond the paper's (N = 8, 10, 12 and dense N = 20, 30; issue 14).

The robot drives along +x through the 22 x 10 m hall from ``ROBOT_START`` = (2, 5) to
``ROBOT_GOAL`` = (20, 5) (route 18 m), heading 0. Its start and goal are fixed (no noise; the
protocol allows either, docs/protocol.md, Scenarios), so configurations differ by the pedestrians
only. The robot's right is -y.
Every pedestrian's nominal start and goal (:func:`nominal_layout`) get Gaussian noise with
``SIGMA`` = 0.2 m (paper Sec. IV-A); standing and conversational pedestrians draw one place
(start = goal). Desired speeds are uniform per pedestrian (one draw per walking group).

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

Crowds no model was trained on (``CROWD_SUB_SCENARIOS``, seeds from ``CROWD_SEED_BASE``): the
N = 7 layout plus people of the scenario's own roles (``CROWD_COUNTS``; in scenario 3 the crossing
group grows, walking in pairs abreast, one pair behind the other):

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
``CROWD_SEPARATION`` (1.2 m, more than ``NOMINAL_SEPARATION``) to somebody already placed, so a
dense crowd is spread out rather than packed; the placement checks below are the same for all N.
A world holding them needs ``WorldConfig(n_max=CROWD_N_MAX)`` (30 slots).

Timing: everybody starts at t = 0. A walker's nominal start lies on its line through its
*meeting point* such that at its class's mid speed it is there when a robot driving straight at
``ROBOT_SPEED`` = 0.6 m/s is (start = meet - u v_mid (x_meet - 2) / 0.6); where that start would
leave the hall it is moved along the line to the inner margin (the walker meets the robot a
little earlier). As the hall is 22 m long and walkers are 2 to 4 times faster than the robot,
oncoming and crossing walkers meet it at robot x ~ 5..10 m; slow walkers are overtaken at
x ~ 9..15 m.

Nobody is placed overlapping anybody or the robot's start or goal: starts (and goals) are
pairwise >= 2 r_ped + ``MIN_GAP`` apart, >= r_ped + r_robot + ``ROBOT_CLEARANCE`` from the robot's
start and goal, >= r_ped + ``MIN_GAP`` from the walls; otherwise the noise is redrawn from the
same stream (1 % to 24 % of draws by sub-scenario, most in scenario 3 with its abreast groups;
0 % to 52 % for the crowds, most in dense scenario 3; the residuals keep a std of 0.2 m, tested).
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass

import numpy as np

from socialnav_lib.core.seeding import rng
from socialnav_lib.world.sim.simulator import Simulator
from socialnav_lib.world.sim.state import Kind, ScenarioConfig
from socialnav_lib.world.sim.world import WorldConfig

SCENARIOS = (1, 2, 3, 4)
N_RANGE = (4, 5, 6, 7)
SUB_SCENARIOS = [(s, n) for s in SCENARIOS for n in N_RANGE]
"""The 16 sub-scenarios (scenario, N), in the order used everywhere."""
SIGMA = 0.2
"""Std of the Gaussian noise on every pedestrian start and goal [m] (paper Sec. IV-A)."""
DEMO_SEED_BASE = 0
"""First seed of the demonstration configurations."""
EVAL_SEED_BASE = 1_000_000
"""First seed of the evaluation configurations of Table I (disjoint from the demonstrations')."""
VALIDATION_SEED_BASE = 2_000_000
"""First seed of the validation configurations, on which the choices the paper leaves open
are made (``choices``); disjoint from the demonstrations' and from Table I's."""
SEEDS_PER_SUB_SCENARIO = 10_000
"""Seed stride between sub-scenarios: index in [0, 10000) keeps ranges disjoint."""

SCENARIO_TITLES = {
    1: "pass oncoming walkers without disturbing the standing people on the right",
    2: "pass a conversational group, then avoid the walking pedestrians",
    3: "cross and pass walking groups, avoid the standing person on the left",
    4: "overtake slow walkers without disturbing the conversational group on the left",
}
"""One-line descriptions of the scenarios (paper Fig. 2 caption)."""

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
MIN_GAP = 0.05
"""Clearance between two pedestrians' bodies, and to a wall, at placement [m]."""
NOMINAL_SEPARATION = 0.85
"""Nominal places (starts, and goals) are at least this far apart [m] (design check), so that
the noise rarely makes two bodies overlap; they keep this + SIGMA from the robot's start and
goal."""
ROBOT_CLEARANCE = 0.1
"""Clearance between a pedestrian's body and the robot's at its start and goal [m]."""

CROWD_N = (8, 10, 12)
"""Crowd sizes beyond the paper's (issue 14): the N = 7 layout plus people of the same roles."""
DENSE_N = (20, 30)
"""Dense variants of every scenario (issue 14)."""
SUPPORTED_N = N_RANGE + CROWD_N + DENSE_N
"""Every crowd size ``make_config`` accepts."""
CROWD_SUB_SCENARIOS = tuple((s, n) for s in SCENARIOS for n in CROWD_N + DENSE_N)
"""The 20 sub-scenarios (scenario, N) no model was trained on, in the order used everywhere;
kept apart from SUB_SCENARIOS so that the paper's 16 (and their seeds) stay as they are."""
CROWD_SEED_BASE = 3_000_000
"""First seed of the crowd evaluation configurations (disjoint from the demonstration, Table I
and validation ranges)."""
CROWD_DEMO_SEED_BASE = 3_200_000
"""First seed of the crowd demonstrations that the models retrained with N_max = 30 learn from
(issue 14, way b): the range after CROWD_SEED_BASE's, so disjoint from every other."""
CROWD_SEED_BASES = (CROWD_SEED_BASE, CROWD_DEMO_SEED_BASE)
"""The seed ranges of the crowd sub-scenarios (:func:`crowd_config_seed`)."""
ROOT_STRIDE = 10_000_000
"""The seed ranges of root seed k are those of root 0 (all below 3,400,000) shifted by k
ROOT_STRIDE (:func:`seed_range`), so runs of different root seeds never share a configuration,
and each root keeps its ranges disjoint."""
CROWD_N_MAX = max(DENSE_N)
"""Pedestrian slots a world needs for every crowd sub-scenario (``WorldConfig.n_max``)."""
CROWD_SEPARATION = 1.2
"""The added people's nominal places keep this distance from everybody's [m] (more than
NOMINAL_SEPARATION, so that the noise of a dense crowd rarely needs a redraw)."""
LANE_SPACING = 1.3
"""Spacing of the added walkers' lanes and goal columns [m] (CROWD_SEPARATION + 0.1)."""
CROWD_COUNTS = {
    1: {8: (1, 0), 10: (3, 0), 12: (5, 0), 20: (9, 4), 30: (11, 12)},
    2: {8: (0, 1), 10: (0, 3), 12: (0, 5), 20: (4, 9), 30: (16, 7)},
    3: {8: (4, 0, 0, 0), 10: (6, 0, 0, 0), 12: (8, 0, 0, 0), 20: (8, 3, 3, 2), 30: (8, 7, 3, 8)},
    4: {8: (0, 1), 10: (0, 3), 12: (0, 5), 20: (4, 9), 30: (12, 11)},
}
"""People added to the N = 7 layout per crowd sub-scenario (module doc, second table), by
scenario: 1 (oncoming walkers, standing right), 2 and 4 (members of extra conversational groups of
4, walkers), 3 (size of the crossing group, members of extra walking groups: oncoming G3 then
crossing G2x, oncoming walkers, standing left); each role is added in this order."""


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


def _walker(meet, goal, speed, role, hall, kind=Kind.WALKING, group=-1, extent=0.0):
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


def _walking_group(meet, goal, size, group, role, hall, rows=1):
    """``size`` members in ``rows`` rows of size / rows abreast (perpendicular to the walking
    direction; later rows ROW_SPACING behind the first), one speed draw."""
    offsets = (np.arange(size // rows) - (size // rows - 1) / 2) * GROUP_SPACING
    extent = max(offsets[-1], (rows - 1) * ROW_SPACING)
    centre = _walker(meet, goal, GROUP_SPEED, role, hall, Kind.WALKING_GROUP, group, extent)
    u = np.subtract(goal, meet) / np.linalg.norm(np.subtract(goal, meet))
    normal = np.array([-u[1], u[0]])
    shifts = [o * normal - r * ROW_SPACING * u for r in range(rows) for o in offsets]
    return [
        dataclasses.replace(centre, start=tuple(centre.start + d), goal=tuple(centre.goal + d))
        for d in shifts
    ]


def _standing(place, role):
    return NominalPed(Kind.STANDING, tuple(place), tuple(place), (0.0, 0.0), -1, role)


def _conversation(centre, size, group, role):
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
    peds = [_walker(m, g, WALK_SPEED, "oncoming", hall) for m, g in walkers[:n_walk]]
    return peds + [_standing(p, "standing right") for p in standing[:n_stand]]


def _scenario_2(n, hall):
    size, n_walk = {4: (2, 2), 5: (3, 2), 6: (3, 3), 7: (4, 3)}[n]
    walkers = [
        ((9.0, 5.6), (0.9, 7.6), "oncoming"),
        ((7.5, 5.0), (1.5, 1.5), "crossing"),
        ((8.5, 5.0), (1.5, 8.5), "crossing"),
    ]
    peds = _conversation((5.0, 5.0), size, 0, "conversational group")
    return peds + [_walker(m, g, WALK_SPEED, role, hall) for m, g, role in walkers[:n_walk]]


def _scenario_3(n, hall):
    crossing, oncoming, walker = {4: (2, 0, 1), 5: (2, 2, 0), 6: (3, 2, 0), 7: (3, 2, 1)}[n]
    peds = [_standing((11.0, 5.9), "standing left")]
    peds += _walking_group((6.5, 5.0), (1.5, 1.3), crossing, 0, "crossing group", hall)
    if oncoming:
        peds += _walking_group((9.0, 4.9), (0.9, 6.8), oncoming, 1, "oncoming group", hall)
    if walker:
        peds.append(_walker((8.0, 4.3), (0.9, 3.4), WALK_SPEED, "oncoming", hall))
    return peds


def _scenario_4(n, hall):
    size, n_slow = {4: (2, 2), 5: (3, 2), 6: (3, 3), 7: (4, 3)}[n]
    slow = [((10.5, 5.07), (21.1, 5.0)), ((13.0, 4.3), (21.1, 4.0)), ((14.5, 5.8), (21.1, 6.2))]
    peds = _conversation((13.0, 7.2), size, 0, "conversational group left")
    return peds + [_walker(m, g, SLOW_SPEED, "slow ahead", hall) for m, g in slow[:n_slow]]


_LAYOUTS = {1: _scenario_1, 2: _scenario_2, 3: _scenario_3, 4: _scenario_4}


# Crowds beyond the paper (N = 8..30): the N = 7 layout (scenario 3: its larger groups) plus
# people of the scenario's own roles, taken in order from candidate lists (below) and skipping any
# closer than CROWD_SEPARATION to someone already placed (module doc, second table).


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
            yield [_walker((mx, y), (gx, y), WALK_SPEED, "oncoming", hall)]


def _crossing_walkers(hall):
    """Walkers crossing the route diagonally, alternately from the right and from the left."""
    for mx in (7.0, 8.3, 9.6, 10.9, 12.2, 13.5, 14.8, 16.1):
        for gy in (1.1, 8.9):
            yield [_walker((mx, 5.0), (mx - 5.5, gy), WALK_SPEED, "crossing", hall)]


def _slow_walkers(hall):
    """Slow walkers ahead going +x in lanes across the hall, overtaken at x = 9.5 .. 16.5."""
    for mx, gx in ((9.5, 21.1), (13.0, 19.8), (16.5, 18.5)):
        for y in _lanes(hall):
            yield [_walker((mx, y), (gx, y), SLOW_SPEED, "slow ahead", hall)]


def _standing_right():
    """Standing people right of the route (rows at y = 3.5, 2.3, 1.1)."""
    for y in (3.5, 2.3, 1.1):
        for x in (8.75, 11.25, 13.75, 15.0, 16.25, 17.5, 7.5, 10.0, 12.5, 18.75, 6.25, 5.0):
            yield [_standing((x, y), "standing right")]


def _conversations(centres, role):
    """Conversational groups of 4 at ``centres`` (group ids from 100; renumbered later)."""
    for i, centre in enumerate(centres):
        yield _conversation(centre, 4, 100 + i, role)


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
            yield [_standing((x, y), "standing left")]


def _oncoming_groups(hall):
    """Oncoming walking groups of 3 abreast in a lane on each side of the route, in waves
    starting at x ~ 9.8, 13.6, 17.5 (group ids from 100; renumbered later)."""
    waves = ((5.0, 3.6), (6.5, 2.3), (8.0, 1.0))  # (meeting x, goal x)
    for i, ((mx, gx), y) in enumerate(itertools.product(waves, (2.0, 8.0))):
        yield _walking_group((mx, y), (gx, y), 3, 100 + i, "oncoming group", hall)


def _crossing_groups(hall):
    """Pairs crossing the route diagonally from the right to the left (group ids from 200)."""
    for i, mx in enumerate((8.0, 9.5, 11.0, 12.5, 14.0, 15.5)):
        yield _walking_group((mx, 5.0), (mx - 4.5, 8.7), 2, 200 + i, "crossing group", hall)


def _grown_scenario_3(crossing, hall):
    """Scenario 3's N = 7 layout with a crossing group of ``crossing`` members, in pairs abreast
    one behind the other (4 abreast would leave the hall)."""
    peds = [_standing((11.0, 5.9), "standing left")]
    rows = crossing // 2
    peds += _walking_group((6.5, 5.0), (1.5, 1.3), crossing, 0, "crossing group", hall, rows)
    peds += _walking_group((9.0, 4.9), (0.9, 6.8), 2, 1, "oncoming group", hall)
    peds.append(_walker((8.0, 4.3), (0.9, 3.4), WALK_SPEED, "oncoming", hall))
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


def _crowd_layout(scenario, n, hall):
    """The people of crowd sub-scenario (scenario, n): the N = 7 layout (scenario 3: its crossing
    group grown) plus CROWD_COUNTS[scenario][n] people of each role, group ids renumbered."""
    counts = CROWD_COUNTS[scenario][n]
    if scenario == 3:
        peds, counts = _grown_scenario_3(counts[0], hall), counts[1:]
    else:
        peds = _LAYOUTS[scenario](7, hall)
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


def _check_int(name: str, value: object) -> None:
    """TypeError naming parameter ``name`` unless ``value`` is an integer (bool and float
    excluded: ``n_peds=4.0`` or ``seed='7'`` is a caller's mistake, not a number to round)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name}: expected an int, got {type(value).__name__} {value!r}")


def _check_sub_scenario(
    scenario: int, n_peds: int, supported: tuple[int, ...] = SUPPORTED_N
) -> None:
    """TypeError / ValueError naming the parameter unless (scenario, n_peds) is a sub-scenario
    with n_peds in ``supported``."""
    _check_int("scenario", scenario)
    _check_int("n_peds", n_peds)
    if scenario not in SCENARIOS:
        raise ValueError(f"scenario: expected one of {SCENARIOS}, got {scenario!r}")
    if n_peds not in supported:
        raise ValueError(f"n_peds: expected one of {supported}, got {n_peds!r}")


def nominal_layout(
    scenario: int, n_peds: int, world: WorldConfig | None = None
) -> tuple[NominalPed, ...]:
    """The nominal (noise-free) pedestrians of sub-scenario (scenario, n_peds); tables above."""
    _check_sub_scenario(scenario, n_peds)
    world = world or WorldConfig()
    if world.hall is None:
        raise ValueError("world.hall: the scenarios need a walled hall, got None")
    if n_peds in N_RANGE:
        peds = tuple(_LAYOUTS[scenario](n_peds, world.hall))
    else:
        peds = tuple(_crowd_layout(scenario, n_peds, world.hall))
    start, goal = np.array([p.start for p in peds]), np.array([p.goal for p in peds])
    if len(peds) != n_peds or not _placement_ok(start, goal, world, NOMINAL_SEPARATION):
        raise ValueError(
            f"nominal layout of scenario {scenario}, N {n_peds}: places closer than "
            f"NOMINAL_SEPARATION or outside world.hall {world.hall} (designed for 22 x 10 m)"
        )
    return peds


def _placement_ok(
    start: np.ndarray, goal: np.ndarray, world: WorldConfig, separation: float | None = None
) -> bool:
    """No overlaps (module doc): start (N, 2), goal (N, 2); ``separation`` for nominal places."""
    r = world.ped_radius
    robot = np.array([ROBOT_START, ROBOT_GOAL])  # (2, 2)
    for pts in (start, goal):
        gaps = np.linalg.norm(pts[:, None] - pts[None], axis=-1)  # (N, N)
        np.fill_diagonal(gaps, np.inf)
        if gaps.min() < (separation or 2 * r + MIN_GAP):
            return False
    everyone = np.concatenate([start, goal])  # (2N, 2)
    to_robot = np.linalg.norm(everyone[:, None] - robot[None], axis=-1)
    clearance = r + world.robot_radius + ROBOT_CLEARANCE
    if to_robot.min() < (separation + SIGMA if separation else clearance):
        return False
    x0, y0, x1, y1 = world.hall
    m = r + MIN_GAP
    inside = (everyone >= [x0 + m, y0 + m]) & (everyone <= [x1 - m, y1 - m])
    return bool(inside.all())


def make_config(
    scenario: int, n_peds: int, seed: int, world: WorldConfig | None = None
) -> ScenarioConfig:
    """One configuration of sub-scenario (scenario, n_peds) drawn with ``seed`` (validated).

    Noise N(0, SIGMA^2 I) on every nominal start and goal, speeds uniform in each pedestrian's
    range; all from ``seeding.rng(seed, 'scenario')``. Same arguments, same configuration.
    ``world`` defaults to ``WorldConfig()`` (``n_max`` = CROWD_N_MAX for N > 7), whose 22 x 10 m
    hall the layouts are made for. TypeError naming the parameter if ``scenario``, ``n_peds`` or
    ``seed`` is not an int, ValueError if it is out of range (``n_peds``: SUPPORTED_N) or if
    ``world.n_max`` < ``n_peds``.
    """
    _check_int("seed", seed)
    if seed < 0:
        raise ValueError(f"seed: expected a non-negative int, got {seed}")
    _check_sub_scenario(scenario, n_peds)
    if world is None:
        world = WorldConfig() if n_peds in N_RANGE else WorldConfig(n_max=CROWD_N_MAX)
    if world.n_max < n_peds:
        raise ValueError(
            f"world.n_max: expected >= n_peds = {n_peds} pedestrian slots, got {world.n_max}"
        )
    peds = nominal_layout(scenario, n_peds, world)
    gen = rng(seed, "scenario")
    kind = np.array([p.kind for p in peds], dtype=np.int64)
    group = np.array([p.group for p in peds], dtype=np.int64)
    nom_start = np.array([p.start for p in peds])  # (N, 2)
    nom_goal = np.array([p.goal for p in peds])  # (N, 2)
    static = (kind == Kind.STANDING) | (kind == Kind.CONVERSATIONAL)
    lo, hi = np.array([p.speed for p in peds]).T  # (N,) each
    u = gen.uniform(size=n_peds)
    for g in np.unique(group[kind == Kind.WALKING_GROUP]):  # one speed per walking group
        u[group == g] = u[np.argmax(group == g)]
    speed = np.where(static, 0.0, lo + u * (hi - lo))
    for _ in range(1000):
        start = nom_start + gen.normal(0.0, SIGMA, size=(n_peds, 2))
        goal = nom_goal + gen.normal(0.0, SIGMA, size=(n_peds, 2))
        goal[static] = start[static]  # standing kinds: one place
        if _placement_ok(start, goal, world):
            break
    else:
        raise ValueError(
            f"make_config: no overlap-free placement for scenario {scenario}, N {n_peds}, "
            f"seed {seed} in 1000 draws; expected the nominal layout to be well separated"
        )
    config = ScenarioConfig(
        scenario=scenario,
        ped_kind=kind,
        ped_start=start,
        ped_goal=goal,
        ped_speed=speed,
        ped_group=group,
        robot_start=np.array(ROBOT_START),
        robot_heading=0.0,
        robot_goal=np.array(ROBOT_GOAL),
        seed=seed,
    )
    config.validate(world)
    return config


def config_seed(scenario: int, n_peds: int, index: int, base: int) -> int:
    """Seed of configuration ``index`` of sub-scenario (scenario, n_peds) in the range ``base``.

    base + SEEDS_PER_SUB_SCENARIO * position in SUB_SCENARIOS + index, so the 16 sub-scenarios
    and the demo / eval / validation ranges (DEMO_SEED_BASE, EVAL_SEED_BASE,
    VALIDATION_SEED_BASE) never share a seed. The crowd sub-scenarios have their own seeds
    (:func:`crowd_config_seed`).
    """
    _check_sub_scenario(scenario, n_peds, N_RANGE)
    _check_index(index)
    if base < 0:
        raise ValueError(f"base: expected a non-negative seed base, got {base}")
    return base + SEEDS_PER_SUB_SCENARIO * SUB_SCENARIOS.index((scenario, n_peds)) + index


def _check_index(index: int) -> None:
    if not 0 <= index < SEEDS_PER_SUB_SCENARIO:
        raise ValueError(f"index: expected 0 <= index < {SEEDS_PER_SUB_SCENARIO}, got {index}")


def seed_range(base: int, root: int) -> int:
    """The first seed of range ``base`` (a root-0 base such as ``EVAL_SEED_BASE``, or a range of
    any root: its root-0 part is taken) under root seed ``root``: base + ROOT_STRIDE root."""
    if isinstance(root, bool) or not isinstance(root, int) or root < 0:
        raise ValueError(f"root: expected an integer seed >= 0, got {root!r}")
    return base % ROOT_STRIDE + ROOT_STRIDE * root


def root_of(base: int) -> int:
    """The root seed whose range ``base`` is (:func:`seed_range`)."""
    return base // ROOT_STRIDE


def crowd_config_seed(scenario: int, n_peds: int, index: int, base: int = CROWD_SEED_BASE) -> int:
    """Seed of configuration ``index`` of crowd sub-scenario (scenario, n_peds) in the range
    ``base`` (one of :data:`CROWD_SEED_BASES`): base + SEEDS_PER_SUB_SCENARIO * position in
    CROWD_SUB_SCENARIOS + index, so in [3,000,000, 3,200,000) for the evaluation crowds and
    [3,200,000, 3,400,000) for the crowd demonstrations, disjoint from each other and from every
    :func:`config_seed` range below them.
    """
    _check_sub_scenario(scenario, n_peds, CROWD_N + DENSE_N)
    _check_index(index)
    if base % ROOT_STRIDE not in CROWD_SEED_BASES:
        raise ValueError(
            f"base: expected one of {CROWD_SEED_BASES} (+ a multiple of ROOT_STRIDE), got {base!r}"
        )
    position = CROWD_SUB_SCENARIOS.index((scenario, n_peds))
    return base + SEEDS_PER_SUB_SCENARIO * position + index


def generate(
    base: int, per_sub_scenario: int = 10, world: WorldConfig | None = None
) -> list[ScenarioConfig]:
    """``per_sub_scenario`` configurations of every sub-scenario, in the order of SUB_SCENARIOS."""
    return [
        make_config(s, n, config_seed(s, n, i, base), world)
        for s, n in SUB_SCENARIOS
        for i in range(per_sub_scenario)
    ]


def generate_crowds(
    per_sub_scenario: int = 10,
    world: WorldConfig | None = None,
    sizes: tuple[int, ...] = CROWD_N + DENSE_N,
    base: int = CROWD_SEED_BASE,
) -> list[ScenarioConfig]:
    """``per_sub_scenario`` configurations of every crowd sub-scenario with N in ``sizes``
    (order of CROWD_SUB_SCENARIOS, seeds :func:`crowd_config_seed` in the range ``base``);
    ``world`` defaults to
    ``WorldConfig(n_max=CROWD_N_MAX)``, which holds them all in one simulator (a simulator
    computes every slot, padded or not: a world of max(sizes) slots is faster)."""
    world = world or WorldConfig(n_max=CROWD_N_MAX)
    unknown = [n for n in sizes if n not in CROWD_N + DENSE_N]
    if unknown or not sizes:
        raise ValueError(f"sizes: expected crowd sizes of {CROWD_N + DENSE_N}, got {sizes}")
    return [
        make_config(s, n, crowd_config_seed(s, n, i, base), world)
        for s, n in CROWD_SUB_SCENARIOS
        if n in sizes
        for i in range(per_sub_scenario)
    ]


def preview_paths(
    configs: list[ScenarioConfig],
    world: WorldConfig | None = None,
    duration: float = 30.0,
    robot_speed: float = 0.0,
) -> tuple[list[np.ndarray], np.ndarray]:
    """Simulate the pedestrians of ``configs`` for ``duration`` s, the robot driving straight.

    The robot holds its start heading at ``robot_speed`` (0: it stands at its start), so the
    paths show where the pedestrians go (for figures and checks; not an episode). Returns the
    pedestrian paths, one (T, N_b, 2) array per config, and the robot paths (B, T, 2) [m].
    """
    world = world or WorldConfig()
    sim = Simulator(world, configs)
    state = sim.reset()
    cmd = np.tile([robot_speed, 0.0], (sim.n_envs, 1))  # (B, 2) = (v, omega)
    peds, robot = [state.ped_pos], [state.robot_pose[:, :2]]
    for _ in range(int(round(duration / world.dt))):
        state = sim.step(state, cmd)
        peds.append(state.ped_pos)
        robot.append(state.robot_pose[:, :2])
    ped = np.stack(peds, axis=1)  # (B, T, M, 2)
    return [ped[b, :, : c.n_peds] for b, c in enumerate(configs)], np.stack(robot, axis=1)
