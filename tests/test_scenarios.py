"""Scenarios: valid configs of the documented kinds, seeding, noise statistics, timing; the figure."""

from __future__ import annotations

from collections import Counter

import matplotlib.colors
import numpy as np
import pytest

from socialnav_lib.core import seeding
from socialnav_lib.figures import common, simulation
from socialnav_lib.world import scenarios
from socialnav_lib.world.paper_layouts import SIGMA
from socialnav_lib.world.records import EpisodeRecord
from socialnav_lib.world.sim import Kind, WorldConfig

WORLD = WorldConfig()
W, S, C, G = Kind.WALKING, Kind.STANDING, Kind.CONVERSATIONAL, Kind.WALKING_GROUP

# paper_layouts's docstring table: kind counts and group sizes per sub-scenario.
EXPECTED = {
    (1, 4): ({W: 2, S: 2}, []),
    (1, 5): ({W: 3, S: 2}, []),
    (1, 6): ({W: 3, S: 3}, []),
    (1, 7): ({W: 4, S: 3}, []),
    (2, 4): ({C: 2, W: 2}, [2]),
    (2, 5): ({C: 3, W: 2}, [3]),
    (2, 6): ({C: 3, W: 3}, [3]),
    (2, 7): ({C: 4, W: 3}, [4]),
    (3, 4): ({S: 1, G: 2, W: 1}, [2]),
    (3, 5): ({S: 1, G: 4}, [2, 2]),
    (3, 6): ({S: 1, G: 5}, [3, 2]),
    (3, 7): ({S: 1, G: 5, W: 1}, [3, 2]),
    (4, 4): ({C: 2, W: 2}, [2]),
    (4, 5): ({C: 3, W: 2}, [3]),
    (4, 6): ({C: 3, W: 3}, [3]),
    (4, 7): ({C: 4, W: 3}, [4]),
}

# crowd_layouts's docstring table (issue 14): kind counts, group sizes and roles.
EXPECTED_CROWDS = {
    (1, 8): ({W: 5, S: 3}, [], {"oncoming": 5, "standing right": 3}),
    (1, 10): ({W: 7, S: 3}, [], {"oncoming": 7, "standing right": 3}),
    (1, 12): ({W: 9, S: 3}, [], {"oncoming": 9, "standing right": 3}),
    (1, 20): ({W: 13, S: 7}, [], {"oncoming": 13, "standing right": 7}),
    (1, 30): ({W: 15, S: 15}, [], {"oncoming": 15, "standing right": 15}),
    (2, 8): ({C: 4, W: 4}, [4], {"conversational group": 4, "oncoming": 2, "crossing": 2}),
    (2, 10): ({C: 4, W: 6}, [4], {"conversational group": 4, "oncoming": 3, "crossing": 3}),
    (2, 12): ({C: 4, W: 8}, [4], {"conversational group": 4, "oncoming": 3, "crossing": 5}),
    (2, 20): ({C: 8, W: 12}, [4, 4], {"conversational group": 8, "oncoming": 4, "crossing": 8}),
    (2, 30): (
        {C: 20, W: 10},
        [4, 4, 4, 4, 4],
        {"conversational group": 20, "oncoming": 3, "crossing": 7},
    ),
    (3, 8): (
        {S: 1, G: 6, W: 1},
        [4, 2],
        {"standing left": 1, "crossing group": 4, "oncoming group": 2, "oncoming": 1},
    ),
    (3, 10): (
        {S: 1, G: 8, W: 1},
        [6, 2],
        {"standing left": 1, "crossing group": 6, "oncoming group": 2, "oncoming": 1},
    ),
    (3, 12): (
        {S: 1, G: 10, W: 1},
        [8, 2],
        {"standing left": 1, "crossing group": 8, "oncoming group": 2, "oncoming": 1},
    ),
    (3, 20): (
        {S: 3, G: 13, W: 4},
        [8, 2, 3],
        {"standing left": 3, "crossing group": 8, "oncoming group": 5, "oncoming": 4},
    ),
    (3, 30): (
        {S: 9, G: 17, W: 4},
        [8, 2, 3, 2, 2],
        {"standing left": 9, "crossing group": 12, "oncoming group": 5, "oncoming": 4},
    ),
    (4, 8): ({C: 4, W: 4}, [4], {"conversational group left": 4, "slow ahead": 4}),
    (4, 10): ({C: 4, W: 6}, [4], {"conversational group left": 4, "slow ahead": 6}),
    (4, 12): ({C: 4, W: 8}, [4], {"conversational group left": 4, "slow ahead": 8}),
    (4, 20): ({C: 8, W: 12}, [4, 4], {"conversational group left": 8, "slow ahead": 12}),
    (4, 30): ({C: 16, W: 14}, [4] * 4, {"conversational group left": 16, "slow ahead": 14}),
}
CROWD_WORLD = WorldConfig(n_max=scenarios.CROWD_N_MAX)

