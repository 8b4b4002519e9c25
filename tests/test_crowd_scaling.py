"""Navigation against crowd size (issue 14): the crowd protocol, the demonstrator's cached
rollouts, the results structure, the verdict rule on hand-made numbers, the report section and
the figure."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from PIL import Image

from socialnav_lib.core import seeding
from socialnav_lib.core.layout import Layout
from socialnav_lib.demos.dataset import DemoConfig, quality
from socialnav_lib.demos.reference_policies import StandStill, StraightLine
from socialnav_lib.experiments import crowd_scaling
from socialnav_lib.experiments.evaluation import EvalConfig, eval_configs, evaluate
from socialnav_lib.figures.crowd import plot_crowd_scaling
from socialnav_lib.report.crowd import CROWD_FILE, crowd_scaling_section, crowd_verdict
from socialnav_lib.report.format import load_paper_reference
from socialnav_lib.world import metrics, scenarios
from socialnav_lib.world.sim import WorldConfig

TABLE_I = EvalConfig(per_sub_scenario=1, time_limit=4.0)
STUDY = crowd_scaling.CrowdScalingConfig(per_sub_scenario=1)
PAPER = load_paper_reference()


def test_crowd_protocol_draws_n_people_in_n_slots_from_the_crowd_seeds():
    for n in crowd_scaling.UNSEEN_NS:
        cfg, world = STUDY.protocol(n, TABLE_I)
        configs = eval_configs(cfg, world)
        assert world.n_max == n and cfg.nearest and cfg.time_limit == TABLE_I.time_limit
        assert [(c.scenario, c.n_peds) for c in configs] == [(s, n) for s in scenarios.SCENARIOS]
        assert len(configs) == cfg.episodes_per_run
        assert all(c.seed == scenarios.crowd_config_seed(c.scenario, n, 0) for c in configs)
    with pytest.raises(ValueError, match="n_peds"):
        STUDY.protocol(7, TABLE_I)
    with pytest.raises(ValueError, match="crowd_size"):
        EvalConfig(crowd_size=9, seed_base=seeding.CROWD_SEED_BASE)
    with pytest.raises(ValueError, match="seed_base"):
        EvalConfig(crowd_size=8)
    with pytest.raises(ValueError, match="methods"):
        crowd_scaling.CrowdScalingConfig(methods=("BC",))
    with pytest.raises(ValueError, match="sizes"):
        scenarios.generate_crowds(1, sizes=(9,))


def test_demonstrator_jobs_cover_table_i_and_every_crowd_and_are_cached(tmp_path):
    demos = DemoConfig(time_limit=2.0)  # 2 s of each: the job, not the planner, is tested
    jobs = crowd_scaling.demonstrator_jobs(STUDY, TABLE_I, WorldConfig(), demos, Layout(tmp_path))
    assert [j.eval_cfg.crowd_size for j in jobs] == [0, *crowd_scaling.UNSEEN_NS]
    crowds = [j.cost for j in jobs[1:]]  # pedestrians over the episodes: larger crowds first
    assert crowds == sorted(crowds) and crowds[0] == 4 + 8 * len(scenarios.SCENARIOS)
    job = jobs[1]  # N = 8
    first = crowd_scaling.demonstrator_job(job)
    again = crowd_scaling.demonstrator_job(job)
    assert not first["cached"] and again["cached"] and job.cached()
    assert first["artefact"] == again["artefact"]
    (records,) = crowd_scaling.load_job_records([again])
    assert [(r.scenario, r.n_peds) for r in records] == [(s, 8) for s in scenarios.SCENARIOS]
    assert jobs[2].entry != job.entry and replace(job, force=True).cached() is False


@pytest.fixture(scope="module")
def summary():
    """Two 'methods' (the straight line as GE+CNMP, standing still as BC), two identical runs,
    on Table I's N = 4, 7 sub-scenarios of scenario 1 and the crowds of 8 (4 s episodes)."""
    world = WorldConfig()
    table_i = [c for c in eval_configs(TABLE_I, world) if c.scenario == 1 and c.n_peds in (4, 7)]
    crowd, crowd_world = STUDY.protocol(8, TABLE_I)
    crowds = eval_configs(crowd, crowd_world)
    records = {}
    for name, policy in (("GE+CNMP", StraightLine()), ("BC", StandStill())):
        a = evaluate(policy, world, table_i, time_limit=4.0, progress=False)
        b = evaluate(policy, crowd_world, crowds, time_limit=4.0, progress=False)
        records[name] = (a, b)
    demo = records["GE+CNMP"]

    def rows(recs):
        return [metrics.episode_row(r) for r in recs]

    return crowd_scaling.crowd_summary(
        {m: [rows(a), rows(a)] for m, (a, _) in records.items()},
        {m: [rows(b), rows(b)] for m, (_, b) in records.items()},
        rows(demo[0]),
        rows(demo[1]),
        quality(demo[1], DemoConfig().ending),
    ), records


