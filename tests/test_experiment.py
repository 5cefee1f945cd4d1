"""The simulated hitting experiment: noise-free hits, braking triggers, MuJoCo contact agreement."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import dynshape as ds
from arms import HIT_VELOCITY, TARGET, reference
from dynshape.analysis.bat import bat_and_ball, plan_bat
from dynshape.experiments.contact import ContactCheck, mujoco_contact
from dynshape.experiments.experiment import (
    MonteCarloSettings,
    coasting_outcome,
    run_experiment,
)
from dynshape.motion import SampledMotion
from dynshape.noise import GaussianWhiteNoise
from dynshape.planning import comparison_plan, plan_hit

#: One trial on the MuJoCo plant itself.
ONE = MonteCarloSettings(trials=1, seed=0, engine="mujoco")


@pytest.fixture(scope="module")
def shaped():
    return plan_hit(reference(), TARGET, HIT_VELOCITY)


def _geometry(plan):
    return plan_bat(reference(), plan.q[plan.hit_index], plan.hit_velocity, plan.target)


def test_swing_and_coast_holds_the_plan_then_sends_nothing(shaped):
    nom = shaped.coasting(window=0.05)
    h = shaped.hit_index
    np.testing.assert_array_equal(nom.tau_hold[:h], shaped.tau_hold[:h])
    assert np.all(nom.tau_hold[h:] == 0) and nom.t[-1] == pytest.approx(shaped.t_hit + 0.05)


@pytest.mark.parametrize("trigger", ["after-hit", "nominal"])
def test_noise_free_swing_hits_the_ball_along_the_wanted_direction(shaped, trigger):
    arm = reference()
    geo = _geometry(shaped)
    ex = run_experiment(arm, shaped, geo, None, mc=ONE, brake_trigger=trigger)
    out = ex.outcome
    assert out.hit[0]
    # the front face meets the ball surface r before its centre, at 2 m/s
    assert abs(out.contact_time[0] - (shaped.t_hit - geo.ball_radius / 2.0)) < 1e-4
    # The face touches the ball 2.5 ms before the hitting pose, while the bat still turns
    # (about 9 rad/s), so even a perfect swing sends the ball about 1.2° off.
    assert abs(np.rad2deg(out.ball_angle[0])) < 2.0
    # and then the brake stops the arm
    assert np.abs(ex.ensemble.qd[0, -1]).max() < 0.05


def test_nominal_trigger_brakes_a_late_arm_short_of_the_ball(shaped):
    arm = reference()
    geo = _geometry(shaped)
    slow = ds.GaussianWhiteNoise(np.zeros(3), period=1e-4)
    # A late swing: the same plan started 30 ms behind (held still for 30 control periods),
    # about 60 mm short of the ball at the nominal hitting time, farther than braking needs.
    k = 30
    pad = np.repeat(shaped.q[:1], k, axis=0)
    nominal = SampledMotion(
        t=np.arange(len(shaped.t) + k) * shaped.control_period, q=np.vstack([pad, shaped.q]),
        qd=np.vstack([0 * pad, shaped.qd]), qdd=np.vstack([0 * pad, shaped.qdd]),
        tau=np.vstack([0 * pad, shaped.tau]), tau_hold=np.vstack([0 * pad, shaped.tau_hold]),
        control_period=shaped.control_period,
    )
    fields = {
        "nominal": nominal,
        "p": np.vstack([np.repeat(shaped.p[:1], k, axis=0), shaped.p]),
        "u_max": np.vstack([np.repeat(shaped.u_max[:1], k, axis=0), shaped.u_max]),
        "alignment": np.r_[np.full(k, np.nan), shaped.alignment],
    }
    late_plan = dataclasses.replace(shaped, details=None, **fields)  # t_hit still the nominal one
    for trigger, hits in (("nominal", False), ("after-hit", True)):
        ex = run_experiment(arm, late_plan, geo, slow, mc=ONE, brake_trigger=trigger)
        assert ex.outcome.hit[0] == hits


def test_unknown_trigger(shaped):
    with pytest.raises(ds.InvalidInputError, match="after-hit, nominal"):
        run_experiment(reference(), shaped, _geometry(shaped), None, mc=ONE, brake_trigger="soon")


def test_same_seed_same_outcome_and_the_fast_evaluator_agrees_with_mujoco(shaped):
    arm = reference()
    base = comparison_plan(arm, "baseline", shaped)
    geo = _geometry(base)
    noise = GaussianWhiteNoise(np.full(3, 16.0), period=1e-4)
    mc = MonteCarloSettings(trials=40, seed=3, engine="mujoco")
    _, a = coasting_outcome(arm, base, geo, noise, mc=mc)
    _, b = coasting_outcome(arm, base, geo, noise, mc=mc)
    np.testing.assert_array_equal(a.hit, b.hit)
    assert 0 < a.hits < 40  # the baseline both hits and misses at this noise
    check: ContactCheck = mujoco_contact(arm, base, geo, a, noise, mc)
    assert check.agreement >= 0.95
    both = check.fast_hit & check.mujoco_hit
    assert np.median(np.rad2deg(np.abs(check.fast_angle[both] - check.mujoco_angle[both]))) < 2.0


def test_ur5_noisy_paddle_swings_fast_verdicts_equal_a_stiff_mujoco_contact():
    """3-D: the fast evaluator on a UR5 ensemble (square paddle, sphere) against MuJoCo's ball."""
    from arms import ur5
    from dynshape.experiments.contact import mujoco_verdict
    from dynshape.experiments.experiment import ensemble_outcome, outcome_stats
    from dynshape.experiments.scene import add_bat_and_ball, ball_velocity
    from dynshape.motion import coast_after, sample_motion
    from dynshape.simulation.monte_carlo import monte_carlo
    from dynshape.simulation.mujoco_engine import MujocoEngine

    arm = ur5()
    q_hit, v = np.array([0.3, -1.2, 1.5, -1.6, -1.57, 0.4]), np.array([0.0, 2.0, 0.0])
    qd_hit = np.linalg.pinv(arm.jacobian(q_hit)) @ v
    swing = ds.QuinticTrajectory.from_boundary(q_hit - 0.12 * qd_hit, q_hit, 0.3, qdf=qd_hit)
    nominal = coast_after(sample_motion(arm, swing), window=0.03)  # no planner, no braking
    geo = bat_and_ball(arm, q_hit, v, target=arm.position(q_hit))
    engine = MujocoEngine(arm, scene=lambda spec: add_bat_and_ball(spec, arm, geo, contact_timeconst=2e-4),
                          timestep=1e-4, threads=1)
    ens = monte_carlo(arm, nominal, GaussianWhiteNoise([16.0] * 6, period=1e-3), trials=12, seed=1,
                      engine=engine, progress=False)
    out = ensemble_outcome(arm, geo, ens)
    assert out.ball_direction.shape == (12, 3) and out.lateral_offset.shape == (12, 2)
    ball_v = ball_velocity(arm, ens.scene_state[:, -1])
    mujoco_hit, mujoco_foul, _ = mujoco_verdict(arm, geo, ens, engine)
    assert 6 <= out.hits < 12  # hits on the face and near the edges, and a miss
    np.testing.assert_array_equal(out.hit, mujoco_hit)
    np.testing.assert_array_equal(out.foul, mujoco_foul)  # a first touch by the paddle's side
    d = ball_v[out.hit] / np.linalg.norm(ball_v[out.hit], axis=1, keepdims=True)
    gap = np.rad2deg(np.arccos(np.clip(np.sum(d * out.ball_direction[out.hit], axis=1), -1, 1)))
    assert gap.max() < 0.5  # measured: 0.04 deg
    stats = outcome_stats(out)
    lat = stats["lateral_offset_mm"]
    assert len(lat["mean_axes"]) == 2 and lat["std"] == pytest.approx(np.hypot(*lat["std_axes"]))
    assert 0 <= stats["ball_direction_deg"]["mean"] <= 180  # unsigned in 3-D
