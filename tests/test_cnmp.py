"""GE+CNMP: aggregation invariants, task sampling, loss parity, learning a toy family, ablations."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from socialnav_lib.core.seeding import torch_generator
from socialnav_lib.methods.cnmp.model import (
    CNMP,
    CNMPConfig,
    _head,
    cnmp_loss,
    sample_tasks,
    train_cnmp,
)
from socialnav_lib.methods.learning import Trajectories, init_weights_

torch.set_num_threads(1)  # tiny models: threads only add contention on a shared 2-core machine

TINY = CNMPConfig(hidden=32, n_max_obs=4, n_targets=8, batch_size=8, iterations=20, eval_every=10)


def toy_family(n: int = 4, z_dim: int = 3) -> Trajectories:
    """n smooth curves from (-0.8, 0) to goals (0.8, y_i), bending alternately up and down."""
    t = np.linspace(0.0, 30.0, 61)
    s = t / 30.0
    ps, zs, gs = [], [], []
    for i, y in enumerate(np.linspace(-0.6, 0.6, n)):
        start, goal = np.array([-0.8, 0.0]), np.array([0.8, y])
        p = start + (goal - start) * (3 * s**2 - 2 * s**3)[:, None]
        p[:, 1] += 0.3 * (-1) ** i * np.sin(np.pi * s)
        z = np.stack([np.sin(2 * np.pi * s + i), np.cos(2 * np.pi * s + i), y * s], 1)
        ps.append(p)
        zs.append(np.tile(z, (1, z_dim // 3 + 1))[:, :z_dim])
        gs.append(goal)
    return Trajectories(t=[t] * n, p=ps, z=zs, g=np.array(gs))


def random_model(z_dim: int = 3) -> CNMP:
    return init_weights_(CNMP(TINY, z_dim), torch_generator(0, "test")).eval()


def random_obs(b: int, n: int, z_dim: int = 3):
    g = torch_generator(1, "obs")
    return (
        torch.rand(b, n, generator=g) * 30,
        torch.randn(b, n, 2, generator=g),
        torch.randn(b, n, z_dim, generator=g),
        torch.randn(b, 2, generator=g),
    )


def test_aggregation_does_not_depend_on_observation_order():
    model = random_model()
    t, p, z, g = random_obs(3, 5)
    mask = torch.ones(3, 5, dtype=torch.bool)
    q = torch.linspace(0, 30, 7).expand(3, 7)
    perm = torch.tensor([3, 0, 4, 1, 2])
    with torch.no_grad():
        r1 = model.encode(t, p, z, g, mask)
        r2 = model.encode(t[:, perm], p[:, perm], z[:, perm], g, mask)
        out1, out2 = (
            model(t, p, z, g, mask, q),
            model(t[:, perm], p[:, perm], z[:, perm], g, mask, q),
        )
    torch.testing.assert_close(r1, r2, atol=1e-6, rtol=0)
    for a, b in zip(out1, out2, strict=True):
        torch.testing.assert_close(a, b, atol=1e-6, rtol=0)


def test_masked_padding_observations_change_nothing():
    model = random_model()
    t, p, z, g = random_obs(2, 6)
    mask = torch.tensor([[1, 1, 1, 0, 0, 0], [1, 0, 0, 0, 0, 0]], dtype=torch.bool)
    q = torch.linspace(0, 30, 5).expand(2, 5)
    with torch.no_grad():
        garbage = (t + 100 * ~mask, p + 50 * (~mask)[..., None], z - 9 * (~mask)[..., None])
        r1, r2 = model.encode(t, p, z, g, mask), model.encode(*garbage, g, mask)
        r_short = model.encode(t[1:, :1], p[1:, :1], z[1:, :1], g[1:], mask[1:, :1])
    torch.testing.assert_close(r1, r2, atol=1e-6, rtol=0)
    torch.testing.assert_close(r1[1:], r_short, atol=1e-6, rtol=0)
    mean1, std1 = model.predict(t, p, z, g, q, mask)
    mean2, std2 = model.predict(*garbage, g, q, mask)
    torch.testing.assert_close(mean1, mean2, atol=1e-6, rtol=0)
    torch.testing.assert_close(std1, std2, atol=1e-6, rtol=0)
    assert (std1 >= TINY.std_floor).all()


def test_sample_tasks_draws_valid_observations_and_targets():
    demos = toy_family()
    short = Trajectories(t=[demos.t[0][:3]], p=[demos.p[0][:3]], z=[demos.z[0][:3]], g=[[0.0, 9.0]])
    data = Trajectories(
        t=demos.t + short.t,
        p=demos.p + short.p,
        z=demos.z + short.z,
        g=np.vstack([demos.g, short.g]),
    ).padded()
    b = sample_tasks(data, TINY, 400, torch_generator(0, "tasks"))
    count = b["obs_mask"].sum(1)
    assert count.min() == 1 and count.max() == TINY.n_max_obs
    assert set(count.tolist()) == set(range(1, TINY.n_max_obs + 1))
    for i in range(400):
        t_obs = b["obs_t"][i][b["obs_mask"][i]]
        assert len(set(t_obs.tolist())) == len(t_obs)  # distinct observation times
    # the short demonstration (3 steps, zero padded) never yields padding times beyond its end
    is_short = (b["obs_g"] == torch.as_tensor(short.g, dtype=torch.float32)).all(1)
    assert is_short.any() and (b["obs_mask"][is_short].sum(1) <= 3).all()
    assert (b["query_t"][is_short] <= float(short.t[0][-1])).all()
    # targets fall before, between and after the observations
    first = b["obs_t"].masked_fill(~b["obs_mask"], 1e9).min(1).values[:, None]
    last = b["obs_t"].masked_fill(~b["obs_mask"], -1e9).max(1).values[:, None]
    q = b["query_t"]
    assert (q < first).any() and (q > last).any() and ((q > first) & (q < last)).any()


def test_loss_is_gaussian_nll_plus_lambda_mse():
    model = random_model()
    b = sample_tasks(toy_family().padded(), TINY, 5, torch_generator(0, "loss"))
    with torch.no_grad():
        total, l_traj, l_state = cnmp_loss(model, b)
        mean, std, z_hat = model(
            *(b[k] for k in ("obs_t", "obs_p", "obs_z", "obs_g", "obs_mask", "query_t"))
        )
        ref_nll = -torch.distributions.Normal(mean, std).log_prob(b["p_tar"]).sum(-1).mean()
        ref_mse = torch.nn.functional.mse_loss(z_hat, b["z_tar"])  # identity z_norm here
    torch.testing.assert_close(l_traj, ref_nll, atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(l_state, ref_mse, atol=1e-6, rtol=1e-6)
    torch.testing.assert_close(total, l_traj + TINY.lambda_state * l_state)


def test_reproduces_toy_trajectories_from_their_first_point():
    demos = toy_family()
    cfg = CNMPConfig(
        hidden=64,
        n_max_obs=3,
        n_targets=16,
        batch_size=16,
        lr=2e-3,
        iterations=1200,
        eval_every=100,
        n_val_tasks=64,
        frame="absolute",
        lr_decay=False,
    )  # fmt: skip  (the paper's frame: whole 30 s paths from their first point)
    # seeds 0-3 give mean errors 0.04, 0.016, 0.017, 0.027 (normalised units)
    model, hist = train_cnmp(cfg, demos, demos, seed=1, progress=False)
    assert hist.best_step in hist.step and np.isfinite(hist.best_val_loss)
    obs = [np.array([a[:1] for a in x]) for x in (demos.t, demos.p, demos.z)]
    mean, std = model.predict(*obs, demos.g, np.array(demos.t))
    err = np.linalg.norm(mean.numpy() - np.array(demos.p), axis=-1)  # (4, 61)
    assert err.mean() < 0.05, f"mean position error {err.mean():.3f} (normalised units)"
    z_hat = model.predict_state(*obs, demos.g, np.array(demos.t))
    assert np.abs(z_hat.numpy() - np.array(demos.z)).mean() < 0.2


def test_lambda_zero_trains_trajectory_and_leaves_state_head_untouched():
    demos = toy_family(z_dim=16)  # also the raw-state ablation: z of width 2 (N_max + 1) = 16
    cfg = replace(TINY, lambda_state=0.0, iterations=60, eval_every=30)
    model, hist = train_cnmp(cfg, demos, demos, seed=3, progress=False)
    fresh = init_weights_(CNMP(cfg, 16), torch_generator(3, "cnmp", "init"))
    for a, b in zip(model.state_head.parameters(), fresh.state_head.parameters(), strict=True):
        torch.testing.assert_close(a, b, atol=0, rtol=0)
    assert not torch.equal(model.traj_head[0].weight, fresh.traj_head[0].weight)
    assert all(np.isfinite(hist.train_loss)) and hist.val_loss[-1] < hist.val_loss[0] + 1.0


def test_same_seed_same_model_other_seed_other_model():
    demos = toy_family()
    m1, h1 = train_cnmp(TINY, demos, None, seed=5, progress=False)
    m2, h2 = train_cnmp(TINY, demos, None, seed=5, progress=False)
    m3, _ = train_cnmp(TINY, demos, None, seed=6, progress=False)
    w = "encoder.0.weight"
    assert torch.equal(m1.state_dict()[w], m2.state_dict()[w]) and h1.train_loss == h2.train_loss
    assert not torch.equal(m1.state_dict()[w], m3.state_dict()[w])
    assert h1.best_step == TINY.iterations and np.isnan(h1.best_val_loss)
    restored = CNMP(TINY, demos.z_dim)  # weights and the z normaliser travel in the state_dict
    restored.load_state_dict(m1.state_dict())
    obs = [np.array([a[:2] for a in x]) for x in (demos.t, demos.p, demos.z)]
    q = np.array(demos.t)[:, 5:9]
    for a, b in zip(restored.predict(*obs, demos.g, q), m1.predict(*obs, demos.g, q), strict=True):
        torch.testing.assert_close(a, b, atol=0, rtol=0)


def test_bad_inputs_raise_value_errors_naming_the_field():
    demos = toy_family()
    with pytest.raises(ValueError, match="Trajectories.p"):
        Trajectories(t=demos.t, p=[demos.p[0][:, :1]] * 4, z=demos.z, g=demos.g)
    with pytest.raises(ValueError, match="n_max_obs"):
        CNMPConfig(n_max_obs=0)
    with pytest.raises(ValueError, match="obs_z"):
        random_model().predict(
            np.zeros((1, 2)),
            np.zeros((1, 2, 2)),
            np.zeros((1, 2, 4)),
            np.zeros((1, 2)),
            np.zeros((1, 3)),
        )


def test_ahead_targets_fall_in_the_window_after_the_latest_observation():
    demos = toy_family()
    cfg = replace(TINY, targets="ahead", target_window=3.0, n_targets=32)
    b = sample_tasks(demos.padded(), cfg, 64, torch_generator(0, "t"))
    last = b["obs_t"].masked_fill(~b["obs_mask"], -1.0).max(1).values[:, None]
    end = torch.tensor(demos.t[0][-1])
    assert bool((b["query_t"] >= last - 1e-6).all())
    assert bool((b["query_t"] <= torch.minimum(last + 3.0, end) + 1e-6).all())
    uniform = sample_tasks(
        demos.padded(), replace(cfg, targets="uniform"), 64, torch_generator(0, "t")
    )
    assert bool((uniform["query_t"] < last - 3.0).any())  # the paper's targets fall anywhere


def test_the_relative_frame_sees_only_offsets_from_the_latest_observation():
    cfg = replace(TINY, frame="relative")
    model = init_weights_(CNMP(cfg, 3), torch_generator(0, "test")).eval()
    t, p, z, g = random_obs(2, 4)
    mask = torch.tensor([[True, True, True, False], [True, False, False, False]])
    q = t[:, :1] + torch.linspace(0, 3, 5)
    shift_t, shift_p = 7.0, torch.tensor([0.3, -0.2])
    with torch.no_grad():
        mean, std, _ = model(t, p, z, g, mask, q)
        moved, std2, _ = model(t + shift_t, p + shift_p, z, g + shift_p, mask, q + shift_t)
    torch.testing.assert_close(moved, mean + shift_p)  # the mean moves with the frame
    torch.testing.assert_close(std2, std)
    t0, p0 = model.origin(t, p, mask)
    latest = t.masked_fill(~mask, -1e9).argmax(1)
    torch.testing.assert_close(p0, p[torch.arange(2), latest])
    absolute = CNMP(replace(TINY, frame="absolute"), 3).eval()
    assert torch.equal(absolute.origin(t, p, mask)[1], torch.zeros(2, 2))


def test_beta_nll_weights_each_term_by_the_predicted_variance():
    demos = toy_family()
    b = sample_tasks(demos.padded(), TINY, 8, torch_generator(2, "b"))
    plain = init_weights_(CNMP(TINY, 3), torch_generator(0, "test"))
    beta = CNMP(replace(TINY, beta=0.5), 3)
    beta.load_state_dict(plain.state_dict())
    mean, std, _ = plain(
        *(b[k] for k in ("obs_t", "obs_p", "obs_z", "obs_g", "obs_mask", "query_t"))
    )
    nll = -torch.distributions.Normal(mean, std).log_prob(b["p_tar"])
    expected = (nll * std.detach()).sum(-1).mean()
    torch.testing.assert_close(cnmp_loss(beta, b)[1], expected, atol=1e-5, rtol=1e-5)


def test_patience_stops_training_when_validation_stops_improving():
    demos = toy_family()
    cfg = replace(TINY, iterations=400, eval_every=10, patience=2, lr=0.0)  # nothing improves
    _, hist = train_cnmp(cfg, demos, demos, seed=0, progress=False)
    assert hist.step[-1] == 30 and hist.best_step == 10
    _, mse = train_cnmp(replace(TINY, select="mse_ahead"), demos, demos, seed=0, progress=False)
    assert np.isfinite(mse.best_val_loss) and mse.best_val_loss >= 0
    with pytest.raises(ValueError, match="frame"):
        CNMPConfig(frame="polar")


def test_a_cnmp_passes_through_the_point_it_is_conditioned_on():
    """Issue 20: trained on a handful of demonstrations (positions in the hall's frame, scale
    11 m), conditioned on one point of one of them, the mean at that time lies within 0.15 m of
    it on average (seeds 0-3 give 0.10, 0.15, 0.23, 0.10 m; the first CNMP, absolute inputs at a
    constant 3e-4, missed by 0.3 m here and by 0.5 m on unseen demonstrations at full size;
    docs/protocol.md, Fitting the CNMP)."""
    demos = toy_family(4)
    cfg = CNMPConfig(hidden=64, n_targets=10, iterations=3000, eval_every=500)  # default frame, lr
    model, _ = train_cnmp(cfg, demos, None, seed=0, progress=False)
    errors = []
    for t, p, z, g in zip(demos.t, demos.p, demos.z, demos.g, strict=True):
        k = np.arange(2, len(t) - 1, 3)
        mean, _ = model.predict(
            t[k, None], p[k, None], z[k, None], np.tile(g, (len(k), 1)), t[k, None]
        )
        errors.append(np.linalg.norm(mean.numpy()[:, 0] - p[k], axis=-1) * 11.0)
    assert np.concatenate(errors).mean() < 0.15


def test_the_heads_first_layer_split_is_the_mlp_on_r_and_t():
    model = random_model()
    r, t = torch.randn(3, TINY.hidden), torch.randn(3, 5, 1)
    x = torch.cat([r[:, None, :].expand(-1, 5, -1), t], -1)
    for head in (model.traj_head, model.state_head):
        torch.testing.assert_close(_head(head, r, t), head(x), atol=1e-5, rtol=1e-5)
