"""The robust planner (it maximises the predicted hit probability): an ordinary plan that
verifies, predicted and simulated side by side; its noise checked at the door."""

from __future__ import annotations

import json

import numpy as np
import pytest

import arms
import dynshape as ds
from dynshape.cli import main
from dynshape.experiments.experiment import MonteCarloSettings, coasting_outcome

HEAVY = ds.GaussianWhiteNoise([16.0, 16.0, 16.0], period=1e-3)  # the paper's planner: ~55 % here


@pytest.fixture(scope="module")
def robust():
    return ds.plan_hit(arms.reference(), arms.TARGET, arms.HIT_VELOCITY, objective="robust",
                       noise=HEAVY, budget=40)


def test_the_robust_plan_is_an_ordinary_plan_that_verifies(robust, tmp_path):
    arm = arms.reference()
    assert robust.name == "robust" and robust.objective == "robust"
    check = robust.verify(arm)
    assert check.ok, str(check)
    assert np.all(robust.peak_torque_ratio <= 1.0 + 1e-9)
    np.testing.assert_allclose(robust.achieved_velocity, arms.HIT_VELOCITY, atol=5e-3)
    c = robust.robust  # the task planner's choice (plan_hit(objective='robust') runs it)
    assert 0.0 <= c.predicted_success <= c.predicted_contact <= 1.0
    assert c.history.shape[1] == 8 and c.history.shape[0] <= 40  # the budget caps the evaluations
    assert c.predicted_success == pytest.approx(np.nanmax(c.history[:, 4]), abs=2e-3)
    assert c.run_up >= 0.10 - 1e-9  # the planner chose the start: at least the default run-up
    back = ds.HittingPlan.load(robust.save(tmp_path / "robust.npz"))
    assert back.objective == "robust"
    np.testing.assert_array_equal(back.robust.history, c.history)
    np.testing.assert_array_equal(back.tau_hold, robust.tau_hold)


def test_it_hits_where_the_paper_plan_misses_and_the_monte_carlo_agrees(robust):
    """At sigma^2 = 16 per 1 ms the paper's swing hits about 55 %; the robust one (in 40 predictions),
    predicted and simulated."""
    arm = arms.reference()
    geo = robust.bat(arm)
    _, out = coasting_outcome(arm, robust, geo, HEAVY, mc=MonteCarloSettings(trials=2000, seed=5))
    assert out.hit_rate >= 0.95
    assert abs(out.hit_rate - robust.robust.predicted_contact) <= 0.02
    assert abs(out.success(np.deg2rad(10.0)).mean() - robust.robust.predicted_success) <= 0.02


def test_at_the_default_reading_the_ball_leaves_within_ten_degrees():
    arm, noise = arms.reference(), ds.GaussianWhiteNoise([16.0, 16.0, 16.0])
    plan = ds.plan_hit(arm, arms.TARGET, arms.HIT_VELOCITY, objective="robust", noise=noise,
                       budget=40)
    geo = plan.bat(arm)
    _, out = coasting_outcome(arm, plan, geo, noise, mc=MonteCarloSettings(trials=2000, seed=6))
    assert out.hit_rate >= 0.999
    angle = np.rad2deg(out.ball_angle[out.hit])
    assert np.mean(np.abs(angle) <= 10.0) >= 0.95
    # the predicted spread of the ball's direction is the simulated one
    predicted = np.rad2deg(ds.predict_hit(arm, plan, geo, noise).ball_direction_std)
    assert predicted == pytest.approx(angle.std(), rel=0.15)


def test_the_search_is_seeded_and_repeatable_and_robust_is_its_name():
    arm = arms.reference()
    a = ds.plan_hit(arm, arms.TARGET, arms.HIT_VELOCITY, objective="robust", noise=HEAVY, budget=24)
    b = ds.plan_hit(arm, arms.TARGET, arms.HIT_VELOCITY, objective="robust", noise=HEAVY, budget=24)
    np.testing.assert_array_equal(a.robust.history, b.robust.history)
    np.testing.assert_array_equal(a.tau_hold, b.tau_hold)


