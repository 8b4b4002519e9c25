"""Stage choose_settings (notebook 05): the settings the paper leaves open, picked on
validation episodes.

Every candidate of every studied method (``choices.candidates``: the hold time after the
arrival, GE+CNMP's anchoring and context observations, the re-planning period) is trained on
the profile's study runs and driven in closed loop on the validation configurations; the rule
written before the comparison ran (``choices.pick``) picks one per method, and the methods not
studied inherit theirs (``choices.inherited``). Training and evaluation jobs are cached
artefacts (the picked checkpoints are those Table I's runs reuse).
"""

from __future__ import annotations

import time

from socialnav_lib.core.artefacts import Force
from socialnav_lib.core.executor import shared_pool
from socialnav_lib.core.layout import Layout
from socialnav_lib.core.results import Choices
from socialnav_lib.experiments import choice_study, choices, training
from socialnav_lib.experiments.profiles import Profile


def run(profile: Profile, layout: Layout, seed: int = 0, force: Force = False) -> Choices:
    """Run the validation study of ``profile.choices`` (``choice_study.run_study``); writes and
    returns ``choices.json``."""
    study = profile.choices
    n_candidates = sum(len(choices.candidates(m, study.hold_times)) for m in choices.STUDIED)
    print(
        f"profile {profile.name}: {n_candidates} candidates of {list(choices.STUDIED)} x runs "
        f"{study.runs} on {study.eval.episodes_per_run} validation episodes each"
    )
    start = time.perf_counter()
    with shared_pool(profile.workers):  # one process pool for the stage
        summary, jobs = choice_study.run_study(
            layout, study, profile.models, profile.world, seed, profile.workers, force
        )
    path = layout.results(Choices.FILE)
    seconds = training.stage_seconds(path, jobs, time.perf_counter() - start)
    results = Choices(**summary, **seconds)
    results.write(layout)
    print(f"wrote {path.resolve()} ({results.seconds / 60:.1f} min)")
    return results