def test_summary_has_every_method_n_metric_and_run(summary):
    out, records = summary
    json.dumps(out)  # JSON-serialisable
    assert out["n_runs"] == 2 and out["episodes"] == {"4": 1, "7": 1, "8": 4}
    ge = out["methods"]["GE+CNMP"]
    assert sorted(ge["per_n"], key=int) == ["4", "7", "8"]
    pooled = metrics.aggregate(records["GE+CNMP"][0])  # Table I's numbers: N = 4..7 pooled
    assert ge["paper_crowds"]["pzic"] == [pooled["pzic"]] * 2
    at_8 = metrics.aggregate(records["GE+CNMP"][1])
    assert ge["per_n"]["8"]["izic"] == [at_8["izic"]] * 2
    assert out["demonstrator"]["per_n"]["8"]["mdtp"] == pytest.approx(at_8["mdtp"])
    assert out["demonstrator"]["quality"]["n_demos"] == 4
    with pytest.raises(ValueError, match="same methods"):
        crowd_scaling.crowd_summary({"GE+CNMP": [[]]}, {"BC": [[]]}, [], [], None)


def _results(count_advantage, mdtp_advantage, paper_advantage, spread=0.02):
    """A crowd_scaling.json with GE+CNMP and BC, 5 runs: IZIC and PZIC of BC above GE+CNMP's by
    ``count_advantage(N)``, MDTP of GE+CNMP above BC's by ``mdtp_advantage(N)``, both by
    ``paper_advantage`` on the paper's crowds; run noise ``spread``."""
    noise = spread * np.array([-2.0, -1.0, 0.0, 1.0, 2.0])
    shift = np.array([0.0, 0.01, -0.01, 0.02, -0.02])  # BC's run noise differs: defined t-tests

    def row(base, a_count, a_mdtp):
        ge = {"izic": base + noise, "pzic": 2 * base + noise, "mdtp": 1.0 + a_mdtp + noise}
        bc = {k: v - (a_mdtp if k == "mdtp" else -a_count) + shift for k, v in ge.items()}
        for d in (ge, bc):
            d |= {"success": np.full(5, 100.0), "collisions": np.zeros(5)}
        return [{k: v.tolist() for k, v in d.items()} for d in (ge, bc)]

    per_n = {n: row(0.1 * n, count_advantage(n), mdtp_advantage(n)) for n in NS}
    paper = row(0.5, paper_advantage, paper_advantage)
    methods = {
        m: {"per_n": {str(n): rows[i] for n, rows in per_n.items()}, "paper_crowds": paper[i]}
        for i, m in enumerate(("GE+CNMP", "BC"))
    }
    demo = {str(n): {k: v[0] for k, v in rows[0].items()} for n, rows in per_n.items()}
    obj = {
        "ns": list(NS),
        "paper_ns": [4, 5, 6, 7],
        "n_runs": 5,
        "episodes": {str(n): 4 for n in NS},
        "methods": methods,
        "demonstrator": {"per_n": demo},
        "view": "the nearest 7",
    }
    return {CROWD_FILE: obj}


NS = crowd_scaling.NS
PER_PED = lambda a: lambda n: a * n  # noqa: E731  (the same advantage per pedestrian)
CONST = lambda a: lambda n: a  # noqa: E731


@pytest.mark.parametrize(
    ("counts", "mdtp", "verdict"),
    [
        (PER_PED(0.05), CONST(0.3), "unchanged"),  # ahead everywhere, the same size
        (PER_PED(0.05), lambda n: 0.3 if n <= 12 else -0.3, "changes in sign"),  # reverses
        (PER_PED(0.05), lambda n: 0.3 if n <= 12 else 0.0, "changes in sign"),  # fades
        (lambda n: 0.05 * n * n, CONST(0.3), "changes in size"),  # grows faster than N
        (CONST(0.3), CONST(0.3), "changes in size"),  # constant counts: less per pedestrian
    ],
)
def test_crowd_verdict_follows_the_rule(counts, mdtp, verdict):
    got, evidence = crowd_verdict(_results(counts, mdtp, 0.3), PAPER["table_I"])
    assert got == verdict, evidence
    assert len(evidence) == 4 and "lowest success rate" in evidence[-1]