class _Uniform(ds.NoiseModel):
    """A noise model that is not Gaussian white noise (the linear prediction cannot take it)."""

    @property
    def n(self) -> int:
        return 3

    def _sample(self, rng, n_steps, step):
        return rng.uniform(-1.0, 1.0, (n_steps, 3))

    def describe(self):
        return {"kind": "uniform"}


WRONG_NOISE = [
    (ds.GaussianWhiteNoise([16.0, 16.0]), r"`noise` is for 2 joints.* 3"),
    ([16.0, 16.0, 16.0], r"`noise` must be a NoiseModel.*got list"),
    (_Uniform(), r"`noise` must be a GaussianWhiteNoise.*got _Uniform"),
    (ds.GaussianWhiteNoise([0.0, 0.0, 0.0]), r"`noise` has zero variance on every joint"),
    (ds.GaussianWhiteNoise([16.0] * 3, period=1.5e-3), r"`noise` has sample period .* whole number"),
]


@pytest.mark.parametrize(("noise", "match"), WRONG_NOISE)
def test_a_wrong_noise_is_an_invalid_input_naming_it(noise, match):
    """Not 'no swing respects the limits' (issue 21): the noise is checked before any planning."""
    arm = arms.reference()
    with pytest.raises(ds.InvalidInputError, match=match):
        ds.plan_hit(arm, arms.TARGET, arms.HIT_VELOCITY, objective="robust", noise=noise, budget=8)


@pytest.fixture(scope="module")
def shaped():
    return ds.plan_hit(arms.reference(), arms.TARGET, arms.HIT_VELOCITY)


@pytest.mark.parametrize(("noise", "match"), WRONG_NOISE)
def test_optimise_hit_checks_its_noise_at_its_own_door(shaped, noise, match):
    from dynshape.planning.robust import optimise_hit

    with pytest.raises(ds.InvalidInputError, match=match):
        optimise_hit(arms.reference(), shaped, noise, budget=8)


def test_a_candidate_that_fails_for_a_wrong_input_is_not_called_infeasible(shaped):
    """Past the door, the search counts only infeasibility as a bad candidate: a noise for another
    arm (which the door refuses) would be an error, never a swing 'outside the limits'."""
    from dynshape.planning.ik import default_ik
    from dynshape.planning.robust import _Problem

    arm = arms.reference()
    near = {f.branch: f.q for f in shaped.details.phase1.families}
    prob = _Problem(arm, shaped.target, shaped.hit_velocity, ds.GaussianWhiteNoise([16.0, 16.0]), None,
                    shaped.q[0].copy(), shaped.control_period, default_ik(arm, shaped.target), near)
    chosen = shaped.details.phase1.families[shaped.details.chosen]
    with pytest.raises(ds.InvalidInputError, match="is for 2 joints"):
        prob.score([chosen.parameter, 1.0, shaped.swing_duration, 0.0], chosen.branch)


def test_the_bat_sizes_are_one_value_and_geometry_still_gives_them(shaped):
    from dynshape.analysis.bat import BatSize

    arm = arms.reference()
    wide = BatSize(bat_width=0.04)
    a = ds.plan_hit(arm, arms.TARGET, arms.HIT_VELOCITY, objective="robust", noise=HEAVY, bat=wide, budget=8)
    geo = shaped.bat(arm, BatSize(bat_width=0.04))
    b = ds.plan_hit(arm, arms.TARGET, arms.HIT_VELOCITY, objective="robust", noise=HEAVY, geometry=geo,
                    budget=8)
    np.testing.assert_array_equal(a.robust.history, b.robust.history)
    with pytest.raises(ds.InvalidInputError, match="`bat` must be a BatSize"):
        ds.plan_hit(arm, arms.TARGET, arms.HIT_VELOCITY, objective="robust", noise=HEAVY, bat=0.04)
    with pytest.raises(ds.InvalidInputError, match="once"):
        ds.plan_hit(arm, arms.TARGET, arms.HIT_VELOCITY, objective="robust", noise=HEAVY, bat=wide,
                    geometry=geo)


