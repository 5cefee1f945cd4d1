"""Model-error ensembles (issue 23 item 3, docs/design.md §8): each trial its own plant, replayable alone,
the same in both engines, and the prediction's mean and spread against the Monte Carlo."""

from __future__ import annotations

import functools
import json

import numpy as np
import pytest

import dynshape as ds
from arms import fig3_case, reference, ur5, ur5_swing
from dynshape.analysis.covariance import predict_errors
from dynshape.errors import InvalidInputError
from dynshape.model import ModelUncertainty, PlantParameters
from dynshape.model.model_error import MODEL_ERROR_STREAM, model_error_seed
from dynshape.noise import GaussianWhiteNoise, trial_seed
from dynshape.simulation import Brake, monte_carlo
from dynshape.simulation._plant_draw import draw_plants
from dynshape.simulation.mujoco_engine import MujocoEngine
from dynshape.simulation.numba_engine import NumbaEngine

TOL = 1e-9  # rad, final joint states (issue 23)
#: The issue's example: 10 % on masses and inertias, 5 mm on the centres of mass, 0.3 N m friction, 5 %
#: armature.
SPEC = "mass=0.1,inertia=0.1,com=0.005,friction=0.3,armature=0.05"
FIELDS = ("mass", "com", "inertia", "friction", "armature")


@functools.cache
def reference_case():
    return (*fig3_case(), GaussianWhiteNoise([4.0, 4.0, 4.0]))


@functools.cache
def ur5_case():
    """The UR5 with joint friction and armature (so that every spread acts), a 0.25 s swing."""
    arm = ur5().with_joint_dynamics(damping=[1.0, 1.0, 0.5, 0.2, 0.2, 0.1],
                                    friction=[1.0, 1.0, 0.6, 0.3, 0.3, 0.2],
                                    armature=[0.1, 0.1, 0.05, 0.02, 0.02, 0.02])
    return (*ur5_swing(arm), GaussianWhiteNoise.isotropic(4.0, 6))


def test_parse_describe_and_one_line_errors():
    spread = ModelUncertainty.parse(SPEC)
    values = (spread.mass, spread.inertia, spread.com, spread.friction, spread.armature)
    assert values == (0.1, 0.1, 0.005, 0.3, 0.05)
    assert ModelUncertainty.parse(spread.spec()) == spread
    assert ModelUncertainty.parse(" friction = 0.2 ") == ModelUncertainty(friction=0.2)
    assert spread.describe()["friction_Nm"] == 0.3 and set(spread.describe()["distributions"]) == set(FIELDS)
    assert ModelUncertainty().is_zero and not spread.is_zero
    for bad, words in (("", "key=value"), ("mass", "not key=value"), ("mass=x", "not a number"),
                       ("weight=0.1", "unknown key"), ("mass=0.1,mass=0.2", "twice"),
                       ("mass=1.2", "[0, 0.9]"), ("com=-0.01", "[0, 1] m"), ("friction=nan", "N m")):
        with pytest.raises(InvalidInputError, match=words.replace("[", r"\[").replace("]", r"\]")) as info:
            ModelUncertainty.parse(bad)
        assert "\n" not in str(info.value)


def test_the_draws_follow_the_documented_distributions():
    """On 4000 plants of the reference arm (no friction of its own): masses within +-10 %, friction
    U(0, 0.3) N m (non-negative, mean 0.15), com shifts within 5 mm, and the mean plant as documented."""
    arm = reference()
    spread = ModelUncertainty.parse(SPEC)
    plants = draw_plants(spread, arm, 3, trials=4000)
    own = PlantParameters.of(arm)
    ratio = plants.mass / own.mass
    assert ratio.min() >= 0.9 and ratio.max() <= 1.1 and abs(ratio.mean() - 1) < 3 * 0.1 / np.sqrt(3 * 4000)
    assert plants.friction.min() >= 0 and plants.friction.max() <= 0.3
    np.testing.assert_allclose(plants.friction.mean(axis=0), 0.15, atol=3 * 0.3 / np.sqrt(12 * 4000))
    np.testing.assert_allclose(plants.friction.std(axis=0), 0.3 / np.sqrt(12), rtol=0.05)
    assert np.abs(plants.com - own.com).max() <= 0.005
    np.testing.assert_array_equal(plants.armature, 0.0)  # a relative spread of nothing is nothing
    np.testing.assert_allclose(spread.mean(arm).friction, 0.15)
    frictional = arm.with_joint_dynamics(friction=[1.0, 0.2, 0.0])  # U(max(0, f - F), f + F)
    np.testing.assert_allclose(spread.mean(frictional).friction, [1.0, 0.25, 0.15])


