# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Navigation in simulation (paper Table I, Fig. 3)
#
# Every trained method (notebook 06) drives the robot in closed loop among reactive Social Force
# pedestrians, on the same fresh configurations for every method and run: `per_sub_scenario`
# per sub-scenario (10 x 16 = 160 episodes per run at the default profile), drawn from the
# evaluation seed range (disjoint from the demonstrations'), 60 s time limit. The policies plan
# through one interface (`socialnav_lib/policies.py`: the CNMP, BC and Diffusion Policy
# wrappers) and the shared carrot controller; the evaluation never looks at a method's name.
# Each method plans with the settings picked for it on validation episodes (notebook 05,
# `data/results/choices.json`); GE+CNMP is evaluated once more with the other anchoring of its
# mean path, as an ablation row.
# Each (method, run) rollout is an artefact under `data/cache/sim_eval/` keyed by the
# checkpoint's digest and the protocol (an interrupted stage resumes).
#
# Table I: mean +- sample std over runs; bold per column the best and every method whose paired
# t-test against it has p > 0.05, as in the paper; the Demonstrations row is our demonstrator.
# Writes every episode to `data/episodes/simulation/<method>_run<r>.npz`,
# `data/results/sim_eval.json`, `data/results/open_loop.json` (the open-loop check of GE+CNMP's
# mean path on the held-out demonstrations), `figures/snapshots_ge_cnmp.png` and
# `figures/ge_cnmp_scenario{1..4}.gif`.

# %%
import json
import time
from pathlib import Path

from IPython.display import Image, display

from socialnav_lib import choices, open_loop, plots, training
from socialnav_lib.artefacts import force_once, write_json
from socialnav_lib.dataset import load_dataset
from socialnav_lib.evaluation import eval_configs, records_path, summarise_runs
from socialnav_lib.families.methods import METHODS
from socialnav_lib.metrics import success
from socialnav_lib.profiles import get_profile
from socialnav_lib.records import records_by_method_run, save_records
from socialnav_lib.report_tables import open_loop_table, table_i_section
from socialnav_lib.scenarios import SCENARIOS
from socialnav_lib.stats import PAPER_REFERENCE, load_paper_reference

# %% tags=["parameters"]
profile = "default"  # profile name, see socialnav_lib.profiles (protocol, runs, workers)
seed = 0  # root seed of the trained runs (as in notebook 06) and of the configurations
out_dir = "."  # project root where data/ and figures/ are written
force = False  # re-run every evaluation rollout even if its artefact is cached
force_since = 0.0  # with force: keep the artefacts made after this Unix time (0: none)
shown_method = "GE+CNMP"  # method of the snapshots and GIFs (paper Fig. 3: ours)
shown_run = 0  # run of the shown episodes
shown_n_peds = 7  # pedestrians in the shown episodes (the largest N if none has this many)

# %%
force = force_once(force, force_since)  # pipeline --force: each artefact once per call
cfg = get_profile(profile, seed)
world = cfg.world
out = Path(out_dir)
episodes_dir = out / "data" / "episodes" / "simulation"
results_path = out / "data" / "results" / "sim_eval.json"
quality_path = out / "data" / "results" / "demonstrations_quality.json"
open_loop_path = out / "data" / "results" / "open_loop.json"
snapshots_path = out / "figures" / "snapshots_ge_cnmp.png"
gif_paths = {s: out / "figures" / f"ge_cnmp_scenario{s}.gif" for s in SCENARIOS}
configs = eval_configs(cfg.eval, world)
print(f"profile {profile}: {cfg.n_runs} runs x {len(METHODS)} methods x {len(configs)} episodes")

# %%
start = time.perf_counter()
picks = choices.load_picks(out)
holds = {m: (picks[m].hold,) for m in METHODS}
jobs = training.training_jobs(out, cfg.n_runs, cfg.models, seed, holds=holds)
trained = training.load_trained(jobs)
evals = training.run_evaluations(
    choices.table_i_eval_jobs(trained, picks, out, cfg.eval, world, force), workers=cfg.workers
)
records = records_by_method_run(evals)
for name, runs in records.items():
    for run, recs in enumerate(runs):
        save_records(records_path(episodes_dir, name, run), recs)
print(f"{sum(not e['cached'] for e in evals)} rollouts run; episodes in {episodes_dir.resolve()}")

# %% [markdown]
# ## Parameters and planning latency (median ms of one planning call for one robot, run 0)

# %%
run0 = [r for r in trained if r["run"] == 0]
param_counts = {r["method"]: r["parameter_count"] for r in run0}
latency_config = next(c for c in configs if c.n_peds == max(x.n_peds for x in configs))
plans = {m: choices.plan_configs(picks[m]) for m in param_counts}
latency_ms = training.planning_latencies(
    run0, out, world, latency_config, cfg.eval.latency_calls, plans
)
for name in param_counts:
    print(f"{name:22s} {param_counts[name]:>10,} parameters  {latency_ms[name]:8.2f} ms")

# %%
summary = summarise_runs(records, param_counts, latency_ms)
summary |= training.stage_seconds(results_path, evals, time.perf_counter() - start)
summary["rollout_seconds"] = {m: [e["seconds"] for e in evals if e["method"] == m] for m in records}
write_json(results_path, summary)
print(f"wrote {results_path.resolve()} (stage: {summary['seconds'] / 60:.1f} min)")

# %% [markdown]
# ## Table I, our extra rows and metrics, and the per-scenario breakdown

# %%
results = {"sim_eval.json": summary}
if quality_path.is_file():
    results["demonstrations_quality.json"] = json.loads(quality_path.read_text())
paper_params = json.loads(PAPER_REFERENCE.read_text())["param_counts"]["approximate"]
print(table_i_section(results, load_paper_reference(), paper_params))

# %% [markdown]
# ## Open-loop check: where does GE+CNMP's mean path end?
#
# Conditioned on one observation of each held-out (test split) demonstration at 20 %, 50 % and
# 80 % of its way to the goal, the distance of the predicted mean path to the goal at the
# demonstration's end and 10 s later, and its closest approach (every run's GE+CNMP).

# %%
dataset = load_dataset(out / "data" / "demonstrations")
check = open_loop.check_checkpoints([r for r in trained if r["method"] == "GE+CNMP"], out, dataset)
write_json(open_loop_path, check)
print(open_loop_table(check))
print(f"wrote {open_loop_path.resolve()}")

# %% [markdown]
# ## Qualitative episodes (paper Fig. 3): one per scenario, time from left to right

# %%
shown = training.shown_episodes(records[shown_method][shown_run], shown_n_peds)
for s, rec in shown.items():
    print(f"scenario {s}: seed {rec.seed}, N = {rec.n_peds}, success {success(rec)}")
written = plots.plot_snapshots(world, shown, snapshots_path)
print(f"wrote {written.resolve()}")
display(Image(filename=str(written)))

# %%
for s, gif in gif_paths.items():
    plots.save_episode_gif(world, shown[s], gif)
    print(f"wrote {gif.resolve()} ({gif.stat().st_size / 1e6:.2f} MB)")