def test_bad_requests_are_named():
    arm = arms.reference()
    with pytest.raises(ds.InvalidInputError, match="needs `noise`, a GaussianWhiteNoise for the arm's 3"):
        ds.plan_hit(arm, arms.TARGET, arms.HIT_VELOCITY, objective="robust")
    with pytest.raises(ds.InvalidInputError, match="unknown objective"):
        ds.plan_hit(arm, arms.TARGET, arms.HIT_VELOCITY, objective="fast")
    with pytest.raises(ds.InvalidInputError, match="apply to objective"):
        ds.plan_hit(arm, arms.TARGET, arms.HIT_VELOCITY, noise=HEAVY)


def test_plan_command_with_the_hit_probability_objective(tmp_path, capsys):
    out = tmp_path / "r.npz"
    code = main(["plan", "--target", "0.1", "0.45", "--velocity", "2", "0", "--objective", "hit-probability",
                 "--noise-variance", "16", "--noise-period", "1e-3", "--budget", "40", "--out", str(out),
                 "--json"])
    assert code == 0
    res = json.loads(capsys.readouterr().out)
    assert res["objective"] == "robust" and res["verified"]
    assert 0.95 <= res["predicted_hit_probability"] <= 1.0
    assert main(["plan", "--target", "0.1", "0.45", "--velocity", "2", "0", "--noise-variance", "16",
                 "--out", str(out)]) == 2
    assert "--objective hit-probability" in capsys.readouterr().err


def test_robust_plans_made_in_worker_processes_equal_those_made_here():
    from dynshape.experiments.parallel import parallel_map
    from dynshape.experiments.robust_jobs import plan_job as _plan_job
    from dynshape.planning.settings import DEFAULT_SETTINGS

    arm = arms.reference()
    shaped = ds.plan_hit(arm, arms.TARGET, arms.HIT_VELOCITY)
    jobs = [(arm, shaped, noise, 8, DEFAULT_SETTINGS, ("path", "timing"), "robust")
            for noise in (HEAVY, ds.GaussianWhiteNoise([4.0, 4.0, 4.0]))]
    here = parallel_map(_plan_job, jobs, workers=1)
    there = parallel_map(_plan_job, jobs, workers=2)
    for a, b in zip(here, there):
        np.testing.assert_array_equal(a.tau_hold, b.tau_hold)
        np.testing.assert_array_equal(a.robust.history, b.robust.history)


def test_on_a_3d_task_the_robust_swing_hits_where_the_shaped_one_misses():
    """The UR5 (6 joints, gravity, three redundant joints: phase 1's manifold families) at 30 per 1 ms:
    the shaped swing hits about 80 %; timing and path alone already reach the prediction's ~100 %."""
    from dynshape.planning.plan import plan_from_trajectory
    from dynshape.planning.robust import optimise_hit

    arm = arms.ur5()
    target = arm.position([0.0, -1.5, 2.0, -0.5, 0.0, 0.0])
    noise = ds.GaussianWhiteNoise([30.0] * arm.n, period=1e-3)
    shaped = ds.plan_hit(arm, target, 1.5 * np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0))
    traj, choice = optimise_hit(arm, shaped, noise, budget=24, free=("path", "timing"))
    plan = plan_from_trajectory(arm, traj, name="robust", target=shaped.target,
                                   hit_velocity=shaped.hit_velocity)
    assert plan.verify(arm).ok and np.all(plan.peak_torque_ratio <= 1.0 + 1e-9)
    assert arm.within_limits(choice.q_hit) and choice.predicted_hit_probability > 0.97
    geo = plan.bat(arm)
    _, out = coasting_outcome(arm, plan, geo, noise, mc=MonteCarloSettings(trials=500, seed=5))
    assert out.hit_rate >= 0.95