def test_one_trials_plant_replays_alone_and_the_compiled_draw_is_numpys():
    arm = ur5_case()[0]
    spread = ModelUncertainty.parse(SPEC)
    batch = spread.draw_trials(arm, 11, trials=6, first_trial=4)
    fast = draw_plants(spread, arm, 11, trials=6, first_trial=4)
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(fast, name), getattr(batch, name))
    one = spread.draw(arm, 11, 7)
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(batch.trial(3), name), getattr(one, name))
    # its own stream: the child (trial, MODEL_ERROR_STREAM), not the noise's (trial,)
    assert model_error_seed(11, 7).spawn_key == (7, MODEL_ERROR_STREAM) != trial_seed(11, 7).spawn_key
    big = draw_plants(spread, arm, 2**40 + 5, trials=2, first_trial=2**32 - 1)  # multi-word seed and trial
    np.testing.assert_array_equal(big.mass[1], spread.draw(arm, 2**40 + 5, 2**32).mass)


@pytest.mark.parametrize("path", ["planar", "general"])
def test_a_zero_spread_is_the_arm_and_the_noise_is_unchanged_by_a_model_error(path):
    arm, nom, noise = reference_case()
    eng = NumbaEngine(arm, path=path)
    plain = eng.rollout_sampled(nom, noise, seed=5, trials=7)
    zero = eng.rollout_sampled(nom, noise, seed=5, trials=7, model_error=ModelUncertainty())
    model_error = ModelUncertainty.parse(SPEC)
    spread = eng.rollout_sampled(nom, noise, seed=5, trials=7, model_error=model_error)
    for name in ("q", "qd", "position", "torque"):
        np.testing.assert_array_equal(getattr(zero, name), getattr(plain, name))
    np.testing.assert_array_equal(spread.torque, plain.torque)  # unbraked: hold + the same noise
    assert np.abs(spread.q[:, -1] - plain.q[:, -1]).max() > 1e-3  # and the plants do differ
    alone = eng.rollout_sampled(nom, noise, seed=5, trials=1, first_trial=4, model_error=model_error)
    np.testing.assert_array_equal(alone.q[0], spread.q[4])


def _agree(arm, nom, noise, spread, seed, trials, **kwargs):
    fast = monte_carlo(arm, nom, noise, trials=trials, seed=seed, model_error=spread, **kwargs)
    plant = monte_carlo(arm, nom, noise, trials=trials, seed=seed, model_error=spread,
                        engine=MujocoEngine(arm, threads=1), **kwargs)
    np.testing.assert_allclose(fast.q[:, -1], plant.q[:, -1], rtol=0, atol=TOL)
    np.testing.assert_allclose(fast.q, plant.q, rtol=0, atol=TOL)
    np.testing.assert_allclose(fast.qd, plant.qd, rtol=0, atol=1e-7)
    np.testing.assert_allclose(fast.position, plant.position, rtol=0, atol=1e-10)
    assert fast.model_error == spread


def test_the_engines_agree_under_an_ensemble_on_the_reference_arm_with_braking():
    arm, nom, noise = reference_case()
    brake = Brake.for_arm(arm)
    _agree(arm, nom, noise, ModelUncertainty.parse(SPEC), 2, 5, brake=brake,
           brake_times=np.array([0.1, 0.2, 0.25, np.inf, np.inf]))


def test_the_engines_agree_under_an_ensemble_on_a_six_joint_arm_with_friction_and_armature():
    arm, nom, noise = ur5_case()
    _agree(arm, nom, noise, ModelUncertainty.parse(SPEC), 4, 4)


