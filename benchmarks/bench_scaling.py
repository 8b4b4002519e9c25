"""Cost against crowd size (issue 14), each cost with its reference measured in the same run.

- Simulator: env-steps/s of 160 environments of N = 8, 32, 64, 128, 256 agents (the robot and
  N - 1 walkers on bench_sim.py's scenes) against PySocialForce on the same scenes, one scene at
  a time; PySocialForce is timed on the first 4 scenes and on fewer steps, both shrinking with N
  (``Sizes``), its rate per env-step.
- GFAE embedding: graphs/s of z = encode(x) for complete graphs of 8 .. 256 nodes, the dense
  transformer / max-pooling GFAE (default profile) against PyG's ``TransformerConv`` +
  ``global_max_pool`` with the same weights (bench_gfae.py); z must agree to 1e-5 (asserted).
- Planning: median latency of one ``plan()`` for one robot among N = 8 .. 256 pedestrians
  (``evaluation.planning_latency`` on bench_sim.py's scene), GE+CNMP and GE+BC with untrained
  models of the default profile's sizes and a GFAE of n_max = N (N + 1 node slots).

Every cost is in ms per unit of work (env-step, graph, plan); its growth exponent k (cost ~
c N^k, least squares on log-log, ``stats.growth_exponent``) is printed and written with the
measurements to data/results/bench_scaling.json, the curves to figures/cost_scaling.png. Goals
(issue 14): the simulator at 256 agents at least 50x PySocialForce's rate, the dense GFAE at
256 nodes at least as fast as PyG's layers. Rates are wall-clock on one thread (``--threads``);
the JSON also keeps process CPU times, the steadier clock on a shared machine.

    python benchmarks/bench_scaling.py [--quick] [--out-dir .] [--threads 1]
"""

from __future__ import annotations

import argparse
import platform
from dataclasses import asdict, dataclass
from functools import partial
from importlib import metadata
from pathlib import Path

import torch
from bench_gfae import PyGEncoder, complete_graphs
from bench_sim import bench_ours, bench_pysocialforce, scene_config, world_for
from timing import median_seconds, threads
from tqdm import tqdm

from socialnav_lib.core.artefacts import library_versions
from socialnav_lib.core.atomic import write_json
from socialnav_lib.core.seeding import torch_generator
from socialnav_lib.core.stats import growth_exponent
from socialnav_lib.experiments.evaluation import planning_latency
from socialnav_lib.experiments.profiles import get_profile
from socialnav_lib.figures.crowd import plot_cost_scaling
from socialnav_lib.methods.bc.model import BC
from socialnav_lib.methods.bc.policy import BCPolicy
from socialnav_lib.methods.cnmp.model import CNMP
from socialnav_lib.methods.cnmp.policy import CNMPPolicy
from socialnav_lib.methods.encoder import CrowdEncoder
from socialnav_lib.methods.gfae.model import GFAE
from socialnav_lib.methods.learning import init_weights_

RESULTS = Path("data") / "results" / "bench_scaling.json"
FIGURE = Path("figures") / "cost_scaling.png"
SIM_GOAL = 50.0
"""Least simulator ratio at 256 agents (issue 14)."""
GFAE_GOAL = 1.0
"""Least dense / PyG embedding-throughput ratio at 256 nodes (issue 14)."""
GOAL_SIZE = 256
"""The size at which both goals are checked."""
Z_TOL = 1e-5
"""Dense and PyG embeddings must agree to this (absolute and relative)."""


@dataclass(frozen=True)
class Sizes:
    """What is timed, and how much (defaults: the full benchmark, about 2 min on one core)."""

    sim_agents: tuple[int, ...] = (8, 32, 64, 128, 256)
    """Agents per scene (robot + pedestrians) of the simulator sweep."""
    envs: int = 160
    """Environments stepped together by our simulator."""
    steps_at_8: int = 600
    """Control steps a timing of ours at 8 agents; at N agents (8 / N)^1.5 times as many."""
    psf_scenes: int = 4
    """Scenes PySocialForce steps (one at a time), the first of ours."""
    psf_steps_at_8: int = 50
    """PySocialForce steps per scene a timing at 8 agents, scaled like ``steps_at_8``."""
    min_steps: int = 3
    """Fewest steps a timing, on either side."""
    gfae_nodes: tuple[int, ...] = (8, 16, 32, 64, 128, 256)
    """Nodes per complete graph of the embedding sweep."""
    nodes_per_batch: int = 4096
    """Graphs a timing = max(8, nodes_per_batch // nodes)."""
    plan_peds: tuple[int, ...] = (8, 16, 32, 64, 128, 256)
    """Pedestrians around the robot of the planning sweep."""
    plan_calls: int = 10
    """Timed plan() calls per policy and size (after 3 untimed)."""
    repeats: int = 3
    """Timings per measurement of the simulator and the GFAE (median)."""

    def steps(self, at_8: int, n: int) -> int:
        """Steps a timing at ``n`` agents: ``at_8`` at 8 agents, fewer as the cost grows."""
        return max(self.min_steps, round(at_8 * (8 / n) ** 1.5))


