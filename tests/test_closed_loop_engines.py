"""The controller in every engine (issue 24): the compiled kernel against the MuJoCo plant's stepped loop and
against a plain NumPy loop of the law (Pinocchio's ABA and RK4 written here), open loop unchanged bit for
bit, each trial's measurement stream replayable alone, and feedback cutting the spread."""

from __future__ import annotations

import functools
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

import dynshape as ds
from arms import fig3_case, reference, ur5_swing
from dynshape.control import Controller, measurement_seed, stiff_gains
from dynshape.errors import InvalidInputError
from dynshape.model import ModelUncertainty
from dynshape.motion import coast_after, sample_motion
from dynshape.noise import GainError, GaussianWhiteNoise, NoiseSum
from dynshape.planning.comparison import fig3_trajectory
from dynshape.simulation import Brake, monte_carlo
from dynshape.simulation.mujoco_engine import MujocoEngine
from dynshape.simulation.numba_engine import NumbaEngine

TOL = 1e-9  # rad: the engines under PD without delay or sensor noise (issue 24)
KP, KD = (1000.0, 300.0, 30.0), (50.0, 15.0, 1.5)  # the reference arm's stiff set


@functools.cache
def reference_case():
    """The paper's Fig. 3 comparison swing, then the untracked coast (what the experiment sends)."""
    arm, swing = fig3_case()
    return arm, coast_after(swing), GaussianWhiteNoise([4.0, 4.0, 4.0])


@functools.cache
def ur5_case():
    arm, swing = ur5_swing()
    return arm, coast_after(swing, window=0.03), GaussianWhiteNoise.isotropic(2.0, 6)


def _both(arm, nominal, noise, controller, *, timestep=1e-3, trials=6, seed=4, **kwargs):
    fast = monte_carlo(arm, nominal, noise, trials=trials, seed=seed, controller=controller,
                       engine=NumbaEngine(arm, timestep=timestep), **kwargs)
    plant = monte_carlo(arm, nominal, noise, trials=trials, seed=seed, controller=controller,
                        engine=MujocoEngine(arm, timestep=timestep, threads=1), **kwargs)
    return fast, plant


def _agree(fast, plant):
    np.testing.assert_allclose(fast.q, plant.q, rtol=0, atol=TOL)
    np.testing.assert_allclose(fast.qd, plant.qd, rtol=0, atol=1e-7)
    np.testing.assert_allclose(fast.position, plant.position, rtol=0, atol=1e-10)
    np.testing.assert_allclose(fast.torque, plant.torque, rtol=0, atol=1e-7)


@pytest.mark.parametrize("scale", [0.1, 1.0])
def test_the_engines_agree_under_pd_on_the_reference_arm(scale):
    arm, nom, noise = reference_case()
    pd = Controller.pd(KP, KD, gain_scale=scale)
    fast, plant = _both(arm, nom, noise, pd)
    _agree(fast, plant)
    assert fast.controller == pd and plant.controller == pd
    # the feedback acted: the trials are not the open-loop ones
    open_ = monte_carlo(arm, nom, noise, trials=6, seed=4)
    assert np.max(np.abs(open_.q[:, -1] - fast.q[:, -1])) > 1e-3


@pytest.mark.parametrize("scale", [0.01, 0.1])
def test_the_engines_agree_under_pd_on_the_ur5_at_two_plant_steps_per_period(scale):
    arm, nom, noise = ur5_case()
    kp, kd = stiff_gains(arm)
    pd = Controller.pd(kp, kd, gain_scale=scale)
    _agree(*_both(arm, nom, noise, pd, trials=4))
    _agree(*_both(arm, nom, noise, pd, trials=3, timestep=5e-4))


def test_the_engines_agree_under_computed_torque_with_delay_noise_and_braking():
    arm, nom, noise = reference_case()
    ct = Controller("computed-torque", [400.0] * 3, [40.0] * 3, delay=3, measurement_std=[1e-3, 1e-2],
                    resolution=1e-4, torque_rate=2000.0)
    brake = Brake.for_arm(arm)
    noisy = NoiseSum(GaussianWhiteNoise([4.0, 4.0, 4.0]), GainError([0.05] * 3))
    times = np.array([0.1, 0.25, 0.3, np.inf, 0.2, np.inf])
    fast, plant = _both(arm, nom, noisy, ct, brake=brake, brake_times=times)
    _agree(fast, plant)
    free = monte_carlo(arm, nom, noise, trials=6, seed=4, controller=ct.with_gain_scale(0.0))
    assert np.max(np.abs(free.q[:, nom.tracked_samples - 1] - fast.q[:, nom.tracked_samples - 1])) > 1e-3


