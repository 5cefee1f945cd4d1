"""The compiled general-chain kernel (dynamics/chain_eval.py) against Pinocchio (Dynamics(compiled=False))."""

from __future__ import annotations

import numpy as np
import pytest

import arms
from dynshape.dynamics import Dynamics, canonical_sign, chain_parameters, continuous_sign
from dynshape.dynamics import chain_eval as ce

ARMS = ["ur5", "panda", "kinova", "xarm7", "reference_vertical"]


def _configurations(arm, count: int, seed: int = 0) -> np.ndarray:
    lo = np.where(np.isfinite(arm.lower_limits), arm.lower_limits, -np.pi)
    hi = np.where(np.isfinite(arm.upper_limits), arm.upper_limits, np.pi)
    return np.random.default_rng(seed).uniform(lo, hi, (count, arm.n))


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


@pytest.mark.parametrize("name", ARMS)
def test_kernel_equals_pinocchio(name):
    arm = getattr(arms, name)()
    ref = Dynamics(arm, compiled=False)
    n, m, K = arm.n, arm.m, 20
    Q = _configurations(arm, K)
    cols = n * n if arm.has_gravity else n
    out = dict(P=np.empty((K, m)), J=np.empty((K, m, n)), M=np.empty((K, n, n)), g=np.empty((K, n)),
               G=np.empty((K, n, n)), N=np.empty((K, m, cols)), U=np.empty((K, m)), ratio=np.empty(K))
    T = ce.chain_table(chain_parameters(arm), arm.task_axes)
    ce.chain_eval(T, Q, 31, *out.values())
    for k, q in enumerate(Q):
        assert _rel(out["P"][k], ref.position(q)) < 1e-13
        assert _rel(out["J"][k], ref.jacobian(q)) < 1e-13
        assert _rel(out["M"][k], ref.mass_matrix(q)) < 1e-13
        assert _rel(out["g"][k], arm.inverse_dynamics(q, 0 * q, 0 * q)) < 1e-13
        assert _rel(out["G"][k], arm.gravity_derivative(q)) < 1e-13
        assert _rel(out["N"][k], ref.output_matrix(q)) < 1e-10
        u, ratio = ref.u_max(q)
        assert _rel(out["U"][k], u) < 1e-10
        assert abs(out["ratio"][k] / ratio - 1.0) < 1e-9  # LAPACK's small sigma_2 is the looser one


def test_analytic_gravity_derivative_matches_central_differences():
    arm = arms.panda()
    T = ce.chain_table(chain_parameters(arm), arm.task_axes)
    q = _configurations(arm, 1, seed=3)[0]
    g, G = np.empty((1, arm.n)), np.empty((1, arm.n, arm.n))
    e2, e3 = np.empty((0, 0)), np.empty((0, 0, 0))
    ce.chain_eval(T, q[None, :], ce.GRAVITY, e2, e3, e3, g, G, e3, e2, np.empty(0))
    h, fd = 1e-6, np.empty((arm.n, arm.n))
    for j in range(arm.n):
        dq = np.zeros(arm.n)
        dq[j] = h
        gp, gm = np.empty((1, arm.n)), np.empty((1, arm.n))
        ce.chain_eval(T, (q + dq)[None, :], ce.GRAVITY, e2, e3, e3, gp, np.empty_like(G), e3, e2, np.empty(0))
        ce.chain_eval(T, (q - dq)[None, :], ce.GRAVITY, e2, e3, e3, gm, np.empty_like(G), e3, e2, np.empty(0))
        fd[:, j] = (gp[0] - gm[0]) / (2 * h)
    assert _rel(G[0], fd) < 1e-8
    assert np.allclose(G[0], G[0].T, rtol=0, atol=1e-12 * np.abs(G[0]).max())  # a Hessian


@pytest.mark.parametrize("name", ["ur5", "kinova"])
def test_dynamics_front_door_compiled_equals_reference(name):
    arm = getattr(arms, name)()
    fast, ref = Dynamics(arm), Dynamics(arm, compiled=False)
    assert fast.compiled and not ref.compiled
    Q = _configurations(arm, 30, seed=1)
    assert _rel(fast.position(Q), ref.position(Q)) < 1e-13
    assert _rel(fast.jacobian(Q), ref.jacobian(Q)) < 1e-13
    assert _rel(fast.mass_matrix(Q), ref.mass_matrix(Q)) < 1e-13
    u, ratio = fast.u_max(Q)
    u_ref, ratio_ref = ref.u_max(Q)
    assert _rel(u, u_ref) < 1e-10 and np.allclose(ratio, ratio_ref, rtol=1e-9)
    assert np.array_equal(u, canonical_sign(u))
    u1, r1 = fast.u_max(Q[0])
    assert u1.shape == (arm.m,) and np.ndim(r1) == 0 and np.array_equal(u1, u[0])


def test_u_max_sign_continuity_along_a_path_unchanged():
    arm = arms.ur5()
    fast, ref = Dynamics(arm), Dynamics(arm, compiled=False)
    q0 = np.array([0.0, -1.5, 2.0, -0.5, 0.0, 0.0])
    Q = q0 + np.linspace(0.0, 1.0, 400)[:, None] * np.array([0.8, 0.6, -1.2, 1.5, 0.9, 2.0])
    u, u_ref = fast.u_max_along(Q), ref.u_max_along(Q)
    assert _rel(u, u_ref) < 1e-10
    assert np.all(np.sum(u[1:] * u[:-1], axis=1) > 0)  # continuous in sign
    assert np.array_equal(continuous_sign(u), u)


def test_planar_arms_keep_their_closed_forms():
    for arm in (arms.reference(), arms.reference_vertical()):
        dyn = Dynamics(arm)
        assert dyn.planar is not None and not dyn.compiled
