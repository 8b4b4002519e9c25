"""The sub-scenarios of the paper's four social scenarios (Fig. 2) and of the crowds beyond them,
and the configurations drawn from them.

The paper's 16 sub-scenarios (``SUB_SCENARIOS``: scenarios 1..4, N = 4..7 pedestrians) have
their nominal layouts in ``paper_layouts``; the 20 crowds (``CROWD_SUB_SCENARIOS``: N = 8, 10,
12 and dense N = 20, 30; issue 14) in ``crowd_layouts``. Every pedestrian's nominal start and
goal (:func:`nominal_layout`) get Gaussian noise with ``SIGMA`` = 0.2 m (paper Sec. IV-A);
standing and conversational pedestrians draw one place (start = goal). Desired speeds are
uniform per pedestrian (one draw per walking group). Configuration i of a sub-scenario is drawn
from its seed (:func:`config_seed`, :func:`crowd_config_seed`; the ranges in ``seeding``).

Nobody is placed overlapping anybody or the robot's start or goal: starts (and goals) are
pairwise >= 2 r_ped + ``MIN_GAP`` apart, >= r_ped + r_robot + ``ROBOT_CLEARANCE`` from the robot's
start and goal, >= r_ped + ``MIN_GAP`` from the walls; otherwise the noise is redrawn from the
same stream (1 % to 24 % of draws by sub-scenario, most in scenario 3 with its abreast groups;
0 % to 52 % for the crowds, most in dense scenario 3; the residuals keep a std of 0.2 m, tested).
"""

from __future__ import annotations

import numpy as np

from socialnav_lib.core.seeding import (
    CROWD_SEED_BASE,
    CROWD_SEED_BASES,
    ROOT_STRIDE,
    rng,
    sub_scenario_seed,
)
from socialnav_lib.world.crowd_layouts import crowd_layout
from socialnav_lib.world.paper_layouts import (
    ROBOT_GOAL,
    ROBOT_START,
    SIGMA,
    NominalPed,
    paper_layout,
)
from socialnav_lib.world.sim.simulator import Simulator
from socialnav_lib.world.sim.state import Kind, ScenarioConfig
from socialnav_lib.world.sim.world import WorldConfig

SCENARIOS = (1, 2, 3, 4)
N_RANGE = (4, 5, 6, 7)
SUB_SCENARIOS = [(s, n) for s in SCENARIOS for n in N_RANGE]
"""The 16 sub-scenarios (scenario, N), in the order used everywhere."""

SCENARIO_TITLES = {
    1: "pass oncoming walkers without disturbing the standing people on the right",
    2: "pass a conversational group, then avoid the walking pedestrians",
    3: "cross and pass walking groups, avoid the standing person on the left",
    4: "overtake slow walkers without disturbing the conversational group on the left",
}
"""One-line descriptions of the scenarios (paper Fig. 2 caption)."""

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
CROWD_N_MAX = max(DENSE_N)
"""Pedestrian slots a world needs for every crowd sub-scenario (``WorldConfig.n_max``)."""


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
    """The nominal (noise-free) pedestrians of sub-scenario (scenario, n_peds): the tables of
    ``paper_layouts`` (N = 4..7) and ``crowd_layouts`` (N > 7), their placement checked."""
    _check_sub_scenario(scenario, n_peds)
    world = world or WorldConfig()
    if world.hall is None:
        raise ValueError("world.hall: the scenarios need a walled hall, got None")
    if n_peds in N_RANGE:
        peds = tuple(paper_layout(scenario, n_peds, world.hall))
    else:
        peds = tuple(crowd_layout(scenario, n_peds, world.hall))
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

    base + SEEDS_PER_SUB_SCENARIO * position in SUB_SCENARIOS + index
    (``seeding.sub_scenario_seed``), so the 16 sub-scenarios and the demo / eval / validation
    ranges (``seeding.DEMO_SEED_BASE``, ``EVAL_SEED_BASE``, ``VALIDATION_SEED_BASE``) never
    share a seed. The crowd sub-scenarios have their own seeds (:func:`crowd_config_seed`).
    """
    _check_sub_scenario(scenario, n_peds, N_RANGE)
    if base < 0:
        raise ValueError(f"base: expected a non-negative seed base, got {base}")
    return sub_scenario_seed(base, SUB_SCENARIOS.index((scenario, n_peds)), index)


def crowd_config_seed(scenario: int, n_peds: int, index: int, base: int = CROWD_SEED_BASE) -> int:
    """Seed of configuration ``index`` of crowd sub-scenario (scenario, n_peds) in the range
    ``base`` (one of ``seeding.CROWD_SEED_BASES``): base + SEEDS_PER_SUB_SCENARIO * position in
    CROWD_SUB_SCENARIOS + index (``seeding.sub_scenario_seed``), so in [3,000,000, 3,200,000)
    for the evaluation crowds and [3,200,000, 3,400,000) for the crowd demonstrations, disjoint
    from each other and from every :func:`config_seed` range below them.
    """
    _check_sub_scenario(scenario, n_peds, CROWD_N + DENSE_N)
    if base % ROOT_STRIDE not in CROWD_SEED_BASES:
        raise ValueError(
            f"base: expected one of {CROWD_SEED_BASES} (+ a multiple of ROOT_STRIDE), got {base!r}"
        )
    return sub_scenario_seed(base, CROWD_SUB_SCENARIOS.index((scenario, n_peds)), index)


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