# -- a plain NumPy loop of the law ------------------------------------------------------------------
def _numpy_loop(arm, nom, controller, w, v, gain, timestep):
    """The law of dynshape.control.controller, written out: RK4 of Pinocchio's ABA at the plant step."""
    model, data = arm.model, arm.model.createData()
    n, p = arm.n, round(nom.control_period / timestep)
    K = controller.gain_table(arm, nom.q)
    std = controller.measurement_std.reshape(-1)
    res = controller.resolution
    r = controller.torque_rate * nom.control_period

    def f(x, u):
        return np.concatenate([x[n:], pin.aba(model, data, x[:n], x[n:], u)])

    qs = np.empty((w.shape[0], nom.t.size, n))
    taus = np.empty(w.shape)
    for b in range(w.shape[0]):
        x = np.concatenate([nom.q[0], nom.qd[0]])
        prev, ys = nom.tau_hold[0].copy(), []
        qs[b, 0] = x[:n]
        for k in range(nom.n_steps):
            if k < nom.tracked_periods:
                m = x + std * v[b, k]
                m[:n] = np.where(res > 0, res * np.round(m[:n] / np.where(res > 0, res, 1)), m[:n])
                ys.append(m)
                y = ys[max(k - controller.delay, 0)]
                e = np.concatenate([nom.q[k], nom.qd[k]]) - y
                c = nom.tau_hold[k] + K[k if K.shape[0] > 1 else 0] @ e
                c = prev + np.clip(c - prev, -r, r)
                prev = c
            else:
                c = nom.tau_hold[k]
            for s in range(k * p, (k + 1) * p):
                u = (1 + gain[b]) * c + w[b, s]
                taus[b, s] = u
                h = timestep
                k1 = f(x, u)
                k2 = f(x + 0.5 * h * k1, u)
                k3 = f(x + 0.5 * h * k2, u)
                k4 = f(x + h * k3, u)
                x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            qs[b, k + 1] = x[:n]
    return qs, taus


@pytest.mark.parametrize("kind", ["pd", "computed-torque"])
def test_the_compiled_delayed_noisy_quantised_rate_limited_loop_is_the_numpy_loop(kind):
    arm = reference()
    nom = coast_after(sample_motion(arm, fig3_trajectory()).window(0, 120), window=0.02)
    timestep = 5e-4
    gains = (KP, KD) if kind == "pd" else ([300.0] * 3, [30.0] * 3)
    ctl = Controller(kind, *gains, gain_scale=0.5, delay=2, measurement_std=[[2e-3, 1e-3, 5e-4], [2e-2] * 3],
                     resolution=[1e-3, 5e-4, 0.0], torque_rate=[400.0, 300.0, 150.0])
    eng = NumbaEngine(arm, timestep=timestep)
    rng = np.random.default_rng(7)
    b, steps = 3, eng.plant_steps(nom)
    w = 3.0 * rng.standard_normal((b, steps, 3))
    v = rng.standard_normal((b, nom.n_steps, 6))
    gain = 0.05 * rng.standard_normal((b, 3))
    out = eng.rollout(nom, w, gain=gain, controller=ctl, measurement=v)
    qs, taus = _numpy_loop(arm, nom, ctl, w, v, gain, timestep)
    np.testing.assert_allclose(out.q, qs, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out.torque, taus, rtol=0, atol=1e-9)
    # the delay, the rate limit and the quantisation each acted
    for change in ({"delay": 0}, {"torque_rate": np.inf}, {"resolution": 0.0}):
        other = eng.rollout(nom, w, gain=gain, controller=replace(ctl, **change), measurement=v)
        assert np.max(np.abs(other.q - out.q)) > 1e-9, change


# -- open loop, replay, the measurement streams -----------------------------------------------------
@pytest.mark.parametrize("path", ["planar", "general"])
def test_open_loop_and_a_zero_gain_pd_are_todays_trials_bit_for_bit(path):
    arm, nom, _ = reference_case()
    noise = NoiseSum(GaussianWhiteNoise([4.0, 4.0, 4.0]), GainError([0.05] * 3))
    eng = NumbaEngine(arm, path=path)
    brake = {"brake": Brake.for_arm(arm), "brake_times": np.array([0.2, np.inf, 0.3])}
    today = eng.rollout_sampled(nom, noise, seed=9, trials=3, **brake)
    for ctl in (None, Controller.open_loop(), Controller.pd(KP, KD, gain_scale=0.0)):
        again = eng.rollout_sampled(nom, noise, seed=9, trials=3, controller=ctl, **brake)
        for name in ("q", "qd", "position", "torque"):
            np.testing.assert_array_equal(getattr(again, name), getattr(today, name))
    assert monte_carlo(arm, nom, noise, trials=2, controller=Controller.open_loop()).controller is None


