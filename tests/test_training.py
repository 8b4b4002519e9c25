"""Training and evaluation jobs: aligned training data, cached (resumable) jobs, weights-only
checkpoints that rebuild the policy, cached evaluation rollouts, the training.json summary."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
import torch
from safetensors import safe_open

from socialnav_lib.core.checkpoints import load_checkpoint
from socialnav_lib.core.executor import JobError
from socialnav_lib.core.seeding import DEMO_SEED_BASE
from socialnav_lib.demos.embedding_store import crowd_states, raw_crowd_states
from socialnav_lib.demos.graphs import SIM_CENTRE, SIM_SCALE, graphs_from_records, raw_states
from socialnav_lib.experiments import choices, sim_eval, training
from socialnav_lib.experiments.choices import Choice
from socialnav_lib.experiments.crowd_scaling import CrowdScalingConfig
from socialnav_lib.experiments.evaluation import EvalConfig
from socialnav_lib.experiments.profiles import get_profile
from socialnav_lib.methods.bc.model import BCConfig
from socialnav_lib.methods.cnmp.model import CNMPConfig
from socialnav_lib.methods.diffusion.model import DiffusionConfig
from socialnav_lib.methods.gfae.model import load_gfae
from socialnav_lib.methods.kernel.model import KernelConfig
from socialnav_lib.methods.learning import parameter_count
from socialnav_lib.methods.policy import MODEL_FILE, load_model, make_policy
from socialnav_lib.methods.table import METHODS
from socialnav_lib.report.table1 import training_table
from socialnav_lib.world.records import records_by_method_run
from socialnav_lib.world.scenarios import config_seed, make_config
from socialnav_lib.world.sim import WorldConfig

WORLD = WorldConfig()
CNMP_CFG = CNMPConfig(hidden=16, iterations=60, eval_every=30, n_val_tasks=32)
BC_CFG = BCConfig(hidden=16, epochs=2)
DIFF_CFG = DiffusionConfig(
    down_dims=(8, 16), step_embed_dim=8, epochs=1, lr_warmup_steps=2, n_val_windows=64
)
MODELS = {"cnmp": CNMP_CFG, "bc": BC_CFG, "diffusion": DIFF_CFG, "kernel": KernelConfig()}


@pytest.fixture(scope="module")
def trained(project):
    out, _ = project
    jobs = training.training_jobs(out, 1, MODELS)
    first = training.run_training(jobs, workers=0, progress=False)
    return jobs, first


def test_training_data_are_aligned_with_the_records(project):
    out, dataset = project
    raw = raw_crowd_states(dataset.records, WORLD.n_max)
    rec = dataset.records[4]
    expected = raw_states(graphs_from_records([rec], WORLD.n_max)[0])
    np.testing.assert_array_equal(raw[4], expected)
    trajs = training.demo_trajectories(dataset.records, raw)
    np.testing.assert_allclose(trajs.p[4], (rec.robot_pose[:, :2] - SIM_CENTRE) / SIM_SCALE)
    np.testing.assert_allclose(trajs.p[4], raw[4][:, :2], atol=1e-6)  # robot first in the state
    np.testing.assert_allclose(trajs.g[4], (rec.robot_goal - SIM_CENTRE) / SIM_SCALE)
    assert training.step_dt(dataset.records) == pytest.approx(WORLD.dt)
    zs = crowd_states("gfae", out, 0, dataset, WORLD.n_max)
    assert [len(z) for z in zs] == [len(r.t) for r in dataset.records]


def test_jobs_cover_every_method_and_their_keys_follow_config_and_inputs(project, trained):
    out, _ = project
    jobs, _ = trained
    assert [j.method for j in jobs] == list(METHODS)
    assert len({j.entry for j in jobs}) == len(jobs)
    ge = next(j for j in jobs if j.method == "GE+CNMP")
    ablation = next(j for j in jobs if j.method == "GE+CNMP (lambda=0)")
    assert ge.model_cfg.lambda_state == 1.0 and ablation.model_cfg.lambda_state == 0.0
    assert len(ge.inputs) == 2 and len(next(j for j in jobs if j.method == "BC").inputs) == 1
    assert replace(ge, model_cfg=replace(CNMP_CFG, hidden=24)).entry != ge.entry
    assert replace(ge, seed=7).entry != ge.entry
    assert ge.hold == 0.0 and replace(ge, hold=5.0).entry != ge.entry
    held = training.training_jobs(
        out, [0], MODELS, methods=("BC", "GE+CNMP"),
        holds={"GE+CNMP": (0.0, 5.0, 10.0)},
    )  # fmt: skip
    assert [(j.method, j.hold) for j in held] == [
        ("BC", 0.0), ("GE+CNMP", 0.0), ("GE+CNMP", 5.0), ("GE+CNMP", 10.0)
    ]  # fmt: skip
    assert held[1].entry == ge.entry
    with pytest.raises(ValueError, match="unknown"):
        training.training_jobs(out, 1, MODELS, methods=("GE+MPC",))


def test_training_jobs_are_cached_and_checkpoints_load_weights_only(trained):
    jobs, first = trained
    assert not any(r["cached"] for r in first)
    threads = torch.get_num_threads()
    again = training.run_training(jobs, workers=0, progress=False)
    assert torch.get_num_threads() == threads
    assert all(r["cached"] for r in again)
    assert [r["artefact"] for r in again] == [r["artefact"] for r in first]
    for r in first:
        path = f"{r['artefact']}/{MODEL_FILE}"
        with safe_open(path, framework="pt") as f:  # safetensors: tensors only, no pickle
            assert all(torch.is_tensor(f.get_tensor(k)) for k in f.keys())
        state, _ = load_checkpoint(path)
        model, info = load_model(r["artefact"])
        assert info["method"] == r["method"]
        assert info["parameter_count"] > 0 or info["family"] == "kernel"  # it stores, learns not
        assert sum(p.numel() for p in model.parameters()) == info["parameter_count"]
        for k, v in model.state_dict().items():
            torch.testing.assert_close(v, state[k], rtol=0, atol=0)


def test_training_summary_has_one_value_per_run_and_keeps_the_computing_time(trained, tmp_path):
    _, results = trained
    path = tmp_path / "training.json"
    summary = training.training_summary(results, 100.0, path)
    assert set(summary["methods"]) == set(METHODS) and summary["seconds"] == 100.0
    for m in summary["methods"].values():
        assert all(len(v) == 1 for v in m.values())
    by_method = {r["method"]: r for r in results}
    for name, m in summary["methods"].items():
        assert m["steps"] == [by_method[name]["history"]["step"][-1]]
        if name != "Kernel regression":  # no optimiser step: its one record is at step 0
            assert 0 < m["best_step"][0] <= m["steps"][0]
    table = training_table(summary)
    cnmp = summary["methods"]["GE+CNMP"]
    last = int(cnmp["best_step"][0] == cnmp["steps"][0])
    assert f"| {cnmp['best_step'][0]} / {cnmp['steps'][0]} | {last} of 1 |" in table
    path.write_text(json.dumps(summary))  # JSON-able
    cached = [r | {"cached": True} for r in results]
    again = training.training_summary(cached, 2.0, path)
    assert again["seconds"] == 100.0 and again["seconds_this_call"] == 2.0
    assert training.training_summary(cached[1:], 2.0, path)["seconds"] == 2.0  # other artefacts


def test_every_checkpoint_becomes_a_policy_and_evaluations_are_cached(project, trained):
    out, _ = project
    _, results = trained
    gfae = load_gfae(out.gfae(0))[0]
    with pytest.raises(ValueError, match="gfae"):
        make_policy(next(r for r in results if r["crowd"] == "gfae")["artefact"], None)
    for r in results:
        policy = make_policy(r["artefact"], gfae)
        assert policy.name == r["method"]
        assert parameter_count(policy.model.requires_grad_(True)) == r["parameter_count"]
    cfg = EvalConfig(per_sub_scenario=1, time_limit=1.0)
    jobs = sim_eval.eval_jobs(results[:3], out, cfg, WORLD)
    first = sim_eval.run_evaluations(jobs, workers=0, progress=False)
    again = sim_eval.run_evaluations(jobs, workers=0, progress=False)
    assert not any(r["cached"] for r in first) and all(r["cached"] for r in again)
    by_method = records_by_method_run(again)
    assert list(by_method) == [r["method"] for r in results[:3]]
    for name, runs in by_method.items():
        assert len(runs) == 1 and len(runs[0]) == cfg.episodes_per_run
        assert all(rec.method == name for rec in runs[0])
    shown = sim_eval.shown_episodes(by_method[results[0]["method"]][0], n_peds=7)
    assert sorted(shown) == [1, 2, 3, 4] and all(r.n_peds == 7 for r in shown.values())
    assert all(r.scenario == s for s, r in shown.items())


def test_planning_latencies_are_positive(project, trained):
    out, _ = project
    _, results = trained
    config = make_config(1, 7, config_seed(1, 7, 0, DEMO_SEED_BASE), WORLD)
    ms = sim_eval.planning_latencies(results, out, WORLD, config, n_calls=2)
    assert list(ms) == [r["method"] for r in results]
    assert all(np.isfinite(v) and v > 0 for v in ms.values())


def test_every_checkpoint_drives_a_crowd_of_12_seeing_the_nearest_7(project, trained):
    out, _ = project
    _, results = trained
    table_i = EvalConfig(per_sub_scenario=1, time_limit=1.0)
    crowd, world = CrowdScalingConfig(per_sub_scenario=1).protocol(12, table_i)
    assert world.n_max == 12 and crowd.nearest and crowd.crowd_size == 12
    jobs = sim_eval.eval_jobs(results, out, crowd, world)
    plain = sim_eval.eval_jobs(results, out, table_i, WORLD)
    assert {j.entry for j in jobs}.isdisjoint(j.entry for j in plain)
    done = sim_eval.run_evaluations(jobs, workers=0, progress=False)
    for name, runs in records_by_method_run(done).items():
        assert [(r.scenario, r.n_peds) for r in runs[0]] == [(s, 12) for s in (1, 2, 3, 4)], name
    blind = replace(jobs[0], eval_cfg=replace(crowd, nearest=False))  # 12 slots for 7: an error
    with pytest.raises(JobError):
        sim_eval.run_evaluations([blind], workers=0, progress=False)


def test_table_i_keys_do_not_depend_on_the_crowd_options():
    fields = {"per_sub_scenario", "seed_base", "time_limit", "latency_calls"}
    assert set(EvalConfig().key_config) == fields  # the fields Table I's keys were made of
    crowd = CrowdScalingConfig().protocol(20, EvalConfig())[0]
    assert crowd.key_config["crowd_size"] == 20 and crowd.key_config["nearest"] is True


def test_picked_jobs_train_each_method_on_its_own_runs(project):
    out, _ = project
    picks = {m: Choice(m, 0.0, None) for m in METHODS}
    every = choices.picked_jobs(out, picks, 1, MODELS)
    assert [j.method for j in every] == list(METHODS)
    runs = {m: 0 if METHODS[m].ablation else 1 for m in METHODS}  # as Profile.runs_of gives
    kept = choices.picked_jobs(out, picks, runs, MODELS)
    assert [j.method for j in kept] == [m for m in METHODS if not METHODS[m].ablation]
    assert [j.entry for j in kept] == [j.entry for j in every if not METHODS[j.method].ablation]
    default, smoke = get_profile("default"), get_profile("smoke")
    assert [default.runs_of(m) for m in ("GE+CNMP", "GE+CNMP (lambda=0)", "CNMP (raw states)")] == [
        5, 3, 3
    ]  # fmt: skip
    assert {smoke.runs_of(m) for m in METHODS} == {smoke.n_runs}  # never more than n_runs
    with pytest.raises(ValueError, match="ablation_runs"):
        replace(default, ablation_runs=0)
