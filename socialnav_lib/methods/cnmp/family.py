"""The CNMP family: GE+CNMP and its ablations (``cnmp.model.CNMP``, ``cnmp.policy.CNMPPolicy``)."""

from __future__ import annotations

from socialnav_lib.methods.cnmp.model import CNMP, CNMPConfig, train_cnmp
from socialnav_lib.methods.cnmp.policy import CNMPPlanConfig, CNMPPolicy, cnmp_forecast
from socialnav_lib.methods.registry import Family, register


def _train(cfg, train, val, include_p, seed, progress):
    model, hist = train_cnmp(cfg, train, val, seed, progress=progress)
    return model, hist, {"z_dim": train.z_dim}


FAMILY = register(
    Family(
        name="cnmp",
        config=CNMPConfig,
        plan=CNMPPlanConfig,
        cost=2,
        train=_train,
        build=lambda cfg, info: CNMP(cfg, info["z_dim"]),
        policy=lambda name, model, encoder, info, plan: CNMPPolicy(name, model, encoder, plan),
        forecast=lambda model, encoder, info, plan, context: cnmp_forecast(
            model, encoder, plan, context
        ),
    )
)
"""The CNMP family: conditions on (t, p, z, g) observations, predicts (p, z) at target times;
its policy hands the mean path to the controller (``CNMPPlanConfig``); its forecast is the plain
mean conditioned as the policy would be (``cnmp.policy.cnmp_forecast``)."""
