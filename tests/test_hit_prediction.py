"""The predicted hit against the Monte Carlo on small cases (the 12-scenario table is a benchmark)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import arms
import dynshape as ds
from dynshape.analysis._crossing import BatView, evaluate_near
from dynshape.analysis.bat import plan_bat
from dynshape.analysis.hit_prediction import predict_hit_from_nominal
from dynshape.dynamics import Dynamics
from dynshape.experiments.experiment import MonteCarloSettings, coasting_outcome
from dynshape.planning import comparison_plan

TRIALS = 1500


@pytest.fixture(scope="module")
def case():
    arm = arms.reference()
    shaped = ds.plan_hit(arm, arms.TARGET, arms.HIT_VELOCITY)
    plans = {"shaped": shaped, "baseline": comparison_plan(arm, "baseline", shaped)}
    geos = {n: plan_bat(arm, p.q[p.hit_index], shaped.hit_velocity, shaped.target)
            for n, p in plans.items()}
    return arm, plans, geos


def _monte_carlo(arm, plan, geo, noise):
    _, out = coasting_outcome(arm, plan, geo, noise, mc=MonteCarloSettings(trials=TRIALS, seed=21))
    return out


@pytest.mark.parametrize("name", ["shaped", "baseline"])
def test_prediction_matches_the_monte_carlo_at_the_default_reading(case, name):
    arm, plans, geos = case
    noise = ds.GaussianWhiteNoise([16.0, 16.0, 16.0])
    pred = ds.predict_hit(arm, plans[name], geos[name], noise)
    out = _monte_carlo(arm, plans[name], geos[name], noise)
    p = out.hit_rate
    half = 1.96 * np.sqrt(max(p * (1 - p), 0.01) / TRIALS)
    assert pred.valid, pred.flags
    assert abs(pred.hit_probability - p) <= max(0.02, half)
    lat = out.lateral_offset[np.isfinite(out.lateral_offset)]
    assert pred.lateral_offset_std == pytest.approx(lat.std(), rel=0.1)
    assert abs(pred.lateral_offset_mean - lat.mean()) < 0.15 * lat.std() + 5e-4
    t_pass = out.pass_time[np.isfinite(out.pass_time)]
    assert pred.timing_std == pytest.approx(t_pass.std(), rel=0.1)
    np.testing.assert_allclose(pred.weights.sum(), 1.0)
    assert pred.task_covariance_at_hit.shape == (2, 2)


def test_the_shaped_swing_drifts_sideways_a_second_order_effect_the_prediction_keeps(case):
    arm, plans, geos = case
    pred = ds.predict_hit(arm, plans["shaped"], geos["shaped"], ds.GaussianWhiteNoise([16.0] * 3))
    assert 2e-3 < pred.lateral_offset_mean < 5e-3  # docs/design.md §7: about +3.7 mm, one-signed
    # a purely linear map of the crossing would put the mean on the nominal offset (zero)
    assert abs(np.nanmean(pred.node_offset[np.abs(pred.nodes) < 0.5])) < 1e-3


def test_heavy_noise_is_flagged_invalid(case):
    arm, plans, geos = case
    heavy = ds.GaussianWhiteNoise([16.0] * 3, period=1e-3)
    pred = ds.predict_hit(arm, plans["shaped"], geos["shaped"], heavy)
    assert not pred.valid
    assert any("never reach the ball's plane" in f for f in pred.flags)
    assert pred.no_crossing > 0.02


def test_the_compiled_bat_view_equals_pinocchio_and_numpy(case):
    """The planar compiled loop (kin + closed-form frames) and the NumPy path (bat_frames) against
    Pinocchio's task point and task-frame rotation at every configuration."""
    arm, _, geos = case
    geo = geos["shaped"]
    fast = BatView.of(Dynamics(arm), geo)
    assert fast.bases is not None
    slow = BatView(dyn=Dynamics(arm), geometry=geo, bases=None, pair=None)
    q = np.random.default_rng(3).uniform(-2.5, 2.5, (5, 7, arm.n))
    ref = []
    for row in q.reshape(-1, arm.n):
        rot = arm.rotation(row)
        normal, face = (rot @ geo.normal_local)[:2], (rot @ geo.axis_local)[:2]
        rel = geo.target - arm.position(row)
        u = geo.direction
        ref.append([rel @ face, rel @ normal, np.arctan2(u[0] * normal[1] - u[1] * normal[0], normal @ u)])
    ref = np.array(ref).T.reshape(3, 5, 7)
    for view in (fast, slow):
        for got, want in zip(view.local(q), ref):
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    a, d, none = fast.local(q, angle=False)
    assert none is None and np.array_equal(a, fast.local(q)[0]) and np.array_equal(d, fast.local(q)[1])


