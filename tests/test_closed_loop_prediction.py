"""The closed-loop prediction (issue 24) against plain NumPy: the linearised closed loop's Monte Carlo,
finite differences of a noise-free closed-loop rollout of the law, open loop unchanged."""

from __future__ import annotations

import numpy as np
import pytest

import arms
import dynshape as ds
from dynshape.analysis.covariance import _rk4_step, linearise_steps, predict_errors
from dynshape.control import Controller
from dynshape.motion import coast_after, sample_motion
from dynshape.noise import GainError, GaussianWhiteNoise, NoiseSum
from dynshape.planning.comparison import fig3_trajectory

KP, KD = np.array([1000.0, 300.0, 30.0]), np.array([50.0, 15.0, 1.5])


@pytest.fixture(scope="module")
def fig3():
    """The Fig. 3 motion, its first 0.15 s, then 40 ms untracked (the tracked count is exercised)."""
    nominal = sample_motion(arms.reference(), fig3_trajectory()).window(0, 151)
    return coast_after(nominal, window=0.04)


def _law_rollout(arm, nominal, controller, x0, p):
    """The law of dynshape.control.controller written out in plain NumPy, noise-free, on the plant's RK4
    (p steps per control period): the states (K, 2n) from x0 (the controller measures x0 exactly)."""
    n, K = arm.n, nominal.t.size
    h = nominal.control_period / p
    gains = controller.gain_table(arm, nominal.q)
    desired = np.concatenate([nominal.q, nominal.qd], axis=1)
    rate = controller.rate_step(nominal.control_period)
    model, data = arm.model, arm.model.createData()
    x = np.empty((K, 2 * n))
    x[0] = x0
    prev = nominal.tau_hold[0].copy()
    for k in range(K - 1):
        if k < nominal.tracked_periods:
            gk = gains[k if len(gains) > 1 else 0]
            c = nominal.tau_hold[k] + gk @ (desired[k] - x[max(k - controller.delay, 0)])
            c = prev + np.clip(c - prev, -rate, rate)
        else:
            c = nominal.tau_hold[k]
        q, v = x[k, :n].copy(), x[k, n:].copy()
        for _ in range(p):
            q, v = _rk4_step(model, data, q, v, c, h)
        x[k + 1] = np.concatenate([q, v])
        prev = c
    return x


def _linear_monte_carlo(steps, controller, nominal, W, hold, trials, rng, gain_sd=None):
    """The linearised closed loop simulated trial by trial (vectorised over trials) in plain NumPy:
    x_{s+1} = F_s x_s + G_s (u_k + w_s + delta c_k), u_k = -K_k (x_{k-d} + v_{k-d}) for k < T, each sample's
    measurement noise drawn fresh (the encoder's rounding as uniform noise). The state (trials, K, 2n)."""
    F, G, p = steps.F, steps.G, steps.steps_per_sample
    S, n2, n = G.shape
    K = S // p + 1
    d, T = controller.delay, nominal.tracked_periods
    gains = controller.gain_table(arms.reference(), nominal.q)
    sq, sqd = controller.measurement_std
    res = controller.resolution
    command = steps.loop.command
    delta = np.zeros((trials, n)) if gain_sd is None else rng.standard_normal((trials, n)) * gain_sd
    x = np.zeros((trials, n2))
    out = np.zeros((trials, K, n2))
    ys = []
    w = None
    for k in range(K - 1):
        v = np.concatenate([rng.standard_normal((trials, n)) * sq + rng.uniform(-0.5, 0.5, (trials, n)) * res,
                            rng.standard_normal((trials, n)) * sqd], axis=1)
        ys.append(x + v)
        u = -ys[max(k - d, 0)] @ gains[k if len(gains) > 1 else 0].T if k < T else np.zeros((trials, n))
        for s in range(k * p, (k + 1) * p):
            if s % hold == 0:
                w = rng.standard_normal((trials, n)) @ np.linalg.cholesky(W).T
            x = x @ F[s].T + (u + w + delta * command[k]) @ G[s].T
        out[:, k + 1] = x
    return out


def _assert_covariance(sample, predicted, trials, sigmas=5.0):
    """Every entry of a sample covariance within ``sigmas`` of its sampling spread about the predicted."""
    d = np.sqrt(np.diag(predicted))
    spread = np.sqrt((np.outer(d, d) ** 2 + predicted**2) / trials)
    gap = np.abs(sample - predicted)
    assert np.all(gap <= sigmas * spread + 1e-18), np.max(gap / spread)