# SHA-256 of generate(base, 2, WorldConfig()) for the demonstration, Table I and validation
# bases, computed before the crowd sub-scenarios were added: N = 4..7 must stay bit-identical.
PAPER_FINGERPRINTS = {
    seeding.DEMO_SEED_BASE: "bd573ee24951e947e7f0ba04914277cc733767ff9afeff00721c2beec91e7641",
    seeding.EVAL_SEED_BASE: "11c312b15049a1ecb24b4396f87c98b82e71309afca90668e067e2cd1051aa0e",
    seeding.VALIDATION_SEED_BASE: (
        "18ba77a0a4dbe31ba642ee7070c9d9bd7e155750e5890571f5c70daad2d55f76"
    ),
}
CONFIG_FIELDS = ("ped_kind", "ped_start", "ped_goal", "ped_speed", "ped_group", "robot_start")


def test_sub_scenarios_cover_the_paper():
    assert scenarios.SUB_SCENARIOS == [(s, n) for s in (1, 2, 3, 4) for n in (4, 5, 6, 7)]
    assert set(EXPECTED) == set(scenarios.SUB_SCENARIOS)


@pytest.mark.parametrize(("scenario", "n"), scenarios.SUB_SCENARIOS)
def test_config_is_valid_with_documented_kinds(scenario, n):
    c = scenarios.make_config(scenario, n, seed=3)
    c.validate(WORLD)
    assert c.n_peds == n and c.scenario == scenario and c.seed == 3
    kinds, sizes = EXPECTED[(scenario, n)]
    assert Counter(Kind(k) for k in c.ped_kind) == kinds
    groups = [g for g in dict.fromkeys(c.ped_group.tolist()) if g >= 0]
    assert [int(np.sum(c.ped_group == g)) for g in groups] == sizes
    static = np.isin(c.ped_kind, [S, C])
    assert np.all(c.ped_speed[static] == 0.0) and np.all(c.ped_goal[static] == c.ped_start[static])
    assert np.all(c.ped_speed[~static] >= 0.3)
    np.testing.assert_allclose(c.robot_start, (2.0, 5.0))
    np.testing.assert_allclose(c.robot_goal, (20.0, 5.0))
    for g in groups:  # a walking group shares one speed
        assert np.ptp(c.ped_speed[c.ped_group == g]) == 0.0


def _kinds_and_groups(c):
    """Kind counts and group sizes in order of first appearance of configuration ``c``."""
    groups = [g for g in dict.fromkeys(c.ped_group.tolist()) if g >= 0]
    return Counter(Kind(k) for k in c.ped_kind), [int(np.sum(c.ped_group == g)) for g in groups]


@pytest.mark.parametrize(("scenario", "n"), scenarios.CROWD_SUB_SCENARIOS)
def test_crowd_config_has_exactly_n_people_of_the_documented_roles(scenario, n):
    kinds, sizes, roles = EXPECTED_CROWDS[(scenario, n)]
    nominal = scenarios.nominal_layout(scenario, n)
    assert Counter(p.role for p in nominal) == roles
    for i in range(3):
        seed = scenarios.crowd_config_seed(scenario, n, i)
        c = scenarios.make_config(scenario, n, seed)
        c.validate(CROWD_WORLD)
        assert (c.scenario, c.n_peds, c.seed) == (scenario, n, seed)
        assert _kinds_and_groups(c) == (kinds, sizes)
        np.testing.assert_array_equal(c.ped_kind, [p.kind for p in nominal])
        np.testing.assert_array_equal(c.ped_group, [p.group for p in nominal])
        again = scenarios.make_config(scenario, n, seed, CROWD_WORLD)
        for name in CONFIG_FIELDS:
            np.testing.assert_array_equal(getattr(again, name), getattr(c, name))


def test_crowds_of_n_up_to_12_extend_the_n_7_layout():
    for s in scenarios.SCENARIOS:
        if s == 3:  # its crossing group grows instead
            continue
        seven = scenarios.nominal_layout(s, 7)
        for n in scenarios.CROWD_N:
            assert scenarios.nominal_layout(s, n)[:7] == seven


