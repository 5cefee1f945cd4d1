"""The prediction and the planners under the noise models of issue 23: against finite differences of
the engine, the white noise's own prediction, and the Monte Carlo (the 20 000-trial "within 2 pp"
table is benchmarks/noise_models.py)."""

from __future__ import annotations

import numpy as np
import pytest

import arms
import dynshape as ds
from dynshape.analysis._noise_propagation import _gain_covariance
from dynshape.analysis.bat import plan_bat
from dynshape.analysis.covariance import linearise_steps, predict_errors, propagate
from dynshape.errors import InvalidInputError
from dynshape.experiments.experiment import MonteCarloSettings, coasting_outcome
from dynshape.motion import sample_motion
from dynshape.noise import GainError, GaussianWhiteNoise, NoiseSum, SignalDependentNoise
from dynshape.planning import comparison_plan, plan_task
from dynshape.planning.comparison import fig3_trajectory
from dynshape.simulation.numba_engine import NumbaEngine
from dynshape.task import HitTask

TRIALS = 1500


@pytest.fixture(scope="module")
def fig3():
    return sample_motion(arms.reference(), fig3_trajectory())


@pytest.fixture(scope="module")
def case():
    arm = arms.reference()
    shaped = ds.plan_hit(arm, arms.TARGET, arms.HIT_VELOCITY)
    baseline = comparison_plan(arm, "baseline", shaped)
    geo = plan_bat(arm, baseline.q[baseline.hit_index], shaped.hit_velocity, shaped.target)
    return arm, shaped, baseline, geo


def test_the_gain_errors_sensitivity_is_the_engines_own(fig3):
    """D (the state's sensitivity to delta) against central differences of the compiled engine."""
    arm = arms.reference()
    eng = NumbaEngine(arm)
    eps = 1e-5
    out = eng.rollout(fig3, np.zeros((6, eng.plant_steps(fig3), 3)), gain=np.vstack([eps * np.eye(3),
                                                                                       -eps * np.eye(3)]))
    x = np.concatenate([out.q, out.qd], axis=2)  # (6, K, 2n)
    D = (x[:3] - x[3:]).transpose(1, 2, 0) / (2 * eps)  # (K, 2n, n)
    cov = _gain_covariance(linearise_steps(arm, fig3), np.eye(3), eng.held_torque(fig3))
    for k in (100, 200, fig3.t.size - 1):
        np.testing.assert_allclose(cov[k], D[k] @ D[k].T, rtol=1e-6, atol=1e-9 * np.abs(cov[k]).max())


@pytest.mark.parametrize("period", [1e-4, 4e-3])  # averaged over the step; held over 4 steps
def test_signal_dependent_noise_without_k_predicts_the_white_noise(fig3, period):
    arm = arms.reference()
    white = predict_errors(arm, fig3, GaussianWhiteNoise([4.0, 1.0, 2.0], period=period))
    flat = predict_errors(arm, fig3, SignalDependentNoise([4.0, 1.0, 2.0], [0.0] * 3, period=period))
    np.testing.assert_allclose(flat.state_covariance, white.state_covariance, rtol=1e-12, atol=1e-20)
    # and a per-step table of one W is the one W
    steps = white.steps
    W = np.diag([4.0, 1.0, 2.0]) * 0.1
    np.testing.assert_allclose(propagate(steps, np.broadcast_to(W, (steps.F.shape[0], 3, 3)).copy()),
                               propagate(steps, W), rtol=1e-12, atol=1e-20)


@pytest.mark.parametrize("noise", [
    SignalDependentNoise([0.0] * 3, [0.1] * 3),
    SignalDependentNoise([0.0] * 3, [0.05] * 3, period=4e-3),
    GainError.isotropic(0.02, 3),
    NoiseSum(SignalDependentNoise([1.0] * 3, [0.1] * 3), GainError.isotropic(0.02, 3)),
], ids=["signal-dependent", "signal-dependent-held", "gain-error", "sum"])
def test_task_covariance_matches_the_monte_carlo(fig3, noise):
    """3000 trials: a covariance estimate's relative error is about sqrt(2 / 3000) = 2.6 % per entry
    (and a gain error is only three draws per trial), so 8 % is about three of its standard errors."""
    arm = arms.reference()
    pred = predict_errors(arm, fig3, noise)
    ens = ds.monte_carlo(arm, fig3, noise, trials=3000, seed=3)
    for t in (0.18, 0.3):
        k = pred.index(t)
        mc = np.cov((ens.position[:, k] - ens.position[:, k].mean(axis=0)).T)
        assert np.linalg.norm(pred.task_covariance[k] - mc) / np.linalg.norm(mc) < 0.08


