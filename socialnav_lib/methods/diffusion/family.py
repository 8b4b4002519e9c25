"""The Diffusion Policy family (``diffusion.model.DiffusionPolicy``,
``diffusion.policy.DiffusionPolicyWrapper``)."""

from __future__ import annotations

from dataclasses import replace

from socialnav_lib.methods.bc.model import bc_episodes
from socialnav_lib.methods.diffusion.model import DiffusionConfig, DiffusionPolicy, train_diffusion
from socialnav_lib.methods.diffusion.policy import (
    DiffusionPlanConfig,
    DiffusionPolicyWrapper,
    diffusion_forecast,
)
from socialnav_lib.methods.registry import Family, register


def _train(cfg, train, val, include_p, seed, progress):
    episodes = bc_episodes(train, include_p=include_p)
    model, hist = train_diffusion(cfg, episodes, bc_episodes(val, include_p), seed, progress)
    return model, hist, {"obs_dim": model.obs_dim, "act_dim": model.act_dim}


def _build(cfg, info):
    return DiffusionPolicy(replace(cfg, device="cpu"), info["obs_dim"], info["act_dim"])


def _policy(name, model, encoder, info, plan):
    return DiffusionPolicyWrapper(name, model, encoder, info["step_dt"], info["seed"], plan)


def _forecast(model, encoder, info, plan, context):
    return diffusion_forecast(model, encoder, info["step_dt"], info["seed"], context)


FAMILY = register(
    Family(
        name="diffusion",
        config=DiffusionConfig,
        plan=DiffusionPlanConfig,
        cost=3,
        train=_train,
        build=_build,
        policy=_policy,
        forecast=_forecast,
    )
)
"""The Diffusion Policy family: Chi et al.'s U-Net over BC's observations and actions; its
policy samples the run's seed stream (``DiffusionPlanConfig``); its forecast executes its own
samples against the recorded crowd (``diffusion.policy.diffusion_forecast``)."""