def test_crowd_seeds_lie_in_their_own_range():
    last = seeding.SEEDS_PER_SUB_SCENARIO - 1
    seeds = {
        scenarios.crowd_config_seed(s, n, i)
        for s, n in scenarios.CROWD_SUB_SCENARIOS
        for i in (0, 1, last)
    }
    assert len(seeds) == 3 * len(scenarios.CROWD_SUB_SCENARIOS) == 60
    highest_paper_seed = scenarios.config_seed(4, 7, last, seeding.VALIDATION_SEED_BASE)
    assert min(seeds) == seeding.CROWD_SEED_BASE > highest_paper_seed
    assert max(seeds) < seeding.CROWD_SEED_BASE + 20 * seeding.SEEDS_PER_SUB_SCENARIO
    configs = scenarios.generate_crowds(per_sub_scenario=1)
    assert [(c.scenario, c.n_peds) for c in configs] == list(scenarios.CROWD_SUB_SCENARIOS)
    assert configs[0].seed == seeding.CROWD_SEED_BASE
    paths, _ = scenarios.preview_paths(configs, CROWD_WORLD, duration=1.0)  # one simulator
    assert [p.shape[1] for p in paths] == [n for _, n in scenarios.CROWD_SUB_SCENARIOS]


def test_paper_sub_scenarios_are_unchanged_by_the_crowds():
    import hashlib

    assert len(scenarios.SUB_SCENARIOS) == 16
    for base, expected in PAPER_FINGERPRINTS.items():
        h = hashlib.sha256()
        for c in scenarios.generate(base, 2, WorldConfig()):
            for name in CONFIG_FIELDS + ("robot_goal",):
                h.update(np.ascontiguousarray(getattr(c, name)).tobytes())
            h.update(str((c.scenario, c.n_peds, c.seed)).encode())
        assert h.hexdigest() == expected, base


