"""The general chain's compiled linearisation (:mod:`dynshape.analysis._chain_rk4`) against Pinocchio's
(``computeABADerivatives`` at every RK4 stage, :func:`~dynshape.analysis._rk4.rk4_sweep`), and the 3-D
nodes' crossing (:meth:`BatView.cross`) against :func:`evaluate_near` on the whole grid (bit for bit)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

import dynshape as ds
from arms import ur5, ur5_swing
from dynshape.analysis import predict_hit_from_nominal
from dynshape.analysis._chain_rk4 import _scratch, chain_linearise, chain_rollout, chain_stage, table_of
from dynshape.analysis._crossing import BatView, evaluate_near
from dynshape.analysis._rk4 import _friction, _hold, _rk4_jacobians, rk4_rollout, rk4_sweep
from dynshape.analysis.covariance import linearise_steps, rollout_from
from dynshape.dynamics import Dynamics


def _driven_ur5() -> ds.Arm:
    return ur5().with_joint_dynamics(damping=[2.0, 2.0, 1.0, 0.5, 0.5, 0.2],
                                     friction=[3.0, 3.0, 2.0, 1.0, 1.0, 0.5],
                                     armature=[0.3, 0.3, 0.2, 0.05, 0.05, 0.02])


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


@pytest.mark.parametrize("driven", [False, True])
def test_stage_derivatives_are_pinocchios(driven):
    arm = _driven_ur5() if driven else ur5()
    T, n = table_of(arm), arm.n
    model, data = arm.model, arm.model.createData()
    ddq, Dq, Dv, Mi = np.empty(n), np.empty((n, n)), np.empty((n, n)), np.empty((n, n))
    W = _scratch(n)
    rng = np.random.default_rng(5)
    for _ in range(5):
        q, v, u = rng.uniform(-3, 3, n), rng.uniform(-4, 4, n), rng.uniform(-30, 30, n)
        chain_stage(T, q, v, u, True, W, ddq, Dq, Dv, Mi)
        dq, dv, minv = pin.computeABADerivatives(model, data, q, v, u)
        assert _rel(ddq, np.array(data.ddq)) < 1e-13
        assert _rel(Dq, dq) < 1e-13 and _rel(Dv, dv) < 1e-13 and _rel(Mi, minv) < 1e-13
        chain_stage(T, q, v, u, False, W, ddq, Dq, Dv, Mi)
        assert _rel(ddq, np.array(pin.aba(model, data, q, v, u))) < 1e-13


@pytest.mark.parametrize("driven", [False, True])
@pytest.mark.parametrize("p", [1, 2])
def test_compiled_linearisation_is_pinocchios(driven, p):
    arm, nominal = ur5_swing(_driven_ur5() if driven else None)
    assert table_of(arm) is not None
    steps = linearise_steps(arm, nominal, timestep=nominal.control_period / p)
    n, h, S = arm.n, steps.timestep, nominal.n_steps * p
    x = np.empty_like(steps.x)
    x[0] = steps.x[0]
    stages = np.empty((S, 4, 3, n, n))
    assert rk4_sweep(arm.model, arm.model.createData(), x[0], _hold(nominal), h, p, 0, S, x, stages,
                     _friction(arm)) == -1
    F, G = _rk4_jacobians(stages[:, :, 0], stages[:, :, 1], stages[:, :, 2], h)
    assert _rel(steps.x, x) < 1e-13 and _rel(steps.F, F) < 1e-12 and _rel(steps.G, G) < 1e-12
    k0 = 5
    out = rollout_from(arm, nominal, k0, x[k0], steps, k0 + 10)
    ref = np.empty_like(out)
    rk4_rollout(arm.model, arm.model.createData(), x[k0], _hold(nominal), h, p, k0 * p, (k0 + 10) * p, ref,
                _friction(arm))
    assert _rel(out, ref) < 1e-13


def test_compiled_rollout_marks_a_divergence():
    arm, nominal = ur5_swing()
    tau = np.full_like(_hold(nominal), 1e300)
    out = np.empty((4, 2 * arm.n))
    chain_rollout(table_of(arm), None, np.zeros(2 * arm.n), tau, 1e-3, 1, 0, 3, out)
    assert np.all(np.isfinite(out[0])) and np.all(np.isnan(out[-1]))
    x, F, G = np.empty((4, 2 * arm.n)), np.empty((3, 2 * arm.n, 2 * arm.n)), np.empty((3, 2 * arm.n, arm.n))
    assert chain_linearise(table_of(arm), None, np.zeros(2 * arm.n), tau, 1e-3, 1, x, F, G) == 0


@pytest.mark.parametrize("moving", [False, True])
def test_cross_is_evaluate_near_bit_for_bit(ur5_hit, moving):
    arm, plan = ur5_hit
    geo = plan.bat(arm)
    if moving:
        geo = dataclasses.replace(geo, ball_velocity=np.array([0.3, -0.2, 0.1]), hit_time=plan.nominal.t[
            plan.hit_index] - plan.nominal.t[0])
    view = BatView.of(Dynamics(arm), geo)
    assert view.reach is not None
    nominal = plan.coasting()
    q_nom, t = nominal.q, nominal.t
    rng = np.random.default_rng(7)
    grow = np.linspace(0.0, 1.0, t.size)[None, :, None]
    ab, d, table = view.nominal_table(q_nom, t)  # the nominal's view: local's numbers, bit for bit
    a_ref, d_ref, _ = view.local(q_nom, t, angle=False)
    assert np.array_equal(ab, a_ref) and np.array_equal(d, d_ref) and np.array_equal(table[:, 0], d)
    for scale in (0.0, 0.003, 0.03, 0.3, 1.0):  # from the nominal itself to motions far from it
        q = q_nom[None] + scale * grow * rng.standard_normal((24, 1, arm.n))
        fast = view.cross(q, q_nom, t)
        slow = evaluate_near(t, *view.local(q, t[None], angle=False)[:2])
        given = view.cross(q, q_nom, t, table=table)  # with the nominal's table given
        assert np.array_equal(fast.pass_time, slow.pass_time, equal_nan=True), scale
        assert np.array_equal(fast.lateral_offset, slow.lateral_offset, equal_nan=True), scale
        assert np.array_equal(given.pass_time, slow.pass_time, equal_nan=True), scale
        assert np.array_equal(given.lateral_offset, slow.lateral_offset, equal_nan=True), scale
    assert np.isfinite(slow.pass_time).any()


def test_ur5_prediction_with_and_without_the_bound(ur5_hit, monkeypatch):
    """The whole 3-D prediction with :meth:`BatView.cross`'s bound and with every sample evaluated
    (``reach`` None): the same numbers, bit for bit."""
    arm, plan = ur5_hit
    geo = plan.bat(arm)
    noise = ds.GaussianWhiteNoise.isotropic(16.0, arm.n, period=1e-4)
    nominal = plan.coasting()
    steps = linearise_steps(arm, nominal)
    fast = predict_hit_from_nominal(arm, nominal, plan.hit_index, geo, noise, steps=steps, nodes=15)
    build = BatView.of.__func__
    monkeypatch.setattr(BatView, "of", classmethod(
        lambda cls, dyn, geometry: dataclasses.replace(build(cls, dyn, geometry), reach=None)))
    slow = predict_hit_from_nominal(arm, nominal, plan.hit_index, geo, noise, steps=steps, nodes=15)
    for name in ("hit_probability", "success_probability", "lateral_offset_mean", "lateral_offset_std",
                 "side_offset_std", "timing_mean", "timing_std", "ball_direction_mean", "no_crossing"):
        assert getattr(fast, name) == getattr(slow, name) or (np.isnan(getattr(fast, name))
                                                              and np.isnan(getattr(slow, name))), name
    assert np.array_equal(fast.node_hit_probability, slow.node_hit_probability)
