"""Kernel regression, the non-parametric reference: with tiny bandwidths it returns a training
demonstration's own future, the same-N restriction (and its fallback), its bandwidths checked,
and the family through training, a checkpoint, closed-loop evaluation and the forecast."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from socialnav_lib.core.seeding import EVAL_SEED_BASE
from socialnav_lib.experiments import training
from socialnav_lib.experiments.evaluation import evaluate
from socialnav_lib.methods.encoder import CrowdEncoder
from socialnav_lib.methods.kernel import model as kernel
from socialnav_lib.methods.kernel.model import (
    BANDWIDTH_CANDIDATES,
    KernelConfig,
    KernelPlanConfig,
    KernelPredictor,
    KernelRegression,
)
from socialnav_lib.methods.kernel.policy import KernelPolicy
from socialnav_lib.methods.learning import Trajectories
from socialnav_lib.methods.policy import PlanConfigs, load_model, make_policy
from socialnav_lib.methods.registry import FAMILIES
from socialnav_lib.methods.table import METHODS
from socialnav_lib.world.scenarios import config_seed, make_config
from socialnav_lib.world.sim import WorldConfig

WORLD = WorldConfig()
N_MAX = WORLD.n_max
SCALE = 11.0
"""The normalised frame's metres per unit (``graphs.SIM_SCALE``)."""
TINY = KernelPlanConfig(time_bandwidth=1e-4, robot_bandwidth=1e-4, crowd_bandwidth=1e-4)
"""Bandwidths so small that only a query's own point has weight."""
HUGE = KernelPlanConfig(time_bandwidth=1e6, robot_bandwidth=1e6, crowd_bandwidth=1e6)
"""Bandwidths so large that every candidate point has the same weight."""
OFFSETS = (0.0, 0.1, 0.25, 1.0, 10.0)
"""Seconds ahead: now, on a step, between steps, later, beyond the demonstration's end."""


def toy_demo(n_peds: int, lane: float, speed: float = 0.02, T: int = 40):
    """A drive along x at ``speed`` per 0.1 s step in lane y = ``lane`` (normalised frame),
    ``n_peds`` pedestrians walking along x: t (T,), p (T, 2), raw state z (T, 2 (N_max + 1))."""
    t = 0.1 * np.arange(T)
    p = np.stack([0.2 + speed * np.arange(T), np.full(T, lane)], axis=1)
    peds = np.zeros((T, N_MAX, 2))
    peds[:, :n_peds, 0] = 0.9 - 0.01 * np.arange(T)[:, None]
    peds[:, :n_peds, 1] = 0.3 + 0.05 * np.arange(n_peds)
    return t, p, np.concatenate([p, peds.reshape(T, -1)], axis=1)


def toy_trajectories(*demos) -> Trajectories:
    t, p, z = zip(*demos, strict=True)
    return Trajectories(t=t, p=p, z=z, g=np.stack([q[-1] for q in p]))


def own_future(t: np.ndarray, p: np.ndarray, k: int, offsets=OFFSETS) -> np.ndarray:
    """(Q, 2): demonstration (t, p) at t_k + tau, linear in time, held after its end."""
    when = t[k] + np.asarray(offsets)
    return np.stack([np.interp(when, t, p[:, c]) for c in range(2)], axis=1)


def predict(trajs: Trajectories, i: int, k: int, plan: KernelPlanConfig) -> np.ndarray:
    """(Q, 2): the prediction at :data:`OFFSETS` conditioned on demonstration i's step k."""
    model = KernelRegression.from_trajectories(KernelConfig(stride=2), trajs)
    predictor = KernelPredictor(model, OFFSETS)
    t, p, z = trajs.t[i][k : k + 1], trajs.p[i][k : k + 1], trajs.z[i][k : k + 1]
    return predictor.predict(t, p, z, plan, SCALE)[0]


