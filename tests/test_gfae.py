"""Crowd graphs and the GFAE: hand cases, masking and permutation invariants, training, storage."""

from __future__ import annotations

import pickle
from dataclasses import replace

import numpy as np
import pytest
import torch

from socialnav_lib.core.seeding import rng, torch_generator
from socialnav_lib.demos.graphs import (
    CrowdGraphs,
    crowd_graphs,
    graphs_from_records,
    load_graph_splits,
    nearest_crowd,
    raw_states,
    save_graph_splits,
)
from socialnav_lib.methods.gfae.layers import LAYERS, POOLINGS
from socialnav_lib.methods.gfae.model import (
    GFAE,
    GFAEConfig,
    ablation_jobs,
    embed,
    load_gfae,
    reconstruction_mse,
    run_ablation_job,
    save_gfae,
    train_gfae,
)
from socialnav_lib.world.records import EpisodeRecord

N_MAX = 7


@pytest.fixture(autouse=True)
def one_thread():
    """Tiny tensors: one intra-op thread is several times faster than two on a shared machine."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


SMALL = GFAEConfig(hidden=16, decoder_hidden=32, batch_size=64, max_epochs=6, patience=3)


def synthetic_graphs(seed: int, n_graphs: int) -> CrowdGraphs:
    """Random crowds in the 22 x 10 m hall, 1..7 pedestrians at random slots."""
    g = rng(seed, "synthetic")
    robot = g.uniform((0, 0), (22, 10), size=(n_graphs, 2))
    peds = g.uniform((0, 0), (22, 10), size=(n_graphs, N_MAX, 2))
    present = g.random((n_graphs, N_MAX)) < 0.7
    present[:, 0] = True
    return crowd_graphs(robot, peds, present, N_MAX)


def test_crowd_graphs_by_hand() -> None:
    graphs = crowd_graphs(
        robot_xy=[[11.0, 5.0]],
        ped_xy=[[[22.0, 10.0], [0.0, 0.0]]],
        ped_mask=[[True, False]],
        n_max=3,
    )
    assert graphs.x.shape == (1, 4, 6) and graphs.x.dtype == np.float32
    np.testing.assert_array_equal(graphs.mask, [[True, True, False, False]])
    np.testing.assert_allclose(graphs.x[0, 0], [0, 0, 1, 0, 0, 0])
    np.testing.assert_allclose(graphs.x[0, 1], [1, 5 / 11, 0, 1, 0, 0], rtol=1e-6)
    assert np.all(graphs.x[0, 2:] == 0)  # absent and unused slots are zero padding
    np.testing.assert_allclose(raw_states(graphs), [[0, 0, 1, 5 / 11, 0, 0, 0, 0]], rtol=1e-6)
    with pytest.raises(ValueError, match="n_max"):
        crowd_graphs([[0.0, 0.0]], np.zeros((1, 4, 2)), np.ones((1, 4), bool), n_max=3)


def _record(T: int, n_peds: int, offset: float) -> EpisodeRecord:
    t = np.arange(T) * 0.1
    pose = np.stack([t + offset, np.full(T, 5.0), np.zeros(T)], axis=1)
    ped_pos = np.stack([np.stack([t, np.full(T, float(k))], axis=1) for k in range(n_peds)], axis=1)
    present = np.ones((T, n_peds), bool)
    present[1, 0] = False
    return EpisodeRecord(
        t=t, robot_pose=pose, robot_vel=np.zeros((T, 2)), ped_pos=ped_pos,
        ped_vel=np.zeros((T, n_peds, 2)), ped_present=present, ped_kind=np.zeros(n_peds, int),
        robot_goal=np.array([20.0, 5.0]), scenario=1, n_peds=n_peds, seed=0, method="test",
    )  # fmt: skip


def test_graphs_from_records_index_and_padding() -> None:
    records = [_record(5, 2, 0.0), _record(3, 3, 1.0)]
    graphs, index = graphs_from_records(records, N_MAX, stride=2)
    np.testing.assert_array_equal(index, [[0, 0], [0, 2], [0, 4], [1, 0], [1, 2]])
    assert graphs.x.shape == (5, N_MAX + 1, 2 + N_MAX + 1)
    np.testing.assert_array_equal(graphs.mask.sum(1), [3, 3, 3, 4, 4])
    for row, (i, j) in enumerate(index):
        np.testing.assert_allclose(
            graphs.x[row, 0, :2], (records[i].robot_pose[j, :2] - (11, 5)) / 11, rtol=1e-6
        )
    _, index1 = graphs_from_records(records, N_MAX, stride=1)
    assert index1[1].tolist() == [0, 1]
    g1, _ = graphs_from_records(records, N_MAX, stride=1)
    assert not g1.mask[1, 1] and g1.mask[2, 1]  # ped 0 of record 0 absent at step 1 only
    with pytest.raises(ValueError, match="n_max"):
        graphs_from_records(records, n_max=2)


def test_graph_splits_roundtrip(tmp_path) -> None:
    splits = {"train": synthetic_graphs(0, 10), "test": synthetic_graphs(1, 4)}
    save_graph_splits(tmp_path / "g.npz", splits)
    loaded = load_graph_splits(tmp_path / "g.npz")
    assert sorted(loaded) == ["test", "train"]
    np.testing.assert_array_equal(loaded["train"].x, splits["train"].x)
    np.testing.assert_array_equal(loaded["test"].mask, splits["test"].mask)


def _model(layer: str, pooling: str) -> GFAE:
    cfg = replace(SMALL, layer=layer, pooling=pooling)
    return GFAE(cfg, N_MAX + 1, generator=torch_generator(0, "test", layer, pooling)).eval()


def test_decoder_split_first_layer_equals_concatenation() -> None:
    model = _model("transformer", "max")
    g = synthetic_graphs(2, 8)
    x, mask = torch.from_numpy(g.x), torch.from_numpy(g.mask)
    x_hat, z = model(x, mask)
    one_hot = x[..., 2:]
    joined = torch.cat([z[:, None].expand(-1, one_hot.shape[1], -1), one_hot], dim=-1)
    torch.testing.assert_close(x_hat, model.decoder(joined), atol=1e-6, rtol=1e-5)


def _assert_padding_ignored(model: GFAE, x: torch.Tensor, mask: torch.Tensor):
    """Noise in the padded node slots changes neither z nor the real nodes' reconstructions;
    returns the (reconstruction, z) of ``x``."""
    with torch.no_grad():
        x_hat, z = model(x, mask)
        noise = torch.randn(x.shape, generator=torch_generator(3, "noise"))
        x_hat2, z2 = model(torch.where(mask[..., None], x, noise), mask)
    torch.testing.assert_close(z2, z, atol=0, rtol=0)
    torch.testing.assert_close(x_hat2[mask], x_hat[mask], atol=0, rtol=0)
    return x_hat, z


@pytest.mark.parametrize("layer", LAYERS)
@pytest.mark.parametrize("pooling", POOLINGS)
def test_a_gfae_with_n_max_30_ignores_the_18_padded_slots_of_a_crowd_of_12(layer, pooling):
    n_max, n_real = 30, 12
    cfg = replace(SMALL, layer=layer, pooling=pooling)
    model = GFAE(cfg, n_max + 1, generator=torch_generator(0, "test30", layer, pooling)).eval()
    g = rng(4, "crowd30")
    robot = g.uniform((0, 0), (22, 10), size=(4, 2))
    present = np.zeros((4, n_max), dtype=bool)
    for row in present:  # 12 real pedestrians at random slots
        row[g.choice(n_max, n_real, replace=False)] = True
    peds = g.uniform((0, 0), (22, 10), size=(4, n_max, 2))
    other = np.where(present[..., None], peds, g.uniform(-50, 50, size=peds.shape))
    a, b = crowd_graphs(robot, peds, present, n_max), crowd_graphs(robot, other, present, n_max)
    assert a.mask.sum(axis=1).tolist() == [n_real + 1] * 4  # the robot and 12 pedestrians
    np.testing.assert_array_equal(embed(model, a), embed(model, b))
    _assert_padding_ignored(model, torch.from_numpy(a.x), torch.from_numpy(a.mask))


def test_nearest_crowd_keeps_the_7_nearest_of_12_by_hand() -> None:
    robot = np.array([[10.0, 5.0]])
    # distances along the axes (exact norms); pedestrian 10 is absent, 4 and 6 tie at 6 m
    dist = np.array([9.0, 1.0, 8.0, 2.0, 6.0, 3.0, 6.0, 4.0, 5.0, 3.0, 0.5, 10.0])
    axes = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    peds = robot[:, None] + dist[None, :, None] * axes[np.arange(12) % 4]  # (1, 12, 2)
    present = np.ones((1, 12), dtype=bool)
    present[0, 10] = False
    xy, mask = nearest_crowd(robot, peds, present, 7)
    kept = [1, 3, 4, 5, 7, 8, 9]  # the 7 nearest present, the tie to the lower index, in order
    np.testing.assert_array_equal(xy[0], peds[0, kept])
    np.testing.assert_array_equal(mask, np.ones((1, 7), dtype=bool))
    # only 5 present: they fill slots 0..4 in index order, then zero padding
    few = np.zeros((1, 12), dtype=bool)
    few[0, [11, 0, 2, 10, 6]] = True
    xy, mask = nearest_crowd(robot, peds, few, 7)
    np.testing.assert_array_equal(mask[0], [True] * 5 + [False] * 2)
    np.testing.assert_array_equal(xy[0, :5], peds[0, [0, 2, 6, 10, 11]])
    assert np.all(xy[0, 5:] == 0)
    # a crowd that fits keeps its slots (the plain padded view the models were trained on)
    xy, mask = nearest_crowd(robot, peds[:, :5], present[:, :5] & [[True, False] * 2 + [True]], 7)
    np.testing.assert_array_equal(mask[0], [True, False, True, False, True, False, False])
    np.testing.assert_array_equal(xy[0, [0, 2, 4]], peds[0, [0, 2, 4]])
    assert np.all(xy[0, [1, 3, 5, 6]] == 0)
    with pytest.raises(ValueError, match="n_max"):
        nearest_crowd(robot, peds, present, 0)
    with pytest.raises(ValueError, match="ped_mask"):
        nearest_crowd(robot, peds, present[:, :5], 7)


@pytest.mark.parametrize("layer", LAYERS)
@pytest.mark.parametrize("pooling", POOLINGS)
def test_padding_and_node_order_do_not_matter(layer: str, pooling: str) -> None:
    model = _model(layer, pooling)
    g = synthetic_graphs(3, 16)
    x, mask = torch.from_numpy(g.x), torch.from_numpy(g.mask)
    x_hat, z = _assert_padding_ignored(model, x, mask)
    with torch.no_grad():
        # reorder the node slots (features incl. one-hot move with their node): z is invariant
        # and each node's reconstruction moves with it
        perm = torch.randperm(N_MAX + 1, generator=torch_generator(3, "perm"))
        x_hat3, z3 = model(x[:, perm], mask[:, perm])
    torch.testing.assert_close(z3, z, atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(
        x_hat3[mask[:, perm]], x_hat[:, perm][mask[:, perm]], atol=1e-5, rtol=1e-5
    )


def test_training_lowers_loss_and_is_deterministic() -> None:
    train, val = synthetic_graphs(4, 384), synthetic_graphs(5, 128)
    model, hist = train_gfae(SMALL, train, val, seed=0, progress=False)
    assert hist["val_loss"][-1] < hist["val_loss"][0]
    assert hist["train_loss"][-1] < hist["train_loss"][0]
    assert reconstruction_mse(model, val) == pytest.approx(hist["best_val_loss"], rel=1e-6)
    _, again = train_gfae(SMALL, train, val, seed=0, progress=False)
    assert again == hist
    _, other = train_gfae(replace(SMALL, max_epochs=1), train, val, seed=1, progress=False)
    assert other["train_loss"][0] != hist["train_loss"][0]


def test_early_stopping_keeps_the_best_weights() -> None:
    cfg = replace(SMALL, lr=0.3, max_epochs=10, patience=1)  # a large step makes val loss wander
    train, val = synthetic_graphs(6, 192), synthetic_graphs(7, 64)
    model, hist = train_gfae(cfg, train, val, seed=0, progress=False)
    assert hist["n_epochs"] == len(hist["val_loss"]) < cfg.max_epochs  # it stopped early
    assert hist["n_epochs"] - 1 - hist["best_epoch"] == cfg.patience
    assert hist["best_val_loss"] == min(hist["val_loss"]) < hist["val_loss"][-1]
    assert reconstruction_mse(model, val) == pytest.approx(hist["best_val_loss"], rel=1e-6)


def test_save_load_roundtrip(tmp_path) -> None:
    model = _model("gatv2", "attention")
    path = tmp_path / "gfae.safetensors"
    save_gfae(path, model, model.cfg)
    loaded, cfg = load_gfae(path)
    assert cfg == model.cfg
    g = synthetic_graphs(8, 32)
    np.testing.assert_array_equal(embed(loaded, g), embed(model, g))
    assert embed(model, g).shape == (32, cfg.embedding_dim)


def test_config_validation() -> None:
    with pytest.raises(ValueError, match="layer"):
        GFAEConfig(layer="gin")
    with pytest.raises(ValueError, match="patience"):
        GFAEConfig(patience=0)


def test_ablation_jobs_run(tmp_path) -> None:
    path = tmp_path / "graphs.npz"
    splits = {
        "train": synthetic_graphs(9, 128),
        "val": synthetic_graphs(10, 32),
        "test": synthetic_graphs(11, 32),
    }
    save_graph_splits(path, splits)
    jobs = ablation_jobs(path, replace(SMALL, max_epochs=2), model_dir=tmp_path)
    assert len(jobs) == 45 and len({(j.cfg.layer, j.cfg.pooling, j.run) for j in jobs}) == 45
    job = pickle.loads(pickle.dumps(jobs[7]))
    torch.set_num_threads(2)
    result = run_ablation_job(job)
    assert torch.get_num_threads() == 2  # the job ran on one thread and restored the setting
    assert (result["layer"], result["pooling"], result["run"]) == (
        job.cfg.layer,
        job.cfg.pooling,
        job.run,
    )
    model, _ = load_gfae(job.model_path)
    assert result["test_mse"] == pytest.approx(reconstruction_mse(model, splits["test"]), rel=1e-6)
