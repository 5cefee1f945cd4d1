"""The planar prediction's compiled paths (issue 27, the task planner's inner loop) against the NumPy
forms they replace: the covariance recursion symmetrised in its loop and the per-sample task fields
(:mod:`dynshape.analysis._planar_errors`), the per-node terms
(:mod:`dynshape.analysis._planar_nodes`), and the nominal's pass with its bound table shared by the
crossing tracks (:func:`~dynshape.analysis._planar_nodes.nominal_pass`, ``lin=``)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import dynshape as ds
from dynshape.analysis import predict_errors, predict_hit_from_nominal
from dynshape.analysis._crossing import BatView
from dynshape.analysis._planar_nodes import lin_table, nominal_pass
from dynshape.analysis._prediction_steps import flow_gap, hermite, sample_flow
from dynshape.analysis.controllability import axis_angle
from dynshape.analysis.covariance import linearise_steps
from dynshape.dynamics import Dynamics, canonical_sign


@pytest.fixture(scope="module")
def shaped():
    arm = ds.reference_arm()
    plan = ds.plan_hit(arm, (0.1, 0.45), (2.0, 0.0))
    return arm, plan


def _numpy_errors(arm: ds.Arm, nominal: ds.SampledMotion, W: np.ndarray) -> dict[str, np.ndarray]:
    """The error prediction as NumPy computed it before issue 27's third round: the general
    linearisation, Sigma <- F Sigma F^T + G W G^T step by step, then the task fields."""
    steps = linearise_steps(arm, nominal, path="general")
    n = arm.n
    sigma = np.zeros((2 * n, 2 * n))
    out = [sigma]
    for s in range(steps.F.shape[0]):
        Ws = W if W.ndim == 2 else W[s]
        sigma = steps.F[s] @ sigma @ steps.F[s].T + steps.G[s] @ Ws @ steps.G[s].T
        out.append(sigma)
    sigma = np.array(out)
    sigma = 0.5 * (sigma + np.swapaxes(sigma, 1, 2))
    dyn = Dynamics(arm)
    q, qd = steps.x[:, :n], steps.x[:, n:]
    jac = dyn.jacobian(q)
    task = jac @ sigma[:, :n, :n] @ np.swapaxes(jac, 1, 2)
    task = 0.5 * (task + np.swapaxes(task, 1, 2))
    direction = canonical_sign(np.linalg.eigh(task)[1][:, :, -1])
    u_max, _ = dyn.u_max(q)
    vel = np.einsum("kmn,kn->km", jac, qd)
    with np.errstate(invalid="ignore", divide="ignore"):  # NaN where the arm is still, as predict_errors
        tangent = vel / np.linalg.norm(vel, axis=1)[:, None]
    along = np.einsum("ki,kij,kj->k", tangent, task, tangent)
    still = np.trace(task, axis1=1, axis2=2) <= 0
    return {"state": steps.x, "state_covariance": sigma, "task_covariance": task,
            "noise_direction": direction, "u_max": u_max,
            "angle_to_u_max": np.where(still, np.nan, axis_angle(direction, u_max)),
            "position": dyn.position(q),
            "std_along": np.sqrt(along), "std_across": np.sqrt(np.trace(task, axis1=1, axis2=2) - along)}


@pytest.mark.parametrize("signal_dependent", [False, True])
def test_compiled_planar_errors_match_numpy(shaped, signal_dependent):
    arm, plan = shaped
    nominal = plan.coasting()
    if signal_dependent:
        noise = ds.SignalDependentNoise(np.full(3, 4.0), np.full(3, 0.1), period=1e-3)
        var = noise.step_std(np.asarray(nominal.tau_hold[:-1], dtype=float), nominal.control_period) ** 2
        W = var[:, :, None] * np.eye(3)
    else:
        noise = ds.GaussianWhiteNoise.isotropic(16.0, 3, period=1e-4)
        W = np.diag(noise.step_variance(nominal.control_period))
    fast = predict_errors(arm, nominal, noise)
    ref = _numpy_errors(arm, nominal, W)
    assert np.isfinite(fast.std_along).sum() > 0.9 * nominal.t.size
    for name, value in ref.items():
        got = getattr(fast, name)
        if name in ("std_along", "std_across"):  # NaN where the arm is still
            assert np.array_equal(np.isfinite(got), np.isfinite(value)), name
        scale = np.max(np.abs(value[np.isfinite(value)]))
        np.testing.assert_allclose(got, value, rtol=0, atol=1e-11 * scale, err_msg=name)
    # with the linearisation given: the same covariance through propagate's kernel
    given = predict_errors(arm, nominal, noise, steps=linearise_steps(arm, nominal))
    np.testing.assert_allclose(given.state_covariance, fast.state_covariance, rtol=0,
                               atol=1e-14 * np.max(np.abs(fast.state_covariance)))


@pytest.mark.parametrize("moving", [False, True])
def test_planar_prediction_compiled_matches_numpy_view(shaped, moving, monkeypatch):
    """The whole planar prediction with the compiled view (nominal pass, shared bounds, node kernel)
    and with the NumPy one (``BatView.of`` made to build it without the closed-form bases)."""
    arm, plan = shaped
    geo = plan.bat(arm, ball_velocity=np.array([0.0, -0.5])) if moving else plan.bat(arm)
    noise = ds.GaussianWhiteNoise.isotropic(16.0, 3, period=1e-4)
    nominal = plan.coasting()
    steps = linearise_steps(arm, nominal)
    fast = predict_hit_from_nominal(arm, nominal, plan.hit_index, geo, noise, steps=steps, nodes=21)
    build = BatView.of.__func__
    monkeypatch.setattr(BatView, "of", classmethod(
        lambda cls, dyn, geometry: dataclasses.replace(build(cls, dyn, geometry), bases=None)))
    slow = predict_hit_from_nominal(arm, nominal, plan.hit_index, geo, noise, steps=steps, nodes=21)
    assert 0.05 < fast.hit_probability < 0.999
    for name in ("hit_probability", "success_probability", "lateral_offset_mean", "lateral_offset_std",
                 "timing_mean", "timing_std", "ball_direction_mean", "ball_direction_std", "no_crossing"):
        assert getattr(fast, name) == pytest.approx(getattr(slow, name), rel=1e-8, abs=1e-13), name
    np.testing.assert_allclose(fast.node_hit_probability, slow.node_hit_probability, rtol=1e-8, atol=1e-13)
    np.testing.assert_allclose(fast.node_offset, slow.node_offset, rtol=0, atol=1e-14)
    assert fast.flags == slow.flags


@pytest.mark.parametrize("moving", [False, True])
def test_compiled_flow_gap_is_the_numpy_one(shaped, moving):
    arm, plan = shaped
    geo = plan.bat(arm, ball_velocity=np.array([0.0, -0.5])) if moving else plan.bat(arm)
    nominal = plan.coasting()
    errors = predict_errors(arm, nominal, ds.GaussianWhiteNoise.isotropic(16.0, 3, period=1e-4))
    view = BatView.of(Dynamics(arm), geo)
    k_star = plan.hit_index
    grad = view.gradients(errors.state[k_star:k_star + 1, :3], errors.t[k_star:k_star + 1])[1][0]
    c = np.concatenate([grad, np.zeros(3)])
    m = sample_flow(errors, k_star, c) / np.sqrt(c @ errors.state_covariance[k_star] @ c)
    for scale in (1.0, 30.0):  # the second one far from linear
        fast = flow_gap(arm, view, errors, nominal, geo, scale * m, k_star)
        slow = flow_gap(arm, dataclasses.replace(view, bases=None), errors, nominal, geo, scale * m, k_star)
        assert fast == pytest.approx(slow, rel=1e-12, abs=1e-15)


def test_nominal_pass_and_shared_bounds(shaped):
    arm, plan = shaped
    geo = plan.bat(arm)
    nominal = plan.coasting()
    errors = predict_errors(arm, nominal, ds.GaussianWhiteNoise.isotropic(16.0, 3, period=1e-4))
    view = BatView.of(Dynamics(arm), geo)
    q = np.ascontiguousarray(errors.state[:, :3])
    a, d, grad = nominal_pass(view, q, errors.t)
    a0, d0, _ = view.local(q, errors.t, angle=False)
    assert np.array_equal(a, a0) and np.array_equal(d, d0)
    _, g_fd, _ = view.gradients(q[::50], errors.t[::50])
    np.testing.assert_allclose(grad[::50], g_fd, rtol=0, atol=1e-6)
    rng = np.random.default_rng(5)
    dq = 0.01 * rng.standard_normal(q.shape)
    s, _ = hermite(15)
    own = view.track(q, dq, s, errors.t)
    shared = view.track(q, dq, s, errors.t, lin=lin_table(d, grad, dq))
    assert np.array_equal(own[0], shared[0], equal_nan=True) and np.array_equal(own[1], shared[1])
