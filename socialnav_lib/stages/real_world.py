"""Stage real_world (notebook 08): Table III and Fig. 6 on each real-world dataset.

BC and GE+CNMP learn from 5 s windows of real data and are tested by replay on scenes they
never saw, beside the Straight line, Stand still and the recorded robots
(``experiments.real_world.run_experiment``: every fold of every dataset, jobs cached under the
layout's cache). The windows are read from the repository's fetched data,
``real_world.fetch.DEFAULT_DEST`` (``data/real_world`` under ``core.layout.REPOSITORY``, whatever
the working directory; ``python -m socialnav_lib.real_world fetch`` fills it), not from the output
folder, so that a run into another folder (the smoke runs of ``nox -s reproduce``) reads the same
data; without them the stage stops before writing anything, naming the folder and the fetch
command. Writes one results file per dataset (``results.RealWorld.file_of(dataset)``) and its
Fig. 6 (:func:`figure_path`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from socialnav_lib.core.artefacts import Force
from socialnav_lib.core.layout import Layout
from socialnav_lib.core.results import RealWorld
from socialnav_lib.experiments.profiles import Profile
from socialnav_lib.experiments.real_world import LEARNT_METHODS, run_experiment
from socialnav_lib.experiments.real_world_results import SAMPLE_RULE, results_json, samples
from socialnav_lib.figures.real_world import plot_real_world_samples
from socialnav_lib.real_world.fetch import DEFAULT_DEST

FIGURE = "real_world_samples_{dataset}.png"
"""Fig. 6's file name for one dataset, under ``layout.figures``."""


@dataclass(frozen=True)
class RealWorldResults:
    """What stage real_world wrote: one Table III per dataset."""

    datasets: dict[str, RealWorld]
    """{dataset: its results (``RealWorld.file_of(dataset)``)}, in the profile's order."""


def figure_path(layout: Layout, dataset: str) -> Path:
    """Fig. 6 (sample test windows of run 0) of ``dataset`` under ``layout``."""
    return layout.figure(FIGURE.format(dataset=dataset))


def run(
    profile: Profile,
    layout: Layout,
    seed: int = 0,
    force: Force = False,
    *,
    data_dir: str | Path = DEFAULT_DEST,
) -> RealWorldResults:
    """Run ``profile.real_world`` for ``profile.n_runs`` folds on the fetched data in ``data_dir``
    (default: the repository's, module doc); writes and returns each dataset's results and draws its
    Fig. 6 by ``real_world_results.SAMPLE_RULE``."""
    cfg = profile.real_world
    print(
        f"profile {profile.name}: {profile.n_runs} folds x {len(LEARNT_METHODS)} learnt methods x "
        f"{len(cfg.datasets)} datasets, {profile.workers} workers; data from "
        f"{data_dir}"
    )
    start = time.perf_counter()
    outcomes = run_experiment(
        cfg,
        layout,
        data_dir,
        n_runs=profile.n_runs,
        seed=seed,
        workers=profile.workers,
        force=force,
    )
    seconds = time.perf_counter() - start
    n_computed = sum(bool(j["computed"]) for o in outcomes.values() for j in o.jobs)
    print(f"real-world stage in {seconds / 60:.1f} min ({n_computed} jobs computed, others cached)")
    print(f"Fig. 6 rule: {SAMPLE_RULE}")
    out = {}
    for d, outcome in outcomes.items():
        name = RealWorld.file_of(d)
        out[d] = RealWorld.from_json(results_json(outcome, seconds), name)
        print(f"wrote {out[d].write(layout, name)}")
        windows, records = samples(outcome, cfg.n_samples)
        figure = plot_real_world_samples(
            windows,
            records,
            figure_path(layout, d),
            title=f"{outcome.source.title.partition(' (')[0]}: run 0's test windows where the "
            f"methods' paths differ most ({len(outcome.splits)} folds by scene)",
        )
        print(f"wrote {figure}")
    return RealWorldResults(out)