@pytest.mark.parametrize("noise", [
    SignalDependentNoise([0.0] * 3, [1.0] * 3),
    GainError.isotropic(0.05, 3),
    NoiseSum(SignalDependentNoise([4.0] * 3, [0.5] * 3), GainError.isotropic(0.02, 3)),
], ids=["signal-dependent", "gain-error", "sum"])
def test_hit_prediction_matches_the_monte_carlo(case, noise):
    """The baseline plan, where these models give 40-75 % hits: within 2 pp or the Monte Carlo's 95 %
    interval (1500 trials: about +-2.5 pp)."""
    arm, _, baseline, geo = case
    pred = ds.predict_hit(arm, baseline, geo, noise)
    _, out = coasting_outcome(arm, baseline, geo, noise, mc=MonteCarloSettings(trials=TRIALS, seed=21))
    p = out.hit_rate
    assert 0.3 < p < 0.9  # a case that can tell
    assert pred.valid, pred.flags
    assert abs(pred.hit_probability - p) <= max(0.02, 1.96 * np.sqrt(p * (1 - p) / TRIALS))
    lat = out.lateral_offset[np.isfinite(out.lateral_offset)]
    assert pred.lateral_offset_std == pytest.approx(lat.std(), rel=0.1)


def test_the_prediction_refuses_what_it_cannot_take(fig3):
    arm = arms.reference()

    class Uniform(ds.NoiseModel):
        n = 3

        def _sample(self, rng, n_steps, step):
            return rng.uniform(-1.0, 1.0, (n_steps, 3))

        def describe(self):
            return {"kind": "uniform"}

    with pytest.raises(InvalidInputError, match=r"Gaussian white noise or a model built on it.*Uniform"):
        predict_errors(arm, fig3, Uniform())
    with pytest.raises(InvalidInputError, match=r"Gaussian white noise.*Uniform"):
        predict_errors(arm, fig3, NoiseSum(Uniform(), GainError.isotropic(0.1, 3)))
    with pytest.raises(InvalidInputError, match="whole number of plant steps"):
        predict_errors(arm, fig3, SignalDependentNoise([1.0] * 3, [0.1] * 3, period=2.5e-3))


@pytest.mark.parametrize("noise", [
    SignalDependentNoise([0.0] * 3, [1.0] * 3, period=1e-3),
    NoiseSum(SignalDependentNoise([0.0] * 3, [0.5] * 3), GainError.isotropic(0.05, 3)),
    GaussianWhiteNoise.per_motor(arms.reference()),
], ids=["signal-dependent", "sum", "per-motor"])
def test_both_planners_take_every_model(case, noise):
    arm, shaped, _, _ = case
    task = HitTask.for_arm(arm, arms.TARGET, arms.HIT_VELOCITY, start=shaped.q[0],
                           hit_time=round(shaped.swing_duration, 3))
    plan = plan_task(arm, task, noise, budget=12, paper=shaped)
    assert plan.verify(arm).ok
    # what it optimised is the prediction under this noise (not under the paper's)
    own = ds.predict_hit(arm, plan, plan.bat(arm), noise).success_probability
    paper_noise = ds.predict_hit(arm, plan, plan.bat(arm), GaussianWhiteNoise([16.0] * 3)).success_probability
    assert plan.robust.predicted_success == pytest.approx(own, abs=1e-6)
    assert abs(own - paper_noise) > 1e-3
    robust = ds.plan_hit(arm, arms.TARGET, arms.HIT_VELOCITY, objective="robust", noise=noise, budget=12)
    assert robust.objective == "robust" and np.isfinite(robust.robust.predicted_success)


def test_the_robust_planner_refuses_a_model_without_noise(case):
    arm = case[0]
    for silent in (SignalDependentNoise([0.0] * 3, [0.0] * 3), GainError.isotropic(0.0, 3)):
        with pytest.raises(InvalidInputError, match="zero variance on every joint"):
            ds.plan_hit(arm, arms.TARGET, arms.HIT_VELOCITY, objective="robust", noise=silent, budget=12)
