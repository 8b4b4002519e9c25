"""The cost-scaling benchmark runs end to end at toy size (``--quick``) and writes its results;
no timing is asserted (the growth-exponent fit has its own test in test_stats.py)."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_quick_benchmark_writes_every_cost_with_its_exponent(tmp_path):
    for reference in ("pysocialforce", "torch_geometric"):
        if importlib.util.find_spec(reference) is None:
            pytest.skip(f"{reference} not installed (the `bench` extra)")
    env = {
        **os.environ,
        "NUMBA_DISABLE_JIT": "1",  # PySocialForce's numba compilation alone takes ~10 s
        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
    }
    script = ROOT / "benchmarks" / "bench_scaling.py"
    cmd = [sys.executable, str(script), "--quick", "--out-dir", str(tmp_path)]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    results = json.loads((tmp_path / "data" / "results" / "bench_scaling.json").read_text())
    assert (tmp_path / "figures" / "cost_scaling.png").stat().st_size > 0
    assert set(results["costs"]) == {"simulator", "gfae", "planning"}
    for panel in results["costs"].values():
        for name, cost in panel["cost"].items():
            assert len(cost) == len(panel["sizes"]) and all(c > 0 for c in cost), name
            assert isinstance(panel["exponent"][name], float), name
    assert max(results["costs"]["gfae"]["max_abs_diff"]) <= 1e-5
    assert all(g["met"] is None for g in results["goals"].values())  # 256 is not timed
    assert "growth exponent" in done.stdout


IMPORT_PSF = """
import logging, sys
sys.path.insert(0, sys.argv[1])
import bench_sim
root = logging.getLogger()
before = (root.level, list(root.handlers))
bench_sim.import_pysocialforce()
print("restored" if (root.level, list(root.handlers)) == before else "changed")
"""


def test_pysocialforce_is_imported_without_debug_lines_nor_a_log_file(tmp_path):
    if importlib.util.find_spec("pysocialforce") is None:
        pytest.skip("pysocialforce not installed (the `bench` extra)")
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
    }
    cmd = [sys.executable, "-c", IMPORT_PSF, str(ROOT / "benchmarks")]
    done = subprocess.run(cmd, env=env, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.strip() == "restored"
    assert "DEBUG" not in done.stdout + done.stderr, done.stderr[:2000]
    assert not (tmp_path / "file.log").exists()


def test_cost_figure_defines_its_exponent_k(tmp_path, monkeypatch):
    from socialnav_lib.figures import crowd
    from tests.test_crowd_scaling import drawn

    panel = {"title": "simulator", "size": "agents N", "unit": "s per step", "sizes": [8, 16]}
    panel |= {"cost": {"ours": [1.0, 2.0]}, "exponent": {"ours": 1.0}}
    fig = drawn(monkeypatch, crowd.plot_cost_scaling, {"sim": panel}, tmp_path / "c.png")
    legend = fig.axes[0].get_legend()
    assert legend.get_title().get_text() == "k: cost ~ N^k (least-squares fit in log-log)"
    assert [t.get_text() for t in legend.get_texts()] == ["ours (k = 1.00)"]
