"""The replication pipeline: every stage notebook in order, through papermill.

``python -m socialnav_lib.pipeline [--profile NAME] [--out-dir DIR] [--only STAGE ...] [--force]``

Each stage is a notebook under ``notebooks/`` run with the same parameters (``profile``,
``seed``, ``out_dir``, and ``force`` and ``force_since`` where the notebook has them: where its
stage caches anything); its executed copy is kept under
``data/executed/``. What a stage prints, and its text progress bars (jobs done of all, elapsed,
time left), are streamed to this terminal as they come. Stages reuse their artefacts when their inputs are unchanged, so an interrupted
run resumes. With ``--force`` every stage gets ``force_since`` = the call's start time, so an
artefact is recomputed at most once per call (one a later stage also needs, such as the runs 0 and
1 that choose_settings trains for train_policies, is kept; :func:`artefacts.reusable`). The wall
time of each stage is written to ``data/results/timings_<profile>.json``.

Before the first stage, :func:`preflight` checks in seconds every input that no stage makes (the
notebooks, the real-world data's checksums, the output and ``--compare`` folders) and the CPU
kernels (README, Reproducibility); a whole run of the default profile under seed 0 ends by
comparing its results with those committed in the checkout (:func:`compare_with_committed`).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from socialnav_lib.core.atomic import write_bytes, write_json
from socialnav_lib.core.layout import REPOSITORY as ROOT
from socialnav_lib.core.layout import Layout
from socialnav_lib.core.result_checks import compare_results
from socialnav_lib.core.results import Environment
from socialnav_lib.experiments.folder_profile import check_folder
from socialnav_lib.experiments.profiles import PROFILE_NAMES, get_profile
from socialnav_lib.stages import STAGES
from socialnav_lib.stages import stage as stage_named

NOTEBOOKS = ROOT / "notebooks"
"""The stage notebooks (``Stage.notebook`` names a file here)."""
FORCE_PARAMETERS = ("force", "force_since")
"""The parameters a notebook has only where its stage caches anything (not ``scenarios``)."""


def prerequisites(name: str) -> list[str]:
    """Every stage that must have run before stage ``name`` (what it needs, and what those
    need), in pipeline order; ValueError naming the stage if it is unknown."""
    needed, todo = set(), list(stage_named(name).needs)
    while todo:
        earlier = todo.pop()
        if earlier not in needed:
            needed.add(earlier)
            todo.extend(stage_named(earlier).needs)
    return [s.name for s in STAGES if s.name in needed]


def missing_input_hint(name: str, exception: str, selected: list[str]) -> str:
    """What to run first when stage ``name`` failed with ``exception`` (``"Name: message"``)
    because an input is missing (a FileNotFoundError): the prerequisite stages that were not
    selected in this call, as a command line. An empty string for any other failure or when
    every prerequisite was selected."""
    if not exception.startswith("FileNotFoundError"):
        return ""
    first = [s for s in prerequisites(name) if s not in selected]
    if not first:
        return ""
    return (
        f"stage {name} reads what stage(s) {', '.join(first)} write; run them first with the "
        f"same profile, seed and output folder: python -m socialnav_lib.pipeline --only "
        f"{' '.join(first)}"
    )


def stage_names() -> list[str]:
    """Names of the stages whose notebook exists, in pipeline order."""
    return [s.name for s in STAGES if (NOTEBOOKS / s.notebook).is_file()]


def environment(profile: str, seed: int) -> dict:
    """The machine and library versions of this run (``data/results/environment.json``)."""
    import platform
    from importlib.metadata import PackageNotFoundError, version

    libraries = {}
    for name in ("numpy", "scipy", "torch", "torch_geometric", "diffusers", "scikit-learn"):
        try:
            libraries[name] = version(name)
        except PackageNotFoundError:
            libraries[name] = None
    cpu = platform.processor() or platform.machine()
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.is_file():
        names = [
            ln.split(":", 1)[1].strip()
            for ln in cpuinfo.read_text().splitlines()
            if ln.startswith("model name")
        ]
        cpu = names[0] if names else cpu
    return {
        "python": platform.python_version(),
        "platform": platform.platform(terse=True),
        "cpu": cpu,
        "cores": os.cpu_count() or 1,
        "cpu_kernels": cpu_kernels(),
        "libraries": libraries,
        "profile": profile,
        "seed": seed,
    }


def cpu_kernels() -> dict:
    """The CPU kernels this process computes with: the pin's variables as they stand
    (``socialnav_lib.CPU_PIN``; None where unset), ATen's capability in use and numpy's
    dispatched instruction sets that are on."""
    import numpy as np
    import torch

    import socialnav_lib

    names = [*socialnav_lib.CPU_PIN, *socialnav_lib.CPU_PIN_DEFAULTS, socialnav_lib.PIN_VARIABLE]
    try:  # numpy 2's table of dispatch targets and whether each is on in this process
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    except ImportError:  # another numpy: its own description
        numpy_on = None
    else:
        numpy_on = [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]
    return {
        "variables": {name: os.environ.get(name) for name in names},
        "aten_capability": torch.backends.cpu.get_cpu_capability(),
        "numpy_dispatch": numpy_on,
        "numpy": np.__version__,
    }


def cpu_pin_problem(kernels: dict) -> str:
    """Why this process's kernels (:func:`cpu_kernels`) are not those of the committed results
    (ATen at AVX2, numpy at most AVX2); an empty string when they are."""
    import socialnav_lib

    variables = kernels["variables"]
    off = variables.get(socialnav_lib.PIN_VARIABLE) == "off"
    if off or variables.get("NPY_DISABLE_CPU_FEATURES") is None:  # set by the pin alone
        return f"the CPU pin is off ({socialnav_lib.PIN_VARIABLE}=off) or not applied on this CPU"
    if kernels["aten_capability"] != "AVX2":
        return (
            f"ATen runs {kernels['aten_capability']} kernels, not AVX2 (this CPU lacks AVX2, or "
            f"{socialnav_lib.ATEN_VARIABLE} asks for another capability)"
        )
    above = [f for f in kernels["numpy_dispatch"] or () if f.startswith(("X86_V4", "AVX512"))]
    if above:
        return f"numpy dispatches {', '.join(above)} (numpy was imported before socialnav_lib)"
    return ""


def check_writable(folder: Path, option: str) -> None:
    """ValueError naming ``option`` when ``folder`` (made if missing) is not a folder this
    process can write into."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        raise ValueError(
            f"{option} {folder}: not a folder this user can write into ({exc})"
        ) from None


