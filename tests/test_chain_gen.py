"""The chain's own compiled forward dynamics (dynshape.dynamics.chain_gen) against the lane kernels,
Pinocchio's ABA and, through the engine, MuJoCo's RK4."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

import dynshape as ds
from arms import reference, ur5, ur5_swing
from dynshape.dynamics import chain_gen, chain_lanes
from dynshape.dynamics.chain import chain_parameters
from dynshape.dynamics.chain_trace import turned_chain
from dynshape.dynamics.lane_math import LANES
from dynshape.noise import GaussianWhiteNoise
from dynshape.simulation.mujoco_engine import MujocoEngine
from dynshape.simulation.numba_engine import NumbaEngine


@njit
def _fd(f, W, nl):
    f(chain_gen.address(W), nl)


@njit
def _tip(f, W, nl, pos):
    f(chain_gen.address(W), nl, chain_gen.address(pos))


def _frictional_ur5() -> ds.Arm:
    return ur5().with_joint_dynamics(damping=[2.0, 2.0, 1.0, 0.5, 0.5, 0.2],
                                     friction=[1.5, 1.5, 1.0, 0.5, 0.5, 0.3],
                                     armature=[0.1, 0.1, 0.05, 0.02, 0.02, 0.02])


def _scratch(c, q, qd, tau) -> np.ndarray:
    n = q.shape[0]
    W = chain_lanes.chain_scratch(n, c.gravity).reshape(-1)
    for i in range(n):
        for col, a in ((62, q), (63, qd), (64, tau)):
            at = ((i + 1) * chain_lanes.NC + col) * chain_lanes.PITCH
            W[at:at + LANES] = a[i]
    return W


def _qdd(W, n) -> np.ndarray:
    at = [((i + 1) * chain_lanes.NC + 64) * chain_lanes.PITCH for i in range(n)]
    return np.array([W[a:a + LANES] for a in at])


@pytest.mark.parametrize("make", [ur5, _frictional_ur5])
def test_compiled_chain_matches_the_lane_kernels_and_pinocchio(make):
    arm = make()
    c = chain_parameters(arm)
    chain, n, nl = c.lanes(), arm.n, LANES - 3
    fd, tip = chain_gen.compiled(chain, c.tip, c.gravity)
    rng = np.random.default_rng(7)
    q, qd = rng.uniform(-3, 3, (n, LANES)), rng.uniform(-4, 4, (n, LANES))
    tau = rng.uniform(-30, 30, (n, LANES))
    lanes, mine = _scratch(c, q, qd, tau), _scratch(c, q, qd, tau)
    chain_lanes.fd_core(chain, lanes, np.zeros(n * n * LANES), nl, n)
    _fd(fd, mine, nl)
    got, ref = _qdd(mine, n), _qdd(lanes, n)
    scale = np.abs(ref[:, :nl]).max()
    np.testing.assert_allclose(got[:, :nl], ref[:, :nl], rtol=0, atol=1e-13 * scale)
    np.testing.assert_array_equal(got[:, nl:], tau[:, nl:])  # lanes past nl untouched
    pin = np.array([arm.forward_dynamics(q[:, ln], qd[:, ln], tau[:, ln]) for ln in range(nl)]).T
    np.testing.assert_allclose(got[:, :nl], pin, rtol=0, atol=1e-12 * scale)
    pos, want = np.zeros((3, LANES)), np.zeros((3, LANES))
    _tip(tip, mine, nl, pos)
    chain_lanes.chain_tip(chain, c.tip, q, nl, chain_lanes.chain_scratch(n, c.gravity), want)
    np.testing.assert_allclose(pos[:, :nl], want[:, :nl], rtol=0, atol=1e-15)


def test_turned_frames_are_exact_for_axes_along_the_frames_axes_and_prismatic_chains_are_declined():
    c = chain_parameters(ur5())
    C = turned_chain(c.lanes(), c.tip)[0]
    assert set(np.unique(np.round(C, 9))) <= {-1.0, 0.0, 1.0}  # rotations by quarter turns (to 5e-12)
    np.testing.assert_array_equal(C[0] @ [0.0, 0.0, 1.0], [0.0, 0.0, 1.0])  # the base axis is z already
    kind = c.kind.copy()
    kind[2] = 1
    chain = (kind, *c.lanes()[1:])
    assert turned_chain(chain, c.tip) is None and chain_gen.compiled(chain, c.tip, c.gravity) is None
    assert chain_gen.source(c.lanes(), c.tip, c.gravity).count("\n") > 1000


def test_engine_on_the_compiled_chain_agrees_with_the_lane_kernels_and_mujoco():
    """The whole rollout (noise, braking substeps, a model-error ensemble: its trials keep the lane
    kernels) on both forward dynamics: the same trials to rounding, and MuJoCo's to 1e-9 rad."""
    arm, nom = ur5_swing()
    w = GaussianWhiteNoise.isotropic(4.0, 6).sample_trials(3, nom.n_steps, 1e-3, trials=66)
    brake = ds.Brake.for_arm(arm, [400.0, 400.0, 200.0, 50.0, 50.0, 20.0])
    times = np.where(np.arange(66) % 3 == 0, np.inf, 0.05 + 0.003 * np.arange(66))
    mine = NumbaEngine(arm)
    assert mine._compiled_chain() is not None
    fast = mine.rollout(nom, w, brake=brake, brake_times=times)
    lanes = NumbaEngine(arm, compiled_chain=False).rollout(nom, w, brake=brake, brake_times=times)
    for name in ("q", "qd", "position", "torque"):
        np.testing.assert_allclose(getattr(fast, name), getattr(lanes, name), rtol=1e-11, atol=1e-11)
    plant = MujocoEngine(arm, threads=1).rollout(nom, w[:6], brake=brake, brake_times=times[:6])
    np.testing.assert_allclose(fast.q[:6], plant.q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.position[:6], plant.position, rtol=0, atol=1e-10)


def test_the_planar_path_never_builds_a_chain():
    assert NumbaEngine(reference())._compiled_chain() is None