def test_tiny_bandwidths_return_the_demonstrations_own_future():
    demos = [toy_demo(4, 0.3), toy_demo(4, 0.35, speed=0.03), toy_demo(5, 0.4), toy_demo(6, 0.5)]
    trajs = toy_trajectories(*demos)
    for i, k in ((0, 10), (1, 10), (1, 20), (3, 0)):  # candidate steps (stride 2)
        t, p, _ = demos[i]
        expected = own_future(t, p, k)
        got = predict(trajs, i, k, TINY)
        np.testing.assert_allclose(got, expected, rtol=1e-6)
        np.testing.assert_allclose(got[0], p[k], rtol=1e-6)  # tau = 0: the current position
        np.testing.assert_allclose(got[-1], p[-1], rtol=1e-6)  # held at the end


def test_demonstrations_of_another_n_get_no_weight_and_none_alike_falls_back_to_all():
    a, b = toy_demo(4, 0.3), toy_demo(5, 0.3, speed=0.03)  # same lane and first 4 pedestrians
    both = toy_trajectories(a, b)
    plan = KernelPlanConfig(time_bandwidth=3.0, robot_bandwidth=5.0, crowd_bandwidth=5.0)
    for i, alone in ((0, toy_trajectories(a)), (1, toy_trajectories(b))):
        np.testing.assert_allclose(predict(both, i, 10, plan), predict(alone, 0, 10, plan))
    assert not np.allclose(predict(both, 0, 10, plan), predict(both, 1, 10, plan))
    # N = 6: no demonstration has it, every point counts (huge bandwidths: the plain mean)
    model = KernelRegression.from_trajectories(KernelConfig(stride=2), both)
    predictor = KernelPredictor(model, OFFSETS)
    t, p, z = toy_demo(6, 0.3)
    got = predictor.predict(t[10:11], p[10:11], z[10:11], HUGE, SCALE)[0]
    futures = [own_future(d[0], d[1], k) for d in (a, b) for k in range(0, 40, 2)]
    np.testing.assert_allclose(got, np.mean(futures, axis=0), rtol=1e-6)


def test_leaving_out_the_negligible_points_changes_nothing(monkeypatch):
    demos = [toy_demo(4, 0.3 + 0.01 * i, speed=0.02 + 0.002 * i) for i in range(5)]
    trajs = toy_trajectories(*demos)
    plan = KernelPlanConfig(time_bandwidth=0.3, robot_bandwidth=0.1, crowd_bandwidth=0.1)
    cut = [predict(trajs, 2, k, plan) for k in (0, 10, 30)]
    monkeypatch.setattr(kernel, "NEGLIGIBLE", math.inf)  # every point in the sum
    np.testing.assert_allclose(cut, [predict(trajs, 2, k, plan) for k in (0, 10, 30)], rtol=1e-12)


def test_a_batch_of_queries_of_mixed_crowd_sizes_is_each_query_alone():
    demos = [toy_demo(4, 0.3), toy_demo(5, 0.35, speed=0.03), toy_demo(4, 0.4, speed=0.025)]
    model = KernelRegression.from_trajectories(KernelConfig(stride=2), toy_trajectories(*demos))
    predictor = KernelPredictor(model, OFFSETS)
    plan = KernelPlanConfig(time_bandwidth=0.5, robot_bandwidth=0.3, crowd_bandwidth=0.4)
    queries = [(0, 3), (1, 7), (2, 20), (1, 31), (0, 12)]  # N = 4, 5, 4, 5, 4: grouped by N
    t, p, z = (np.stack([demos[i][c][k] for i, k in queries]) for c in range(3))
    t6, p6, z6 = toy_demo(6, 0.33)  # N = 6: no demonstration has it (the fallback)
    t, p, z = np.r_[t, t6[5]], np.vstack([p, p6[5]]), np.vstack([z, z6[5]])
    alone = [
        predictor.predict(t[b : b + 1], p[b : b + 1], z[b : b + 1], plan, SCALE)[0]
        for b in range(6)
    ]
    np.testing.assert_allclose(predictor.predict(t, p, z, plan, SCALE), alone, rtol=1e-12)
    assert not np.allclose(alone[0], alone[1])


def test_only_raw_crowd_states_are_accepted():
    t, p, z = toy_demo(4, 0.3)
    embedding = z.copy()
    embedding[:, :2] += 0.5  # e.g. a GFAE embedding: the robot position is not its first slot
    with pytest.raises(ValueError, match=r"trajectories\.z\[0\]: expected the raw"):
        KernelRegression.from_trajectories(KernelConfig(), toy_trajectories((t, p, embedding)))