def check_real_world_data(root: Path) -> None:
    """ValueError, naming the folder and the fetch command, when the real-world data under
    ``root`` are missing or not the pinned files (``fetch.verify``)."""
    from socialnav_lib.real_world.fetch import verify

    try:
        verify(root)
    except (FileNotFoundError, ValueError) as exc:
        raise ValueError(f"the real-world stage's data: {exc}") from None


def preflight(
    profile: str, out_dir: Path, selected: list[str], seed: int, compare: Path | None = None
) -> Layout:
    """Every input of the selected stages that no earlier stage makes, checked in seconds before
    anything runs or is written: the notebooks and their pairing, the real-world data and their
    checksums (where stage real_world is selected), the output folder's profile and
    writability, and ``compare``'s results; ValueError naming the first problem and the command
    that solves it. Prints a warning when the CPU kernels are not those of the committed
    results (:func:`cpu_pin_problem`). Returns the output folder's layout."""
    from socialnav_lib.notebook_runner import check_pairing
    from socialnav_lib.real_world.fetch import DEFAULT_DEST

    for stage in STAGES:
        if stage.name in selected:
            notebook = NOTEBOOKS / stage.notebook
            if not notebook.is_file():
                raise ValueError(f"stage {stage.name}: notebook {notebook} not found")
            check_pairing(notebook)  # a paired .ipynb holding newer edits than the .py
    if out_dir.exists() and not out_dir.is_dir():
        raise ValueError(f"--out-dir {out_dir}: a file, not a folder")
    layout = Layout(out_dir)
    check_folder(layout, profile, seed)
    if compare is not None and not any(Layout(compare).results_dir.glob("*.json")):
        found = Layout(compare).results_dir
        raise ValueError(f"--compare {compare}: no results (*.json) under {found}")
    if "real_world" in selected:
        check_real_world_data(DEFAULT_DEST)
    check_writable(layout.results_dir, "--out-dir")  # last: it makes the folder
    problem = cpu_pin_problem(cpu_kernels())
    if problem:
        print(f"[pipeline] warning: {problem}; the results may differ from the committed ones")
    return layout


