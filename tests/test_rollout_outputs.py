"""The Monte Carlo's output buffers (``out=``), its optional torque record and its chunk schedule on
threads: each gives the numbers of the plain call, bit for bit."""

from __future__ import annotations

import functools
import itertools

import numpy as np
import pytest

import dynshape as ds
from arms import fig3_case, ur5_swing
from dynshape.dynamics.lane_math import LANES
from dynshape.noise import GaussianWhiteNoise
from dynshape.simulation import Brake, Rollout
from dynshape.simulation.mujoco_engine import MujocoEngine
from dynshape.simulation.numba_engine import NumbaEngine, _schedule

FIELDS = ("q", "qd", "position", "torque", "limit_crossed")


@functools.cache
def reference_case():
    arm, nom = fig3_case()
    return arm, nom, GaussianWhiteNoise.isotropic(16.0, 3, period=1e-4)


def _buffers(eng, nom, trials, *, torque=True):
    """Buffers of ``trials`` trials, filled with garbage (NaN, crossed) as a previous call may leave them."""
    out = Rollout.empty(trials, nom.t.shape[0], eng.plant_steps(nom), eng.arm.n, eng.arm.m, torque=torque)
    for name in FIELDS[:4]:
        if getattr(out, name) is not None:
            getattr(out, name).fill(np.nan)
    out.limit_crossed.fill(True)
    return out


def _same(a, b, fields=FIELDS):
    for name in fields:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


@pytest.mark.parametrize("case", ["reference", "ur5"])
def test_reused_buffers_give_the_numbers_of_fresh_ones(case):
    arm, nom, noise = reference_case() if case == "reference" else (*ur5_swing(), None)
    noise = noise or GaussianWhiteNoise.isotropic(4.0, 6)
    eng = NumbaEngine(arm)
    trials = LANES + 5  # a full block and a partial one
    out = _buffers(eng, nom, trials)
    for seed in (3, 4):  # the second call reuses what the first wrote
        fresh = eng.rollout_sampled(nom, noise, seed=seed, trials=trials)
        into = eng.rollout_sampled(nom, noise, seed=seed, trials=trials, out=out)
        assert into.q is out.q and into.torque is out.torque and into.limit_crossed is out.limit_crossed
        _same(into, fresh)
    w = noise.sample_trials(1, eng.plant_steps(nom), 1e-3, trials=trials)  # the noise-array path
    _same(eng.rollout(nom, w, out=out), eng.rollout(nom, w))


def test_without_the_torque_record_the_states_are_the_same():
    arm, nom, noise = reference_case()
    eng = NumbaEngine(arm)
    brake = Brake.for_arm(arm)
    kwargs = {"seed": 2, "trials": 9, "brake": brake, "brake_times": np.linspace(0.05, 0.3, 9)}
    full = eng.rollout_sampled(nom, noise, **kwargs)
    lean = eng.rollout_sampled(nom, noise, record_torque=False, **kwargs)
    assert lean.torque is None
    _same(lean, full, ("q", "qd", "position", "limit_crossed"))
    lean_out = _buffers(eng, nom, 9, torque=False)
    into = eng.rollout_sampled(nom, noise, record_torque=False, out=lean_out, **kwargs)
    _same(into, full, ("q", "qd", "position", "limit_crossed"))


def test_limit_crossing_flags_survive_reused_buffers():
    arm, nom, _ = reference_case()
    eng = NumbaEngine(arm)
    loud = GaussianWhiteNoise.isotropic(4e4, 3)  # large enough that some trials leave the limits
    fresh = eng.rollout_sampled(nom, loud, seed=0, trials=40)
    assert 0 < fresh.limit_crossed.sum() < 40
    into = eng.rollout_sampled(nom, loud, seed=0, trials=40, out=_buffers(eng, nom, 40))
    assert into.limit_crossed.view(np.uint8).max() == 1  # a valid bool array
    _same(into, fresh)


