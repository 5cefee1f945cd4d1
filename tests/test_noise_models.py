"""The noise models of issue 23 (signal-dependent, per-motor, gain error, sums): their draws, their
validation, and both engines on them (same streams, final joint states within 1e-9 rad)."""

from __future__ import annotations

import functools
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from arms import reference, ur5
from dynshape.errors import InvalidInputError
from dynshape.motion import sample_motion
from dynshape.noise import (
    GainError,
    GaussianWhiteNoise,
    NoiseSum,
    SignalDependentNoise,
    trial_generator,
)
from dynshape.planning.comparison import fig3_trajectory
from dynshape.simulation import Brake
from dynshape.simulation.mujoco_engine import MujocoEngine
from dynshape.simulation.numba_engine import NumbaEngine
from dynshape.trajectory import QuinticTrajectory

TOL = 1e-9  # rad, final joint states (issue 23)


def _rng(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(seed)


def _models(n: int) -> dict[str, object]:
    return {
        "signal-dependent": SignalDependentNoise(np.full(n, 1.0), np.full(n, 0.2)),
        "signal-dependent, no floor": SignalDependentNoise(np.zeros(n), np.full(n, 0.3)),
        "signal-dependent, held 2 ms": SignalDependentNoise(np.full(n, 1.0), np.full(n, 0.2), period=2e-3),
        "per-motor": GaussianWhiteNoise.per_motor(np.linspace(20.0, 120.0, n)),
        "gain error": GainError.isotropic(0.1, n),
        "sum": NoiseSum(SignalDependentNoise(np.zeros(n), np.full(n, 0.2)), GainError.isotropic(0.1, n)),
    }


# -- the models ------------------------------------------------------------------------------------
def test_per_motor_noise_is_four_sixtieths_of_each_limit():
    noise = GaussianWhiteNoise.per_motor([170.0, 60.0, 6.3])
    np.testing.assert_allclose(noise.variance, [(170 * 4 / 60) ** 2, 16.0, (6.3 * 4 / 60) ** 2], rtol=1e-14)
    np.testing.assert_allclose(GaussianWhiteNoise.per_motor(reference()).variance,
                               (reference().torque_limits / 15.0) ** 2, rtol=1e-14)
    assert GaussianWhiteNoise.per_motor([10.0, 20.0], relative=0.1, period=1e-3).period == 1e-3
    for bad in ([60.0, np.inf, 6.0], [60.0, 0.0, 6.0], []):
        with pytest.raises(InvalidInputError, match="effort limit"):
            GaussianWhiteNoise.per_motor(bad)


@pytest.mark.parametrize("step", [1e-3, 2.5e-5, 0.4e-4])  # averaged, held (4 steps), held (2.5 steps)
def test_signal_dependent_noise_without_k_is_the_white_noise_bit_for_bit(step):
    white = GaussianWhiteNoise([4.0, 1.0, 0.0])
    flat = SignalDependentNoise([4.0, 1.0, 0.0], [0.0, 0.0, 0.0])
    torque = _rng(5).normal(0.0, 30.0, (400, 3))
    np.testing.assert_array_equal(flat.sample(_rng(3), 400, step, torque=torque),
                                  white.sample(_rng(3), 400, step))


def test_signal_dependent_noise_is_a_unit_stream_times_the_torques_sigma():
    noise = SignalDependentNoise([1.0, 0.0], [0.2, 0.5])
    torque = np.repeat(_rng(1).uniform(-40.0, 40.0, (50, 2)), 20, axis=0)  # held over 20 steps each
    w = noise.sample(_rng(7), 1000, 1e-3, torque=torque)
    unit = _rng(7).standard_normal((1000, 2))
    np.testing.assert_array_equal(w, unit * np.sqrt((noise.floor_variance + (noise.k * torque) ** 2) * 0.1))
    # the variance it promises, over many draws of one torque
    tau = np.tile([10.0, -30.0], (200_000, 1))
    var = noise.sample(_rng(2), 200_000, 1e-3, torque=tau).var(axis=0)
    np.testing.assert_allclose(var, [(1.0 + 4.0) * 0.1, 225.0 * 0.1], rtol=0.01)


@settings(max_examples=40, deadline=None)
@given(floor=st.floats(0.0, 50.0), k=st.floats(0.0, 2.0), period=st.floats(1e-5, 1e-2),
       step=st.floats(1e-5, 1e-2), steps=st.integers(0, 50), spread=st.floats(0.0, 0.5))
def test_any_grid_gives_finite_noise_of_the_right_shape(floor, k, period, step, steps, spread):
    """Signal-dependent noise plus a gain error on any grid: finite, the right shape, zero where both its
    floor and its torque are zero, and the white noise's draws without k (the same period rules)."""
    torque = np.column_stack([_rng(2).normal(0.0, 20.0, steps), np.zeros(steps)])
    noise = NoiseSum(SignalDependentNoise([floor, 0.0], [k, k], period=period), GainError([spread, spread]))
    w = noise.sample(_rng(1), steps, step, torque=torque)
    assert w.shape == (steps, 2) and np.all(np.isfinite(w)) and np.all(w[:, 1] == 0.0)
    flat = SignalDependentNoise([floor, 0.0], [0.0, 0.0], period=period)
    white = GaussianWhiteNoise([floor, 0.0], period=period)
    np.testing.assert_array_equal(flat.sample(_rng(1), steps, step, torque=torque),
                                  white.sample(_rng(1), steps, step))


def test_a_held_sample_takes_its_sigma_from_the_torque_where_it_starts():
    noise = SignalDependentNoise([0.0], [1.0], period=1e-3)
    torque = np.where(np.arange(40) % 4 < 2, 1.0, 3.0)[:, None]  # changes mid-sample
    w = noise.sample(_rng(0), 40, 2.5e-4, torque=torque)  # 4 steps per sample
    unit = _rng(0).standard_normal((10, 1))
    np.testing.assert_array_equal(w, np.repeat(unit * 1.0, 4, axis=0))  # sigma of step 4j: 1 N m


def test_gain_error_is_drawn_once_per_trial_first_and_scales_the_torque():
    gain = GainError([0.1, 0.0, 0.3])
    torque = _rng(1).normal(0.0, 20.0, (30, 3))
    parts = gain.sample_parts(_rng(4), 30, 1e-3, torque=torque)
    np.testing.assert_array_equal(parts.gain, _rng(4).standard_normal(3) * gain.spread)
    assert np.all(parts.additive == 0.0)
    np.testing.assert_array_equal(gain.sample(_rng(4), 30, 1e-3, torque=torque), parts.gain * torque)
    deltas = gain.sample_trials_parts(0, 1, 1e-3, trials=20_000, torque=np.ones((1, 3)))[1]
    np.testing.assert_allclose(deltas.std(axis=0), gain.spread, rtol=0.02)


def test_a_sum_draws_the_gain_error_first_then_the_stream_whatever_the_order_given():
    sd = SignalDependentNoise([0.5, 0.5], [0.2, 0.1])
    ge = GainError([0.05, 0.2])
    torque = _rng(2).normal(0.0, 10.0, (100, 2))
    a, b = NoiseSum(sd, ge), NoiseSum(ge, sd)
    assert a.describe() == b.describe() and [m["kind"] for m in a.describe()["models"]] == ["gain-error",
                                                                                             "signal-dependent"]
    rng = _rng(9)
    delta = rng.standard_normal(2) * ge.spread
    stream = rng.standard_normal((100, 2)) * sd.step_std(torque, 1e-3)
    for total in (a, b):
        np.testing.assert_array_equal(total.sample(_rng(9), 100, 1e-3, torque=torque),
                                      stream + delta * torque)
    white = GaussianWhiteNoise([4.0, 4.0])
    np.testing.assert_array_equal(NoiseSum(white).sample(_rng(1), 50, 1e-3), white.sample(_rng(1), 50, 1e-3))


@pytest.mark.parametrize(("make", "match"), [
    (lambda: SignalDependentNoise([1.0, 1.0], [0.1]), "one of each per joint"),
    (lambda: SignalDependentNoise([1.0], [-0.1]), r"`k` must be in \[0, 100\]"),
    (lambda: SignalDependentNoise([-1.0], [0.1]), "`floor_variance` must be in"),
    (lambda: SignalDependentNoise([1.0], [0.1], period=0.0), "period"),
    (lambda: GainError([0.1, 2.0]), r"`spread` must be in \[0, 1\]"),
    (lambda: GainError([np.nan]), "finite"),
    (lambda: NoiseSum(GaussianWhiteNoise([1.0]), SignalDependentNoise([1.0], [0.1])), "at most one per-step"),
    (lambda: NoiseSum(GainError([0.1]), GainError([0.1])), "at most one GainError"),
    (lambda: NoiseSum(GainError([0.1]), GaussianWhiteNoise([1.0, 1.0])), "different numbers of joints"),
    (lambda: NoiseSum(), "at least one"),
    (lambda: NoiseSum(3.0), "adds NoiseModels"),
])
def test_bad_parameters_are_one_clear_error(make, match):
    with pytest.raises(InvalidInputError, match=match):
        make()


def test_a_torque_dependent_model_needs_the_torque_of_the_grid():
    noise = SignalDependentNoise([1.0, 1.0], [0.1, 0.1])
    with pytest.raises(InvalidInputError, match="depends on the nominal torque"):
        noise.sample(_rng(), 10, 1e-3)
    with pytest.raises(InvalidInputError, match=r"`torque` must have shape \(10, 2\)"):
        noise.sample(_rng(), 10, 1e-3, torque=np.ones((9, 2)))
    # the white noise ignores a torque (and keeps its stream)
    white = GaussianWhiteNoise([1.0, 1.0])
    np.testing.assert_array_equal(white.sample(_rng(), 10, 1e-3, torque=np.ones((10, 2))),
                                  white.sample(_rng(), 10, 1e-3))


def test_every_model_describes_itself_in_json():
    for noise in _models(3).values():
        text = json.dumps(noise.describe())
        assert json.loads(text)["kind"] in ("gaussian-white", "signal-dependent", "gain-error", "sum")


# -- the engines -------------------------------------------------------------------------------------
@functools.cache
def _reference():
    arm = reference()
    return arm, sample_motion(arm, fig3_trajectory())


@functools.cache
def _ur5():
    arm = ur5()
    q0 = np.array([0.2, -1.2, 1.0, -0.8, 0.6, 0.3])
    qf = np.array([0.9, -0.7, 1.6, -1.4, 1.2, -0.4])
    return arm, sample_motion(arm, QuinticTrajectory.from_boundary(q0, qf, 0.25))


@pytest.mark.parametrize("name", list(_models(3)))
def test_both_engines_agree_on_the_reference_arm_under_each_model_with_braking(name):
    arm, nom = _reference()
    noise = _models(3)[name]
    brake = Brake.for_arm(arm)
    times = np.array([0.0, 0.15, 0.3, np.inf, 0.2, 0.25])
    kwargs = {"seed": 11, "trials": 6, "brake": brake, "brake_times": times}
    fast = NumbaEngine(arm, chunk=4).rollout_sampled(nom, noise, **kwargs)
    plant = MujocoEngine(arm, threads=1).rollout_sampled(nom, noise, **kwargs)
    np.testing.assert_allclose(fast.q[:, -1], plant.q[:, -1], rtol=0, atol=TOL)
    np.testing.assert_allclose(fast.q, plant.q, rtol=0, atol=TOL)
    np.testing.assert_allclose(fast.torque, plant.torque, rtol=1e-12, atol=1e-9)
    # and they are the model's own trials: drawn alone, rolled out from arrays
    w, gain = noise.sample_trials_parts(11, fast.torque.shape[1], 1e-3, trials=6,
                                        torque=NumbaEngine(arm).held_torque(nom))
    again = NumbaEngine(arm).rollout(nom, w, gain=gain, brake=brake, brake_times=times)
    np.testing.assert_allclose(again.q, fast.q, rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", ["signal-dependent", "gain error", "sum"])
def test_both_engines_agree_on_the_ur5_under_the_new_models(name):
    arm, nom = _ur5()
    noise = _models(6)[name]
    kwargs = {"seed": 2, "trials": 4, "brake": Brake.for_arm(arm, [400.0, 400.0, 200.0, 50.0, 50.0, 20.0]),
              "brake_times": np.array([np.inf, 0.1, 0.2, 0.25])}
    fast = NumbaEngine(arm).rollout_sampled(nom, noise, **kwargs)
    plant = MujocoEngine(arm, threads=1).rollout_sampled(nom, noise, **kwargs)
    np.testing.assert_allclose(fast.q[:, -1], plant.q[:, -1], rtol=0, atol=TOL)
    np.testing.assert_allclose(fast.qd, plant.qd, rtol=0, atol=1e-7)


def test_the_gain_error_acts_on_the_nominal_command_only_not_on_the_brake():
    arm, nom = _reference()
    brake = Brake.for_arm(arm)
    gain = GainError.isotropic(0.2, 3)
    eng = NumbaEngine(arm)
    # braking from the first sample: the nominal command is never sent, so the gain error never acts
    braked = eng.rollout_sampled(nom, gain, seed=1, trials=3, brake=brake, brake_times=0.0)
    silent = eng.rollout(nom, np.zeros((3, eng.plant_steps(nom), 3)), brake=brake, brake_times=0.0)
    np.testing.assert_array_equal(braked.q, silent.q)
    # without braking, delta scales the held torque: the same trial as its additive form delta * tau
    free = eng.rollout_sampled(nom, gain, seed=1, trials=3)
    delta = np.stack([gain.sample_parts(trial_generator(1, b), 0, 1e-3, torque=np.zeros((0, 3))).gain
                      for b in range(3)])
    additive = delta[:, None, :] * eng.held_torque(nom)[None]
    np.testing.assert_allclose(free.q, eng.rollout(nom, additive).q, rtol=0, atol=1e-12)
    assert np.abs(free.q[:, -1] - silent.q[:, -1]).max() > 1e-3  # and it does something


def test_the_kernel_draws_the_same_trials_in_any_chunk_and_alone():
    arm, nom = _reference()
    noise = _models(3)["sum"]
    full = NumbaEngine(arm, chunk=3, threads=2).rollout_sampled(nom, noise, seed=4, trials=7)
    one = NumbaEngine(arm).rollout_sampled(nom, noise, seed=4, trials=1, first_trial=5)
    np.testing.assert_array_equal(one.q[0], full.q[5])


def test_every_model_runs_the_one_compiled_kernel_signature():
    """Every array reaches the kernel writable and C-contiguous (a frozen model's read-only spread would
    be another type to numba, and compile the whole kernel again)."""
    from dynshape.simulation._rollout import rollout_chunk

    arm, nom = _reference()
    eng = NumbaEngine(arm)
    eng.rollout_sampled(nom, GaussianWhiteNoise([4.0] * 3), seed=0, trials=2)
    before = len(rollout_chunk.signatures)
    steps = eng.plant_steps(nom)
    for noise in _models(3).values():
        eng.rollout_sampled(nom, noise, seed=0, trials=2)
    eng.rollout(nom, np.zeros((2, steps, 3)), gain=GainError.isotropic(0.1, 3).spread)
    assert len(rollout_chunk.signatures) == before


def test_both_engines_agree_under_the_new_models_on_an_arm_with_friction():
    """The gain error scales the nominal command, the joint friction acts on the velocity: the engines
    keep agreeing when both are on (reference arm, viscous and Coulomb friction, armature)."""
    arm0, nom = _reference()
    arm = arm0.with_joint_dynamics(damping=[0.5, 0.3, 0.1], friction=[1.0, 0.6, 0.3],
                                   armature=[0.02, 0.01, 0.005])
    kwargs = {"seed": 5, "trials": 4, "brake": Brake.for_arm(arm),
              "brake_times": np.array([np.inf, 0.2, 0.3, 0.1])}
    noise = _models(3)["sum"]
    fast = NumbaEngine(arm).rollout_sampled(nom, noise, **kwargs)
    plant = MujocoEngine(arm, threads=1).rollout_sampled(nom, noise, **kwargs)
    np.testing.assert_allclose(fast.q[:, -1], plant.q[:, -1], rtol=0, atol=TOL)
