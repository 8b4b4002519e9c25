"""One profile per output folder: which profile and root seed a folder's results come from.

``environment.json`` (written by the pipeline at the start of every call) names the profile and
root seed of the folder. The results files that record a run count (``n_runs``, ``choices.json``'s
``runs``) or a value fixed by the root seed (``tsne.json``'s ``seed``, ``choices.json``'s
``seed_base``) must agree with that profile (:func:`expected`). The pipeline refuses to run
another profile or seed into a folder that already holds stage results (:func:`check_folder`),
and the report refuses a folder whose files disagree (:func:`mismatches`), naming the files: a
report must never print one profile's name over another profile's tables.

A results file that records none of these values cannot be told apart (``default`` and ``paper``
share their run counts); the pipeline's check, made before any stage runs, covers it.
"""

from __future__ import annotations

from collections.abc import Mapping
from fnmatch import fnmatch
from typing import Any

from socialnav_lib.core.artefacts import read_json_object
from socialnav_lib.core.layout import Layout
from socialnav_lib.core.results import Environment, kind_of
from socialnav_lib.experiments.profiles import get_profile


def expected(profile: str, seed: int) -> dict[str, dict[str, Any]]:
    """{results file name pattern: {field: the value profile ``profile`` under root ``seed``
    writes}} for every results field that records the profile or the root seed."""
    p = get_profile(profile, seed)
    runs = {"n_runs": p.n_runs}
    return {
        "sim_eval.json": runs,
        "open_loop.json": runs,
        "crowd_scaling.json": runs,
        "crowd_retraining.json": {"n_runs": p.crowd_scaling.retrain_runs},
        "real_world_*.json": runs,
        "choices.json": {"runs": list(p.choices.runs), "seed_base": p.choices.eval.seed_base},
        "tsne.json": {"seed": seed},
    }


def mismatches(results: Mapping[str, Any], profile: str, seed: int) -> list[str]:
    """One line per results field of ``results`` ({file name: parsed object}) that another
    profile or root seed wrote than ``profile`` under ``seed``: ``"file: field = got (profile
    P, seed S writes want)"``; empty when every file agrees."""
    want = expected(profile, seed)
    out = []
    for name, obj in sorted(results.items()):
        for pattern, values in want.items():
            if not fnmatch(name, pattern) or not isinstance(obj, Mapping):
                continue
            for key, value in values.items():
                if key in obj and obj[key] != value:
                    out.append(
                        f"{name}: {key} = {obj[key]!r} (profile {profile}, seed {seed} writes "
                        f"{value!r})"
                    )
    return out


def is_stage_results(name: str) -> bool:
    """Whether ``name`` is a results file that a pipeline stage writes (not ``environment.json``,
    the benchmarks' file or the timings)."""
    cls = kind_of(name)
    return cls is not None and cls is not Environment and not cls.STAGE.startswith("(")


def check_folder(layout: Layout, profile: str, seed: int) -> None:
    """ValueError, before anything is written, when ``layout`` already holds stage results of
    another profile or root seed than ``profile`` under ``seed``: the message names the folder's
    profile and seed, the files that disagree and the way out. A folder without stage results
    takes any profile."""
    files = sorted(p for p in layout.results_dir.glob("*.json") if is_stage_results(p.name))
    if not files:
        return
    problems = []
    env_path = layout.results(Environment.FILE)
    if env_path.is_file():
        env = Environment.read_path(env_path)
        if (env.profile, env.seed) != (profile, seed):
            problems.append(f"{Environment.FILE}: profile {env.profile}, seed {env.seed}")
    problems += mismatches({p.name: read_json_object(p) for p in files}, profile, seed)
    if problems:
        raise ValueError(
            f"{layout.results_dir} holds results of another profile or seed than this call's "
            f"(profile {profile}, seed {seed}): {'; '.join(problems)}. Write this run to its own "
            f"folder with --out-dir DIR, or delete {layout.results_dir} to start this folder "
            "over (cached artefacts are kept and reused where their keys match)"
        )
