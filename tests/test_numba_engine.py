"""The compiled batched simulator against the MuJoCo plant: same RK4, same noise, same braking."""

from __future__ import annotations

import functools

import numpy as np
import pytest

import dynshape as ds
from arms import fig3_case, reference, ur5, ur5_swing
from dynshape.dynamics.chain import chain_parameters
from dynshape.dynamics.lane_math import sincos_array
from dynshape.noise import GaussianWhiteNoise
from dynshape.simulation import Brake, make_engine, monte_carlo
from dynshape.simulation.mujoco_engine import MujocoEngine
from dynshape.simulation.numba_engine import NumbaEngine

TOL = 1e-9  # rad, final joint states (issue 6)


@functools.cache
def reference_case():
    return (*fig3_case(), GaussianWhiteNoise([4.0, 4.0, 4.0]))


@functools.cache
def ur5_case():
    """A 0.25 s swing of the UR5 under gravity, well inside its +-180 deg joint limits."""
    arm, nom = ur5_swing()
    return arm, nom, GaussianWhiteNoise.isotropic(4.0, 6)


def _compare(fast, plant, *, q_tol=TOL):
    np.testing.assert_allclose(fast.q[:, -1], plant.q[:, -1], rtol=0, atol=q_tol)
    np.testing.assert_allclose(fast.q, plant.q, rtol=0, atol=q_tol)
    np.testing.assert_allclose(fast.qd, plant.qd, rtol=0, atol=1e-7)
    np.testing.assert_allclose(fast.position, plant.position, rtol=0, atol=1e-10)
    np.testing.assert_allclose(fast.torque, plant.torque, rtol=1e-12, atol=1e-9)


def test_sincos_kernel_matches_libm():
    x = np.concatenate([np.linspace(-60.0, 60.0, 200_001), [0.0, np.pi / 4, -np.pi / 2, 1e-300]])
    s, c = sincos_array(x)
    assert np.abs(s - np.sin(x)).max() < 3e-16
    assert np.abs(c - np.cos(x)).max() < 3e-16


def test_closed_form_three_joint_step_equals_the_generic_planar_step():
    """The unrolled planar 3-joint RK4 step against the generic lane-loop planar kernel (the reference
    copy in tests/planar_lanes_reference.py), damper on."""
    from dynshape.dynamics.lane_math import LANES
    from dynshape.simulation._planar3_rk4 import step_planar3
    from dynshape.simulation._slots import slot_rows
    from planar_lanes_reference import rk4_planar

    eng = NumbaEngine(reference())
    P = eng._planar_args[0]
    rng = np.random.default_rng(0)
    x, v = rng.uniform(-3, 3, (3, LANES)), rng.uniform(-5, 5, (3, LANES))
    base, brk = rng.normal(0, 20, (3, LANES)), (np.arange(LANES) % 3 == 0).astype(float)
    damping, limits = np.array([500.0, 250.0, 300.0]), np.array([60.0, 30.0, 20.0])
    g3 = np.array([0.0, -9.81, 0.0])  # in-plane gravity exercises the gravity terms
    n, rows = 3, slot_rows(3)
    Y = np.zeros((2, rows.size, LANES))  # the lane record: noise = base, no nominal torque
    Y[0, rows.q:rows.q + n], Y[0, rows.qd:rows.qd + n] = x, v
    Y[0, rows.noise:rows.noise + n], Y[0, rows.brk] = base, brk
    step_planar3(P, g3[:2], 1e-3, Y.reshape(-1), np.zeros(n), damping, limits, np.full(n, -1e9),
                 np.full(n, 1e9), eng._tip, LANES - 1)
    x1, v1 = x.copy(), v.copy()
    rk4_planar(P, g3[:2], 1e-3, x1, v1, base, brk, damping, limits, LANES - 1,
         np.empty((11, n, LANES)), np.empty((13, n + 1, LANES)), np.empty((n, n, LANES)))
    x2, v2 = Y[1, rows.q:rows.q + n], Y[1, rows.qd:rows.qd + n]
    np.testing.assert_allclose(x2[:, :-1], x1[:, :-1], rtol=0, atol=1e-14)
    np.testing.assert_allclose(v2[:, :-1], v1[:, :-1], rtol=1e-13, atol=1e-12)
    assert not Y[1, :, -1].any()  # lanes beyond nl untouched


