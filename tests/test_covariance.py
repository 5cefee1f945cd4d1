"""Linear covariance along a trajectory against the real step and the Monte Carlo."""

from __future__ import annotations

import numpy as np
import pytest

import arms
import dynshape as ds
from dynshape.analysis.covariance import linearise_steps, predict_errors
from dynshape.motion import sample_motion
from dynshape.planning.comparison import fig3_trajectory
from dynshape.simulation.numba_engine import NumbaEngine


@pytest.fixture(scope="module")
def fig3():
    return sample_motion(arms.reference(), fig3_trajectory())


def _one_step(arm, nominal, k, x0, tau_offset):
    """The compiled engine's own step from state x0 (B, 2n) over control period k, torque offset (B, n)."""
    n = arm.n
    piece = ds.motion.SampledMotion(
        t=nominal.t[k:k + 2], q=nominal.q[k:k + 2], qd=nominal.qd[k:k + 2], qdd=nominal.qdd[k:k + 2],
        tau=nominal.tau[k:k + 2], tau_hold=nominal.tau_hold[k:k + 2], control_period=nominal.control_period,
    )
    out = NumbaEngine(arm).rollout(piece, tau_offset[:, None, :], q0=x0[:, :n], qd0=x0[:, n:])
    return np.concatenate([out.q[:, 1], out.qd[:, 1]], axis=1)