@pytest.mark.parametrize("case", ["delay 2, p 1", "delay 1, p 2, held noise, gain error"])
def test_covariance_equals_the_monte_carlo_of_the_linearised_closed_loop(case, fig3):
    arm = arms.reference()
    rng = np.random.default_rng(5)
    if case.startswith("delay 2"):
        ctl = Controller.pd(KP, KD, gain_scale=0.05, delay=2, measurement_std=(2e-3, 5e-2), resolution=4e-3)
        noise, p, hold, gain_sd = GaussianWhiteNoise(np.full(3, 4.0)), 1, 1, None
        W = np.diag(noise.step_variance(fig3.control_period))  # the period average of sigma^2 over 0.1 ms
    else:
        ctl = Controller.pd(KP, KD, gain_scale=0.02, delay=1, measurement_std=(1e-3, 2e-2))
        noise = NoiseSum(GaussianWhiteNoise(np.full(3, 4.0), period=1e-3), GainError.isotropic(0.05, 3))
        p, hold, gain_sd = 2, 2, 0.05
        W = np.diag(np.full(3, 4.0))
    steps = linearise_steps(arm, fig3, timestep=fig3.control_period / p, controller=ctl)
    pred = predict_errors(arm, fig3, noise, timestep=fig3.control_period / p, steps=steps, controller=ctl)
    trials = 6000
    x = _linear_monte_carlo(steps, ctl, fig3, W, hold, trials, rng, gain_sd)
    for k in (20, 80, 150, 170, fig3.t.size - 1):
        _assert_covariance(np.cov(x[:, k].T), pred.state_covariance[k], trials)
    assert pred.flags == ()


@pytest.mark.parametrize("path", ["planar", "general"])
def test_linearisation_is_the_noise_free_closed_loop_and_its_derivative(path, fig3):
    """x is the law's noise-free closed-loop rollout (plain NumPy), and the augmented step's flow of an
    initial error is the central difference of that rollout (the controller measuring the error)."""
    arm = arms.reference()
    ctl = Controller.pd(KP, KD, gain_scale=0.05, delay=2)
    steps = linearise_steps(arm, fig3, path=path, controller=ctl)
    x0 = np.concatenate([fig3.q[0], fig3.qd[0]])
    ref = _law_rollout(arm, fig3, ctl, x0, 1)
    np.testing.assert_allclose(steps.x, ref, rtol=0, atol=1e-10)
    assert not np.allclose(steps.x, np.concatenate([fig3.q, fig3.qd], axis=1), atol=1e-6)  # it tracks
    loop = steps.loop
    n, eps = arm.n, 1e-6
    for i in (0, 2, 4):
        e = np.eye(2 * n)[i]
        fd = (_law_rollout(arm, fig3, ctl, x0 + eps * e, 1) - _law_rollout(arm, fig3, ctl, x0 - eps * e, 1))
        fd /= 2 * eps
        z = np.zeros(loop.size)  # the initial error measured: y_0 = e in every slot, u_0 = -K_0 e
        z[:2 * n] = e
        for j in range(ctl.delay + 1):
            z[loop.slot(j)] = e
        z[loop.u] = -loop.law.gain(0) @ e
        lin = [z[:2 * n]]
        for s in range(loop.F.shape[0]):
            z = loop.F[s] @ z
            lin.append(z[:2 * n])
        np.testing.assert_allclose(np.array(lin), fd, rtol=0, atol=2e-6 * np.abs(fd).max())


def test_open_loop_is_unchanged_and_a_zero_gain_loop_is_open_loop():
    arm = arms.reference()
    plan = ds.plan_hit(arm, [0.1, 0.45], [2.0, 0.0])
    geo = plan.bat(arm)
    noise = GaussianWhiteNoise(np.full(3, 16.0), period=1e-3)
    base = ds.predict_hit(arm, plan, geo, noise)
    for ctl in (None, Controller.open_loop()):
        other = ds.predict_hit(arm, plan, geo, noise, controller=ctl)
        assert other.hit_probability == base.hit_probability
        assert np.array_equal(other.errors.state_covariance, base.errors.state_covariance)
        assert other.errors.augmented_covariance is None
    zero = ds.predict_hit(arm, plan, geo, noise, controller=Controller.pd(KP, KD, gain_scale=0.0))
    np.testing.assert_allclose(zero.errors.state_covariance, base.errors.state_covariance, rtol=1e-12, atol=0)
    assert abs(zero.hit_probability - base.hit_probability) < 1e-12


