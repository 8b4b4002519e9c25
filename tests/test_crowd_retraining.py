"""Crowd size, way (b) (issue 14): the crowd demonstrations' seeds, the joined dataset of 30
slots, its reuse, the GFAE reconstruction per N, the rule on it, the report section and the
figure."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from PIL import Image

from socialnav_lib.core import seeding
from socialnav_lib.core.artefacts import digest
from socialnav_lib.core.layout import Layout
from socialnav_lib.demos.dataset import Dataset, DemoConfig, generator_config, split_indices
from socialnav_lib.demos.graphs import graphs_from_records
from socialnav_lib.experiments import crowd_scaling
from socialnav_lib.experiments.evaluation import EvalConfig, eval_configs
from socialnav_lib.figures.crowd import plot_gfae_mse_by_n
from socialnav_lib.methods.gfae.model import GFAE, GFAEConfig, reconstruction_mse
from socialnav_lib.report.crowd import (
    RETRAIN_FILE,
    crowd_retraining_section,
    crowd_scaling_section,
    gfae_mse_verdict,
)
from socialnav_lib.report.format import load_paper_reference
from socialnav_lib.world import scenarios
from socialnav_lib.world.records import EpisodeRecord
from socialnav_lib.world.sim import WorldConfig

PAPER = load_paper_reference()
DEMOS = DemoConfig(per_sub_scenario=3, split=(1, 1, 1))


def _record(scenario: int, n: int, seed: int, steps: int = 5) -> EpisodeRecord:
    rng = np.random.default_rng(seed)
    return EpisodeRecord(
        t=0.1 * np.arange(steps),
        robot_pose=np.c_[np.linspace(2, 3, steps), np.full(steps, 5.0), np.zeros(steps)],
        robot_vel=np.zeros((steps, 2)),
        ped_pos=rng.uniform(1, 20, (steps, n, 2)),
        ped_vel=np.zeros((steps, n, 2)),
        ped_present=np.ones((steps, n), bool),
        ped_kind=np.zeros(n, int),
        robot_goal=np.array([20.0, 5.0]),
        scenario=scenario,
        n_peds=n,
        seed=seed,
        method="demonstrator",
    )


def _datasets():
    """A Table I dataset of scenario 1 at N = 4 and crowd records at N = 8 and 30, 3 each."""
    table_i = [_record(1, 4, i) for i in range(3)]
    generator = generator_config(DEMOS, WorldConfig())
    base = Dataset(table_i, split_indices(table_i, DEMOS.split), generator)
    crowd = [_record(1, n, 100 + 10 * n + i) for n in (8, 30) for i in range(3)]
    return base, crowd


def test_crowd_demonstrations_draw_seeds_of_their_own_range():
    jobs = crowd_scaling.crowd_demo_jobs(DEMOS, Layout("/nowhere"))
    assert [j.world.n_max for j in jobs] == list(crowd_scaling.UNSEEN_NS)
    demo_seeds, eval_seeds = set(), set()
    for job in jobs:
        configs = eval_configs(job.eval_cfg, job.world)
        assert len(configs) == 4 * DEMOS.per_sub_scenario
        demo_seeds |= {c.seed for c in configs}
        crowd = EvalConfig(
            per_sub_scenario=10, seed_base=seeding.CROWD_SEED_BASE, crowd_size=job.world.n_max
        )
        eval_seeds |= {c.seed for c in eval_configs(crowd, job.world)}
    assert not demo_seeds & eval_seeds
    assert min(demo_seeds) >= seeding.CROWD_DEMO_SEED_BASE > max(eval_seeds)
    with pytest.raises(ValueError, match="base"):
        scenarios.crowd_config_seed(1, 8, 0, base=0)
    with pytest.raises(ValueError, match="seed_base"):
        EvalConfig(crowd_size=8, seed_base=seeding.EVAL_SEED_BASE)


def test_the_joined_dataset_has_30_slots_and_keeps_table_i_split():
    base, crowd = _datasets()
    joined = crowd_scaling.crowd_dataset(base, "sha256:x", crowd, DEMOS)
    assert joined.generator["world"]["n_max"] == scenarios.CROWD_N_MAX == 30
    assert joined.generator["crowd_demos"]["table_i_digest"] == "sha256:x"
    assert joined.records[:3] == base.records
    for name in ("train", "val", "test"):
        assert set(base.split[name]) <= set(joined.split[name])
        assert sorted({joined.records[i].n_peds for i in joined.split[name]}) == [4, 8, 30]
    with pytest.raises(ValueError, match="crowd"):
        crowd_scaling.crowd_dataset(base, "sha256:x", base.records, DEMOS)


def test_a_stored_dataset_with_the_same_generator_is_reused_untouched(tmp_path):
    base, crowd = _datasets()
    joined = crowd_scaling.crowd_dataset(base, "sha256:x", crowd, DEMOS)
    crowd_scaling.store_dataset(tmp_path, joined)
    first = digest(tmp_path)
    again = crowd_scaling.store_dataset(tmp_path, joined)
    assert digest(tmp_path) == first and len(again.records) == len(joined.records)
    other = crowd_scaling.crowd_dataset(base, "sha256:y", crowd, DEMOS)
    crowd_scaling.store_dataset(tmp_path, other)
    assert digest(tmp_path) != first


def test_gfae_mse_by_n_scores_each_crowd_size_of_the_test_split():
    base, crowd = _datasets()
    joined = crowd_scaling.crowd_dataset(base, "sha256:x", crowd, DEMOS)
    torch.manual_seed(0)
    models = {p: [GFAE(GFAEConfig(hidden=8, decoder_hidden=8, pooling=p), 31)] for p in ("max",)}
    out = crowd_scaling.gfae_mse_by_n(models, joined, stride=2)
    assert sorted(out["graphs"], key=int) == ["4", "8", "30"]
    test_30 = [r for r in joined.test if r.n_peds == 30]
    graphs = graphs_from_records(test_30, 30, stride=2)[0]
    assert out["graphs"]["30"] == len(graphs) == 3  # one record of 5 steps, every 2nd step
    assert out["poolings"]["max"]["30"] == [reconstruction_mse(models["max"][0], graphs)]


def _retrained(max_slope: float, max_gap: float, others_slope: float = 0.0) -> dict:
    """A crowd_retraining.json with GFAE MSEs: max = 1e-3 + slope N (+ gap at N = 30), the
    others 1e-3 + others_slope N, 3 runs with noise; navigation results of two methods."""
    ns = crowd_scaling.NS
    noise = np.array([-1.0, 0.0, 1.0]) * 1e-5
    shift = np.array([0.0, 2e-6, -2e-6])

    def row(slope, gap, jitter):
        return {
            str(n): (1e-3 + slope * n + (gap if n == 30 else 0) + noise + jitter).tolist()
            for n in ns
        }

    poolings = {
        "max": row(max_slope, max_gap, 0),
        "mean": row(others_slope, 0, shift),
        "attention": row(others_slope, 1e-4, shift),
    }
    metrics = {"izic": [0.1, 0.2, 0.3], "pzic": [1.0, 1.1, 1.2], "mdtp": [0.9, 1.0, 1.1]}
    metrics |= {"success": [100.0] * 3, "collisions": [0.0] * 3}
    per_n = {str(n): metrics for n in ns}
    methods = {m: {"per_n": per_n, "paper_crowds": metrics} for m in ("GE+CNMP", "BC", "GE+BC")}
    demo = {str(n): {k: v[0] for k, v in metrics.items()} for n in ns}
    obj = {
        "ns": list(ns),
        "paper_ns": [4, 5, 6, 7],
        "n_runs": 3,
        "episodes": {str(n): 4 for n in ns},
        "methods": methods,
        "demonstrator": {"per_n": demo},
        "view": "every pedestrian",
        "gfae_mse": {"poolings": poolings, "graphs": {str(n): 10 for n in ns}},
        "gfae_stride": 16,
        "demonstrations": {"train": 7, "val": 1, "test": 2},
    }
    return {RETRAIN_FILE: obj}


def test_the_gfae_rule_says_whether_max_pooling_loses_the_crowd():
    assert gfae_mse_verdict(_retrained(1e-4, 5e-4)[RETRAIN_FILE])[0] == "loses the crowd"
    grows_alike = _retrained(1e-4, 0.0, others_slope=1e-4)[RETRAIN_FILE]
    assert gfae_mse_verdict(grows_alike)[0] == "degrades as the others do"
    assert gfae_mse_verdict(_retrained(0.0, 0.0)[RETRAIN_FILE])[0] == "does not lose the crowd"


def test_the_retraining_section_renders_and_says_not_run():
    text = crowd_retraining_section(_retrained(1e-4, 5e-4), PAPER)
    assert "**loses the crowd**" in text and "N = 30 (10)" in text
    assert "Does GE+CNMP's advantage change with N?" in text and "7 / 1 / 2" in text
    assert "Not run yet" in crowd_retraining_section({}, PAPER)
    assert "Way (b)" in crowd_scaling_section(_retrained(1e-4, 5e-4), PAPER)


def test_gfae_mse_figure_is_a_readable_image(tmp_path):
    path = plot_gfae_mse_by_n(_retrained(1e-4, 5e-4)[RETRAIN_FILE], tmp_path / "mse.png")
    with Image.open(path) as im:
        assert im.size[0] > 400 and im.size[1] > 250


def test_gfae_mse_figure_says_it_was_trained_on_every_n_and_what_the_bands_span(
    tmp_path, monkeypatch
):
    from tests.test_crowd_scaling import drawn, legend_texts

    fig = drawn(
        monkeypatch, plot_gfae_mse_by_n, _retrained(1e-4, 5e-4)[RETRAIN_FILE], tmp_path / "m.png"
    )
    texts = legend_texts(fig)
    assert texts[:3] == ["max", "mean", "attention"]
    assert texts[3:] == [
        "band: lowest to highest run",
        "Table I's sizes (N = 4..7); trained on N = 4..30",
    ]


def test_retraining_config_is_checked():
    with pytest.raises(ValueError, match="retrain_runs"):
        crowd_scaling.CrowdScalingConfig(retrain_runs=0)
    with pytest.raises(ValueError, match="retrain_methods"):
        crowd_scaling.CrowdScalingConfig(retrain_methods=("BC",))
    cfg, world = crowd_scaling.CrowdScalingConfig().protocol(12, EvalConfig(), nearest=False)
    assert not cfg.nearest and world.n_max == 12
