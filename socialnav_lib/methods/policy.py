"""From a trained checkpoint to a closed-loop policy, through the family it records.

A training artefact (``training.train_job``, ``experiments.real_world``) is a folder with the
model's checkpoint (:data:`MODEL_FILE`, ``checkpoints``), whose info names the method, its
family and crowd state, and the sizes and frame the model was trained in.
:func:`load_model` rebuilds the model through its family (``Family.build``) and
:func:`make_policy` wraps it (``Family.policy``) with the planning settings of
:class:`PlanConfigs`, so that the evaluation never looks at a method's name.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from socialnav_lib.core.checkpoints import load_checkpoint
from socialnav_lib.core.checkpoints import read_info as read_checkpoint_info
from socialnav_lib.methods.bc.policy import BCPlanConfig
from socialnav_lib.methods.cnmp.policy import CNMPPlanConfig
from socialnav_lib.methods.diffusion.policy import DiffusionPlanConfig
from socialnav_lib.methods.encoder import CrowdEncoder
from socialnav_lib.methods.gfae.model import GFAE
from socialnav_lib.methods.kernel.model import KernelPlanConfig
from socialnav_lib.methods.registry import family
from socialnav_lib.world.rollout import Policy

MODEL_FILE = "model.safetensors"
"""The checkpoint inside a training artefact (``checkpoints``: its info names the method, its
family and crowd state, the sizes and frame it was trained in, and how its training went)."""


def _config_from_json(cls: type, data: Mapping[str, Any]):
    """A config dataclass from its canonical JSON (lists back to tuples where the field is one)."""
    values = {}
    for f in dataclasses.fields(cls):
        if f.name in data:
            v = data[f.name]
            default = f.default if f.default is not dataclasses.MISSING else None
            values[f.name] = tuple(v) if isinstance(default, tuple) and isinstance(v, list) else v
    return cls(**values)


def read_info(entry: str | Path) -> dict:
    """The info of a training artefact's checkpoint (``checkpoints.read_info``, verified)."""
    return read_checkpoint_info(Path(entry) / MODEL_FILE)


def load_model(entry: str | Path) -> tuple[torch.nn.Module, dict]:
    """(model in eval mode on the CPU, info) of a training artefact; the weights are read from
    checkpoint (weights only, nothing unpickled, verified) into a model built from its info."""
    state, info = load_checkpoint(Path(entry) / MODEL_FILE)
    try:
        fam = family(info["family"])
    except ValueError as exc:
        raise ValueError(f"{Path(entry) / MODEL_FILE}: info field 'family': {exc}") from None
    model = fam.build(_config_from_json(fam.config, info["model_config"]), info)
    model.load_state_dict(state)
    return model.eval(), info


@dataclass(frozen=True)
class PlanConfigs:
    """How the wrappers plan (each family's ``policy`` module); part of every evaluation key."""

    cnmp: CNMPPlanConfig = CNMPPlanConfig()
    """GE+CNMP and its ablations."""
    bc: BCPlanConfig = BCPlanConfig()
    """BC and GE+BC."""
    diffusion: DiffusionPlanConfig = DiffusionPlanConfig()
    """Diffusion Policy."""
    kernel: KernelPlanConfig = KernelPlanConfig()
    """Kernel regression (the reference row; its bandwidths)."""

    def for_family(self, name: str) -> Any:
        """The planning config of family ``name``: its field here, or for a family without one
        the default of its plan config class (``Family.plan``)."""
        if name in {f.name for f in dataclasses.fields(self)}:
            return getattr(self, name)
        return family(name).plan()


def make_policy(
    entry: str | Path,
    gfae: GFAE | None,
    plans: PlanConfigs = PlanConfigs(),  # noqa: B008
    name: str | None = None,
    nearest: bool = False,
) -> Policy:
    """The :class:`~socialnav_lib.world.rollout.Policy` of a training artefact: the wrapper of its
    family on its crowd state (``gfae``, required when the checkpoint was trained on GFAE
    embeddings, else ignored), named ``name`` (default: the trained method's name), seeing
    the nearest N_max pedestrians of a larger crowd if ``nearest`` (``CrowdEncoder``).
    Diffusion Policy samples from the run's training seed stream."""
    model, info = load_model(entry)
    if info["crowd"] == "gfae" and gfae is None:
        raise ValueError(f"gfae: {info['method']} needs its run's GFAE, got None")
    gfae = gfae if info["crowd"] == "gfae" else None
    encoder = CrowdEncoder(gfae, info["n_max"], info["centre"], info["scale"], nearest)
    fam = family(info["family"])
    return fam.policy(name or info["method"], model, encoder, info, plans.for_family(fam.name))