def test_chain_parameters_detect_the_planar_path():
    assert chain_parameters(reference()).planar
    chain = chain_parameters(ur5())
    assert not chain.planar and chain.kind.tolist() == [0] * 6
    assert NumbaEngine(ur5()).path == "general"
    with pytest.raises(ds.InvalidInputError, match="planar chain"):
        NumbaEngine(ur5(), path="planar")


@pytest.mark.parametrize("path", ["planar", "general"])
def test_reference_arm_agrees_with_mujoco_with_noise(path):
    arm, nom, noise = reference_case()
    w = noise.sample_trials(5, nom.n_steps, 1e-3, trials=6)
    fast = NumbaEngine(arm, path=path).rollout(nom, w)
    plant = MujocoEngine(arm, threads=1).rollout(nom, w)
    _compare(fast, plant)


def test_reference_arm_braking_per_trial_trigger_agrees_with_mujoco():
    arm, nom, noise = reference_case()
    brake = Brake.for_arm(arm)
    assert brake.substeps(1e-3) > 1
    w = noise.sample_trials(1, nom.n_steps, 1e-3, trials=5)
    times = np.array([0.0, 0.15, 0.2005, 0.3, np.inf])  # from the start, mid-swing, at the end, never
    kwargs = {"brake": brake, "brake_times": times}
    fast = NumbaEngine(arm, chunk=2).rollout(nom, w, **kwargs)
    plant = MujocoEngine(arm, threads=1).rollout(nom, w, **kwargs)
    _compare(fast, plant)
    free = NumbaEngine(arm).rollout(nom, w)
    np.testing.assert_array_equal(fast.q[4], free.q[4])
    np.testing.assert_array_equal(fast.q[1, :151], free.q[1, :151])


def test_six_joint_arm_with_gravity_agrees_with_mujoco_with_noise_and_braking():
    arm, nom, noise = ur5_case()
    w = noise.sample_trials(3, nom.n_steps, 1e-3, trials=4)
    brake = Brake.for_arm(arm, [400.0, 400.0, 200.0, 50.0, 50.0, 20.0])
    assert brake.substeps(1e-3) > 1
    times = np.array([np.inf, 0.1, 0.2, 0.25])
    fast = NumbaEngine(arm).rollout(nom, w, brake=brake, brake_times=times)
    plant = MujocoEngine(arm, threads=1).rollout(nom, w, brake=brake, brake_times=times)
    margin = np.pi - np.abs(plant.q).max()
    assert margin > 0.5  # far from MuJoCo's active joint limits
    _compare(fast, plant)


def test_sampled_path_equals_the_noise_array_path_and_replays_one_trial():
    arm, nom, noise = reference_case()
    eng = NumbaEngine(arm, chunk=3, threads=2)
    full = eng.rollout(nom, noise.sample_trials(7, nom.n_steps, 1e-3, trials=8))
    sampled = eng.rollout_sampled(nom, noise, seed=7, trials=8)
    again = NumbaEngine(arm).rollout_sampled(nom, noise, seed=7, trials=8)
    one = eng.rollout_sampled(nom, noise, seed=7, trials=1, first_trial=5)
    slow = GaussianWhiteNoise([4.0, 4.0, 4.0], period=2e-3)  # the model's own sampler
    held = eng.rollout_sampled(nom, slow, seed=7, trials=2)
    for name in ("q", "qd", "position", "torque"):
        np.testing.assert_array_equal(getattr(sampled, name), getattr(full, name))
        np.testing.assert_array_equal(getattr(again, name), getattr(full, name))
        np.testing.assert_array_equal(getattr(one, name)[0], getattr(full, name)[5])
    w = slow.sample_trials(7, nom.n_steps, 1e-3, trials=2)
    np.testing.assert_array_equal(held.q, eng.rollout(nom, w).q)


def test_monte_carlo_runs_on_the_named_engine():
    arm, nom, noise = reference_case()
    ens = monte_carlo(arm, nom, noise, trials=4, seed=1, engine="numba", threads=1)
    ref = monte_carlo(arm, nom, noise, trials=4, seed=1, engine=MujocoEngine(arm, threads=1))
    assert ens.engine == "numba"
    np.testing.assert_allclose(ens.q, ref.q, rtol=0, atol=TOL)
    assert isinstance(make_engine("numba", arm), NumbaEngine)


