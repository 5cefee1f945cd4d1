"""The reference arm's two-pass linearisation (_planar3_split) against the step-by-step kernel.

:func:`linearise3` rolls the nominal first and forms the step Jacobians afterwards, vectorised
across steps; it must give exactly the numbers of :func:`step3` (the prediction's central
differences amplify a last-bit change to ~1e-9, design.md §8), so the bits are compared, not a
tolerance (and the value-only rollout's states, :func:`roll3`): on the Fig. 3 motion of both
reference arms, with several RK4 steps per sample and a step count that is not a multiple of the
block, with joint friction and armature, and when the rollout diverges.
"""

from __future__ import annotations

import numpy as np
import pytest

import arms
from dynshape.analysis._planar3_linear import scratch3
from dynshape.analysis._planar3_split import BLOCK, linearise3, linearise3_stepwise
from dynshape.analysis._planar_linear import linearise_planar, rollout_planar, scratch
from dynshape.dynamics.planar import planar_chain
from dynshape.motion import sample_motion
from dynshape.planning.comparison import fig3_trajectory


def _bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a).view(np.int64)


def _both(table, gravity, x0, hold, h, p, steps):
    out = []
    for split in (True, False):
        x = np.full((steps // p + 1, 6), np.nan)
        F, G = np.full((steps, 6, 6), np.nan), np.full((steps, 6, 3), np.nan)
        if split:
            bad = linearise_planar(table, gravity, x0, hold, h, p, x, F, G, *scratch(3))
        else:
            bad = linearise3_stepwise(table, gravity, x0, hold, h, p, x, F, G, scratch3())
        out.append((bad, x, F, G))
    return out


def _case(name):
    arm = arms.ALL_ARMS[name]()
    nominal = sample_motion(arm, fig3_trajectory())
    chain = planar_chain(arm)
    x0 = np.concatenate([nominal.q[0], nominal.qd[0]])
    return chain.table.copy(), chain.gravity, x0, np.ascontiguousarray(nominal.tau_hold, dtype=float), nominal


@pytest.mark.parametrize("name, p", [("reference", 1), ("reference_vertical", 1), ("reference", 3)])
def test_two_passes_give_the_stepwise_bits(name, p):
    table, gravity, x0, hold, nominal = _case(name)
    h = nominal.control_period / p
    steps = nominal.n_steps * p
    assert steps % BLOCK != 0
    (bad, x, F, G), (bad0, x0_, F0, G0) = _both(table, gravity, x0, hold, h, p, steps)
    assert bad == bad0 == -1
    for a, b in ((x, x0_), (F, F0), (G, G0)):
        assert np.isfinite(a).all()
        np.testing.assert_array_equal(_bits(a), _bits(b))
    roll = np.empty_like(x)  # the value-only rollout (roll3) is step3's too
    rollout_planar(table, gravity, x0, hold, h, p, 0, steps, roll, *scratch(3))
    np.testing.assert_array_equal(_bits(roll), _bits(x0_))


def test_two_passes_with_friction_and_armature():
    table, gravity, x0, hold, nominal = _case("reference_vertical")
    table[11] = [0.02, 0.01, 0.005]  # armature
    table[12] = [0.3, 0.2, 0.1]  # viscous
    table[13] = [0.5, 0.0, 0.2]  # Coulomb (joint 1 viscous only)
    table[14] = [0.05, 0.05, 0.05]
    (bad, x, F, G), (bad0, x0_, F0, G0) = _both(table, gravity, x0, hold, nominal.control_period, 1,
                                                nominal.n_steps)
    assert bad == bad0 == -1
    for a, b in ((x, x0_), (F, F0), (G, G0)):
        np.testing.assert_array_equal(_bits(a), _bits(b))


def test_a_diverging_rollout_stops_at_the_same_step():
    table, gravity, x0, hold, nominal = _case("reference")
    hold = hold.copy()
    hold[100:] = 1e300  # the acceleration overflows a few steps later
    (bad, x, F, G), (bad0, x0_, F0, G0) = _both(table, gravity, x0, hold, nominal.control_period, 1,
                                                nominal.n_steps)
    assert 100 <= bad == bad0 < nominal.n_steps
    np.testing.assert_array_equal(_bits(x[:bad + 1]), _bits(x0_[:bad + 1]))
    np.testing.assert_array_equal(_bits(F[:bad + 1]), _bits(F0[:bad + 1]))
    np.testing.assert_array_equal(_bits(G[:bad + 1]), _bits(G0[:bad + 1]))


def test_the_kernel_is_the_covariance_path():
    """linearise_planar takes the two-pass kernel for a 3-joint chain (direct call, same bits)."""
    table, gravity, x0, hold, nominal = _case("reference")
    S = nominal.n_steps
    got = [(np.empty((S + 1, 6)), np.empty((S, 6, 6)), np.empty((S, 6, 3))) for _ in range(2)]
    assert linearise3(table, gravity, x0, hold, nominal.control_period, 1, *got[0]) == -1
    assert linearise_planar(table, gravity, x0, hold, nominal.control_period, 1, *got[1], *scratch(3)) == -1
    for a, b in zip(*got):
        np.testing.assert_array_equal(_bits(a), _bits(b))