def test_crowd_verdict_names_each_sign_and_size_word():
    t = PAPER["table_I"]
    _, ev = crowd_verdict(_results(PER_PED(0.05), lambda n: 0.3 if n <= 12 else -0.3, 0.3), t)
    assert "Sign: reverses" in ev[2] and "N = 30: behind" in ev[2] and "Sign: holds" in ev[0]
    _, ev = crowd_verdict(_results(PER_PED(0.05), lambda n: 0.3 if n <= 12 else 0.0, 0.3), t)
    assert "Sign: fades" in ev[2] and "N = 20: level" in ev[2]
    _, ev = crowd_verdict(_results(lambda n: 0.0 if n <= 7 else 0.3, CONST(0.3), 0.0), t)
    assert "Sign: emerges" in ev[0] and "level with BC" in ev[0]
    _, ev = crowd_verdict(_results(lambda n: 0.05 * n * n, CONST(0.3), 0.3), t)
    assert ev[0].endswith("grows") and ev[2].endswith("no trend")
    _, ev = crowd_verdict(_results(CONST(0.3), CONST(0.3), 0.3), t)
    assert ev[1].endswith("shrinks")
    assert crowd_verdict({}, t)[0] == "not tested yet"


def test_crowd_section_marks_significant_differences_and_says_not_run():
    text = crowd_scaling_section(_results(PER_PED(0.05), CONST(0.3), 0.3), PAPER)
    assert "**unchanged**" in text and "| 4..7 (Table I) |" in text
    pzic = text.split("### PZIC")[1].split("###")[0]
    assert "N = 30" in pzic and pzic.count("†") == len(NS)  # BC differs from GE+CNMP at every N
    assert "Not run yet" in crowd_scaling_section({}, PAPER)


def test_crowd_section_says_whether_n_4_to_7_are_table_i_numbers():
    results = _results(PER_PED(0.05), CONST(0.3), 0.3)
    pooled = {m: v["paper_crowds"] for m, v in results[CROWD_FILE]["methods"].items()}
    same = results | {"sim_eval.json": {"methods": pooled}}
    assert "pooled equal Table I's numbers" in crowd_scaling_section(same, PAPER)
    other = {m: v | {"pzic": [x + 0.1 for x in v["pzic"]]} for m, v in pooled.items()}
    text = crowd_scaling_section(results | {"sim_eval.json": {"methods": other}}, PAPER)
    assert "*Not Table I's checkpoints*" in text and "2 of 10" in text


def test_crowd_figure_is_a_readable_image(tmp_path, summary):
    path = plot_crowd_scaling(summary[0], tmp_path / "crowd_scaling.png")
    with Image.open(path) as im:
        assert im.size[0] > 800 and im.size[1] > 400


def drawn(monkeypatch, plot, *args, **kwargs):
    """The matplotlib Figure that ``plot(*args, **kwargs)`` saves."""
    from socialnav_lib.figures import common

    figures, save = [], common.save_figure
    monkeypatch.setattr(
        common, "save_figure", lambda fig, path: figures.append(fig) or save(fig, path)
    )
    plot(*args, **kwargs)
    (fig,) = figures
    return fig


def legend_texts(fig) -> list[str]:
    return [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]


def test_crowd_figures_say_what_is_shaded_and_what_the_bands_span(tmp_path, monkeypatch, summary):
    results = summary[0] | {"view": crowd_scaling.VIEW_NEAREST}
    fig = drawn(monkeypatch, plot_crowd_scaling, results, tmp_path / "a.png")
    texts = legend_texts(fig)
    assert "band: lowest to highest run" in texts and "training range (N = 4..7)" in texts
    assert "GE+CNMP" in texts and "Demonstrator" in texts
    success = next(ax for ax in fig.axes if ax.get_ylabel() == "Success rate (%)")
    assert success.get_ylim() == (-2, 102)
    title = fig._suptitle.get_text()
    assert "nearest N_max = 7 pedestrians" in title and "CrowdEncoder" not in title
    retrained = drawn(
        monkeypatch, plot_crowd_scaling, results, tmp_path / "b.png", trained=crowd_scaling.NS
    )
    assert f"Table I's sizes (N = 4..7); trained on N = 4..{max(crowd_scaling.NS)}" in legend_texts(
        retrained
    )
