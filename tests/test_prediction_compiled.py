"""The prediction's fast paths (issue 27) against the slow ones they replace: the general chain's RK4
sweep against :func:`~dynshape.analysis._rk4._rk4_step` step by step (bit for bit), the compiled 3-D
bat view against the NumPy one (to rounding), and the hit prediction through both views."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import dynshape as ds
from arms import ur5, ur5_swing
from dynshape.analysis import predict_hit_from_nominal
from dynshape.analysis._crossing import BatView
from dynshape.analysis._rk4 import _friction, _hold, _rk4_jacobians, _rk4_step, rk4_rollout, rk4_sweep
from dynshape.analysis.covariance import linearise_steps
from dynshape.dynamics import Dynamics


def _frictional_ur5() -> ds.Arm:
    return ur5().with_joint_dynamics(damping=[2.0, 2.0, 1.0, 0.5, 0.5, 0.2],
                                     friction=[3.0, 3.0, 2.0, 1.0, 1.0, 0.5])


def _step_by_step(arm: ds.Arm, nominal: ds.SampledMotion, p: int):
    """The linearisation as it was written before issue 27: _rk4_step in a Python loop."""
    n, h = arm.n, nominal.control_period / p
    S = nominal.n_steps * p
    model, data = arm.model, arm.model.createData()
    derivs = np.empty((3, S, 4, n, n))
    x = np.empty((nominal.t.size, 2 * n))
    q, v = nominal.q[0].astype(float), nominal.qd[0].astype(float)
    x[0] = np.concatenate([q, v])
    for s in range(S):
        q, v = _rk4_step(model, data, q, v, nominal.tau_hold[s // p], h, derivs[:, s], _friction(arm))
        if (s + 1) % p == 0:
            x[(s + 1) // p] = np.concatenate([q, v])
    return x, *_rk4_jacobians(*derivs, h)


@pytest.mark.parametrize("frictional", [False, True])
@pytest.mark.parametrize("p", [1, 2])
def test_rk4_sweep_is_the_step_loop_bit_for_bit(frictional, p):
    # (linearise_steps and rollout_from run the compiled chain kernel on the UR5 since issue 27's
    # chain helper: tests/test_chain_prediction.py checks them against this Pinocchio path)
    arm, nominal = ur5_swing(_frictional_ur5() if frictional else None)
    n, h, S = arm.n, nominal.control_period / p, nominal.n_steps * p
    xs, stages = np.empty((nominal.t.size, 2 * n)), np.empty((S, 4, 3, n, n))
    xs[0] = np.concatenate([nominal.q[0], nominal.qd[0]])
    rk4_sweep(arm.model, arm.model.createData(), xs[0], _hold(nominal), h, p, 0, S, xs, stages,
              _friction(arm))
    Fs, Gs = _rk4_jacobians(stages[:, :, 0], stages[:, :, 1], stages[:, :, 2], h)
    x, F, G = _step_by_step(arm, nominal, p)
    assert np.array_equal(xs, x) and np.array_equal(Fs, F) and np.array_equal(Gs, G)
    # the rollout from a mid sample: the same steps without derivatives
    k0 = 5
    out = np.empty((11, 2 * n))
    rk4_rollout(arm.model, arm.model.createData(), x[k0], _hold(nominal), h, p, k0 * p, (k0 + 10) * p, out,
                _friction(arm))
    model, data = arm.model, arm.model.createData()
    q, v = x[k0, :arm.n].copy(), x[k0, arm.n:].copy()
    for s in range(k0 * p, (k0 + 10) * p):
        q, v = _rk4_step(model, data, q, v, nominal.tau_hold[s // p], h, friction=_friction(arm))
        if (s + 1) % p == 0:
            assert np.array_equal(out[(s + 1) // p - k0], np.concatenate([q, v]))


def test_rk4_rollout_marks_a_divergence():
    arm, nominal = ur5_swing()
    tau = np.full_like(_hold(nominal), 1e300)
    out = np.empty((4, 2 * arm.n))
    rk4_rollout(arm.model, arm.model.createData(), np.zeros(2 * arm.n), tau, 1e-3, 1, 0, 3, out)
    assert np.all(np.isfinite(out[0])) and np.all(np.isnan(out[-1]))
    x = np.empty((4, 2 * arm.n))
    assert rk4_sweep(arm.model, arm.model.createData(), np.zeros(2 * arm.n), tau, 1e-3, 1, 0, 3, x) == 0


@pytest.mark.parametrize("moving", [False, True])
def test_compiled_spatial_view_matches_numpy(ur5_hit, moving):
    arm, plan = ur5_hit
    geo = plan.bat(arm)
    if moving:
        geo = dataclasses.replace(geo, ball_velocity=np.array([0.3, -0.2, 0.1]), hit_time=0.2)
    fast = BatView.of(Dynamics(arm), geo)
    assert fast.spatial is not None
    slow = dataclasses.replace(fast, spatial=None)
    rng = np.random.default_rng(3)
    q = plan.nominal.q[plan.hit_index] + 0.3 * rng.standard_normal((4, 7, arm.n))
    t = np.linspace(0.0, 0.4, 7)[None, :].repeat(4, axis=0)
    for angle in (True, False):
        a1, d1, e1 = fast.local(q, t, angle=angle)
        a0, d0, e0 = slow.local(q, t, angle=angle)
        assert a1.shape == a0.shape == (4, 7, 2) and d1.shape == d0.shape == (4, 7)
        np.testing.assert_allclose(a1, a0, rtol=0, atol=1e-14)
        np.testing.assert_allclose(d1, d0, rtol=0, atol=1e-14)
        if angle:
            np.testing.assert_allclose(e1, e0, rtol=0, atol=1e-14)
        else:
            assert e1 is None and e0 is None
    g1, g0 = fast.gradients(q[0], t[0]), slow.gradients(q[0], t[0])
    for x1, x0 in zip(g1, g0):
        np.testing.assert_allclose(x1, x0, rtol=0, atol=1e-6)  # central differences of rounding


def test_ur5_hit_prediction_through_both_views(ur5_hit, monkeypatch):
    """The whole 3-D prediction with the compiled view and with the NumPy one (``BatView.of`` made to
    build the latter): the same numbers to 1e-9 relative."""
    arm, plan = ur5_hit
    geo = plan.bat(arm)
    noise = ds.GaussianWhiteNoise.isotropic(16.0, arm.n, period=1e-4)
    nominal = plan.coasting()
    steps = linearise_steps(arm, nominal)
    fast = predict_hit_from_nominal(arm, nominal, plan.hit_index, geo, noise, steps=steps, nodes=15)
    build = BatView.of.__func__
    monkeypatch.setattr(BatView, "of", classmethod(
        lambda cls, dyn, geometry: dataclasses.replace(build(cls, dyn, geometry), spatial=None)))
    slow = predict_hit_from_nominal(arm, nominal, plan.hit_index, geo, noise, steps=steps, nodes=15)
    for name in ("hit_probability", "success_probability", "lateral_offset_mean", "lateral_offset_std",
                 "side_offset_std", "timing_mean", "timing_std", "ball_direction_mean", "no_crossing"):
        assert getattr(fast, name) == pytest.approx(getattr(slow, name), rel=1e-9, abs=1e-15), name
    np.testing.assert_allclose(fast.node_hit_probability, slow.node_hit_probability, rtol=1e-9, atol=1e-15)
    assert fast.flags == slow.flags