def test_the_compiled_track_crosses_where_the_whole_grid_does(case):
    """The planar track stops each motion after its crossing; the crossings must be the full grid's."""
    arm, plans, geos = case
    for name, plan in plans.items():
        nominal = plan.coasting()
        fast = BatView.of(Dynamics(arm), geos[name])
        slow = BatView(dyn=Dynamics(arm), geometry=geos[name], bases=None, pair=None)
        ramp = np.linspace(0.0, 1.0, nominal.t.size)[:, None]
        dq = ramp * np.array([0.02, -0.05, 0.3])  # one motion per node, crossing early or late
        s = np.linspace(-6.0, 6.0, 25)
        a, d = fast.track(nominal.q, dq, s)
        assert np.isneginf(d).any()  # some motions were cut after their crossing
        got = evaluate_near(nominal.t, a, d)
        want = evaluate_near(nominal.t, *slow.track(nominal.q, dq, s))
        times = want.pass_time[np.isfinite(want.pass_time)]
        assert times.size > 5 and np.ptp(times) > 0.1
        np.testing.assert_array_equal(got.pass_time, want.pass_time)
        np.testing.assert_allclose(got.lateral_offset, want.lateral_offset, rtol=0, atol=1e-15)


def test_the_track_skips_only_samples_its_curvature_bound_proves_far(case):
    """The planar track's Taylor bound: its curvature bound holds (finite differences of the normal
    distance at random configurations), and the skipped samples (d = +inf) are really more than
    the margin in front of the ball's plane before the motion's first sample within it, in front of
    it after; the crossings equal the whole grid's."""
    from dynshape.analysis._crossing import MARGIN

    arm, plans, geos = case
    view = BatView.of(Dynamics(arm), geos["shaped"])
    curv = view._curvature()
    rng = np.random.default_rng(5)
    h = 1e-4
    for q in rng.uniform(-3.0, 3.0, size=(50, arm.n)):
        for i in range(arm.n):
            for k in range(arm.n):
                ei, ek = h * np.eye(arm.n)[i], h * np.eye(arm.n)[k]
                pts = np.array([q + ei + ek, q + ei - ek, q - ei + ek, q - ei - ek])
                d = view.local(pts, angle=False)[1]
                assert abs((d[0] - d[1] - d[2] + d[3]) / (4 * h * h)) <= curv * (1 + 1e-4)
    nominal = plans["shaped"].coasting()
    ramp = np.linspace(0.0, 1.0, nominal.t.size)[:, None]
    dq = ramp * np.array([0.02, -0.05, 0.3])
    s = np.linspace(-6.0, 6.0, 25)
    _, d = view.track(nominal.q, dq, s)
    _, full, _ = view.local(nominal.q[None] + s[:, None, None] * dq[None], angle=False)
    skipped = np.isposinf(d)
    assert skipped.sum() > 100
    near = np.abs(full) < MARGIN
    first = np.where(near.any(axis=1), np.argmax(near, axis=1), full.shape[1])
    before = np.arange(full.shape[1])[None] < first[:, None]
    assert np.all(full[skipped & before] > MARGIN) and np.all(full[skipped & ~before] > 0)
    assert (skipped & ~before).sum() > 10
    kept = np.isfinite(d)
    np.testing.assert_array_equal(d[kept], full[kept])


