"""fit / forecast: the open-loop fit to the demonstrations on hand-made straight lines, the BC
and CNMP forecasts with stand-in models, fit.json through its results class and the report."""

from __future__ import annotations

import json
from functools import partial

import numpy as np
import pytest
import torch

from socialnav_lib.core.layout import Layout
from socialnav_lib.core.results import Fit
from socialnav_lib.core.seeding import torch_generator
from socialnav_lib.experiments import fit
from socialnav_lib.methods.bc.model import BC, BCConfig
from socialnav_lib.methods.bc.policy import BCPlanConfig, BCPolicy, bc_forecast
from socialnav_lib.methods.cnmp.model import CNMP, CNMPConfig
from socialnav_lib.methods.cnmp.policy import CNMPPlanConfig, CNMPPolicy, cnmp_forecast
from socialnav_lib.methods.diffusion.model import DiffusionConfig, DiffusionPolicy
from socialnav_lib.methods.diffusion.policy import diffusion_forecast
from socialnav_lib.methods.encoder import CrowdEncoder
from socialnav_lib.methods.forecast import ForecastContext, along_path
from socialnav_lib.methods.learning import init_weights_
from socialnav_lib.methods.registry import family
from socialnav_lib.report.studies import fit_section
from socialnav_lib.world.records import EpisodeRecord
from socialnav_lib.world.rollout import Observation

DT = 0.1  # [s]
SPEED = 0.5  # [m/s]
N_PEDS = 2


def line(
    steps: int = 100, scenario: int = 1, y: float = 0.0, ped_speed: float = 0.3
) -> EpisodeRecord:
    """The robot driving along +x at SPEED from (0, y), two pedestrians walking along +y."""
    t = DT * np.arange(steps)
    pose = np.stack([SPEED * t, np.full(steps, y), np.zeros(steps)], axis=1)
    ped = np.stack(
        [np.stack([np.full(steps, 2.0 + k), ped_speed * t - k], axis=1) for k in range(N_PEDS)],
        axis=1,
    )  # (T, N, 2)
    return EpisodeRecord(
        t=t,
        robot_pose=pose,
        robot_vel=np.tile([SPEED, 0.0], (steps, 1)),
        ped_pos=ped,
        ped_vel=np.tile([0.0, ped_speed], (steps, N_PEDS, 1)),
        ped_present=np.ones((steps, N_PEDS), bool),
        ped_kind=np.zeros(N_PEDS, int),
        robot_goal=np.array([SPEED * t[-1], y]),
        scenario=scenario,
        n_peds=N_PEDS,
        seed=0,
        method="line",
    )


def context(rec: EpisodeRecord | None = None) -> ForecastContext:
    rec = rec or line()
    return ForecastContext(rec, fit.start_steps(rec, float(rec.t[-1])), np.array(fit.OFFSETS))


ENCODER = CrowdEncoder(None, N_PEDS, centre=(0.0, 0.0), scale=1.0)  # raw states, world frame


# --- (1) the error computation and the references --------------------------------------------


def test_start_steps_are_every_second_while_three_seconds_remain():
    rec = line()  # t = 0 .. 9.9 s
    assert list(fit.start_steps(rec, 9.9)) == [10, 20, 30, 40, 50, 60]
    assert fit.start_steps(rec, 3.5).size == 0


def test_constant_velocity_fits_a_straight_line_and_stand_still_falls_behind():
    c = context()
    assert np.allclose(fit.errors(fit.constant_velocity(c), c), 0.0)
    still = fit.errors(fit.stand_still(c), c)
    assert np.allclose(still, [0.0, SPEED * 1, SPEED * 3])  # every start