QUICK = Sizes(
    sim_agents=(8, 16),
    envs=4,
    steps_at_8=3,
    psf_scenes=1,
    psf_steps_at_8=2,
    min_steps=2,
    gfae_nodes=(8, 16),
    nodes_per_batch=64,
    plan_peds=(8, 16),
    plan_calls=2,
    repeats=1,
)
"""A run of seconds that checks the code runs (tests/test_bench_scaling.py); its numbers
mean nothing."""


def simulator_costs(s: Sizes) -> dict:
    """ms per env-step of ours and of PySocialForce at each of ``s.sim_agents``."""
    wall = {"socialnav_lib.world.sim": [], "PySocialForce": []}
    cpu = {k: [] for k in wall}
    steps = {k: [] for k in wall}
    for n in tqdm(s.sim_agents, desc="simulator"):
        ours, psf = s.steps(s.steps_at_8, n), s.steps(s.psf_steps_at_8, n)
        timings = {
            "socialnav_lib.world.sim": (ours, bench_ours(n, s.envs, ours, s.repeats)),
            "PySocialForce": (psf, bench_pysocialforce(n, s.psf_scenes, psf, s.repeats)),
        }
        for name, (k, (w, c)) in timings.items():  # env-steps/s (wall, CPU) -> ms per env-step
            wall[name].append(1e3 / w)
            cpu[name].append(1e3 / c)
            steps[name].append(k)
    return {
        "title": f"Simulator, {s.envs} environments",
        "size": "agents (robot + pedestrians)",
        "unit": "ms per env-step",
        "sizes": list(s.sim_agents),
        "cost": wall,
        "cpu_cost": cpu,
        "steps": steps,
        "scenes": {"socialnav_lib.world.sim": s.envs, "PySocialForce": s.psf_scenes},
    }


