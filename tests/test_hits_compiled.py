"""The compiled hit evaluator against its NumPy reference (tests/hits_reference.py) on real ensembles.

Every verdict (hit, foul) the same and every number to 1e-12: the reference arm's paper plan and
the UR5's paddle swing, at the paper's noise and at a noise large enough for misses, fouls, side
touches and trials that never reach the ball's plane, with a ball at rest and a moving one; the
kernel given the bat frames (:func:`evaluate_hits`) and computing them itself
(:func:`evaluate_hits_at`, which leaves out the samples a bound rules out).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

import dynshape as ds
import hits_reference as reference
from arms import reference as reference_arm
from arms import ur5
from dynshape.analysis import hitting
from dynshape.analysis.bat import bat_and_ball, bat_frames
from dynshape.analysis.hitting import HitOutcome, evaluate_hits, evaluate_hits_at
from dynshape.errors import InvalidInputError
from dynshape.motion import coast_after, sample_motion

FIELDS = ("contact_time", "ball_direction", "ball_angle", "lateral_offset", "pass_time")


def assert_same(fast: HitOutcome, slow: HitOutcome) -> None:
    np.testing.assert_array_equal(fast.hit, slow.hit)
    np.testing.assert_array_equal(fast.foul, slow.foul)
    for name in FIELDS:
        a, b = getattr(fast, name), getattr(slow, name)
        assert a.shape == b.shape, name
        np.testing.assert_array_equal(np.isnan(a), np.isnan(b), err_msg=name)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12, err_msg=name)


@functools.cache
def _reference_case():
    arm = reference_arm()
    plan = ds.plan_hit(arm, (0.1, 0.45), (2.0, 0.0))
    runs = {var: ds.monte_carlo(arm, plan.coasting(), ds.GaussianWhiteNoise([var] * 3, period=1e-3),
                                trials=trials, seed=3, progress=False)
            for var, trials in ((16.0, 300), (400.0, 1000))}
    return arm, plan, runs


@functools.cache
def _ur5_case():
    arm = ur5()
    q_hit, v = np.array([0.3, -1.2, 1.5, -1.6, -1.57, 0.4]), np.array([0.0, 2.0, 0.0])
    qd_hit = np.linalg.pinv(arm.jacobian(q_hit)) @ v
    swing = ds.QuinticTrajectory.from_boundary(q_hit - 0.12 * qd_hit, q_hit, 0.3, qdf=qd_hit)
    nominal = coast_after(sample_motion(arm, swing), window=0.03)
    runs = {var: ds.monte_carlo(arm, nominal, ds.GaussianWhiteNoise([var] * 6, period=1e-3), trials=120,
                                seed=2, progress=False) for var in (16.0, 400.0)}
    return arm, q_hit, v, runs


def _check(arm, geo, ens) -> HitOutcome:
    normal, face = bat_frames(arm, geo, ens.q)
    slow = reference.evaluate_hits(ens.t, ens.position, normal, face, geo)
    assert_same(evaluate_hits(ens.t, ens.position, normal, face, geo), slow)
    assert_same(evaluate_hits_at(arm, geo, ens.t, ens.q, ens.position), slow)
    return slow


@pytest.mark.parametrize("ball_velocity", [None, (0.0, -0.5)])
def test_reference_arm_verdicts_equal_the_numpy_reference(ball_velocity):
    arm, plan, runs = _reference_case()
    geo = plan.bat(arm, ball_velocity=ball_velocity)
    small, large = (_check(arm, geo, runs[var]) for var in (16.0, 400.0))
    assert small.hits > 100 and large.hits > 10
    assert (~large.hit & ~large.foul).sum() > 300  # misses
    assert large.fouls > 0
    assert np.isnan(large.pass_time).sum() > 50  # trials that never reach the ball's plane
    side = large.hit & (np.abs(large.ball_angle) > np.pi / 4)
    assert side.any() or ball_velocity is not None  # a touch by a rounded edge, sending the ball wide


@pytest.mark.parametrize("moving", [False, True])
def test_ur5_paddle_verdicts_equal_the_numpy_reference(moving):
    arm, q_hit, v, runs = _ur5_case()
    extra = {"ball_velocity": (0.3, -0.4, 0.2), "hit_time": 0.3} if moving else {}
    geo = bat_and_ball(arm, q_hit, v, target=arm.position(q_hit), **extra)
    small, large = (_check(arm, geo, runs[var]) for var in (16.0, 400.0))
    assert small.hits > 80 and large.hits > 3
    assert large.fouls > 0 and (~large.hit & ~large.foul).sum() > 30
    assert np.isnan(large.pass_time).sum() > 3


def test_compiled_bat_frames_are_numpys_bit_for_bit():
    arm, plan, runs = _reference_case()
    geo = plan.bat(arm)
    q = runs[400.0].q.reshape(-1, 3)
    for got, want in zip(bat_frames(arm, geo, q), reference.numpy_frames(arm, geo, q), strict=True):
        np.testing.assert_array_equal(got, want)
    a5, q_hit, v, runs5 = _ur5_case()
    geo5 = bat_and_ball(a5, q_hit, v, target=a5.position(q_hit))
    q5 = runs5[400.0].q.reshape(-1, 6)
    for got, want in zip(bat_frames(a5, geo5, q5), reference.numpy_frames(a5, geo5, q5), strict=True):
        np.testing.assert_array_equal(got, want)


def test_arms_without_a_compiled_frame_take_bat_frames(monkeypatch):
    arm, plan, runs = _reference_case()
    geo, ens = plan.bat(arm), runs[400.0]
    fast = evaluate_hits_at(arm, geo, ens.t, ens.q[:40], ens.position[:40])
    monkeypatch.setattr(hitting, "_plane_bases", lambda arm, geometry: None)
    assert_same(evaluate_hits_at(arm, geo, ens.t, ens.q[:40], ens.position[:40]), fast)
    a5, q_hit, v, runs5 = _ur5_case()
    geo5, ens5 = bat_and_ball(a5, q_hit, v, target=a5.position(q_hit)), runs5[400.0]
    fast = evaluate_hits_at(a5, geo5, ens5.t, ens5.q[:30], ens5.position[:30])
    monkeypatch.setattr(hitting, "_chain", lambda arm: None)
    assert_same(evaluate_hits_at(a5, geo5, ens5.t, ens5.q[:30], ens5.position[:30]), fast)


def test_a_swing_that_starts_on_the_ball_is_judged_as_the_reference_does():
    arm, plan, runs = _reference_case()
    geo, ens = plan.bat(arm), runs[16.0]
    q, pos = ens.q[:6].copy(), ens.position[:6].copy()
    k = plan.hit_index
    q[0], pos[0] = plan.q[k], geo.target  # on the ball from the first sample: a foul
    q[1, k - 40:], pos[1, k - 40:] = q[1, k - 40], pos[1, k - 40]  # stops short: no contact, no crossing
    q[2, :3], pos[2, :3] = plan.q[k], geo.target  # on the ball at the start, then off it
    normal, face = bat_frames(arm, geo, q)
    slow = reference.evaluate_hits(ens.t, pos, normal, face, geo)
    assert slow.foul[0] and not slow.hit[1] and not slow.foul[1]
    assert_same(evaluate_hits_at(arm, geo, ens.t, q, pos), slow)
    assert_same(evaluate_hits(ens.t, pos, normal, face, geo), slow)


def test_one_sample_is_refused():
    arm, plan, _ = _reference_case()
    z = np.zeros((1, 1, 2))
    with pytest.raises(InvalidInputError, match="at least 2"):
        evaluate_hits([0.0], z, z, z, plan.bat(arm))
