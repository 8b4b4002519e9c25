"""The method families: one module each, one :class:`Family` object each, in :data:`FAMILIES`.

A family is what the pipeline needs to know of a model to train it, store it and drive with
it: its config class, its planning config class, how to train it on the demonstrations'
trajectories, how to rebuild it from a checkpoint's info and how to wrap it as a
:class:`~socialnav_lib.world.rollout.Policy`. The built-in families are

- ``cnmp`` (:mod:`socialnav_lib.methods.cnmp.family`): GE+CNMP and its ablations;
- ``bc`` (:mod:`socialnav_lib.methods.bc.family`): BC and GE+BC;
- ``diffusion`` (:mod:`socialnav_lib.methods.diffusion.family`): Diffusion Policy;
- ``kernel`` (:mod:`socialnav_lib.methods.kernel.family`): Kernel regression, a non-parametric
  reference row (not a method of the paper).

The methods (Table I's rows and our ablations) are data: ``table.METHODS`` names a family and
a crowd state per method (:mod:`socialnav_lib.methods.table`, a module of its own because each
row checks on construction that its family is registered), and
:mod:`socialnav_lib.methods.policy` turns a checkpoint back into a model and a policy through
the family it records. A new family is one module that calls :func:`register`; no other module
compares family names. Jobs carry a family's name, never the object, and worker
processes look it up in their own registry: a family must be registered on import of a module
the workers import too (as the built-in ones are on import of this package).

The package sits below the experiments layer (docs/architecture.md): it imports models,
policies and the world, never an experiment, a stage or the report layer
(``tests/test_method_registry.py`` checks it).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields, replace
from typing import Any

from torch import nn

from socialnav_lib.methods.encoder import CrowdEncoder
from socialnav_lib.methods.learning import TrainHistory, Trajectories
from socialnav_lib.world.rollout import Policy

Trainer = Callable[
    [Any, Trajectories, Trajectories, bool, int, bool], tuple[nn.Module, TrainHistory, dict]
]
"""``train(cfg, train, val, include_p, seed, progress) -> (model, history, info)``: the model of
lowest validation loss on the demonstrations' trajectories ``train`` / ``val``
(``learning.Trajectories``; ``include_p``: the state holds the robot position beside z), its
training history and what its checkpoint's info must hold to rebuild it (e.g. input widths)."""
Builder = Callable[[Any, Mapping[str, Any]], nn.Module]
"""``build(cfg, info) -> model``: an untrained model of the checkpoint's shape (``info``:
its checkpoint's info), into which the stored weights are loaded."""
Wrapper = Callable[[str, nn.Module, CrowdEncoder, Mapping[str, Any], Any], Policy]
"""``policy(name, model, encoder, info, plan) -> Policy``: the closed-loop policy of a trained
model on the crowd states of ``encoder``, planning by ``plan`` (an instance of the family's
plan config class)."""
Forecaster = Callable[[nn.Module, CrowdEncoder, Mapping[str, Any], Any, Any], Any]
"""``forecast(model, encoder, info, plan, context) -> positions``: the open-loop prediction
of a trained model on a recorded demonstration (``forecast.ForecastContext``: the record, the
conditioning steps, the offsets ahead), the robot's predicted world positions
(n_starts, n_offsets, 2) [m], NaN where the family predicts nothing (e.g. a one-step model at
offset 0). Used by the fit measure (``fit``), never by the closed loop."""


@dataclass(frozen=True)
class Family:
    """One method family (module docstring)."""

    name: str
    """Key in :data:`FAMILIES`, stored as ``family`` in every checkpoint's info."""
    config: type
    """The model's config dataclass (its defaults: the ``default`` profile's sizes)."""
    plan: type
    """The policy's planning config dataclass (its defaults: the family's default planning)."""
    cost: int
    """Relative training and planning cost, higher is slower: pending jobs are submitted from
    the most costly, so that the long ones do not end up last on one worker."""
    train: Trainer
    """How to train it (:data:`Trainer`)."""
    build: Builder
    """How to rebuild it from a checkpoint (:data:`Builder`)."""
    policy: Wrapper
    """How to drive with it (:data:`Wrapper`)."""
    forecast: Forecaster | None = None
    """How it predicts open loop (:data:`Forecaster`; None: not measured by ``fit``)."""

    def configure(self, cfg: Any, overrides: Mapping[str, Any]) -> Any:
        """``cfg`` (an instance of :attr:`config`) with a method's ``overrides`` of its fields
        (e.g. ``{"lambda_state": 0.0}``); ValueError naming a field the config lacks."""
        if not isinstance(cfg, self.config):
            raise ValueError(
                f"family {self.name}: expected a {self.config.__name__}, got {type(cfg).__name__}"
            )
        names = {f.name for f in fields(self.config)}
        unknown = sorted(set(overrides) - names)
        if unknown:
            raise ValueError(f"family {self.name}: {self.config.__name__} has no field {unknown}")
        return replace(cfg, **overrides) if overrides else cfg


FAMILIES: dict[str, Family] = {}
"""Every registered family by name (the built-in ones are registered on import)."""


def register(family: Family) -> Family:
    """Add ``family`` to :data:`FAMILIES` (ValueError if its name is taken) and return it."""
    if family.name in FAMILIES and FAMILIES[family.name] is not family:
        raise ValueError(f"family {family.name!r} is already registered")
    FAMILIES[family.name] = family
    return family


def family(name: str) -> Family:
    """The registered family ``name``; ValueError naming the registered ones otherwise."""
    if name not in FAMILIES:
        raise ValueError(f"family: expected one of {', '.join(FAMILIES)}, got {name!r}")
    return FAMILIES[name]