def test_a_trial_replays_alone_and_the_kernel_draws_numpys_measurement_stream():
    arm, nom, noise = reference_case()
    ctl = Controller.pd(KP, KD, gain_scale=0.1, delay=1, measurement_std=[1e-3, 2e-2], resolution=2e-4)
    eng = NumbaEngine(arm, chunk=64)
    many = eng.rollout_sampled(nom, noise, seed=11, trials=70, controller=ctl)
    for i in (0, 65):
        alone = eng.rollout_sampled(nom, noise, seed=11, trials=1, first_trial=i, controller=ctl)
        np.testing.assert_array_equal(alone.q[0], many.q[i])
    # the kernel's draws are default_rng(measurement_seed(seed, i)).standard_normal, row by row
    w, _ = noise.sample_trials_parts(11, eng.plant_steps(nom), eng.timestep, trials=3, first_trial=64)
    v = np.stack([np.random.default_rng(measurement_seed(11, 64 + b)).standard_normal((nom.n_steps, 6))
                  for b in range(3)])
    explicit = eng.rollout(nom, w, controller=ctl, measurement=v)
    np.testing.assert_array_equal(explicit.q, many.q[64:67])
    # and the measurement noise acts: exact measurements give other trials
    exact = eng.rollout(nom, w, controller=ctl)
    assert np.max(np.abs(exact.q - explicit.q)) > 1e-6


def test_feedback_cuts_the_paper_plans_spread_at_the_hit():
    arm = reference()
    nom = ds.plan_hit(arm, (0.1, 0.45), (2.0, 0.0)).coasting()
    noise = GaussianWhiteNoise([4.0, 4.0, 4.0])  # sigma^2 = 16 N^2 m^2
    hit = nom.tracked_samples - 1
    spread = {}
    for s in (None, 0.1):
        ctl = None if s is None else Controller.pd(KP, KD, gain_scale=s)
        ens = monte_carlo(arm, nom, noise, trials=200, seed=1, controller=ctl)
        spread[s] = float(np.sqrt(np.trace(np.cov(ens.position[:, hit].T))))
    assert spread[0.1] < 0.5 * spread[None], spread


def test_bad_closed_loop_inputs_are_one_clear_error():
    arm, nom, noise = reference_case()
    eng = NumbaEngine(arm)
    w = np.zeros((2, eng.plant_steps(nom), 3))
    ctl = Controller.pd(KP, KD, measurement_std=[1e-3, 1e-2])
    with pytest.raises(InvalidInputError, match=r"`measurement` must be .* shape \(2, "):
        eng.rollout(nom, w, controller=ctl, measurement=np.zeros((2, 3, 6)))
    with pytest.raises(InvalidInputError, match="needs a feedback controller"):
        eng.rollout(nom, w, measurement=np.zeros((2, nom.n_steps, 6)))
    with pytest.raises(InvalidInputError, match="gains are for 6 joints, the arm has 3"):
        monte_carlo(arm, nom, noise, trials=2, controller=Controller.pd([1.0] * 6, [1.0] * 6))
    with pytest.raises(InvalidInputError, match=r"must be a dynshape\.Controller"):
        eng.rollout(nom, w, controller="pd")


def test_the_closed_loop_composes_with_a_model_error_threads_and_noise_free_trials():
    arm, nom, noise = reference_case()
    ctl = Controller.pd(KP, KD, gain_scale=0.1, delay=1, measurement_std=[1e-3, 1e-2])
    spread = ModelUncertainty.parse("mass=0.1,inertia=0.1,com=0.005,friction=0.3,armature=0.05")
    _agree(*_both(arm, nom, noise, ctl, trials=4, model_error=spread))
    one = monte_carlo(arm, nom, noise, trials=130, seed=2, controller=ctl)
    two = monte_carlo(arm, nom, noise, trials=130, seed=2, controller=ctl,
                      engine=NumbaEngine(arm, threads=2, chunk=64))
    np.testing.assert_array_equal(one.q, two.q)
    # no torque noise: the measurement noise alone spreads the trials, the same in both engines
    quiet, plant = _both(arm, nom, None, ctl, trials=3)
    _agree(quiet, plant)
    assert np.all(np.std(quiet.q[:, -1], axis=0) > 1e-6)