def gfae_costs(s: Sizes) -> dict:
    """ms per graph of the dense and the PyG encoder at each of ``s.gfae_nodes``."""
    cfg = get_profile("default").gfae
    wall = {"dense (ours)": [], "PyG": []}
    cpu = {k: [] for k in wall}
    graphs, max_diff = [], []
    for n in tqdm(s.gfae_nodes, desc="GFAE embedding"):
        G = max(8, s.nodes_per_batch // n)
        x, mask = complete_graphs(G, n)
        dense = GFAE(cfg, n, generator=torch_generator(0, "bench_scaling", "gfae")).eval()
        pyg = PyGEncoder(dense, x, mask)
        with torch.no_grad():
            z_dense, z_pyg = dense.encode(x, mask), pyg.encode()
            torch.testing.assert_close(z_dense, z_pyg, atol=Z_TOL, rtol=Z_TOL)
            for name, fn in (("dense (ours)", partial(dense.encode, x, mask)), ("PyG", pyg.encode)):
                w, c = median_seconds(fn, s.repeats)
                wall[name].append(1e3 * w / G)
                cpu[name].append(1e3 * c / G)
        graphs.append(G)
        max_diff.append(float((z_dense - z_pyg).abs().max()))
    return {
        "title": f"GFAE embedding ({cfg.layer} / {cfg.pooling}, d = {cfg.hidden})",
        "size": "nodes per complete graph",
        "unit": "ms per graph",
        "sizes": list(s.gfae_nodes),
        "cost": wall,
        "cpu_cost": cpu,
        "graphs": graphs,
        "max_abs_diff": max_diff,
    }


def planning_policies(n_peds: int, step_dt: float) -> dict:
    """GE+CNMP and GE+BC for ``n_peds`` pedestrian slots: untrained models of the default
    profile's sizes (weights from named streams) and a GFAE of n_max = ``n_peds``."""
    prof = get_profile("default")
    gfae = GFAE(prof.gfae, n_peds + 1, generator=torch_generator(0, "bench_scaling", "gfae"))
    encoder = CrowdEncoder(gfae.eval(), n_peds)
    with torch.random.fork_rng(devices=[]):  # default init draws from the global RNG
        cnmp = CNMP(prof.cnmp, encoder.dim)
        bc = BC(prof.bc, encoder.dim + 4)  # [z, p, g]
    init_weights_(cnmp, torch_generator(0, "bench_scaling", "cnmp"))
    init_weights_(bc, torch_generator(0, "bench_scaling", "bc"))
    return {
        "GE+CNMP": CNMPPolicy("GE+CNMP", cnmp, encoder),
        "GE+BC": BCPolicy("GE+BC", bc, encoder, include_p=True, step_dt=step_dt),
    }


def planning_costs(s: Sizes) -> dict:
    """Median ms of one plan() for one robot among each of ``s.plan_peds`` pedestrians."""
    wall = {"GE+CNMP": [], "GE+BC": []}
    for n in tqdm(s.plan_peds, desc="planning"):
        world, config = world_for(n + 1), scene_config(n + 1, 0)
        for name, policy in planning_policies(n, world.dt).items():
            wall[name].append(planning_latency(policy, world, config, n_calls=s.plan_calls))
    return {
        "title": "Planning, one robot",
        "size": "pedestrians",
        "unit": "ms per plan",
        "sizes": list(s.plan_peds),
        "cost": wall,
        "calls": s.plan_calls,
    }


def with_exponents(panel: dict) -> dict:
    """``panel`` with the growth exponent k of each implementation's cost."""
    k = {name: growth_exponent(panel["sizes"], c)[0] for name, c in panel["cost"].items()}
    return {**panel, "exponent": k}


def ratio_at(panel: dict, fast: str, slow: str, clock: str = "cost") -> list[float]:
    """Rate of ``fast`` over rate of ``slow`` (= cost of slow / cost of fast) at every size."""
    return [b / a for a, b in zip(panel[clock][fast], panel[clock][slow], strict=True)]


def goal_check(panel: dict, fast: str, slow: str, goal: float) -> dict:
    """The ratio at GOAL_SIZE against ``goal`` (``met`` None where GOAL_SIZE was not timed)."""
    if GOAL_SIZE not in panel["sizes"]:
        return {"size": GOAL_SIZE, "ratio": None, "goal": goal, "met": None}
    i = panel["sizes"].index(GOAL_SIZE)
    ratio, cpu = ratio_at(panel, fast, slow)[i], ratio_at(panel, fast, slow, "cpu_cost")[i]
    return {"size": GOAL_SIZE, "ratio": ratio, "cpu_ratio": cpu, "goal": goal, "met": ratio >= goal}


def report(costs: dict, goals: dict) -> None:
    """Print every cost, ratio and exponent, and the goals."""
    for panel in costs.values():
        print(f"\n{panel['title']} [{panel['unit']}; growth exponent k of cost ~ N^k]")
        names = list(panel["cost"])
        print(f"  {panel['size']:>30s}  " + "  ".join(f"{n:>18s}" for n in names))
        for i, size in enumerate(panel["sizes"]):
            row = "  ".join(f"{panel['cost'][n][i]:18.4g}" for n in names)
            print(f"  {size:>30d}  {row}")
        print(f"  {'k':>30s}  " + "  ".join(f"{panel['exponent'][n]:18.2f}" for n in names))
    for what, g in goals.items():
        if g["met"] is None:
            print(f"\n{what}: not timed at {g['size']} (quick run)")
        else:
            verdict = "met" if g["met"] else "NOT met"
            print(
                f"\n{what} at {g['size']}: {g['ratio']:,.1f}x (CPU time {g['cpu_ratio']:,.1f}x), "
                f"goal >= {g['goal']:g}x: {verdict}"
            )


def main(argv: list[str] | None = None) -> dict:
    """Run the three sweeps, print them, write the JSON and the figure; return the results."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="tiny sizes: checks the code runs")
    parser.add_argument("--out-dir", type=Path, default=Path("."), help="root of data/, figures/")
    parser.add_argument("--threads", type=int, default=1, help="threads (0: the libraries' own)")
    args = parser.parse_args(argv)
    sizes = QUICK if args.quick else Sizes()
    with threads(args.threads):
        n_threads = torch.get_num_threads()
        costs = {
            "simulator": with_exponents(simulator_costs(sizes)),
            "gfae": with_exponents(gfae_costs(sizes)),
            "planning": with_exponents(planning_costs(sizes)),
        }
    sim, gfae = costs["simulator"], costs["gfae"]
    results = {
        "quick": args.quick,
        "threads": n_threads,
        "clock": "wall (cost), process CPU (cpu_cost)",
        "machine": {"platform": platform.platform(), "processor": platform.processor()},
        "versions": {
            **library_versions(),
            **{dist: metadata.version(dist) for dist in ("pysocialforce", "torch_geometric")},
        },
        "sizes": asdict(sizes),
        "costs": costs,
        "ratios": {
            "simulator": ratio_at(sim, "socialnav_lib.world.sim", "PySocialForce"),
            "gfae": ratio_at(gfae, "dense (ours)", "PyG"),
        },
        "goals": {
            "simulator vs PySocialForce": goal_check(
                sim, "socialnav_lib.world.sim", "PySocialForce", SIM_GOAL
            ),
            "dense GFAE vs PyG": goal_check(gfae, "dense (ours)", "PyG", GFAE_GOAL),
        },
    }
    report(costs, results["goals"])
    json_path = write_json(args.out_dir / RESULTS, results)
    figure = plot_cost_scaling(costs, args.out_dir / FIGURE)
    print(f"\nwrote {json_path} and {figure}")
    return results


if __name__ == "__main__":
    main()
