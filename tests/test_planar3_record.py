"""The reference arm's record at several plant steps per control period: the flush writes the samples
of slots that do not start at a multiple of its slot count (:func:`dynshape.simulation._rollout.
_flush_state`), checked against MuJoCo on the same plant step and noise, and the divergence check
there."""

from __future__ import annotations

import numpy as np
import pytest

import dynshape as ds
from arms import fig3_case
from dynshape.noise import GaussianWhiteNoise
from dynshape.simulation.mujoco_engine import MujocoEngine
from dynshape.simulation.numba_engine import NumbaEngine


@pytest.mark.parametrize("per", [3, 5])
def test_samples_between_slot_boundaries_are_mujocos(per):
    arm, nom = fig3_case()
    dt = nom.control_period / per
    fast = NumbaEngine(arm, timestep=dt)
    steps = fast.plant_steps(nom)
    w = GaussianWhiteNoise.isotropic(16.0, 3, period=1e-4).sample_trials(3, steps, dt, trials=5)
    got = fast.rollout(nom, w)
    plant = MujocoEngine(arm, timestep=dt, threads=1).rollout(nom, w)
    assert got.q.shape == (5, nom.t.shape[0], 3)
    np.testing.assert_allclose(got.q, plant.q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(got.qd, plant.qd, rtol=0, atol=1e-7)
    np.testing.assert_allclose(got.position, plant.position, rtol=0, atol=1e-10)
    lean = fast.rollout(nom, w, record_torque=False)
    for name in ("q", "qd", "position"):
        np.testing.assert_array_equal(getattr(lean, name), getattr(got, name), err_msg=name)


def test_a_diverging_trial_is_caught_between_samples():
    arm, nom = fig3_case()
    eng = NumbaEngine(arm, timestep=nom.control_period / 3)
    w = np.zeros((70, eng.plant_steps(nom), 3))
    w[66, 31:] = 1e300  # a lane of the second block, from a step that starts no sample
    with pytest.raises(ds.SimulationError, match=r"1 trial\(s\) diverged \(first: row 66\)"):
        eng.rollout(nom, w)