@pytest.mark.parametrize(
    "name", ["time_bandwidth", "robot_bandwidth", "crowd_bandwidth", "replan_period", "query_dt"]
)
@pytest.mark.parametrize("value", [0.0, -0.3, math.nan, math.inf])
def test_plan_config_rejects_bad_bandwidths_naming_the_field(name, value):
    with pytest.raises(ValueError, match=rf"KernelPlanConfig\.{name}"):
        KernelPlanConfig(**{name: value})


def test_plan_config_and_config_check_the_rest():
    with pytest.raises(ValueError, match=r"KernelPlanConfig\.horizon"):
        KernelPlanConfig(horizon=0.05)
    with pytest.raises(ValueError, match=r"KernelPlanConfig\.robot_bandwidth: expected a number"):
        KernelPlanConfig(robot_bandwidth="0.3")
    with pytest.raises(ValueError, match=r"KernelConfig\.stride"):
        KernelConfig(stride=0)
    assert KernelPlanConfig().n_queries == 30
    assert 6 <= len(BANDWIDTH_CANDIDATES) <= 9 and len(set(BANDWIDTH_CANDIDATES)) == len(
        BANDWIDTH_CANDIDATES
    )
    assert len({c.label for c in BANDWIDTH_CANDIDATES}) == len(BANDWIDTH_CANDIDATES)


# --- the family through training, a checkpoint, closed-loop evaluation and the forecast ------


@pytest.fixture(scope="module")
def trained(project):
    """The tiny project's Kernel regression trained (stored) through ``training``'s job."""
    out, dataset = project
    jobs = training.training_jobs(
        out, 1, {"kernel": KernelConfig()}, methods=("Kernel regression",)
    )
    (result,) = training.run_training(jobs, workers=0, progress=False)
    return out, dataset, result


def test_the_family_trains_loads_and_drives_through_the_registry(trained):
    out, dataset, result = trained
    assert METHODS["Kernel regression"].family == "kernel" and result["family"] == "kernel"
    model, info = load_model(result["artefact"])
    n_train = len(dataset.split["train"])
    assert isinstance(model, KernelRegression) and info["parameter_count"] == 0
    assert (info["n_demos"], info["z_dim"]) == (n_train, 2 * (N_MAX + 1))
    assert info["history"]["step"] == [0] and math.isnan(info["history"]["val_loss"][0])
    plan = KernelPlanConfig(robot_bandwidth=0.6)
    policy = make_policy(result["artefact"], None, PlanConfigs(kernel=plan))
    assert isinstance(policy, KernelPolicy) and policy.cfg == plan
    assert policy.name == "Kernel regression"
    config = make_config(1, 4, config_seed(1, 4, 0, EVAL_SEED_BASE), WORLD)
    (record,) = evaluate(policy, WORLD, [config], time_limit=25.0, progress=False)
    assert record.method == "Kernel regression" and record.n_peds == 4
    # the only N = 4 demonstration drives 20 s and stops: the robot follows it and holds there
    (demo,) = [dataset.records[i] for i in dataset.split["train"] if dataset.records[i].n_peds == 4]
    assert np.linalg.norm(record.robot_pose[-1, :2] - demo.robot_pose[-1, :2]) < 1.0


def test_the_forecast_returns_a_training_demonstrations_own_future(trained):
    out, dataset, result = trained
    model, info = load_model(result["artefact"])
    encoder = CrowdEncoder(None, info["n_max"], info["centre"], info["scale"])
    records = dataset.with_hold(result["hold"])
    for i in dataset.split["train"]:
        record = records[i]
        starts = np.array([0, 10, 50])
        context = SimpleNamespace(record=record, starts=starts, offsets=np.array(OFFSETS))
        xy = FAMILIES["kernel"].forecast(model, encoder, info, TINY, context)
        assert xy.shape == (len(starts), len(OFFSETS), 2)
        expected = [own_future(record.t, record.robot_pose[:, :2], k) for k in starts]
        np.testing.assert_allclose(xy, expected, rtol=1e-6)