def test_a_forecast_shifted_by_d_has_error_d_and_runs_summarise():
    d = 0.37

    def shifted(model, encoder, info, plan, c):  # a stand-in of Family.forecast
        return c.recorded() + np.array([0.0, d])

    c = context()
    errs = fit.score(partial(shifted, None, ENCODER, {}, None), [c, context(line(scenario=2))])
    assert all(np.allclose(e, d) for e in errs)
    runs = [fit.run_means(errs, [1, 2], fit.OFFSETS)]
    runs.append(fit.run_means([2 * e for e in errs], [1, 2], fit.OFFSETS))
    cells = fit.cells(runs)
    cell = cells["overall"]["3"]
    assert cell["runs"] == pytest.approx([d, 2 * d]) and cell["mean"] == pytest.approx(1.5 * d)
    assert (cell["min"], cell["max"]) == pytest.approx((d, 2 * d))
    assert cell["std"] == pytest.approx(np.std([d, 2 * d], ddof=1))
    assert set(cells["per_scenario"]) == {"1", "2"}
    undefined = fit.run_means([np.full((3, 3), np.nan)], [1], fit.OFFSETS)
    assert fit.cells([undefined])["overall"]["0"] is None


def test_the_blind_mean_path_is_the_mean_of_its_sub_scenario_held_at_the_end():
    c = context(line(y=1.0))
    train = [line(y=0.0), line(y=2.0), line(steps=40, y=1.0), line(scenario=2, y=9.0)]
    predicted = fit.blind_mean_path(train)(c)  # (S, O, 2)
    x_short = SPEED * DT * np.minimum(np.rint(c.times / DT), 39)  # the short one held at 3.9 s
    assert np.allclose(predicted[..., 0], (2 * SPEED * c.times + x_short) / 3)
    assert np.allclose(predicted[..., 1], 1.0)
    with pytest.raises(ValueError, match="scenario 3 with N = 2"):
        fit.blind_mean_path(train)(context(line(scenario=3)))


def test_a_forecast_of_the_wrong_shape_is_refused():
    c = context()
    with pytest.raises(ValueError, match="positions: expected shape"):
        fit.errors(np.zeros((1, 3, 2)), c)
    with pytest.raises(ValueError, match="ForecastContext.starts"):
        ForecastContext(line(), np.array([100]), np.array([1.0]))
    with pytest.raises(ValueError, match="ForecastContext.offsets"):
        ForecastContext(line(), np.array([10]), np.array([-1.0]))


def test_along_path_interpolates_linearly_between_steps():
    xy = np.array([[[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]]])  # points at 0, 0.5, 1 s
    out = along_path(xy, 0.5, np.array([0.0, 0.25, 0.75, 1.0]))
    assert np.allclose(out[0], [[0, 0], [0.5, 0], [1, 1], [1, 2]])


# --- (2) the BC forecast ---------------------------------------------------------------------


class ConstantBC(torch.nn.Module):
    """A stand-in BC model: always the same displacement; remembers the states it saw."""

    def __init__(self, step: tuple[float, float]) -> None:
        super().__init__()
        self.step, self.seen = torch.tensor(step), []
        self.state_dim = ENCODER.dim + 2

    def predict(self, states) -> torch.Tensor:
        self.seen.append(np.asarray(states))
        return self.step.expand(len(states), 2).clone()


def test_the_bc_forecast_of_a_constant_displacement_is_the_straight_line():
    c = context()
    model = ConstantBC((SPEED * DT, 0.0))  # the line's own displacement per step
    xy = bc_forecast(model, ENCODER, False, DT, c)
    assert np.isnan(xy[:, 0]).all()  # no prediction of the current position
    assert np.allclose(xy[:, 1:], c.recorded()[:, 1:])
    assert len(model.seen) == 30  # 3 s of 0.1 s steps
    j = 7  # the crowd of step j is the recorded one at k + j (raw state: robot, then peds)
    peds = c.record.ped_pos[c.starts + j].reshape(len(c.starts), -1)
    assert np.allclose(model.seen[j][:, 2 : 2 + 2 * N_PEDS], peds)


# --- (3) the CNMP forecast -------------------------------------------------------------------


class RecordingCNMP(torch.nn.Module):
    """A stand-in CNMP: predicts the origin; remembers what it was conditioned on."""

    z_dim = ENCODER.dim

    def predict(self, obs_t, obs_p, obs_z, obs_g, query_t, obs_mask=None):
        self.inputs = {"t": obs_t, "p": obs_p, "g": obs_g, "query": query_t, "mask": obs_mask}
        return torch.zeros(*np.shape(query_t), 2), torch.ones(*np.shape(query_t), 2)


