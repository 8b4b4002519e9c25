"""The stages choose_settings, simulation_eval, crowd_scaling and crowd_retraining at toy size
on the tiny project root (``conftest.project``): each returns the typed results it wrote, a
later stage reads what an earlier one wrote (and names the stage to run when it is missing),
and the figures are where the layout says."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace

import pytest

from socialnav_lib.core.layout import Layout
from socialnav_lib.core.results import Choices
from socialnav_lib.core.seeding import VALIDATION_SEED_BASE
from socialnav_lib.demos.dataset import DemoConfig, load_dataset
from socialnav_lib.demos.reference_policies import STRAIGHT_LINE
from socialnav_lib.experiments import choice_study, choices
from socialnav_lib.experiments.crowd_scaling import VIEW_EVERYONE, VIEW_NEAREST, CrowdScalingConfig
from socialnav_lib.experiments.evaluation import EvalConfig, records_path
from socialnav_lib.experiments.fit import REFERENCES
from socialnav_lib.experiments.profiles import get_profile
from socialnav_lib.methods.bc.model import BCConfig
from socialnav_lib.methods.cnmp.model import CNMPConfig
from socialnav_lib.methods.diffusion.model import DiffusionConfig
from socialnav_lib.methods.gfae.model import GFAEConfig
from socialnav_lib.methods.table import METHODS
from socialnav_lib.stages import (
    choose_settings,
    crowd_retraining,
    crowd_scaling,
    simulation_eval,
    train_policies,
)
from socialnav_lib.world.records import load_records
from socialnav_lib.world.scenarios import SCENARIOS

SHORT = 2.0  # [s] of every episode: the stages, not the policies, are tested
TINY = replace(
    get_profile("smoke"),
    n_runs=1,
    workers=1,
    demos=DemoConfig(per_sub_scenario=3, split=(1, 1, 1), time_limit=SHORT),
    gfae=GFAEConfig(hidden=8, decoder_hidden=8, max_epochs=1, patience=1),
    cnmp=CNMPConfig(hidden=8, iterations=4, eval_every=2, n_val_tasks=4),
    bc=BCConfig(hidden=8, epochs=1),
    diffusion=DiffusionConfig(down_dims=(8, 16), step_embed_dim=8, epochs=1, lr_warmup_steps=1),
    eval=EvalConfig(per_sub_scenario=1, time_limit=SHORT, latency_calls=1),
    choices=choice_study.ChoiceStudyConfig(
        runs=(0,),
        eval=EvalConfig(per_sub_scenario=1, seed_base=VALIDATION_SEED_BASE, time_limit=SHORT),
        hold_times=(0.0,),
    ),
    crowd_scaling=CrowdScalingConfig(per_sub_scenario=1, retrain_runs=1, retrain_gfae_stride=20),
)


def _written(layout: Layout, results) -> bool:
    """Whether ``results`` is what its file holds, read raw and through its class (compared as
    JSON text: a nan, of a quality the crowds' short episodes leave undefined, equals itself)."""
    text = json.dumps(results.to_json(), sort_keys=True)
    raw = json.loads(layout.results(results.FILE).read_text())
    typed = type(results).read(layout).to_json()
    return json.dumps(raw, sort_keys=True) == text == json.dumps(typed, sort_keys=True)


@pytest.fixture(scope="module")
def root(project, tmp_path_factory):
    """A copy of the tiny project root, for the stages to write into."""
    layout = Layout(tmp_path_factory.mktemp("stages") / "root")
    shutil.copytree(project[0].root, layout.root)
    return layout


@pytest.fixture(scope="module")
def chosen(root):
    return choose_settings.run(TINY, root)


@pytest.fixture(scope="module")
def evaluated(root, chosen):
    train_policies.run(TINY, root)
    return simulation_eval.run(TINY, root, shown_n_peds=4)


def test_a_stage_without_choices_names_stage_choose_settings(project, tmp_path):
    empty = Layout(tmp_path)
    with pytest.raises(FileNotFoundError, match="choose_settings"):
        choices.load_picks(empty)
    shutil.copytree(project[0].root, tmp_path / "copy")
    for stage in (simulation_eval, crowd_scaling, crowd_retraining):
        with pytest.raises(FileNotFoundError, match="choices.json.*choose_settings"):
            stage.run(TINY, Layout(tmp_path / "copy"))


def test_choose_settings_returns_what_it_wrote_and_picks_every_method(root, chosen):
    assert _written(root, chosen) and Choices.read(root) == chosen
    alternatives = sum(  # phase 2: one training and one evaluation per alternative level
        len(levels)
        for fam in choices.STUDIED.values()
        for _, levels in choices.TRAINING_FACTORS.get(fam, ())
    )
    phase_1 = sum(len(choices.plan_candidates(m)) for m in choices.STUDIED)  # one hold time
    assert chosen.n_jobs == {
        "trainings": len(choices.STUDIED) + alternatives,
        "evaluations": phase_1 + alternatives,
    }
    picks = choices.load_picks(root)
    assert set(picks) == set(choices.STUDIED) | set(choices.INHERITS)
    assert all(picks[m].to_json() == chosen.picked[m] for m in picks)
    assert chosen.episodes_per_run == TINY.choices.eval.episodes_per_run
    again = choose_settings.run(TINY, root)  # every job cached: the stage's seconds are kept
    assert again.keys == chosen.keys and again.seconds == chosen.seconds


def test_simulation_eval_writes_its_results_the_episodes_and_the_figures(root, evaluated):
    assert _written(root, evaluated.sim_eval) and _written(root, evaluated.open_loop)
    assert _written(root, evaluated.fit)
    assert set(evaluated.fit.methods) == set(METHODS) | set(REFERENCES)
    sim = evaluated.sim_eval
    ablation, _ = choices.ablation_of_anchoring(choices.load_picks(root)["GE+CNMP"])
    # the ablation: eval only; the Straight line: a reference that learns nothing
    assert set(sim.methods) == set(METHODS) | {ablation, STRAIGHT_LINE}
    assert sim.metric_validity["n_straight_line"] == sim.episodes_per_run
    assert set(sim.rollout_seconds) == set(sim.methods)
    assert sim.n_runs == 1 and sim.episodes_per_run == TINY.eval.episodes_per_run
    episodes = load_records(records_path(root.episodes, "GE+CNMP", 0))
    assert len(episodes) == sim.episodes_per_run
    assert evaluated.open_loop.method == "GE+CNMP"
    assert evaluated.open_loop.n_demos == len(load_dataset(root.demonstrations).test)
    assert root.figure(simulation_eval.SNAPSHOTS_FIGURE).stat().st_size > 0
    for s in SCENARIOS:
        assert root.figure(simulation_eval.gif_figure(s)).is_file()


def test_crowd_scaling_reuses_table_i_and_returns_what_it_wrote(root, evaluated):
    results = crowd_scaling.run(TINY, root)
    assert _written(root, results)
    assert results.view == VIEW_NEAREST and results.n_runs == 1
    assert set(results.methods) == set(TINY.crowd_scaling.methods)
    sim = evaluated.sim_eval.methods
    for m, row in results.methods.items():  # N = 4..7 are Table I's own episodes
        assert row["paper_crowds"]["pzic"] == sim[m]["pzic"]
    assert root.figure(crowd_scaling.FIGURE).is_file()


def test_crowd_retraining_builds_its_whole_result_in_its_own_root(root, chosen):
    results = crowd_retraining.run(TINY, root)
    assert _written(root, results)
    assert results.view == VIEW_EVERYONE and results.gfae_stride == 20
    assert set(results.methods) == set(TINY.crowd_scaling.retrain_methods)
    assert set(results.gfae_mse["poolings"]) == {"mean", "max", "attention"}
    crowd = root.crowd_retraining
    assert results.demonstrations == {
        name: len(getattr(load_dataset(crowd.demonstrations), name))
        for name in ("train", "val", "test")
    }
    assert results.crowd_demonstrations_quality["n_demos"] == 5 * 4 * 3
    assert crowd.gfae(0).is_file() and crowd.embeddings(0)[0].is_file()
    for name in (crowd_retraining.FIGURE, crowd_retraining.MSE_FIGURE):
        assert root.figure(name).is_file()