def test_the_compiled_crossing_equals_the_numpy_one(case):
    """evaluate_near's compiled planar pass against its NumPy arithmetic (the 3-D branch fed the
    same offsets as a (B, K, 1) array)."""
    arm, plans, geos = case
    nominal = plans["shaped"].coasting()
    view = BatView.of(Dynamics(arm), geos["shaped"])
    s = np.linspace(-8.0, 8.0, 33)
    dq = np.linspace(0.0, 1.0, nominal.t.size)[:, None] * np.array([0.02, -0.05, 0.3])
    a, d, _ = view.local(nominal.q[None] + s[:, None, None] * dq[None], angle=False)
    fast = evaluate_near(nominal.t, a, d)
    slow = evaluate_near(nominal.t, a[..., None], d)
    assert np.isfinite(fast.pass_time).sum() > 5 and np.isnan(fast.pass_time).any()
    np.testing.assert_array_equal(fast.pass_time, slow.pass_time)
    np.testing.assert_array_equal(fast.lateral_offset, slow.lateral_offset[:, 0])


def test_bad_inputs_are_one_clear_error(case):
    arm, plans, geos = case
    noise = ds.GaussianWhiteNoise([16.0] * 3)
    with pytest.raises(ds.InvalidInputError, match="the plan is for joints"):
        ds.predict_hit(arms.ur5(), plans["shaped"], geos["shaped"], ds.GaussianWhiteNoise.isotropic(4.0, 6))
    with pytest.raises(ds.InvalidInputError, match="HittingPlan"):
        ds.predict_hit(arm, plans["shaped"].nominal, geos["shaped"], noise)
    with pytest.raises(ds.InvalidInputError, match="Gaussian white noise"):
        ds.predict_hit(arm, plans["shaped"], geos["shaped"], object())
    with pytest.raises(ds.InvalidInputError, match="BatBall"):
        ds.predict_hit(arm, plans["shaped"], None, noise)
    nominal = plans["shaped"].coasting()
    with pytest.raises(ds.InvalidInputError, match="without a hit"):
        predict_hit_from_nominal(arm, nominal, nominal.t.size - 1, geos["shaped"], noise)


def test_the_grown_paddle_integral_equals_sampling_the_bivariate_normal():
    """Owen's-T square less the centroid-rule corners against counting samples in the rounded square."""
    from dynshape.analysis._paddle_odds import paddle_probability

    rng = np.random.default_rng(7)
    half, radius = 0.012, 0.005
    means = np.array([[0.0, 0.0], [0.012, -0.004], [0.015, 0.016], [-0.02, 0.003]])
    covs = np.array([[[8e-5, 3e-5], [3e-5, 5e-5]], [[2e-5, -1e-5], [-1e-5, 4e-5]],
                     [[1e-5, 0.0], [0.0, 1e-5]], [[3e-4, 1e-4], [1e-4, 1e-4]]])
    predicted = paddle_probability(means, covs, half, radius)
    for mean, cov, p in zip(means, covs, predicted):
        x = np.abs(rng.multivariate_normal(mean, cov, size=400_000)) - half
        inside = np.hypot(np.maximum(x[:, 0], 0), np.maximum(x[:, 1], 0)) <= radius
        assert p == pytest.approx(inside.mean(), abs=3e-3)


