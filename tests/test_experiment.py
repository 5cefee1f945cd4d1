"""The simulated hitting experiment: noise-free hits, braking triggers, MuJoCo contact agreement."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import dynshape as ds
from arms import HIT_VELOCITY, TARGET, reference
from dynshape.analysis.hitting import bat_and_ball
from dynshape.experiments.experiment import (
    MonteCarloSettings,
    coasting_outcome,
    run_experiment,
)
from dynshape.experiments.study import ContactCheck, StudyConfig, _mujoco_contact
from dynshape.noise import GaussianWhiteNoise
from dynshape.nominal import NominalTorque
from dynshape.planning import comparison_plan, plan_hit

#: One trial on the MuJoCo plant itself.
ONE = MonteCarloSettings(trials=1, seed=0, engine="mujoco")


@pytest.fixture(scope="module")
def shaped():
    return plan_hit(reference(), TARGET, HIT_VELOCITY)


def _geometry(plan):
    return bat_and_ball(reference(), plan.q[plan.hit_index], plan.hit_velocity, target=plan.target)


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
    nominal = NominalTorque(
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
    check: ContactCheck = _mujoco_contact(arm, base, geo, a, StudyConfig(mc=mc))
    assert check.agreement >= 0.95
    both = check.fast_hit & check.mujoco_hit
    assert np.median(np.rad2deg(np.abs(check.fast_angle[both] - check.mujoco_angle[both]))) < 2.0