@pytest.mark.parametrize("name", ["reference", "reference_vertical"])
def test_step_jacobians_equal_finite_differences_of_the_real_step(name, fig3):
    arm = arms.ALL_ARMS[name]()
    nominal = fig3 if name == "reference" else sample_motion(arm, fig3_trajectory())
    steps = linearise_steps(arm, nominal)
    n = arm.n
    for k in (0, 120, 250):
        x = steps.x[k]
        eps_x, eps_u = 1e-6, 1e-4
        starts = np.vstack([x + eps_x * e for e in np.eye(2 * n)] + [x - eps_x * e for e in np.eye(2 * n)]
                           + [x] * (2 * n))
        offsets = np.vstack([np.zeros((4 * n, n))] + [eps_u * e for e in np.eye(n)]
                            + [-eps_u * e for e in np.eye(n)])
        end = _one_step(arm, nominal, k, starts, offsets)
        F_fd = (end[:2 * n] - end[2 * n:4 * n]).T / (2 * eps_x)
        G_fd = (end[4 * n:5 * n] - end[5 * n:]).T / (2 * eps_u)
        np.testing.assert_allclose(steps.F[k], F_fd, rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(steps.G[k], G_fd, rtol=1e-6, atol=1e-9)
        # and the noise-free states are the engine's own
        np.testing.assert_allclose(_one_step(arm, nominal, k, x[None], np.zeros((1, n)))[0], steps.x[k + 1],
                                   rtol=0, atol=1e-12)


def test_task_covariance_matches_the_monte_carlo(fig3):
    """Section II-B: Fig. 3 motion, sigma^2 = 4; 4000 trials (the 20 000-trial check is a benchmark)."""
    arm = arms.reference()
    noise = ds.GaussianWhiteNoise([4.0, 4.0, 4.0])
    pred = predict_errors(arm, fig3, noise)
    ens = ds.monte_carlo(arm, fig3, noise, trials=4000, seed=3)
    for t in (0.18, 0.3):
        k = pred.index(t)
        err = ens.position[:, k] - ens.position[:, k].mean(axis=0)
        mc = np.cov(err.T)
        assert np.linalg.norm(pred.task_covariance[k] - mc) / np.linalg.norm(mc) < 0.06
        axis = np.linalg.eigh(mc)[1][:, -1]
        assert np.rad2deg(ds.axis_angle(axis, pred.noise_direction[k])) < 1.0
        assert np.linalg.norm(ens.position[:, k].mean(axis=0) - pred.position[k]) < 2e-3


def test_noise_held_over_several_steps_is_propagated_with_its_hold(fig3):
    arm = arms.reference()
    held = ds.GaussianWhiteNoise([0.25, 0.25, 0.25], period=4e-3)  # held over 4 plant steps
    pred = predict_errors(arm, fig3, held)
    ens = ds.monte_carlo(arm, fig3, held, trials=3000, seed=5)
    k = pred.index(0.3)
    mc = np.cov((ens.position[:, k] - ens.position[:, k].mean(axis=0)).T)
    assert np.linalg.norm(pred.task_covariance[k] - mc) / np.linalg.norm(mc) < 0.07
    # held noise of the same per-sample variance spreads the arm far more than per-step noise
    fresh = predict_errors(arm, fig3, ds.GaussianWhiteNoise([0.25, 0.25, 0.25], period=1e-3))
    assert np.trace(pred.task_covariance[k]) > 3 * np.trace(fresh.task_covariance[k])


def test_covariance_is_symmetric_psd_and_grows_from_zero(fig3):
    pred = predict_errors(arms.reference(), fig3, ds.GaussianWhiteNoise([4.0, 4.0, 4.0]))
    assert np.all(pred.state_covariance[0] == 0)
    eig = np.linalg.eigvalsh(pred.state_covariance)
    assert eig.min() > -1e-15
    traces = np.trace(pred.task_covariance, axis1=1, axis2=2)
    assert np.all(np.diff(traces[1:]) > 0)
    assert pred.u_max.shape == pred.noise_direction.shape == (fig3.t.size, 2)


def test_bad_inputs_are_named(fig3):
    arm = arms.reference()
    with pytest.raises(ds.InvalidInputError, match="Gaussian white noise"):
        predict_errors(arm, fig3, "loud")
    with pytest.raises(ds.InvalidInputError, match="joints"):
        predict_errors(arm, fig3, ds.GaussianWhiteNoise([4.0, 4.0]))
    with pytest.raises(ds.InvalidInputError, match="joints"):
        predict_errors(arms.ur5(), fig3, ds.GaussianWhiteNoise.isotropic(4.0, 6))
    with pytest.raises(ds.InvalidInputError, match="divide"):
        predict_errors(arm, fig3, ds.GaussianWhiteNoise([4.0] * 3), timestep=3e-4)
    with pytest.raises(ds.InvalidInputError, match="whole number"):
        predict_errors(arm, fig3, ds.GaussianWhiteNoise([4.0] * 3, period=1.5e-3))


@pytest.mark.parametrize("name", ["reference", "reference_vertical"])
def test_compiled_linearisation_equals_pinocchio(name, fig3):
    """The planar chain's compiled F, G (tangent Newton-Euler) against Pinocchio's ABA derivatives
    through the same RK4 stages, over a whole motion, and the compiled propagation against NumPy."""
    arm = arms.ALL_ARMS[name]()
    nominal = fig3 if name == "reference" else sample_motion(arm, fig3_trajectory())
    fast = linearise_steps(arm, nominal, path="planar")
    ref = linearise_steps(arm, nominal, path="general")
    np.testing.assert_allclose(fast.x, ref.x, rtol=0, atol=1e-12)
    for a, b in ((fast.F, ref.F), (fast.G, ref.G)):
        scale = np.abs(b).max(axis=(1, 2), keepdims=True)
        assert np.max(np.abs(a - b) / scale) < 1e-9
    W = np.diag([4.0, 2.0, 1.0]) * 1e-3
    sigma = np.zeros((2 * arm.n, 2 * arm.n))
    for s in range(120):
        sigma = ref.F[s] @ sigma @ ref.F[s].T + ref.G[s] @ W @ ref.G[s].T
    got = ds.analysis.covariance.propagate(ref, W)[120]
    np.testing.assert_allclose(got, sigma, rtol=1e-12, atol=1e-12 * np.abs(sigma).max())
    with pytest.raises(ds.InvalidInputError, match="planar chain"):
        linearise_steps(arms.ur5(), sample_motion(arms.ur5(), ds.QuinticTrajectory.from_boundary(
            np.zeros(6), np.full(6, 0.2), 0.05)), path="planar")


@pytest.mark.parametrize("name", ["reference", "reference_vertical"])
def test_unrolled_3_joint_step_equals_the_generic_loops(name, fig3):
    """The unrolled 3-joint RK4 step (_planar3_linear, in two passes by _planar3_split) against the
    generic planar loops, states, F and G, and the value-only rollout, over the whole Fig. 3 motion
    (with gravity on the vertical arm): the same operations in the same order, so equal to 1e-15 (in
    practice bit for bit; tests/test_planar_linear_split.py compares the bits with step3's)."""
    from dynshape.analysis._planar_linear import linearise_planar, rollout_planar, scratch
    from dynshape.dynamics.planar import planar_chain

    arm = arms.ALL_ARMS[name]()
    nominal = fig3 if name == "reference" else sample_motion(arm, fig3_trajectory())
    chain = planar_chain(arm)
    S, n = nominal.n_steps, arm.n
    start = np.concatenate([nominal.q[0], nominal.qd[0]])
    hold = np.ascontiguousarray(nominal.tau_hold, dtype=float)
    got = {}
    for unroll in (False, True):
        x, F, G = np.empty((S + 1, 2 * n)), np.empty((S, 2 * n, 2 * n)), np.empty((S, 2 * n, n))
        assert linearise_planar(chain.table, chain.gravity, start, hold, nominal.control_period, 1, x, F, G,
                                *scratch(n, unroll)) == -1
        roll = np.empty((S + 1, 2 * n))
        rollout_planar(chain.table, chain.gravity, start, hold, nominal.control_period, 1, 0, S, roll,
                       *scratch(n, unroll))
        got[unroll] = (x, F, G, roll)
    for a, b in zip(got[True], got[False]):
        scale = np.abs(b).max()
        assert np.max(np.abs(a - b)) <= 1e-15 * scale
    np.testing.assert_array_equal(got[True][3], got[True][0])  # the rollout is the linearisation's