def test_engines_refuse_plants_that_do_not_fit():
    arm, nom, noise = reference_case()
    eng = NumbaEngine(arm)
    plants = ModelUncertainty(mass=0.1).draw_trials(arm, 0, trials=3)
    with pytest.raises(InvalidInputError, match="3 plants"):
        eng.rollout(nom, noise.sample_trials(0, nom.n_steps, 1e-3, trials=2), plants=plants)
    with pytest.raises(InvalidInputError, match="ModelUncertainty"):
        monte_carlo(arm, nom, noise, trials=2, model_error="mass=0.1")
    stiff = ModelUncertainty(friction=500.0)  # a 500 N m Coulomb level on the wrist: RK4 at 1 ms diverges
    with pytest.raises(InvalidInputError, match="too fast for an RK4 step"):
        monte_carlo(arm, nom, noise, trials=2, model_error=stiff)


def _final_states(arm, nom, noise, spread, trials, seed):
    ens = monte_carlo(arm, nom, noise, trials=trials, seed=seed, model_error=spread)
    return np.concatenate([ens.q[:, -1], ens.qd[:, -1]], axis=1)


@pytest.mark.parametrize("case", [reference_case, ur5_case])
def test_the_predicted_mean_and_spread_match_the_monte_carlo(case):
    """3000 trials: the predicted standard deviation of every final joint angle within 8 % (the
    estimate's own error is 1/sqrt(2 N) = 1.3 %, 3 of them, plus the linearisation's few per cent),
    and the predicted mean offset (the mean plant's, friction of mean F/2 on top of the arm's) within
    3 standard errors of the Monte Carlo's plus 10 % of its size."""
    arm, nom, noise = case()
    spread = ModelUncertainty.parse(SPEC)
    trials = 3000
    pred = predict_errors(arm, nom, noise, model_error=spread)
    x = _final_states(arm, nom, noise, spread, trials, seed=9)
    plain = predict_errors(arm, nom, noise)
    n = arm.n
    sd = np.sqrt(np.diag(pred.state_covariance[-1]))[:n]
    np.testing.assert_allclose(x[:, :n].std(axis=0), sd, rtol=0.08)
    assert np.all(sd > 1.05 * np.sqrt(np.diag(plain.state_covariance[-1]))[:n])  # the parameters add spread
    offset = x[:, :n].mean(axis=0) - plain.state[-1, :n]
    predicted = pred.mean_offset[-1, :n]
    standard_error = x[:, :n].std(axis=0) / np.sqrt(trials)
    assert np.all(np.abs(offset - predicted) <= 3 * standard_error + 0.1 * np.abs(predicted))
    assert np.abs(predicted).max() > 10 * standard_error.max()  # a real offset
    assert pred.parameter_names[0] == "mass[0]"
    assert pred.parameter_factor.shape[2] == len(pred.parameter_names)


def test_the_hit_prediction_under_an_ensemble_matches_the_monte_carlo():
    """The paper's plan of the reference arm at 16 N^2 m^2 under +-10 % masses and inertias and 5 mm on the
    centres of mass: the predicted P_hit within 3 pp of 2000 trials (their standard error about 0.5 pp),
    the lateral spread within 10 %."""
    from dynshape.analysis.bat import plan_bat
    from dynshape.experiments.experiment import MonteCarloSettings, coasting_outcome

    arm = reference()
    plan = ds.plan_hit(arm, [0.1, 0.45], [2.0, 0.0])
    geo = plan_bat(arm, plan.q[plan.hit_index], plan.hit_velocity, plan.target)
    noise = GaussianWhiteNoise([16.0] * 3)
    spread = ModelUncertainty(mass=0.1, inertia=0.1, com=0.005)
    pred = ds.predict_hit(arm, plan, geo, noise, model_error=spread)
    plain = ds.predict_hit(arm, plan, geo, noise)
    mc = MonteCarloSettings(trials=2000, seed=3, model_error=spread)
    _, out = coasting_outcome(arm, plan, geo, noise, mc=mc)
    assert pred.valid, pred.flags
    assert abs(pred.hit_probability - out.hit_rate) <= 0.03
    lat = out.lateral_offset[np.isfinite(out.lateral_offset)]
    assert pred.lateral_offset_std == pytest.approx(lat.std(), rel=0.1)
    assert pred.lateral_offset_std > 1.05 * plain.lateral_offset_std
    assert pred.errors.model_error == spread