def test_the_cnmp_forecast_conditions_on_the_policys_last_three_observations():
    rec = line()
    c = ForecastContext(rec, np.array([2, 10, 20]), np.array(fit.OFFSETS))
    model = RecordingCNMP()
    plan = CNMPPlanConfig(n_context=3, replan_period=0.2)
    xy = cnmp_forecast(model, ENCODER, plan, c)
    seen = model.inputs
    assert np.allclose(seen["mask"], [[False, True, True], [True, True, True], [True] * 3])
    assert np.allclose(seen["t"][1:], [[0.6, 0.8, 1.0], [1.6, 1.8, 2.0]])  # oldest first
    assert np.allclose(seen["t"][0, 1:], [0.0, 0.2])
    assert np.allclose(seen["p"][2, :, 0], SPEED * np.array([1.6, 1.8, 2.0]))
    assert np.allclose(seen["query"], rec.t[c.starts][:, None] + np.array(fit.OFFSETS))
    assert np.allclose(seen["g"], rec.robot_goal)
    assert np.allclose(xy, 0.0)  # the plain mean, denormalised
    plan_1 = CNMPPlanConfig(n_context=1)
    cnmp_forecast(model, ENCODER, plan_1, c)
    assert np.allclose(model.inputs["t"], rec.t[c.starts][:, None])


def observation(rec: EpisodeRecord, k: int) -> Observation:
    """What a policy sees at step k of ``rec`` (one environment)."""
    return Observation(
        t=float(rec.t[k]),
        robot_pose=rec.robot_pose[k][None],
        robot_vel=rec.robot_vel[k][None],
        ped_pos=rec.ped_pos[k][None],
        ped_vel=rec.ped_vel[k][None],
        ped_mask=rec.ped_present[k][None],
        goal=rec.robot_goal[None],
        active=np.ones(1, bool),
        state=None,
    )


AHEAD = DT * np.arange(1, 31)  # [s] the policies' path points, 0.1 .. 3 s


def test_the_cnmp_forecast_is_what_its_policy_plans():
    rec = line()
    model = CNMP(CNMPConfig(hidden=8, n_layers=2), ENCODER.dim)
    init_weights_(model, torch_generator(0, "test"))
    plan = CNMPPlanConfig(n_context=3, replan_period=0.2)
    policy = CNMPPolicy("GE+CNMP", model, ENCODER, plan)
    policy.reset([None], None)
    for k in (16, 18, 20):  # the plans before step 20, 0.2 s apart
        path = policy.plan(observation(rec, k))
    c = ForecastContext(rec, np.array([20]), AHEAD)
    assert np.allclose(cnmp_forecast(model, ENCODER, plan, c), path.xy, atol=1e-5)


def test_the_bc_forecast_is_what_its_policy_plans_among_standing_pedestrians():
    rec = line(ped_speed=0.0)  # the recorded crowd is the one the policy holds
    model = BC(BCConfig(hidden=8, n_layers=2), ENCODER.dim + 2)
    init_weights_(model, torch_generator(0, "test"))
    policy = BCPolicy("BC", model, ENCODER, False, DT, BCPlanConfig(steps=30, crowd_motion="hold"))
    path = policy.plan(observation(rec, 20))
    c = ForecastContext(rec, np.array([20]), AHEAD)
    assert np.allclose(bc_forecast(model, ENCODER, False, DT, c), path.xy, atol=1e-5)


def test_the_diffusion_forecast_is_deterministic_and_predicts_no_current_position():
    cfg = DiffusionConfig(down_dims=(8, 16), step_embed_dim=8, num_inference_steps=2)
    model = DiffusionPolicy(cfg, ENCODER.dim + 2, 2).eval()
    c = ForecastContext(line(), np.array([0, 10, 30]), np.array(fit.OFFSETS))
    xy = diffusion_forecast(model, ENCODER, DT, 3, c)
    assert xy.shape == (3, 3, 2) and np.isnan(xy[:, 0]).all() and np.isfinite(xy[:, 1:]).all()
    assert np.array_equal(xy, diffusion_forecast(model, ENCODER, DT, 3, c), equal_nan=True)