def test_3d_prediction_matches_the_monte_carlo_on_the_ur5():
    """The UR5 (6 joints, gravity) at 10 per 1 ms (about 98 % hits): the shaped swing's predicted P_hit
    within 3 pp of the Monte Carlo, the lateral spreads on both paddle axes within 30 % / 20 %."""
    from dynshape.experiments.maps import wilson_interval

    arm = arms.ur5()
    target = arm.position([0.0, -1.5, 2.0, -0.5, 0.0, 0.0])
    plan = ds.plan_hit(arm, target, 1.5 * np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0))
    geo = plan_bat(arm, plan.q[plan.hit_index], plan.hit_velocity, plan.target)
    noise = ds.GaussianWhiteNoise([10.0] * arm.n, period=1e-3)
    pred = ds.predict_hit(arm, plan, geo, noise)
    _, out = coasting_outcome(arm, plan, geo, noise, mc=MonteCarloSettings(trials=1000, seed=5))
    lo, hi = wilson_interval(out.hits, out.trials)
    assert pred.valid, pred.flags
    assert lo - 0.03 <= pred.hit_probability <= hi + 0.03
    assert pred.node_offset.shape == (pred.weights.size, 2) == pred.nodes.shape
    assert pred.task_covariance_at_hit.shape == (3, 3)
    lat = out.lateral_offset[np.isfinite(out.pass_time)]
    assert pred.lateral_offset_std == pytest.approx(lat[:, 0].std(), rel=0.3)
    assert pred.side_offset_std == pytest.approx(lat[:, 1].std(), rel=0.2)
    assert "side_offset_mm" in pred.summary()


def test_3d_prediction_matches_the_monte_carlo_on_the_panda_where_a_quarter_misses():
    """The Panda (7 joints, four redundant, gravity) at 3 per 1 ms: about 75 % hits; the prediction
    within 4 pp of 1000 compiled-engine trials (measured +2.3 pp against 2000)."""
    arm = arms.panda()
    plan = ds.plan_hit(arm, arm.position([0.0, 0.0, 0.0, -1.8, 0.0, 1.8, 0.8]), [0.5, 0.0, 0.0])
    geo = plan_bat(arm, plan.q[plan.hit_index], plan.hit_velocity, plan.target)
    noise = ds.GaussianWhiteNoise([3.0] * arm.n, period=1e-3)
    pred = ds.predict_hit(arm, plan, geo, noise)
    _, out = coasting_outcome(arm, plan, geo, noise, mc=MonteCarloSettings(trials=1000, seed=11))
    assert pred.valid, pred.flags
    assert 0.6 < out.hit_rate < 0.9
    assert abs(pred.hit_probability - out.hit_rate) <= 0.04


def test_predict_command_json_and_errors(case, tmp_path, capsys):
    from dynshape.cli import main

    arm, plans, geos = case
    path = plans["shaped"].save(tmp_path / "shaped.npz")
    assert main(["predict", str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("hit_probability", "lateral_offset_mm", "timing_std_ms", "ball_direction_std_deg",
                "task_covariance_at_hit", "noise_direction_vs_umax_deg", "valid", "flags", "seconds"):
        assert key in out
    same = ds.predict_hit(arm, plans["shaped"], geos["shaped"], ds.GaussianWhiteNoise([16.0] * 3))
    assert out["hit_probability"] == pytest.approx(same.hit_probability, abs=1e-12)
    assert np.array(out["task_covariance_at_hit"]).shape == (2, 2)
    assert main(["predict", str(path), "--noise-variance", "4"]) == 0
    assert "predicted P(hit)" in capsys.readouterr().out
    ur5 = str(arms.example_robot_data_urdf(arms.UR5_URDF))
    for argv, words in (([str(tmp_path / "none.npz")], "not found"),
                        ([str(path), "--noise-variance", "1", "2"], "--noise-variance"),
                        ([str(path), "--noise-variance", "nan"], "finite"),
                        ([str(path), "--urdf", ur5, "--tip", "tool0"], "was planned for another arm"),
                        ([str(path), "--urdf", ur5, "--tip", "tool0", "--other-arm"], "plan for joints")):
        assert main(["predict", *argv]) == 2
        err = capsys.readouterr().err
        assert words in err and err.count("\n") == 1, err