def test_same_seed_same_config_other_seed_differs():
    a, b = scenarios.make_config(2, 6, 11), scenarios.make_config(2, 6, 11)
    for name in ("ped_kind", "ped_start", "ped_goal", "ped_speed", "ped_group", "robot_start"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    c = scenarios.make_config(2, 6, 12)
    assert not np.allclose(a.ped_start, c.ped_start)
    assert not np.allclose(a.ped_speed, c.ped_speed)


@pytest.mark.parametrize("crowds", [False, True])
def test_noise_is_gaussian_with_sigma_0_2(crowds):
    residuals = []
    for s, n in scenarios.CROWD_SUB_SCENARIOS if crowds else scenarios.SUB_SCENARIOS:
        nominal = scenarios.nominal_layout(s, n)
        start = np.array([p.start for p in nominal])
        goal = np.array([p.goal for p in nominal])
        moving = np.array([p.kind in (W, G) for p in nominal])
        for i in range(40):
            if crowds:  # the redraws of dense layouts must not shrink the noise
                seed = scenarios.crowd_config_seed(s, n, i)
            else:
                seed = scenarios.config_seed(s, n, i, seeding.EVAL_SEED_BASE)
            c = scenarios.make_config(s, n, seed)
            residuals += [c.ped_start - start, (c.ped_goal - goal)[moving]]
    r = np.concatenate(residuals)  # (K, 2), K ~ 5000 (paper), ~ 20000 (crowds)
    assert r.shape[0] > 4000
    np.testing.assert_allclose(r.std(axis=0), SIGMA, rtol=0.05)
    np.testing.assert_allclose(r.mean(axis=0), 0.0, atol=0.015)


def test_seed_ranges_are_disjoint():
    def seeds(base, per=10):
        return {
            scenarios.config_seed(s, n, i, base)
            for s, n in scenarios.SUB_SCENARIOS
            for i in range(per)
        }

    demo, evaluation = seeds(seeding.DEMO_SEED_BASE), seeds(seeding.EVAL_SEED_BASE)
    assert len(demo) == len(evaluation) == 160
    assert demo.isdisjoint(evaluation)
    last = seeding.SEEDS_PER_SUB_SCENARIO - 1  # even the largest index stays below EVAL
    assert max(seeds(seeding.DEMO_SEED_BASE, 1) | {scenarios.config_seed(4, 7, last, 0)}) < (
        seeding.EVAL_SEED_BASE
    )
    configs = scenarios.generate(seeding.DEMO_SEED_BASE, per_sub_scenario=2)
    assert [(c.scenario, c.n_peds) for c in configs] == [
        sn for sn in scenarios.SUB_SCENARIOS for _ in range(2)
    ]
    assert [c.seed for c in configs[:2]] == [0, 1]


def test_scenario_4_walkers_are_slower_than_the_robot_and_ahead():
    for n in scenarios.N_RANGE:
        for seed in range(20):
            c = scenarios.make_config(4, n, seed)
            walking = c.ped_kind == W
            assert np.all(c.ped_speed[walking] < 0.6)
            assert np.all(c.ped_speed[walking] >= 0.3)
            assert np.all(c.ped_goal[walking, 0] > c.ped_start[walking, 0] + 5)  # going +x
            assert np.all(c.ped_start[walking, 0] > c.robot_start[0] + 2)  # ahead


def test_nobody_overlaps_at_placement():
    r = WORLD.ped_radius
    for s, n in scenarios.SUB_SCENARIOS + list(scenarios.CROWD_SUB_SCENARIOS):
        for seed in range(25 if n <= 7 else 5):
            c = scenarios.make_config(s, n, seed)
            for pts in (c.ped_start, c.ped_goal):
                gaps = np.linalg.norm(pts[:, None] - pts[None], axis=-1) + 9 * np.eye(n)
                assert gaps.min() >= 2 * r
            everyone = np.concatenate([c.ped_start, c.ped_goal])
            for robot in (c.robot_start, c.robot_goal):
                assert np.linalg.norm(everyone - robot, axis=1).min() >= r + WORLD.robot_radius


def test_walkers_meet_a_straight_robot_mid_route():
    configs = [scenarios.make_config(s, n, 0) for s, n in scenarios.SUB_SCENARIOS]
    paths, robot = scenarios.preview_paths(configs, WORLD, duration=35.0, robot_speed=0.6)
    for c, ped, rob in zip(configs, paths, robot, strict=True):
        d = np.linalg.norm(ped - rob[:, None], axis=-1)  # (T, N)
        closest = d.argmin(axis=0)
        x_at = rob[closest, 0]
        moving = np.isin(c.ped_kind, [W, G])
        near = 1.8 if c.scenario == 4 else 2.2  # slow walkers are pushed aside by the robot
        assert np.all(d.min(axis=0)[moving] < near), (c.scenario, c.n_peds, d.min(axis=0))
        assert np.all((x_at[moving] > 4.0) & (x_at[moving] < 16.0)), (c.scenario, c.n_peds, x_at)


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="scenario"):
        scenarios.make_config(5, 4, 0)
    supported = r"n_peds: expected one of \(4, 5, 6, 7, 8, 10, 12, 20, 30\)"
    for n in (3, 9, 11, 31):
        with pytest.raises(ValueError, match=supported):
            scenarios.make_config(1, n, 0)
    with pytest.raises(ValueError, match="world.n_max"):
        scenarios.make_config(1, 12, 0, WorldConfig())
    with pytest.raises(ValueError, match="n_peds"):  # the paper's seed ranges hold N = 4..7 only
        scenarios.config_seed(1, 8, 0, seeding.DEMO_SEED_BASE)
    with pytest.raises(ValueError, match="n_peds"):
        scenarios.crowd_config_seed(1, 7, 0)
    with pytest.raises(ValueError, match="seed"):
        scenarios.make_config(1, 4, -1)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"seed": "7"}, "seed"),
        ({"seed": 7.0}, "seed"),
        ({"seed": True}, "seed"),
        ({"n_peds": 4.0}, "n_peds"),
        ({"scenario": "1"}, "scenario"),
    ],
)
def test_make_config_names_a_parameter_of_the_wrong_type(kwargs, name):
    args = {"scenario": 1, "n_peds": 4, "seed": 0, **kwargs}
    with pytest.raises(TypeError, match=rf"^{name}: expected an int"):
        scenarios.make_config(**args)


def test_scenario_labels_are_known_to_the_simulator():
    from socialnav_lib.world.sim.state import REAL_WORLD_SCENARIO, SCENARIO_LABELS

    assert set(scenarios.SCENARIOS) | {REAL_WORLD_SCENARIO} == set(SCENARIO_LABELS)
    with pytest.raises(ValueError, match="index"):
        scenarios.config_seed(1, 4, seeding.SEEDS_PER_SUB_SCENARIO, 0)


def test_plot_scenarios_writes_png(tmp_path):
    configs = {s: scenarios.make_config(s, 4, 0) for s in scenarios.SCENARIOS}
    paths, _ = scenarios.preview_paths(list(configs.values()), WORLD, duration=2.0)
    out = simulation.plot_scenarios(
        WORLD, configs, dict(zip(configs, paths, strict=True)), tmp_path / "s.png"
    )
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["s.png"]  # no temp file left