def test_predict_and_simulate_take_a_model_error(capsys, tmp_path):
    from dynshape.cli import main

    path = tmp_path / "plan.npz"
    assert main(["plan", "--target", "0.1", "0.45", "--velocity", "2", "0", "--out", str(path)]) == 0
    capsys.readouterr()
    assert main(["predict", str(path), "--model-error", "friction=0.3", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["model_error"]["friction_Nm"] == 0.3
    argv = ["simulate", str(path), "--model-error", "mass=0.1", "--trials", "20", "--json", "--quiet"]
    assert main(argv) == 0
    assert json.loads(capsys.readouterr().out)["model_error"]["mass_relative"] == 0.1
    for command in ("predict", "simulate"):
        assert main([command, str(path), "--model-error", "mass=2"]) == 2
        out, err = capsys.readouterr()
        assert out == "" and err.count("\n") == 1 and "--model-error" in err and "[0, 0.9]" in err


def test_the_task_planner_predicts_its_objective_under_the_model_error():
    """A plan_task under a model error reports, as its predicted success, the prediction under that model
    error (not the model's own), which here differs from it by points."""
    from dynshape.planning import plan_task
    from dynshape.task import HitTask

    arm = reference()
    shaped = ds.plan_hit(arm, [0.1, 0.45], [2.0, 0.0])
    task = HitTask.for_arm(arm, [0.1, 0.45], [2.0, 0.0], start=shaped.q[0],
                           hit_time=round(shaped.swing_duration, 3))
    noise = GaussianWhiteNoise(np.full(3, 16.0), period=1e-3)
    spread = ModelUncertainty(mass=0.1, friction=0.3)
    plan = plan_task(arm, task, noise, budget=24, paper=shaped, model_error=spread)
    under = ds.predict_hit(arm, plan, plan.bat(arm), noise, model_error=spread)
    plain = ds.predict_hit(arm, plan, plan.bat(arm), noise)
    assert plan.robust.predicted_success == pytest.approx(under.success_probability, abs=0.01)
    assert abs(under.success_probability - plain.success_probability) > 0.02


def test_a_model_error_composes_with_the_other_noise_models():
    """Signal-dependent noise plus a gain error, under the ensemble: the engines agree to 1e-9 rad and the
    prediction carries both the noise models and the parameter term."""
    from dynshape.noise.gain import GainError, NoiseSum
    from dynshape.noise.signal import SignalDependentNoise

    arm, nom, _ = ur5_case()
    noise = NoiseSum(SignalDependentNoise(np.full(6, 1.0), np.full(6, 0.05), period=1e-3),
                     GainError(np.full(6, 0.02)))
    spread = ModelUncertainty.parse(SPEC)
    _agree(arm, nom, noise, spread, 2, 3)
    pred = predict_errors(arm, nom, noise, model_error=spread)
    plain = predict_errors(arm, nom, noise)
    mean_plant = arm.with_joint_dynamics(friction=spread.mean(arm).friction)
    along_mean = predict_errors(mean_plant, nom, noise)  # the noise models along the mean plant
    # the per-step noise apart from what is constant over a trial (the gain error's delta and the
    # model error's parameters: the columns of parameter_factor, the gain's first)
    np.testing.assert_allclose(pred.state_covariance[-1] - pred.parameter_covariance[-1],
                               along_mean.state_covariance[-1] - along_mean.parameter_covariance[-1],
                               rtol=1e-9, atol=1e-15)
    assert pred.parameter_names[:6] == along_mean.parameter_names == tuple(f"gain[{i}]" for i in range(6))
    np.testing.assert_allclose(pred.parameter_factor[:, :, :6], along_mean.parameter_factor,
                               rtol=1e-9, atol=1e-15)
    assert np.trace(pred.state_covariance[-1]) > np.trace(plain.state_covariance[-1])
