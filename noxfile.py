"""Sessions: install, test, lint, smoke run (and its reproducibility check), full replication,
benchmarks and report.

Quickstart (README): ``pip install nox && nox -s replicate`` and ``pip install nox && nox -s tests``.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import nox

nox.options.sessions = ["tests", "lint"]
nox.options.reuse_existing_virtualenvs = True

PYTHON = "3.11"
TORCH = "torch==2.13.0"  # a CPU build; a looser pin downloads a multi-GB CUDA build


CONSTRAINTS = "constraints.txt"
"""The exact versions of every package that computed the committed results: what the sessions
install (the same numbers need the same libraries; README, Reproducibility)."""


def install(session: nox.Session, *extras: str) -> None:
    """Install torch first (pinned), then the project in editable mode with ``extras``, every
    package at its version in :data:`CONSTRAINTS`."""
    session.install(TORCH, "-c", CONSTRAINTS)
    spec = f".[{','.join(extras)}]" if extras else "."
    session.install("-e", spec, "-c", CONSTRAINTS)


SHARED_DATA = Path("..") / "shared" / "data"  # the real-world data folder beside the checkout
OTHER_KERNELS = {"ATEN_CPU_CAPABILITY": "default", "ONEDNN_MAX_CPU_ISA": "SSE41"}
"""Set outside for reproduce's second run: other CPU kernels, which the pin overrides
(``socialnav_lib.pin_cpu_kernels``); without the pin its results would differ."""


def fetch_real_world(session: nox.Session) -> None:
    """Fill data/real_world/ (checksums verified) before anything is installed: copied from the
    local data folder when there is one, else downloaded at the pinned commits; where neither
    can be done the session stops at once, naming both ways (the fetch needs only the standard
    library, so it runs in the session's bare environment)."""
    way = ["--from", str(SHARED_DATA)] if SHARED_DATA.is_dir() else ["--download"]
    try:
        session.run("python", "-m", "socialnav_lib.real_world", "fetch", *way)
    except nox.command.CommandFailed:
        session.error(
            "the real-world data could not be fetched (see above): give this machine access to "
            "GitHub, or copy a local copy of the data with `python -m socialnav_lib.real_world "
            "fetch --from DIR`, then run this session again"
        )


@nox.session(python=PYTHON)
def tests(session: nox.Session) -> None:
    """Run the unit tests."""
    install(session, "test", "dask")
    session.run("pytest", *session.posargs)


@nox.session(python=PYTHON)
def lint(session: nox.Session) -> None:
    """Check style with ruff (library, tests, benchmarks, notebooks)."""
    session.install("ruff>=0.6")
    paths = ["socialnav_lib", "tests", "benchmarks", "notebooks", "noxfile.py"]
    session.run("ruff", "check", *paths)
    session.run("ruff", "format", "--check", *paths)


def run_smoke(session: nox.Session, out: Path, *args: str, env: dict | None = None) -> None:
    """The whole pipeline at toy size into ``out`` (created empty), ``env`` set outside."""
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    pipeline = ["python", "-m", "socialnav_lib.pipeline", "--profile", "smoke"]
    session.run(*pipeline, "--out-dir", str(out), *args, env=env)


@nox.session(python=PYTHON, default=False)
def smoke(session: nox.Session) -> None:
    """Run the whole pipeline at toy size into a temporary folder."""
    fetch_real_world(session)
    install(session)
    run_smoke(session, Path(session.create_tmp()) / "smoke", *session.posargs)


@nox.session(python=PYTHON, default=False)
def reproduce(session: nox.Session) -> None:
    """Check reproducibility: two smoke runs from nothing must give identical results.

    The same seed both times, the second with other CPU kernels asked for outside (which the pin
    overrides); wall times and cache keys are left out of the comparison."""
    fetch_real_world(session)
    install(session)
    tmp = Path(session.create_tmp())
    run_smoke(session, tmp / "run_a", *session.posargs)
    compare = ["--compare", str(tmp / "run_a")]
    run_smoke(session, tmp / "run_b", *session.posargs, *compare, env=OTHER_KERNELS)


@nox.session(python=PYTHON, default=False)
def replicate(session: nox.Session) -> None:
    """Run the full replication (default profile) into data/, figures/ and paper_results.md.

    Another profile (``-- --profile smoke``) writes to ``runs/PROFILE`` unless ``--out-dir DIR``
    says otherwise. The data are fetched first; a whole run of the default profile ends by
    comparing its results with the committed ones."""
    fetch_real_world(session)
    install(session)
    session.run("python", "-m", "socialnav_lib.pipeline", *session.posargs)


@nox.session(python=PYTHON, default=False)
def bench(session: nox.Session) -> None:
    """Run the benchmarks: ratios against reference implementations, and cost against size.

    Writes data/results/bench_scaling.json and figures/cost_scaling.png."""
    install(session, "bench")
    for script in sorted(Path("benchmarks").glob("bench_*.py")):
        session.run("python", str(script))


@nox.session(python=PYTHON, default=False)
def report(session: nox.Session) -> None:
    """Rebuild paper_results.md from the results (``-- --check`` fails if it differs)."""
    install(session)
    session.run("python", "-m", "socialnav_lib.report", *session.posargs)
