"""The pipeline's stages: one module per notebook, each a thin ``run`` over the jobs layer.

Every stage module exports ``run(profile, layout, seed=0, force=False) -> Results``:

- ``profile``: the :class:`~socialnav_lib.experiments.profiles.Profile` (already under the root seed,
  ``profiles.get_profile(name, seed)``), where every size comes from;
- ``layout``: the :class:`~socialnav_lib.core.layout.Layout` of the output folder, where every path
  comes from;
- ``seed``: the root seed (the run seeds, ``seeding.run_seed``);
- ``force``: recompute the artefacts even if cached (``artefacts.Force``: a Unix time keeps
  those made after it);

and returns its typed results (``socialnav_lib.core.results``), after writing them and its figures.
A stage module imports the jobs layer and the layers below it, never another stage; what a stage
needs of an earlier one it reads from the files that stage wrote (its results, through the
results class, which names the stage to run when the file is missing). The notebooks under
``notebooks/`` are a parameters cell, one ``run`` call and the displays.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from types import ModuleType


@dataclass(frozen=True)
class Stage:
    """One pipeline stage."""

    name: str
    """Short name (``--only``; the module ``socialnav_lib.stages.<name>``)."""
    notebook: str
    """File name under ``notebooks/``."""
    needs: tuple[str, ...] = ()
    """Names of the earlier stages whose files this stage reads."""

    @property
    def module(self) -> ModuleType:
        """The stage's module (imported on first use: stages import torch)."""
        return importlib.import_module(f"{__name__}.{self.name}")


STAGES = (
    Stage("scenarios", "01_scenarios.py"),
    Stage("demonstrations", "02_demonstrations.py"),
    Stage("gfae_ablation", "03_gfae_ablation.py", ("demonstrations",)),
    Stage("embeddings_tsne", "04_embeddings_tsne.py", ("demonstrations", "gfae_ablation")),
    Stage("choose_settings", "05_choose_settings.py", ("demonstrations", "embeddings_tsne")),
    Stage(
        "train_policies",
        "06_train_policies.py",
        ("demonstrations", "embeddings_tsne", "choose_settings"),
    ),
    Stage(
        "simulation_eval",
        "07_simulation_eval.py",
        ("demonstrations", "choose_settings", "train_policies"),
    ),
    Stage("real_world", "08_real_world.py"),
    Stage(
        "crowd_scaling",
        "09_crowd_scaling.py",
        ("demonstrations", "choose_settings", "train_policies", "simulation_eval"),
    ),
    Stage("crowd_retraining", "10_crowd_retraining.py", ("demonstrations", "choose_settings")),
)
"""Stages in pipeline order; names are the keys of ``timings_<profile>.json``."""


def stage(name: str) -> Stage:
    """The stage called ``name``; ValueError naming the known stages otherwise."""
    for s in STAGES:
        if s.name == name:
            return s
    raise ValueError(f"unknown stage {name!r}; expected one of {', '.join(s.name for s in STAGES)}")