def run(
    profile: str,
    out_dir: Path,
    only: list[str] | None,
    force: bool,
    seed: int,
    compare: Path | None = None,
) -> dict:
    """Run the selected stages; returns {stage: wall seconds}. ``force``: recompute every
    artefact the stages use, each at most once in this call. Before anything is written,
    ValueError names an unknown profile or stage, a negative seed, or what :func:`preflight`
    finds. A whole run of the default profile under seed 0 ends with its comparison with the
    results committed in the checkout (:func:`compare_with_committed`)."""
    from socialnav_lib.notebook_runner import NotebookError, notebook_parameters, run_notebook
    from socialnav_lib.report.build import build_report, write_report

    get_profile(profile)  # fails early on an unknown profile
    if seed < 0:
        raise ValueError(f"--seed: expected an integer >= 0, got {seed}")
    known = [s.name for s in STAGES]
    selected = known if not only else only
    for name in selected:
        if name not in known:
            raise ValueError(
                f"unknown stage {name!r} for --only; expected one of {', '.join(known)}"
            )
    out_dir = out_dir.resolve()
    layout = preflight(profile, out_dir, selected, seed, compare)
    timings_path = layout.timings(profile)
    timings = json.loads(timings_path.read_text()) if timings_path.is_file() else {}
    write_json(layout.results(Environment.FILE), environment(profile, seed), 2)
    start_all = time.perf_counter()
    force_since = time.time() if force else 0.0  # artefacts made after it count as fresh
    failed = []
    for stage in STAGES:
        if stage.name not in selected:
            continue
        print(f"[pipeline] stage {stage.name}: notebooks/{stage.notebook} (profile {profile})")
        start = time.perf_counter()
        params = {"profile": profile, "seed": seed, "out_dir": str(out_dir)}
        if set(FORCE_PARAMETERS) <= set(notebook_parameters(NOTEBOOKS / stage.notebook)):
            params |= {"force": force, "force_since": force_since}
        try:
            run_notebook(
                NOTEBOOKS / stage.notebook,
                layout.executed(profile, stage.notebook),
                params,
                cwd=ROOT,
                progress=False,  # the stage's own output and bars are streamed instead
                stream=True,
            )
        except NotebookError as exc:  # keep what the other stages give; fail at the end
            hint = missing_input_hint(stage.name, exc.exception, selected)
            print(f"[pipeline] stage {stage.name} FAILED:\n{exc}" + (f"\n{hint}" if hint else ""))
            failed.append(f"{stage.name} ({hint})" if hint else stage.name)
            continue
        timings[stage.name] = time.perf_counter() - start
        write_json(timings_path, timings, indent=2)
        print(f"[pipeline] stage {stage.name} done in {timings[stage.name] / 60:.1f} min")
    total = time.perf_counter() - start_all
    print(f"[pipeline] {len(selected)} stage(s) in {total / 60:.1f} min; timings in {timings_path}")
    report_path = write_report(out_dir, build_report(out_dir))
    print(f"[pipeline] wrote {report_path}")
    if failed:
        raise RuntimeError(f"stage(s) failed: {', '.join(failed)} (see the errors above)")
    if not only and (profile, seed) == ("default", 0):
        print(f"[pipeline] {compare_with_committed(out_dir)}")
    return timings


