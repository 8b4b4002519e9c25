"""The policy wrappers: valid reference paths for mixed batches, finished envs held, the same
seed the same episodes, one outcome per episode, and the online crowd embedding equal to the
offline one of the same state."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from socialnav_lib.core import seeding
from socialnav_lib.core.seeding import rng, torch_generator
from socialnav_lib.demos.embedding_store import raw_crowd_states
from socialnav_lib.demos.reference_policies import StraightLine
from socialnav_lib.experiments import evaluation
from socialnav_lib.experiments.gfae_study import embed_records
from socialnav_lib.experiments.training import demo_trajectories
from socialnav_lib.methods.bc.model import BC, BCConfig, bc_pairs, train_bc
from socialnav_lib.methods.bc.policy import BCPlanConfig, BCPolicy
from socialnav_lib.methods.cnmp.model import CNMP, CNMPConfig
from socialnav_lib.methods.cnmp.policy import CNMPPlanConfig, CNMPPolicy
from socialnav_lib.methods.diffusion.model import DiffusionConfig, DiffusionPolicy
from socialnav_lib.methods.diffusion.policy import DiffusionPolicyWrapper
from socialnav_lib.methods.encoder import CrowdEncoder
from socialnav_lib.methods.gfae.model import GFAE, GFAEConfig
from socialnav_lib.methods.learning import Affine, init_weights_
from socialnav_lib.world import metrics, scenarios
from socialnav_lib.world.rollout import ReferencePath, observe, rollout
from socialnav_lib.world.sim import Simulator, WorldConfig

WORLD = WorldConfig()
N_MAX = WORLD.n_max
RAW_DIM = 2 * (N_MAX + 1)


def mixed_configs():
    """Three configurations with N = 4, 7 and 5 pedestrians (evaluation seed range)."""
    base = seeding.EVAL_SEED_BASE
    return [
        scenarios.make_config(s, n, scenarios.config_seed(s, n, 0, base), WORLD)
        for s, n in ((1, 4), (2, 7), (4, 5))
    ]


def tiny_gfae(seed: int = 0) -> GFAE:
    return GFAE(GFAEConfig(hidden=8, decoder_hidden=8), N_MAX + 1, torch_generator(seed, "gfae"))


def tiny_cnmp(z_dim: int, seed: int = 0) -> CNMP:
    model = CNMP(CNMPConfig(hidden=16), z_dim)
    return init_weights_(model, torch_generator(seed, "cnmp")).eval()


def tiny_bc(state_dim: int, seed: int = 0) -> BC:
    # small action scale: a random net then moves the robot by a few cm per step
    model = BC(
        BCConfig(hidden=16), state_dim, action_norm=Affine(torch.zeros(2), 0.01 * torch.ones(2))
    )
    return init_weights_(model, torch_generator(seed, "bc")).eval()


def tiny_diffusion(seed: int = 0) -> DiffusionPolicy:
    cfg = DiffusionConfig(down_dims=(8, 16), step_embed_dim=8)
    model = DiffusionPolicy(cfg, RAW_DIM + 2, act_norm=Affine(torch.zeros(2), 0.01 * torch.ones(2)))
    return init_weights_(model, torch_generator(seed, "diffusion")).eval()


def all_policies():
    gfae = tiny_gfae()
    ge, raw = CrowdEncoder(gfae, N_MAX), CrowdEncoder(None, N_MAX)
    d = gfae.cfg.embedding_dim
    return [
        CNMPPolicy("GE+CNMP", tiny_cnmp(d), ge),
        CNMPPolicy("CNMP (raw states)", tiny_cnmp(RAW_DIM), raw, CNMPPlanConfig(n_context=3)),
        BCPolicy("BC", tiny_bc(RAW_DIM + 2), raw, include_p=False, step_dt=WORLD.dt),
        BCPolicy("GE+BC", tiny_bc(d + 4), ge, include_p=True, step_dt=WORLD.dt),
        DiffusionPolicyWrapper("Diffusion Policy", tiny_diffusion(), raw, WORLD.dt, seed=3),
    ]


@pytest.fixture(scope="module")
def policies():
    return all_policies()


@pytest.mark.parametrize("k", range(5))
def test_reference_path_is_valid_for_mixed_batches_and_holds_finished_envs(policies, k):
    policy = policies[k]
    configs = mixed_configs()
    sim = Simulator(WORLD, configs)
    state = sim.reset()
    for _ in range(7):  # move the pedestrians away from their starts
        state = sim.step(state, np.tile([0.5, 0.0], (len(configs), 1)))
    active = np.array([True, False, True])
    policy.reset(configs, WORLD)
    obs = observe(state, active)
    ref = policy.plan(obs)
    assert isinstance(ref, ReferencePath) and ref.t.shape[0] == len(configs)
    assert ref.xy.shape == ref.t.shape + (2,) and ref.t.shape[1] >= 10
    assert np.isfinite(ref.t).all() and np.isfinite(ref.xy).all()
    assert np.all(np.diff(ref.t, axis=1) > 0) and np.all(ref.t[:, 0] > obs.t)
    # the finished env holds still, the others move away from the robot
    np.testing.assert_allclose(ref.xy[1], np.repeat(obs.robot_pose[1:2, :2], ref.t.shape[1], 0))
    moved = np.linalg.norm(ref.xy[[0, 2], -1] - obs.robot_pose[[0, 2], :2], axis=1)
    assert np.all(moved > 1e-4)
    # nothing to do when every env has finished (after a reset: a fresh plan)
    policy.reset(configs, WORLD)
    done = policy.plan(observe(state, np.zeros(3, dtype=bool)))
    np.testing.assert_allclose(done.xy, np.repeat(obs.robot_pose[:, None, :2], done.t.shape[1], 1))


def test_same_policy_and_seed_give_the_same_episodes(policies):
    configs = mixed_configs()
    for policy in policies:
        a = evaluation.evaluate(policy, WORLD, configs, time_limit=3.0, progress=False)
        b = evaluation.evaluate(policy, WORLD, configs, time_limit=3.0, progress=False)
        for ra, rb in zip(a, b, strict=True):
            assert ra.method == policy.name
            np.testing.assert_array_equal(ra.robot_pose, rb.robot_pose)
            np.testing.assert_array_equal(ra.ped_pos, rb.ped_pos)


def test_diffusion_noise_depends_on_the_seed():
    raw = CrowdEncoder(None, N_MAX)
    model = tiny_diffusion()
    configs = mixed_configs()[:1]
    runs = [
        evaluation.evaluate(
            DiffusionPolicyWrapper("DP", model, raw, WORLD.dt, seed=s),
            WORLD,
            configs,
            time_limit=2.0,
            progress=False,
        )[0].robot_pose
        for s in (0, 1)
    ]
    assert not np.array_equal(runs[0], runs[1])


def test_diffusion_wrapper_samples_every_action_horizon_calls():
    policy = all_policies()[-1]
    configs = mixed_configs()
    sim = Simulator(WORLD, configs)
    state = sim.reset()
    policy.reset(configs, WORLD)
    refs = []
    for _ in range(17):
        refs.append(policy.plan(observe(state, np.ones(3, dtype=bool))))
        state = sim.step(state, np.tile([0.5, 0.0], (3, 1)))
    fresh = [i for i in range(17) if i == 0 or refs[i] is not refs[i - 1]]
    assert fresh == [0, 8, 16]  # T_a = 8
    # the path covers the 15 predicted actions from now on and 1 s of extension
    assert refs[0].t.shape[1] == 15 + 10
    ms = evaluation.planning_latency(policy, WORLD, configs[0], n_calls=2, warmup=0)
    assert np.isfinite(ms) and ms > 0


@pytest.fixture(scope="module")
def straight_records():
    base = seeding.DEMO_SEED_BASE
    configs = [
        scenarios.make_config(s, n, scenarios.config_seed(s, n, i, base), WORLD)
        for s, n in ((1, 4), (2, 6), (3, 7), (4, 5))
        for i in range(3)
    ]
    return rollout(
        WORLD,
        configs,
        StraightLine(speed=0.7, times=np.linspace(0.1, 4.0, 40)),
        time_limit=40.0,
        progress=False,
    )


def test_every_episode_ends_in_exactly_one_of_success_or_timeout(straight_records):
    trajs = demo_trajectories(straight_records, raw_crowd_states(straight_records, N_MAX))
    states, actions = bc_pairs(trajs, include_p=False)
    model, _ = train_bc(
        BCConfig(hidden=32, epochs=15, lr=3e-3), states, actions, None, None, 0, False
    )
    policy = BCPolicy("BC", model, CrowdEncoder(None, N_MAX), False, WORLD.dt, BCPlanConfig())
    limit = 40.0
    records = evaluation.evaluate(policy, WORLD, mixed_configs(), time_limit=limit, progress=False)
    outcomes = []
    for rec in records:
        ok = metrics.success(rec)
        timeout = rec.t[-1] >= limit - 1e-9
        assert ok != timeout, (rec.scenario, rec.n_peds, rec.t[-1])
        outcomes.append(ok)
    assert any(outcomes), "a BC trained on straight lines should reach some goals"


def test_policy_embedding_equals_the_offline_embedding_of_the_same_state():
    gfae = tiny_gfae(seed=1)
    d = gfae.cfg.embedding_dim

    class Spy(CNMPPolicy):
        seen: list

        def plan(self, obs):
            ref = super().plan(obs)
            self.seen.append((obs.t, obs.active.copy(), self._z[:, -1].copy()))
            return ref

    spy = Spy("GE+CNMP", tiny_cnmp(d), CrowdEncoder(gfae, N_MAX))
    spy.seen = []
    records = rollout(WORLD, mixed_configs(), spy, time_limit=3.0, progress=False)
    offline = embed_records(gfae, records, N_MAX)  # the embeddings stage's z_t
    assert len(spy.seen) == 6  # plans at t = 0, 0.5, ..., 2.5 s
    for t, active, z in spy.seen:
        step = int(round(t / WORLD.dt))
        for b in np.flatnonzero(active):
            np.testing.assert_allclose(z[b], offline[b][step], rtol=0, atol=1e-6)


def test_crowd_encoder_with_nearest_sees_the_7_nearest_of_a_crowd_of_12():
    g = rng(5, "crowd of 12")
    robot = g.uniform((0, 0), (22, 10), size=(3, 2))
    peds = g.uniform((0, 0), (22, 10), size=(3, 12, 2))
    present = g.random((3, 12)) < 0.9
    near = np.argsort(np.linalg.norm(peds - robot[:, None], axis=-1) + 99 * ~present, axis=1)
    view = np.sort(near[:, :N_MAX], axis=1)  # the 7 nearest present, in index order
    nearest_peds = np.take_along_axis(peds, view[..., None], axis=1)
    nearest_present = np.take_along_axis(present, view, axis=1)
    for gfae in (None, tiny_gfae(seed=2)):
        seen = CrowdEncoder(gfae, N_MAX, nearest=True)(robot, peds, present)
        np.testing.assert_array_equal(
            seen, CrowdEncoder(gfae, N_MAX)(robot, nearest_peds, nearest_present)
        )
        few = peds[:, :5], present[:, :5]  # a crowd that fits: the same as without the option
        np.testing.assert_array_equal(
            CrowdEncoder(gfae, N_MAX, nearest=True)(robot, *few),
            CrowdEncoder(gfae, N_MAX)(robot, *few),
        )
    with pytest.raises(ValueError, match="n_max"):  # default: unchanged, too many slots raise
        CrowdEncoder(None, N_MAX)(robot, peds, present)


def test_cnmp_anchor_shifts_the_mean_path_to_start_at_the_robot():
    configs = mixed_configs()
    state = Simulator(WORLD, configs).reset()
    obs = observe(state, np.ones(3, dtype=bool))
    model, encoder = tiny_cnmp(RAW_DIM), CrowdEncoder(None, N_MAX)
    paths = {}
    for anchor in (True, False):
        policy = CNMPPolicy("CNMP", model, encoder, CNMPPlanConfig(anchor=anchor))
        policy.reset(configs, WORLD)
        paths[anchor] = policy.plan(obs).xy
    shift = paths[True] - paths[False]  # (B, K, 2): p_t - mu(t), the same at every k
    np.testing.assert_allclose(shift, np.repeat(shift[:, :1], shift.shape[1], 1), atol=1e-9)
    p = encoder.normalise(obs.robot_pose[:, :2])
    mu_t = model.predict(
        np.full((3, 1), obs.t),
        p[:, None],
        encoder(obs.robot_pose[:, :2], obs.ped_pos, obs.ped_mask)[:, None],
        encoder.normalise(obs.goal),
        np.full((3, 1), obs.t),
    )[0][:, 0].numpy()
    np.testing.assert_allclose(shift[:, 0], (p - mu_t) * encoder.scale, atol=1e-5)


def test_cnmp_plain_mean_hands_the_controller_exactly_mu_at_the_query_times():
    configs = mixed_configs()
    state = Simulator(WORLD, configs).reset()
    state = Simulator(WORLD, configs).step(state, np.zeros((3, 2)))  # t = 0.1 s, not 0
    obs = observe(state, np.ones(3, dtype=bool))
    model, encoder = tiny_cnmp(RAW_DIM), CrowdEncoder(None, N_MAX)
    cfg = CNMPPlanConfig(anchor=False, horizon=2.0, query_dt=0.1)
    policy = CNMPPolicy("CNMP", model, encoder, cfg)
    policy.reset(configs, WORLD)
    ref = policy.plan(obs)
    k = np.arange(1, cfg.n_queries + 1)
    np.testing.assert_allclose(ref.t, np.tile(obs.t + k * cfg.query_dt, (3, 1)), atol=1e-12)
    robot = obs.robot_pose[:, :2]
    mu, _ = model.predict(
        np.full((3, 1), obs.t),
        encoder.normalise(robot)[:, None],
        encoder(robot, obs.ped_pos, obs.ped_mask)[:, None],
        encoder.normalise(obs.goal),
        ref.t,
    )
    np.testing.assert_allclose(ref.xy, encoder.denormalise(mu.numpy()), rtol=0, atol=1e-5)
