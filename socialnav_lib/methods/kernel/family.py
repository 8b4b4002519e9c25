"""The kernel family: Kernel regression, a non-parametric reference row (``kernel.model``,
``kernel.policy.KernelPolicy``; not a method of the paper)."""

from __future__ import annotations

import math

from socialnav_lib.methods.kernel.model import KernelConfig, KernelPlanConfig, KernelRegression
from socialnav_lib.methods.kernel.policy import KernelPolicy, kernel_forecast
from socialnav_lib.methods.learning import TrainHistory
from socialnav_lib.methods.registry import Family, register


def _train(cfg, train, val, include_p, seed, progress):
    """Store the training demonstrations (nothing is learnt: no optimiser step, no validation
    loss; ``val``, ``include_p``, ``seed`` and ``progress`` are not used)."""
    model = KernelRegression.from_trajectories(cfg, train)
    hist = TrainHistory((0,), (math.nan,), (math.nan,), 0, math.nan)
    m, T, d = model.z.shape
    return model, hist, {"n_demos": int(m), "n_steps": int(T), "z_dim": int(d)}


def _forecast(model, encoder, info, plan, context):
    return kernel_forecast(model, encoder, plan, context.record, context.starts, context.offsets)


FAMILY = register(
    Family(
        name="kernel",
        config=KernelConfig,
        plan=KernelPlanConfig,
        cost=0,
        train=_train,
        build=lambda cfg, info: KernelRegression(
            cfg, info["n_demos"], info["n_steps"], info["z_dim"]
        ),
        policy=lambda name, model, encoder, info, plan: KernelPolicy(name, model, encoder, plan),
        forecast=_forecast,
    )
)
"""The kernel family: the training demonstrations as buffers (checkpoint info: ``n_demos``,
``n_steps``, ``z_dim``, the shapes M, T, d); its policy hands the kernel-weighted mean path of
the demonstrations' futures to the controller (``KernelPlanConfig``, bandwidths in metres and
seconds)."""