def test_mujoco_results_are_copied_into_the_buffers():
    arm, nom, noise = reference_case()
    eng = MujocoEngine(arm, threads=1)
    w = noise.sample_trials(0, eng.plant_steps(nom), 1e-3, trials=3)
    out = _buffers(eng, nom, 3, torque=False)
    into = eng.rollout(nom, w, out=out, record_torque=False)
    assert into.q is out.q and into.torque is None
    _same(into, eng.rollout(nom, w), ("q", "qd", "position", "limit_crossed"))


def test_wrong_buffers_are_refused():
    arm, nom, noise = reference_case()
    eng = NumbaEngine(arm)
    good = _buffers(eng, nom, 4)
    with pytest.raises(ds.InvalidInputError, match=r"`out.q` must be a writable C-contiguous float64"):
        eng.rollout_sampled(nom, noise, seed=0, trials=5, out=good)
    with pytest.raises(ds.InvalidInputError, match=r"`out.torque` must be None exactly"):
        eng.rollout_sampled(nom, noise, seed=0, trials=4, out=good, record_torque=False)


@pytest.mark.parametrize("case", ["reference", "ur5"])
def test_two_threads_give_the_numbers_of_one(case):
    arm, nom, noise = reference_case() if case == "reference" else (*ur5_swing(), None)
    noise = noise or GaussianWhiteNoise.isotropic(4.0, 6)
    trials = 3 * LANES + 7 if case == "reference" else LANES + 7
    one = NumbaEngine(arm).rollout_sampled(nom, noise, seed=5, trials=trials)
    eng = NumbaEngine(arm, threads=2)
    assert len(_schedule(trials, 256, 2)) >= 2
    two = eng.rollout_sampled(nom, noise, seed=5, trials=trials)
    _same(two, one)
    _same(eng.rollout_sampled(nom, noise, seed=5, trials=trials, out=_buffers(eng, nom, trials)), one)


def test_a_diverging_trial_is_caught_in_the_kernel():
    arm, nom, _ = reference_case()
    eng = NumbaEngine(arm)
    w = np.zeros((3, eng.plant_steps(nom), 3))
    w[1, 10:] = 1e300  # trial 1 blows up to infinities and NaNs
    with pytest.raises(ds.SimulationError, match=r"1 trial\(s\) diverged \(first: row 1\)"):
        eng.rollout(nom, w)


@pytest.mark.parametrize(("batch", "chunk", "threads"),
                         [(2000, 256, 2), (7, 256, 2), (300, 256, 2), (1000, 3, 2), (513, 256, 1),
                          (5, 256, 4)])
def test_the_schedule_covers_every_trial_once(batch, chunk, threads):
    bounds = _schedule(batch, chunk, threads)
    assert bounds[0][0] == 0 and bounds[-1][1] == batch
    assert all(a[1] == b[0] for a, b in itertools.pairwise(bounds))
    sizes = [hi - lo for lo, hi in bounds]
    assert max(sizes) <= chunk
    if threads > 1:
        assert len(bounds) >= 2  # the second thread has work
        if batch >= 8 * threads * LANES:
            assert all(s % LANES == 0 for s in sizes[:-1]) and len(bounds) >= 4 * threads


def test_the_six_joint_task_point_read_off_the_first_stage_is_the_arms():
    """The general chain records the task point from the first RK4 stage's kinematics: against
    Pinocchio's forward kinematics of the recorded q, free, braking and in a mixed block."""
    arm, nom = ur5_swing()
    brake = Brake.for_arm(arm, [400.0, 400.0, 200.0, 50.0, 50.0, 20.0])
    times = np.array([np.inf, 0.0, 0.1, 0.2])  # free, braking from the start, mixed blocks
    res = NumbaEngine(arm).rollout_sampled(nom, GaussianWhiteNoise.isotropic(4.0, 6), seed=1, trials=4,
                                           brake=brake, brake_times=times)
    for b in range(4):
        np.testing.assert_allclose(res.position[b], arm.position_batch(res.q[b]), rtol=0, atol=1e-12)
