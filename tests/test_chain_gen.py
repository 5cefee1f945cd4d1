"""The chain's own compiled RK4 step (dynshape.dynamics.chain_gen) against the lane kernels, Pinocchio's
ABA and, through the engine, MuJoCo's RK4."""

from __future__ import annotations

import numpy as np
import pytest

import dynshape as ds
from arms import reference, ur5, ur5_swing
from dynshape.dynamics import chain_gen, chain_lanes
from dynshape.dynamics.chain import chain_parameters
from dynshape.dynamics.chain_trace import turned_chain
from dynshape.dynamics.lane_math import LANES
from dynshape.noise import GaussianWhiteNoise
from dynshape.simulation._chain_rk4 import rk4_chain
from dynshape.simulation.mujoco_engine import MujocoEngine
from dynshape.simulation.numba_engine import NumbaEngine


def _frictional_ur5() -> ds.Arm:
    return ur5().with_joint_dynamics(damping=[2.0, 2.0, 1.0, 0.5, 0.5, 0.2],
                                     friction=[1.5, 1.5, 1.0, 0.5, 0.5, 0.3],
                                     armature=[0.1, 0.1, 0.05, 0.02, 0.02, 0.02])


def _rk4_numpy(arm, q, qd, tau, brk, damping, limits, h):
    """One RK4 step of a lane on Pinocchio's forward dynamics, the damper re-evaluated at every stage."""
    def slope(q, qd):
        u = tau + brk * np.clip(-damping * qd, -limits, limits)
        return qd, arm.forward_dynamics(q, qd, u)
    k1 = slope(q, qd)
    k2 = slope(q + 0.5 * h * k1[0], qd + 0.5 * h * k1[1])
    k3 = slope(q + 0.5 * h * k2[0], qd + 0.5 * h * k2[1])
    k4 = slope(q + h * k3[0], qd + h * k3[1])
    return tuple(x + h * (a / 6 + b / 3 + c / 3 + d / 6) for x, a, b, c, d in zip((q, qd), k1, k2, k3, k4))


@pytest.mark.parametrize("make", [ur5, _frictional_ur5])
def test_compiled_step_matches_the_lane_kernels_and_pinocchio(make):
    """The compiled RK4 step (stages, forward dynamics, task point in one loop) against rk4_chain on the lane
    kernels and a NumPy RK4 on Pinocchio's ABA: half the lanes braking, large states and a long step so that
    every term counts; lanes past nl untouched."""
    arm = make()
    c = chain_parameters(arm)
    chain, n, nl = c.lanes(), arm.n, LANES - 3
    gen = chain_gen.compiled(chain, c.tip, c.gravity)
    assert gen is not None
    rng = np.random.default_rng(7)
    q, qd = rng.uniform(-3, 3, (n, LANES)), rng.uniform(-4, 4, (n, LANES))
    tau = rng.uniform(-30, 30, (n, LANES))
    brk = (np.arange(LANES) % 2).astype(float)
    damping, limits = np.linspace(20.0, 60.0, n), np.linspace(10.0, 40.0, n)
    h = 0.01
    got = []
    for g in (gen, None):
        x, v, pos = q.copy(), qd.copy(), np.zeros((3, LANES))
        S, Mm = chain_lanes.chain_scratch(n, c.gravity), np.empty((n, n, LANES))
        rk4_chain(chain, h, x, v, tau, brk, damping, limits, nl, S, Mm, None, c.tip, pos, g)
        got.append((x, v, pos))
    (x, v, pos), (xl, vl, posl) = got
    np.testing.assert_allclose(x[:, :nl], xl[:, :nl], rtol=0, atol=1e-13)
    np.testing.assert_allclose(v[:, :nl], vl[:, :nl], rtol=0, atol=1e-12 * np.abs(vl[:, :nl]).max())
    np.testing.assert_allclose(pos[:, :nl], posl[:, :nl], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(x[:, nl:], q[:, nl:])
    np.testing.assert_array_equal(pos[:, nl:], 0.0)
    for ln in range(0, nl, 7):
        xp, vp = _rk4_numpy(arm, q[:, ln], qd[:, ln], tau[:, ln], brk[ln], damping, limits, h)
        np.testing.assert_allclose(x[:, ln], xp, rtol=0, atol=1e-12)
        np.testing.assert_allclose(v[:, ln], vp, rtol=0, atol=1e-10 * np.abs(vp).max())
    want = np.zeros((3, LANES))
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
    mine = NumbaEngine(arm, compiled_chain=True)
    assert mine._compiled_chain() is not None
    fast = mine.rollout(nom, w, brake=brake, brake_times=times)
    lanes = NumbaEngine(arm, compiled_chain=False).rollout(nom, w, brake=brake, brake_times=times)
    for name in ("q", "qd", "position", "torque"):
        np.testing.assert_allclose(getattr(fast, name), getattr(lanes, name), rtol=1e-11, atol=1e-11)
    plant = MujocoEngine(arm, threads=1).rollout(nom, w[:6], brake=brake, brake_times=times[:6])
    np.testing.assert_allclose(fast.q[:6], plant.q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.position[:6], plant.position, rtol=0, atol=1e-10)


def test_the_planar_path_never_builds_a_chain():
    assert NumbaEngine(reference(), compiled_chain=True)._compiled_chain() is None
    assert NumbaEngine(ur5_swing()[0])._compiled_chain() is None  # opt-in
