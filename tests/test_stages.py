"""The stage modules: what each writes and returns, at toy size, and the one signature of their
``run`` (the rule that a stage never imports another stage: tests/test_layers.py)."""

from __future__ import annotations

import inspect
import json
from dataclasses import MISSING, fields, replace
from pathlib import Path

import pytest

import socialnav_lib.stages as stages_pkg
from socialnav_lib.core.layout import Layout
from socialnav_lib.core.results import TSNE, DemonstrationsQuality, GFAEAblation
from socialnav_lib.demos.dataset import DemoConfig, load_dataset
from socialnav_lib.experiments.profiles import get_profile
from socialnav_lib.methods.gfae.model import GFAEConfig
from socialnav_lib.report.table1 import quality_table
from socialnav_lib.report.table2 import table_ii
from socialnav_lib.report.tsne import tsne_table, tsne_tests_table
from socialnav_lib.stages import STAGES, demonstrations, embeddings_tsne, gfae_ablation, scenarios
from socialnav_lib.world import scenarios as scen

PACKAGE = Path(stages_pkg.__file__).parent
STAGE_FILES = sorted(p for p in PACKAGE.glob("*.py") if p.name != "__init__.py")

TOY = replace(
    get_profile("smoke"),
    n_runs=1,
    workers=0,
    demos=DemoConfig(
        per_sub_scenario=3,
        split=(1, 1, 1),
        time_limit=4.0,
        hold_time=1.0,
        sub_scenarios=(*((s, 7) for s in scen.SCENARIOS), (1, 4)),  # two N: the cross-N test
    ),
    gfae=GFAEConfig(hidden=8, decoder_hidden=8, batch_size=64, max_epochs=2, patience=2),
    gfae_stride=4,
    tsne_points=60,
)
"""15 demonstrations of 4 s (one sub-scenario per scenario with 7 pedestrians, and scenario 1
with 4), one run, no worker processes, a tiny GFAE."""


def _same(a, b) -> bool:
    """Whether two results are the same JSON (NaN, as ``atomic.write_json`` writes it,
    equal to NaN)."""
    return json.dumps(a.to_json(), sort_keys=True) == json.dumps(b.to_json(), sort_keys=True)


def test_every_stage_has_a_run_of_the_one_signature() -> None:
    for path in STAGE_FILES:
        params = list(inspect.signature(stages_pkg.stage(path.stem).module.run).parameters)
        assert params[:4] == ["profile", "layout", "seed", "force"], path.name
    assert {s.name for s in STAGES} >= {p.stem for p in STAGE_FILES}


def test_scenarios_draws_one_configuration_per_scenario(tmp_path: Path) -> None:
    layout = Layout(tmp_path)
    out = scenarios.run(TOY, layout, n_peds=5, duration=1.0)
    assert out.figure == layout.figure(scenarios.FIGURE) and out.figure.stat().st_size > 0
    assert list(out.kinds) == list(scen.SCENARIOS)
    assert all(len(k) == 5 for k in out.kinds.values())
    assert out.seeds == {s: scen.config_seed(s, 5, 0, TOY.demos.seed_base) for s in scen.SCENARIOS}


@pytest.fixture(scope="module")
def toy_run(tmp_path_factory):
    """Stages demonstrations, gfae_ablation and embeddings_tsne in order on a fresh root."""
    layout = Layout(tmp_path_factory.mktemp("stages"))
    demos = demonstrations.run(TOY, layout)
    ablation = gfae_ablation.run(TOY, layout)
    tsne = embeddings_tsne.run(TOY, layout)
    return layout, demos, ablation, tsne


def test_demonstrations_writes_what_it_returns(toy_run) -> None:
    layout, demos, _, _ = toy_run
    assert _same(DemonstrationsQuality.read(layout), demos)
    assert demos.n_demos == 15 == len(load_dataset(layout.demonstrations).records)
    assert set(demos.per_scenario) == {str(s) for s in scen.SCENARIOS}
    assert demos.collection_seconds is not None and demos.stop["hold_time"] == 1.0
    assert layout.figure(demonstrations.FIGURE).is_file()
    for s in scen.SCENARIOS:
        assert layout.figure(demonstrations.gif_name(s)).read_bytes()[:3] == b"GIF"
    assert "scenario 4" in quality_table(demos.to_json())
    again = demonstrations.run(TOY, layout)  # reuses the stored dataset
    assert _same(again, demos)


def test_gfae_ablation_writes_what_it_returns(toy_run) -> None:
    layout, _, ablation, _ = toy_run
    assert _same(GFAEAblation.read(layout), ablation)
    assert len(ablation.runs) == 9 and all(len(v) == 1 for v in ablation.runs.values())
    assert ablation.jobs_trained == 9 and ablation.provenance["profile"] == "smoke"
    assert layout.gfae(0).is_file() and not layout.gfae(1).exists()
    assert len(table_ii(ablation.to_json()).splitlines()) == 5
    again = gfae_ablation.run(TOY, layout)  # every job cached: the training time is kept
    assert again.jobs_trained == 0 and again.seconds == ablation.seconds
    assert again.keys == ablation.keys and again.runs == ablation.runs


def test_embeddings_tsne_writes_what_it_returns(toy_run) -> None:
    layout, _, _, tsne = toy_run
    assert _same(TSNE.read(layout), tsne)
    assert tsne.n_points == 60 and tsne.run == 0 and tsne.seed == 0
    assert all(layout.embeddings(0)[i].is_file() for i in (0, 1))
    assert layout.figure(embeddings_tsne.FIGURE).is_file()
    assert "GFAE z, 2-D t-SNE" in tsne_table(tsne.to_json())
    assert tsne.format == 2 and tsne.tests["n_demos"] == 15 and tsne.tests["runs"]["full"] == 1
    cell = tsne.tests["scores"]["cross_n_knn"]["tsne2d"]["shuffled"]
    assert cell["gfae"]["interval"][0] <= cell["gfae"]["value"] <= cell["gfae"]["interval"][1]
    assert "Cross-N k-NN accuracy | 2-D t-SNE map | shuffled" in tsne_tests_table(tsne.tests)


@pytest.mark.parametrize("cls", [DemonstrationsQuality, GFAEAblation, TSNE])
def test_a_results_file_missing_a_field_names_the_file_and_the_field(toy_run, cls) -> None:
    layout = toy_run[0]
    obj = json.loads(layout.results(cls.FILE).read_text())
    name = sorted(f.name for f in fields(cls) if f.default is MISSING)[-1]
    del obj[name]
    broken = Layout(layout.root / "broken")
    broken.results(cls.FILE).parent.mkdir(parents=True, exist_ok=True)
    broken.results(cls.FILE).write_text(json.dumps(obj))
    with pytest.raises(
        ValueError, match=rf"{cls.FILE}: missing field '{name}' \(written by stage {cls.STAGE}\)"
    ):
        cls.read(broken)
    with pytest.raises(FileNotFoundError, match=f"run stage {cls.STAGE}"):
        cls.read(Layout(layout.root / "empty"))


def test_null_cpu_seconds_and_collection_seconds_read_back(tmp_path: Path) -> None:
    layout = Layout(tmp_path)
    fields = dict(jobs=[], jobs_trained=0, keys=[], provenance={}, runs={}, seconds=1.0)
    ablation = GFAEAblation(cpu_seconds=None, seconds_this_call=1.0, **fields)
    ablation.write(layout)
    assert GFAEAblation.read(layout) == ablation
    q = DemonstrationsQuality(None, "demonstrator", 0, {}, {}, {})
    q.write(layout)
    assert DemonstrationsQuality.read(layout) == q