def test_validation_table_i_and_demonstration_configurations_share_no_seed():
    from socialnav_lib.experiments.evaluation import eval_configs
    from socialnav_lib.experiments.profiles import get_profile

    for name in ("smoke", "default"):
        p = get_profile(name)
        demo = {
            scenarios.config_seed(s, n, i, p.demos.seed_base)
            for s, n in p.demos.sub_scenarios
            for i in range(p.demos.per_sub_scenario)
        }
        table_i = {c.seed for c in eval_configs(p.eval)}
        validation = {c.seed for c in eval_configs(p.choices.eval)}
        assert len(table_i) == p.eval.episodes_per_run
        assert len(validation) == p.choices.eval.episodes_per_run
        assert demo.isdisjoint(table_i) and demo.isdisjoint(validation)
        assert table_i.isdisjoint(validation)
    # whole ranges, not only the configurations drawn: Table I's largest seed lies below the
    # validation range
    last = seeding.SEEDS_PER_SUB_SCENARIO - 1
    assert scenarios.config_seed(4, 7, last, seeding.EVAL_SEED_BASE) < (
        seeding.VALIDATION_SEED_BASE
    )


def _drawn_figure(monkeypatch):
    """Make ``common.save_figure`` keep the figure it is given (returned list) instead of saving."""
    figures = []
    monkeypatch.setattr(common, "save_figure", lambda fig, path: figures.append(fig) or path)
    return figures


def _panel_titles(fig):
    return [ax.get_title() for ax in fig.axes if ax.axison]


def test_a_fifth_scenario_gets_its_own_panel_in_the_scenario_grids(monkeypatch, tmp_path):
    figures = _drawn_figure(monkeypatch)
    base = scenarios.make_config(1, 4, 0)
    configs = {s: base for s in range(1, 6)}  # five scenarios (the fifth drawn like the first)
    paths = {s: np.repeat(base.ped_start[None], 3, axis=0) for s in configs}  # (T, N, 2)
    simulation.plot_scenarios(WORLD, configs, paths, tmp_path / "s.png")
    titles = _panel_titles(figures[-1])
    assert len(titles) == 5 and titles[-1].startswith("Scenario 5"), titles
    records = [
        EpisodeRecord(
            t=np.array([0.0, 0.1]),
            robot_pose=np.zeros((2, 3)) + [2.0, 5.0, 0.0],
            robot_vel=np.zeros((2, 2)),
            ped_pos=np.zeros((2, 1, 2)) + 9.0,
            ped_vel=np.zeros((2, 1, 2)),
            ped_present=np.ones((2, 1), dtype=bool),
            ped_kind=np.zeros(1, dtype=int),
            robot_goal=np.array([20.0, 5.0]),
            scenario=s,
            n_peds=1,
            seed=0,
            method="demonstrator",
        )
        for s in range(5)  # labels 0..4: five panels
    ]
    simulation.plot_demonstrations(WORLD, records, tmp_path / "d.png")
    assert len(_panel_titles(figures[-1])) == 5
    with pytest.raises(ValueError, match="n_panels"):
        simulation.plot_demonstrations(WORLD, [], tmp_path / "none.png")


def test_the_demonstrations_draw_the_robot_in_one_colour_no_pedestrian_kind_has(
    monkeypatch, tmp_path
):
    figures = _drawn_figure(monkeypatch)
    records = [
        EpisodeRecord(
            t=np.array([0.0, 0.1]),
            robot_pose=np.array([[2.0, 5.0, 0.0], [3.0, 5.0, 0.0]]),
            robot_vel=np.zeros((2, 2)),
            ped_pos=np.zeros((2, n, 2)) + 9.0,
            ped_vel=np.zeros((2, n, 2)),
            ped_present=np.ones((2, n), dtype=bool),
            ped_kind=np.zeros(n, dtype=int),
            robot_goal=np.array([20.0, 5.0]),
            scenario=1,
            n_peds=n,
            seed=0,
            method="demonstrator",
        )
        for n in (4, 5, 6, 7)
    ]
    simulation.plot_demonstrations(WORLD, records, tmp_path / "d.png")
    (fig,) = figures
    to_rgb = matplotlib.colors.to_rgb
    kind_colours = {to_rgb(c) for c, _ in common.KIND_STYLE.values()}
    robot = [line for line in fig.axes[0].lines if len(line.get_xdata()) == 2]
    assert len(robot) == 4 and {to_rgb(line.get_color()) for line in robot} == {
        to_rgb(simulation.ROBOT_COLOUR)
    }
    assert to_rgb(simulation.ROBOT_COLOUR) not in kind_colours
    assert len({line.get_linestyle() for line in robot}) == 4  # N told apart by the line style
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "robot, N = 4" in labels and "pedestrian: walking" in labels
