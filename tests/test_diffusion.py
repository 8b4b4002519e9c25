"""Diffusion Policy: U-Net shapes and size, scheduler settings, DDIM determinism, EMA, windows."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from diffusers.training_utils import EMAModel

from socialnav_lib.core.seeding import rng, torch_generator
from socialnav_lib.methods.diffusion.model import (
    DiffusionConfig,
    DiffusionPolicy,
    Mish,
    diffusion_windows,
    make_schedulers,
    sample_actions,
    train_diffusion,
)
from socialnav_lib.methods.learning import EMA, Affine, init_weights_, parameter_count

torch.set_num_threads(1)  # tiny models: threads only add contention on a shared 2-core machine

TINY = DiffusionConfig(
    down_dims=(16, 32), step_embed_dim=16, batch_size=32, epochs=2, n_val_windows=64
)
OBS_DIM = 18  # raw padded state 2 (N_max + 1) = 16 plus the goal


def tiny_model() -> DiffusionPolicy:
    return init_weights_(DiffusionPolicy(TINY, OBS_DIM), torch_generator(0, "test")).eval()


def toy_episodes(n: int = 3, length: int = 40) -> list[tuple[np.ndarray, np.ndarray]]:
    gen = rng(0, "toy_episodes")
    out = []
    for _ in range(n):
        states = gen.normal(size=(length, OBS_DIM))
        out.append((states, 0.02 + 0.01 * np.tanh(states[:, :2])))
    return out


def test_unet_output_shape_and_conditioning():
    model = tiny_model()
    gen = torch_generator(1, "unet")
    x, obs = torch.randn(4, 16, 2, generator=gen), torch.randn(4, 2, OBS_DIM, generator=gen)
    with torch.no_grad():
        out = model(x, torch.tensor(7), obs)
        assert out.shape == (4, 16, 2)
        torch.testing.assert_close(out, model(x, torch.full((4,), 7), obs))  # scalar k broadcasts
        assert not torch.allclose(out, model(x, torch.tensor(60), obs))  # the step matters
        assert not torch.allclose(
            out, model(x, torch.tensor(7), obs + 1)
        )  # the observation matters


def test_paper_profile_has_chi_et_al_parameter_count():
    paper = DiffusionConfig.paper(device="cpu")
    assert paper.down_dims == (256, 512, 1024) and paper.step_embed_dim == 256
    n = parameter_count(DiffusionPolicy(paper, OBS_DIM))
    assert 60e6 <= n <= 75e6, n
    # Chi et al.'s state-based Colab (obs_dim 5, obs_horizon 2, action_dim 2) prints 6.535322e+07
    assert round(parameter_count(DiffusionPolicy(paper, 5)) / 1e7, 6) == 6.535322
    assert parameter_count(DiffusionPolicy(DiffusionConfig(), OBS_DIM)) < 5e6


def test_schedulers_match_the_specification():
    ddpm, ddim = make_schedulers(DiffusionConfig())
    for s in (ddpm, ddim):
        assert s.config.num_train_timesteps == 100
        assert s.config.beta_schedule == "squaredcos_cap_v2"
        assert s.config.prediction_type == "epsilon" and s.config.clip_sample
    assert ddim.num_inference_steps == 10
    assert ddim.timesteps.tolist() == list(range(90, -1, -10))
    torch.testing.assert_close(ddpm.alphas_cumprod, ddim.alphas_cumprod)


def test_ddim_sampling_is_deterministic_given_its_generator():
    model, (_, ddim) = tiny_model(), make_schedulers(TINY)
    obs = torch.randn(3, 2, OBS_DIM, generator=torch_generator(2, "obs"))
    a = sample_actions(model, ddim, obs, torch.Generator().manual_seed(11))
    b = sample_actions(model, ddim, obs, torch.Generator().manual_seed(11))
    c = sample_actions(model, ddim, obs, torch.Generator().manual_seed(12))
    assert a.shape == (3, TINY.pred_horizon, 2)
    assert torch.equal(a, b) and not torch.allclose(a, c)
    assert (a.abs() <= 1.0 + 1e-6).all()  # identity normaliser: clipped to [-1, 1]
    with pytest.raises(ValueError, match="obs expected shape"):
        sample_actions(model, ddim, obs[:, :1], torch.Generator())


class OracleDenoiser(torch.nn.Module):
    """eps_theta that knows the clean sample x0: eps = (x_k - sqrt(abar_k) x0) / sqrt(1 - abar_k)."""

    def __init__(
        self, cfg: DiffusionConfig, x0: torch.Tensor, alphas_cumprod: torch.Tensor
    ) -> None:
        super().__init__()
        self.cfg, self.obs_dim, self.act_dim = cfg, 3, x0.shape[-1]
        self.act_norm = Affine(torch.tensor([1.0, 2.0]), torch.tensor([0.5, 4.0]))
        self.x0, self.abar, self.unused = x0, alphas_cumprod, torch.nn.Parameter(torch.zeros(1))

    def forward(self, x: torch.Tensor, k: torch.Tensor, obs: torch.Tensor) -> torch.Tensor:
        abar = self.abar[int(k)]
        return (x - abar.sqrt() * self.x0) / (1 - abar).sqrt()


def test_ddim_with_an_exact_denoiser_recovers_the_clean_actions():
    _, ddim = make_schedulers(TINY)
    x0 = torch.tensor([0.5, -0.3])  # normalised units
    oracle = OracleDenoiser(TINY, x0, ddim.alphas_cumprod)
    actions = sample_actions(oracle, ddim, torch.zeros(2, 2, 3), torch.Generator().manual_seed(0))
    expected = (x0 * oracle.act_norm.scale + oracle.act_norm.shift).expand(2, TINY.pred_horizon, 2)
    torch.testing.assert_close(actions, expected, atol=1e-5, rtol=1e-5)


def test_ema_follows_diffusers_ema_and_equals_raw_weights_at_decay_zero():
    net = torch.nn.Linear(3, 2)
    ours, ref = (
        EMA(net, power=0.75, max_decay=0.9999),
        EMAModel(net.parameters(), decay=0.9999, use_ema_warmup=True, power=0.75),
    )
    frozen = EMA(net, max_decay=0.0)
    gen = torch_generator(3, "ema")
    for _ in range(6):
        with torch.no_grad():
            for p in net.parameters():
                p.add_(torch.randn(p.shape, generator=gen))
        ours.update(net)
        ref.step(net.parameters())
        frozen.update(net)
    assert [ours.decay(k) for k in range(200)] == pytest.approx(
        [ref.get_decay(k) for k in range(200)]
    )
    for p_ours, p_ref, p_raw, p_frozen in zip(
        ours.model.parameters(),
        ref.shadow_params,
        net.parameters(),
        frozen.model.parameters(),
        strict=True,
    ):
        torch.testing.assert_close(p_ours, p_ref)
        assert not torch.allclose(p_ours, p_raw)
        torch.testing.assert_close(p_frozen, p_raw, atol=0, rtol=0)


def test_mish_equals_torch_mish_and_its_gradient_up_to_rounding():
    x = torch.cat([torch.linspace(-100.0, 100.0, 20001), torch.tensor([0.0, 19.99, 20.0, 20.01])])
    x = x.requires_grad_()
    ours, ref = Mish()(x), torch.nn.functional.mish(x)
    (g_ours,) = torch.autograd.grad(ours.sum(), x)
    (g_ref,) = torch.autograd.grad(ref.sum(), x)
    assert torch.isfinite(ours).all() and torch.isfinite(g_ours).all()
    torch.testing.assert_close(ours, ref, rtol=1e-6, atol=1e-6)
    torch.testing.assert_close(g_ours, g_ref, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(Mish()(x.detach()), ours.detach(), rtol=0, atol=0)  # no_grad too


def test_ema_update_is_the_per_tensor_formula_bit_for_bit():
    net = torch.nn.Sequential(torch.nn.Linear(3, 4), torch.nn.GroupNorm(2, 4))
    ema = EMA(net, max_decay=0.9)
    shadow = [p.detach().clone() for p in net.parameters()]
    gen = torch_generator(4, "ema")
    for k in range(1, 6):
        with torch.no_grad():
            for p in net.parameters():
                p.add_(torch.randn(p.shape, generator=gen))
        ema.update(net)
        d = ema.decay(k)
        for s, p in zip(shadow, net.parameters(), strict=True):
            s.mul_(d).add_(p.detach(), alpha=1.0 - d)
    for s, p_ema in zip(shadow, ema.model.parameters(), strict=True):
        assert torch.equal(s, p_ema)
    with pytest.raises(ValueError, match="EMA.update"):
        ema.update(torch.nn.Linear(3, 4))


def test_windows_pad_observations_with_the_first_state_and_actions_with_zeros():
    states = np.array([[0.0], [1.0], [2.0]])
    actions = np.array([[10.0, 1], [20, 2], [30, 3]])
    obs, act = diffusion_windows([(states, actions)], obs_horizon=2, pred_horizon=4)
    assert obs.shape == (3, 2, 1) and act.shape == (3, 4, 2)
    np.testing.assert_array_equal(obs[:, :, 0], [[0, 0], [0, 1], [1, 2]])
    np.testing.assert_array_equal(act[0, :, 0], [0, 10, 20, 30])  # starts one step in the past
    np.testing.assert_array_equal(act[2, :, 0], [20, 30, 0, 0])
    assert DiffusionConfig().action_slice == slice(1, 9)


def test_train_diffusion_is_seeded_and_samples_in_the_action_range():
    episodes = toy_episodes()
    m1, h1 = train_diffusion(TINY, episodes, episodes[:1], seed=0, progress=False)
    m2, _ = train_diffusion(TINY, episodes, episodes[:1], seed=0, progress=False)
    assert h1.step == (4, 8) and np.isfinite(h1.val_loss).all() and h1.best_step in h1.step
    assert all(
        torch.equal(a, b)
        for a, b in zip(m1.state_dict().values(), m2.state_dict().values(), strict=True)
    )
    _, ddim = make_schedulers(TINY)
    obs = np.stack([episodes[0][0][:2], episodes[1][0][5:7]])  # (2, T_o, D)
    actions = sample_actions(m1, ddim, obs, torch.Generator().manual_seed(0)).numpy()
    restored = DiffusionPolicy(TINY, OBS_DIM)  # weights and normalisers travel in the state_dict
    restored.load_state_dict(m1.state_dict())
    again = sample_actions(restored, ddim, obs, torch.Generator().manual_seed(0)).numpy()
    np.testing.assert_array_equal(actions, again)
    lo, hi = (
        0.0,
        max(a.max() for _, a in episodes),
    )  # the range fitted on windows (with zero padding)
    assert (
        actions.shape == (2, 16, 2)
        and (actions >= lo - 1e-6).all()
        and (actions <= hi + 1e-6).all()
    )