def committed_results(dest: Path, root: Path = ROOT) -> Path | None:
    """Write the results files of the checkout's last commit (``git show HEAD:data/results/...``)
    under ``dest/data/results``; returns ``dest``, or None where ``root`` is no git checkout (or
    git is missing) or its commit holds no results."""

    def git(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(["git", "-C", str(root), *args], capture_output=True, check=False)

    try:
        listed = git("ls-tree", "--name-only", "HEAD", Layout(Path()).results_dir.as_posix() + "/")
    except OSError:
        return None
    names = [n for n in listed.stdout.decode().splitlines() if n.endswith(".json")]
    if listed.returncode != 0 or not names:
        return None
    for name in names:
        shown = git("show", f"HEAD:{name}")
        if shown.returncode != 0:
            return None
        write_bytes(Layout(dest).results(Path(name).name), shown.stdout)
    return dest


def compare_with_committed(out_dir: Path) -> str:
    """One line: whether ``out_dir``'s results are those committed in the checkout (exactly,
    :func:`compare_results`), and where not, which files and fields differ."""
    with tempfile.TemporaryDirectory() as tmp:
        if committed_results(Path(tmp)) is None:
            return (
                f"no committed results to compare with: {ROOT} is not a git checkout with results"
            )
        diffs = compare_results(out_dir, Path(tmp))
    if not diffs:
        return "results identical to the committed results"
    return (
        "results NOT identical to the committed results (another torch or numpy, or a CPU "
        "without AVX2; README, Reproducibility): " + "; ".join(diffs)
    )


def default_out_dir(profile: str) -> Path:
    """Where a call without ``--out-dir`` writes: the working directory (the project root) for
    the default profile, whose results are the committed ones; ``runs/PROFILE`` for another."""
    return Path(".") if profile == "default" else Path("runs") / profile


def _root_seed(text: str) -> int:
    """``--seed``: an integer >= 0 (argparse names the option when it is not)."""
    try:
        seed = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}") from None
    if seed < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {seed}")
    return seed


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; the exit status is in the epilog (one line on stderr for a
    status of 2, no traceback)."""
    parser = argparse.ArgumentParser(
        prog="python -m socialnav_lib.pipeline",
        description="The whole replication: every stage notebook in order (scenarios ... "
        "crowd_retraining), each reusing its cached artefacts, so an interrupted run resumes; "
        "then paper_results.md. Every input that no stage makes (the notebooks, the real-world "
        "data, the output folder) is checked before the first stage; a whole run of the default "
        "profile ends by comparing its results with the committed ones.",
        epilog="Exit status: 0 done; 1 a stage failed, or the results differ from --compare's; "
        "2 a bad argument or an output folder that holds results of another profile or seed "
        "(both found before anything is run or written), or invalid results for the report.",
    )
    parser.add_argument(
        "--profile",
        default="default",
        help=f"one of {', '.join(PROFILE_NAMES)} (default: default, the committed results)",
    )
    parser.add_argument(
        "--out-dir",
        type=Path,
        help="where data/ and figures/ go (default: the project root for the default profile, "
        "runs/PROFILE for another, so a trial never mixes with the committed results)",
    )
    parser.add_argument(
        "--only", nargs="+", metavar="STAGE", choices=stage_names(), help="run only these stages"
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="recompute even if cached (each artefact once per call)",
    )
    parser.add_argument(
        "--seed", type=_root_seed, default=0, help="root seed of the whole run (default: 0)"
    )
    parser.add_argument(
        "--compare", type=Path, metavar="DIR", help="then check the results equal those in DIR"
    )
    args = parser.parse_args(argv)
    if args.profile not in PROFILE_NAMES:
        parser.error(
            f"unknown profile {args.profile!r}; expected one of {', '.join(PROFILE_NAMES)}"
        )
    out_dir = default_out_dir(args.profile) if args.out_dir is None else args.out_dir
    try:
        run(args.profile, out_dir, args.only, args.force, args.seed, args.compare)
    except ValueError as exc:  # an argument, an input, the folder's profile or the results
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:  # a stage failed; its error is printed above
        print(f"error: {exc}", file=sys.stderr)
        return 1
    if args.compare is not None:
        diffs = compare_results(out_dir, args.compare)
        for line in diffs:
            print(f"[pipeline] not reproduced: {line}")
        if diffs:
            return 1
        print(f"[pipeline] results identical to those in {args.compare}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