@pytest.mark.parametrize("engine", ["numba", "mujoco"])
def test_monte_carlo_is_the_same_on_one_and_two_threads(engine):
    """Fifty braked trials (the reproduce size): the numba engine splits them into one chunk per
    thread, MuJoCo's rollout runs them on its own threads; every array is bit for bit the same."""
    from dynshape.experiments.experiment import MonteCarloSettings

    arm, nom, noise = reference_case()
    kwargs = {"trials": 50, "seed": 3, "brake": Brake.for_arm(arm), "brake_times": np.linspace(0.0, 0.35, 50)}
    one = monte_carlo(arm, nom, noise, engine=engine, threads=1, **kwargs)
    two = monte_carlo(arm, nom, noise, engine=engine, threads=2, **kwargs)
    for key in ("q", "qd", "position", "torque", "limit_crossed"):
        assert np.array_equal(getattr(one, key), getattr(two, key)), key
    assert MonteCarloSettings(threads=2).with_engine(MujocoEngine(arm, threads=1)).threads is None
    with pytest.raises(ds.InvalidInputError, match="threads"):
        MonteCarloSettings(threads=0)
    with pytest.raises(ds.InvalidInputError, match="named engine"):
        MonteCarloSettings(engine=NumbaEngine(arm), threads=2)


def test_bad_inputs():
    arm, nom, noise = reference_case()
    eng = NumbaEngine(arm)
    with pytest.raises(ds.InvalidInputError, match="unknown path"):
        NumbaEngine(arm, path="fast")
    with pytest.raises(ds.InvalidInputError, match="noise"):
        eng.rollout(nom, np.zeros((2, 5, 3)))
    with pytest.raises(ds.InvalidInputError, match="trials"):
        eng.rollout_sampled(nom, noise, seed=0, trials=0)
    with pytest.raises(ds.InvalidInputError, match="NoiseModel"):
        eng.rollout_sampled(nom, None, seed=0, trials=2)
    with pytest.raises(ds.InvalidInputError, match="brake_times"):
        eng.rollout_sampled(nom, noise, seed=0, trials=2, brake=Brake.for_arm(arm))


def test_the_compile_ahead_workload_runs_on_both_paths(caplog):
    """What the compile-ahead process calls (it swallows errors: a failure would only go unseen)."""
    import logging

    from dynshape.ahead.build import _compile

    with caplog.at_level(logging.DEBUG, logger="dynshape.ahead.build"):
        _compile(reference())
        _compile(ur5())
    assert not [r for r in caplog.records if r.name == "dynshape.ahead.build"]


_FRESH_PROCESS = """
import numpy as np
from dynshape.model import reference_arm
from dynshape.noise import GaussianWhiteNoise
from dynshape.motion import sample_motion
from dynshape.planning.comparison import fig3_trajectory
from dynshape.simulation.numba_engine import NumbaEngine
arm = reference_arm()
nom = sample_motion(arm, fig3_trajectory())
noise = GaussianWhiteNoise.isotropic(16.0, 3)
eng = NumbaEngine(arm, threads=1)
for seed in range(4):
    junk = [np.full(size, np.nan) for size in (10, 100, 257, 1000, 4096, 10**4, 5 * 10**4, 10**5, 3 * 10**5)]
    del junk  # freed memory full of NaN: what the kernel's scratch may be handed next
    drawn = eng.rollout_sampled(nom, noise, seed=seed, trials=130)
    given = eng.rollout(nom, noise.sample_trials(seed, nom.n_steps, 1e-3, trials=130))
    assert np.array_equal(drawn.q, given.q) and np.array_equal(drawn.torque, given.torque)
print("equal")
"""


def test_in_kernel_noise_equals_numpys_in_a_fresh_process_twice():
    """The kernel's own noise draw against NumPy's streams in new processes (the second loads the
    kernel from numba's cache) with the heap full of freed NaN: ~1400 rejected ziggurat draws per
    rollout, which once came out NaN when rejected lanes were marked NaN in a fast-math kernel (every
    time from the cache and a dirty heap, now and then otherwise; a clean test process did not see it)."""
    import subprocess
    import sys

    for _ in range(2):
        proc = subprocess.run([sys.executable, "-c", _FRESH_PROCESS], capture_output=True, text=True,
                              check=False, timeout=600)
        assert proc.returncode == 0 and proc.stdout.strip() == "equal", proc.stderr[-2000:]