def test_every_built_in_family_forecasts():
    assert all(family(n).forecast is not None for n in ("cnmp", "bc", "diffusion"))


# --- (4) fit.json and (5) the report ----------------------------------------------------------


def fit_json() -> dict:
    """A small fit.json: one learned method over two runs and the three references."""
    c = [context(), context(line(scenario=2))]
    learned = [
        fit.run_means([e + 0.1 * r for e in fit.score(fit.stand_still, c)], [1, 2], fit.OFFSETS)
        for r in range(2)
    ]
    methods = {
        "GE+CNMP": {"reference": False, "family": "cnmp", "runs": [0, 1], "holds": [5.0, 5.0]}
        | fit.cells(learned),
        "GE+BC": {"reference": False, "family": "bc", "runs": [0], "holds": [0.0]}
        | fit.cells([fit.run_means(fit.score(fit.constant_velocity, c), [1, 2], fit.OFFSETS)]),
    }
    for name, forecast in (
        (fit.BLIND_MEAN_PATH, fit.blind_mean_path([line(), line(scenario=2)])),
        (fit.CONSTANT_VELOCITY, fit.constant_velocity),
        (fit.STAND_STILL, fit.stand_still),
    ):
        runs = [fit.run_means(fit.score(forecast, c), [1, 2], fit.OFFSETS)]
        methods[name] = {"reference": True, "family": None, "runs": None, "holds": None}
        methods[name] |= fit.cells(runs)
    methods["GE+BC"]["overall"]["0"] = None  # a one-step model predicts no current position
    for m in methods.values():
        m["seconds"] = 0.5
    return {
        "every": 1.0, "methods": methods, "n_demos": 2, "n_runs": 2, "n_starts": 12,
        "offsets": list(fit.OFFSETS), "scenarios": {"1": {"demos": 1, "starts": 6}},
        "seconds": 3.0, "split": "test",
    }  # fmt: skip


def test_fit_json_round_trips_and_a_malformed_field_is_refused(tmp_path):
    obj = json.loads(json.dumps(fit_json()))
    layout = Layout(tmp_path)
    Fit(**obj).write(layout)
    assert Fit.read(layout).to_json() == obj
    with pytest.raises(ValueError, match=r"fit\.json: field 'n_demos'"):
        Fit.from_json(obj | {"n_demos": "2"})
    with pytest.raises(ValueError, match=r"fit\.json: missing field 'methods'"):
        Fit.from_json({k: v for k, v in obj.items() if k != "methods"})


def test_the_report_renders_the_fit_section_and_says_not_run_without_it():
    text = fit_section({"fit.json": fit_json()})
    assert text.startswith("## How well each method fits its demonstrations (open loop")
    lines = text.splitlines()
    row = next(x for x in lines if x.startswith("| GE+CNMP |"))
    assert row.startswith("| GE+CNMP | 0.05 ± 0.07 | 0.55 ± 0.07 | 1.55 ± 0.07 | 1.50 – 1.60 |")
    assert next(x for x in lines if x.startswith("| GE+BC |")).startswith("| GE+BC | — | 0.00 |")
    refs = [x.split(" |")[0] for x in lines if "(reference)" in x and x.startswith("|")]
    assert refs[:3] == ["| *Blind mean path* (reference)", "| *Constant velocity* (reference)",
                        "| *Stand still* (reference)"]  # fmt: skip
    assert "GE+CNMP fits worse than it" in text  # 1.55 m at 3 s, the blind path 0
    assert "| GE+CNMP | 0.05 / 0.55 / 1.55 | 0.05 / 0.55 / 1.55 |" in text  # per scenario
    assert "`data/results/fit.json` is missing (stage `simulation_eval`)" in fit_section({})
