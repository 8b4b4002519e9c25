"""The method registry (issue 13): the built-in families, the method table and a method's
overrides, a toy family added through the registry alone that goes through training, a
checkpoint and closed-loop evaluation without any other module knowing of it, and no name taken
from the module it moved out of (the layer rules: tests/test_layers.py)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
import torch
from torch import nn

from socialnav_lib.demos.reference_policies import StraightLine
from socialnav_lib.experiments import sim_eval, training
from socialnav_lib.experiments.evaluation import EvalConfig
from socialnav_lib.methods.bc.model import BCConfig
from socialnav_lib.methods.cnmp.model import CNMPConfig
from socialnav_lib.methods.learning import TrainHistory
from socialnav_lib.methods.policy import load_model
from socialnav_lib.methods.registry import FAMILIES, Family, family
from socialnav_lib.methods.table import METHODS, MethodSpec, model_config
from socialnav_lib.world.metrics import success
from socialnav_lib.world.records import records_by_method_run
from socialnav_lib.world.sim import WorldConfig


@dataclass(frozen=True)
class ToyConfig:
    """The toy family's config: a factor on the learnt speed."""

    factor: float = 1.0


@dataclass(frozen=True)
class ToyPlan:
    """The toy family's planning: how far ahead its straight line reaches [s]."""

    horizon: float = 4.0


class ToySpeed(nn.Module):
    """One number: the demonstrations' mean speed in the models' frame."""

    def __init__(self) -> None:
        super().__init__()
        self.speed = nn.Parameter(torch.zeros(()))


def _train(cfg, train, val, include_p, seed, progress):
    steps = [
        np.linalg.norm(np.diff(p, axis=0), axis=1) / np.diff(t)
        for t, p in zip(train.t, train.p, strict=True)
    ]
    model = ToySpeed()
    with torch.no_grad():
        model.speed.fill_(cfg.factor * float(np.mean(np.concatenate(steps))))
    hist = TrainHistory((0,), (0.0,), (math.nan,), 0, math.nan)
    return model, hist, {"toy": True}


def _policy(name, model, encoder, info, plan):
    speed = float(model.speed.detach()) * encoder.scale  # the models' frame -> m/s
    return StraightLine(speed, name, np.linspace(0.0, plan.horizon, 9))


TOY = Family("toy", ToyConfig, ToyPlan, 0, _train, lambda cfg, info: ToySpeed(), _policy)


@pytest.fixture
def toy(monkeypatch):
    """The toy family registered and a method "Toy" of it in the table, for one test."""
    monkeypatch.setitem(FAMILIES, "toy", TOY)
    monkeypatch.setitem(METHODS, "Toy", MethodSpec("Toy", "toy", "raw"))
    return TOY


def test_the_built_in_families_are_registered_and_a_method_names_one():
    assert {"cnmp", "bc", "diffusion", "kernel"} <= set(FAMILIES)
    assert {m.family for m in METHODS.values()} == {"cnmp", "bc", "diffusion", "kernel"}
    with pytest.raises(ValueError, match="family"):
        family("mpc")


def test_every_row_of_the_method_table_is_validated():
    assert list(METHODS)[:4] == ["BC", "Diffusion Policy", "GE+BC", "GE+CNMP"]  # Table I order
    assert all(name == spec.name for name, spec in METHODS.items())
    assert {spec.crowd for spec in METHODS.values()} == {"gfae", "raw"}
    assert [m for m, spec in METHODS.items() if spec.overrides] == ["GE+CNMP (lambda=0)"]
    with pytest.raises(ValueError, match=r"MethodSpec\.family: .*'mpc'"):
        MethodSpec("X", "mpc", "raw")
    with pytest.raises(ValueError, match=r"MethodSpec\.crowd: .*'pixels'"):
        MethodSpec("X", "bc", "pixels")


def test_a_method_override_reaches_its_config_and_is_checked():
    models = {"cnmp": CNMPConfig(), "bc": BCConfig()}
    ablation = METHODS["GE+CNMP (lambda=0)"]
    assert model_config(ablation, models).lambda_state == 0.0
    assert model_config(METHODS["BC"], models) is models["bc"]
    wrong = MethodSpec("BC (lambda=0)", "bc", "raw", lambda_state=0.0)
    with pytest.raises(ValueError, match="lambda_state"):
        model_config(wrong, models)
    with pytest.raises(ValueError, match="diffusion"):
        model_config(METHODS["Diffusion Policy"], models)


def test_a_toy_family_trains_loads_and_drives_through_the_registry(project, toy):
    out, dataset = project
    jobs = training.training_jobs(out, 1, {"toy": ToyConfig(factor=1.0)}, methods=("Toy",))
    (result,) = training.run_training(jobs, workers=0, progress=False)
    assert result["family"] == "toy" and result["toy"] and not result["cached"]
    model, info = load_model(result["artefact"])
    assert isinstance(model, ToySpeed) and float(model.speed.detach()) > 0
    job = sim_eval.eval_job_for(result, out, EvalConfig(per_sub_scenario=1), WorldConfig())
    assert job.cost == 0
    (evaluated,) = sim_eval.run_evaluations([job], workers=0, progress=False)
    records = records_by_method_run([evaluated])["Toy"][0]
    assert len(records) == 16 and all(r.method == "Toy" for r in records)
    speed = float(model.speed.detach()) * info["scale"]
    assert np.mean([success(r) for r in records]) > 0.5
    moved = [
        np.linalg.norm(r.robot_pose[-1, :2] - r.robot_pose[0, :2]) / r.duration for r in records
    ]
    assert np.median(moved) == pytest.approx(min(speed, 0.8), rel=0.25)  # the learnt speed
