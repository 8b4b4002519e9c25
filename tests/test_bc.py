"""BC / GE+BC: state and action construction, learning a displacement field, model-only rollout."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from socialnav_lib.core.seeding import rng
from socialnav_lib.methods.bc.model import (
    BC,
    BCConfig,
    bc_episodes,
    bc_pairs,
    bc_rollout_path,
    bc_state,
    train_bc,
)
from socialnav_lib.methods.learning import Affine, Trajectories

torch.set_num_threads(1)  # tiny models: threads only add contention on a shared 2-core machine


def field(states: np.ndarray) -> np.ndarray:
    """A smooth synthetic displacement field: 0.05 towards the goal, plus a swirl around the origin."""
    p, g = states[:, :2], states[:, 2:]
    to_goal = (g - p) / (np.linalg.norm(g - p, axis=1, keepdims=True) + 0.1)
    swirl = np.stack([-p[:, 1], p[:, 0]], 1)
    return 0.05 * to_goal + 0.02 * swirl


def test_states_and_actions_are_built_from_demonstrations():
    t = np.arange(4.0)
    p = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 2.0], [0.0, 2.0]])
    z = np.arange(12.0).reshape(4, 3)
    demos = Trajectories(t=[t], p=[p], z=[z], g=[[5.0, 6.0]])
    ((s_ge, a),) = bc_episodes(demos, include_p=True)
    np.testing.assert_array_equal(a, [[1, 0], [0, 2], [-1, 0]])
    np.testing.assert_array_equal(s_ge[1], [3, 4, 5, 1, 0, 5, 6])  # [z_1, p_1, g]
    s_raw, a_raw = bc_pairs(demos, include_p=False)
    np.testing.assert_array_equal(s_raw[2], [6, 7, 8, 5, 6])  # [z_2, g]
    np.testing.assert_array_equal(a_raw, a)
    assert bc_state(z[0], p[0], np.array([5.0, 6.0]), True).shape == (7,)


def test_bc_learns_a_displacement_field():
    gen = rng(0, "test_bc")
    states = gen.uniform(-1, 1, (3000, 4))
    val = gen.uniform(-1, 1, (500, 4))
    cfg = BCConfig(hidden=64, batch_size=100, lr=2e-3, epochs=10)
    model, hist = train_bc(cfg, states, field(states), val, field(val), seed=0, progress=False)
    # observed (seeds 0, 1): validation MSE 0.0023, relative displacement error 0.04
    assert hist.best_val_loss < 0.01, (
        f"validation MSE {hist.best_val_loss:.4f} (standardised units)"
    )
    assert hist.val_loss[-1] < 0.2 * hist.val_loss[0]
    err = np.linalg.norm(model.predict(val).numpy() - field(val), axis=1)
    assert err.mean() < 0.1 * np.linalg.norm(field(val), axis=1).mean()


def test_rollout_path_adds_predicted_displacements():
    model = BC(BCConfig(hidden=8), 4, action_norm=Affine(torch.tensor([0.1, -0.2]), torch.ones(2)))
    with torch.no_grad():  # network output 0 -> displacement = the action shift
        model.net[-1].weight.zero_()
        model.net[-1].bias.zero_()
    seen = []

    def state_fn(p: torch.Tensor, j: int) -> torch.Tensor:
        seen.append(j)
        return torch.cat([p, torch.zeros_like(p)], dim=1)

    path = bc_rollout_path(model, np.array([[0.0, 0.0], [1.0, 1.0]]), state_fn, k=3)
    assert path.shape == (2, 4, 2) and seen == [0, 1, 2]
    expected = torch.tensor([[0.0, 0.0], [1.0, 1.0]])[:, None] + torch.arange(4.0)[
        None, :, None
    ] * torch.tensor([0.1, -0.2])
    torch.testing.assert_close(path, expected)


def test_same_seed_same_model_and_shape_errors():
    gen = rng(1, "test_bc")
    states = gen.uniform(-1, 1, (200, 4))
    cfg = BCConfig(hidden=16, batch_size=50, epochs=2)
    m1, h1 = train_bc(cfg, states, field(states), None, None, seed=3, progress=False)
    m2, h2 = train_bc(cfg, states, field(states), None, None, seed=3, progress=False)
    m3, _ = train_bc(cfg, states, field(states), None, None, seed=4, progress=False)
    assert torch.equal(m1.net[0].weight, m2.net[0].weight) and h1.train_loss == h2.train_loss
    assert not torch.equal(m1.net[0].weight, m3.net[0].weight)
    assert h1.best_step == 8 and np.isnan(h1.best_val_loss)
    restored = BC(cfg, 4)  # weights and normalisers travel in the state_dict
    restored.load_state_dict(m1.state_dict())
    torch.testing.assert_close(restored.predict(states[:5]), m1.predict(states[:5]), atol=0, rtol=0)
    with pytest.raises(ValueError, match="states expected shape"):
        m1.predict(np.zeros((3, 5)))
    with pytest.raises(ValueError, match="actions"):
        train_bc(cfg, states, field(states)[:, :1], None, None, seed=0, progress=False)
