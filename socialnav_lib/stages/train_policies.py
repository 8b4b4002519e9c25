"""Stage train_policies (notebook 06): every method of Table I trained, run by run.

Each (method, run) is one job (``training.training_jobs``) through the profile's worker
processes, cut at the hold time picked for its method on validation episodes (stage
choose_settings, ``choices.json``); an artefact under the cache keyed by its config, seed and
the digests of the dataset and the embeddings, so an interrupted stage resumes.
"""

from __future__ import annotations

import time

from socialnav_lib.core.artefacts import Force
from socialnav_lib.core.layout import Layout
from socialnav_lib.core.results import Training
from socialnav_lib.experiments import choices, training
from socialnav_lib.experiments.profiles import Profile
from socialnav_lib.methods.table import METHODS


def run(profile: Profile, layout: Layout, seed: int = 0, force: Force = False) -> Training:
    """Train every method of ``methods.table.METHODS`` for its runs (``Profile.runs_of``: the
    ablations fewer); writes and returns ``training.json``."""
    picks = choices.load_picks(layout)
    runs = {m: profile.runs_of(m) for m in METHODS}
    print(f"{len(METHODS)} methods, {profile.workers} workers")
    for m in METHODS:
        print(f"{m}: {runs[m]} runs, {picks[m].label}")
    start = time.perf_counter()
    jobs = choices.picked_jobs(layout, picks, runs, profile.models, seed, force=force)
    print(f"{len(jobs)} jobs, {sum(j.cached() for j in jobs)} cached")
    trained = training.run_training(jobs, workers=profile.workers)
    path = layout.results(Training.FILE)
    results = Training(**training.training_summary(trained, time.perf_counter() - start, path))
    results.write(layout)
    print(f"{results.jobs_trained} jobs trained; wrote {path}")
    return results
