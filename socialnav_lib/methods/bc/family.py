"""The BC family: BC and GE+BC (``bc.model.BC``, ``bc.policy.BCPolicy``)."""

from __future__ import annotations

from socialnav_lib.methods.bc.model import BC, BCConfig, bc_pairs, train_bc
from socialnav_lib.methods.bc.policy import BCPlanConfig, BCPolicy, bc_forecast
from socialnav_lib.methods.registry import Family, register


def _train(cfg, train, val, include_p, seed, progress):
    states, actions = bc_pairs(train, include_p)
    v_states, v_actions = bc_pairs(val, include_p)
    model, hist = train_bc(cfg, states, actions, v_states, v_actions, seed, progress)
    return model, hist, {"state_dim": int(states.shape[1]), "include_p": include_p}


def _policy(name, model, encoder, info, plan):
    return BCPolicy(name, model, encoder, info["include_p"], info["step_dt"], plan)


def _forecast(model, encoder, info, plan, context):
    return bc_forecast(model, encoder, info["include_p"], info["step_dt"], context)


FAMILY = register(
    Family(
        name="bc",
        config=BCConfig,
        plan=BCPlanConfig,
        cost=1,
        train=_train,
        build=lambda cfg, info: BC(cfg, info["state_dim"]),
        policy=_policy,
        forecast=_forecast,
    )
)
"""The BC family: a state -> next-step displacement MLP; its policy rolls it out open loop
over a horizon against constant-velocity pedestrians (``BCPlanConfig``); its forecast rolls it
against the recorded crowd (``bc.policy.bc_forecast``)."""