def test_higher_gain_shrinks_the_predicted_spread_and_raises_the_hit():
    arm = arms.reference()
    plan = ds.plan_hit(arm, [0.1, 0.45], [2.0, 0.0])
    geo = plan.bat(arm)
    noise = GaussianWhiteNoise(np.full(3, 16.0), period=1e-3)
    spread, hit = [], []
    for s in (0.0, 0.001, 0.01, 0.1):
        pred = ds.predict_hit(arm, plan, geo, noise, controller=Controller.pd(KP, KD, gain_scale=s))
        spread.append(np.trace(pred.errors.task_covariance[plan.hit_index]))
        hit.append(pred.hit_probability)
    assert np.all(np.diff(spread) < 0), spread
    assert np.all(np.diff(hit) > 0) and hit[-1] > 0.99, hit


def test_a_reachable_torque_rate_limit_is_flagged(fig3):
    arm = arms.reference()
    noise = GaussianWhiteNoise(np.full(3, 4.0))
    free = predict_errors(arm, fig3, noise, controller=Controller.pd(KP, KD, gain_scale=0.05))
    assert free.flags == ()
    change = np.abs(np.diff(free.steps.loop.command[:150], axis=0)).max() / fig3.control_period
    tight = Controller.pd(KP, KD, gain_scale=0.05, measurement_std=(1e-3, 1e-2), torque_rate=0.9 * change)
    pred = predict_errors(arm, fig3, noise, controller=tight)
    assert any("torque-rate limit" in f for f in pred.flags)
    assert not pred.steps.loop.free.all()  # the nominal is clipped somewhere


def test_nonlinear_closed_loop_trials_follow_the_prediction(fig3):
    """A small Monte Carlo of the law itself (plain NumPy on the plant's RK4, torque and measurement
    noise): its covariance at the end of the tracked swing and after the coast."""
    arm = arms.reference()
    ctl = Controller.pd(KP, KD, gain_scale=0.05, delay=1, measurement_std=(5e-4, 1e-2))
    noise = GaussianWhiteNoise(np.full(3, 1.0), period=1e-3)
    pred = predict_errors(arm, fig3, noise, controller=ctl)
    rng = np.random.default_rng(2)
    n, K, trials = arm.n, fig3.t.size, 300
    model, data = arm.model, arm.model.createData()
    gains = ctl.gain_table(arm, fig3.q)[0]
    desired = np.concatenate([fig3.q, fig3.qd], axis=1)
    ends = np.empty((trials, 2, 2 * n))
    for b in range(trials):
        x = np.empty((K, 2 * n))
        x[0] = desired[0]
        ys = []
        for k in range(K - 1):
            ys.append(x[k] + np.concatenate([rng.standard_normal(n) * 5e-4, rng.standard_normal(n) * 1e-2]))
            c = fig3.tau_hold[k].copy()
            if k < fig3.tracked_periods:
                c += gains @ (desired[k] - ys[max(k - 1, 0)])
            q, v = _rk4_step(model, data, x[k, :n], x[k, n:], c + rng.standard_normal(n), fig3.control_period)
            x[k + 1] = np.concatenate([q, v])
        ends[b] = x[[150, K - 1]]
    for j, k in enumerate((150, K - 1)):
        mean = ends[:, j].mean(axis=0)
        sd = np.sqrt(np.diag(pred.state_covariance[k]) / trials)
        assert np.all(np.abs(mean - pred.state[k]) <= 4 * sd + 1e-9), (mean - pred.state[k]) / sd
        _assert_covariance(np.cov(ends[:, j].T), pred.state_covariance[k], trials, sigmas=6.0)


def test_plan_task_predicts_under_the_controller():
    arm = arms.reference()
    plan = ds.plan_hit(arm, [0.1, 0.45], [2.0, 0.0])
    task = ds.task.HitTask.for_arm(arm, [0.1, 0.45], [2.0, 0.0], start=plan.q[0],
                                   hit_time=round(plan.swing_duration, 3))
    noise = GaussianWhiteNoise(np.full(3, 16.0), period=1e-3)
    ctl = Controller.pd(KP, KD, gain_scale=0.01)
    robust = ds.plan_task(arm, task, noise, paper=plan, budget=12, controller=ctl)
    geo = robust.bat(arm)
    closed = ds.predict_hit(arm, robust, geo, noise, controller=ctl)
    assert abs(robust.robust.predicted_success - closed.success_probability) < 1e-9
    open_loop = ds.predict_hit(arm, robust, geo, noise)
    assert abs(open_loop.success_probability - closed.success_probability) > 0.01
