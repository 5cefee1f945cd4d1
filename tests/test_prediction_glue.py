"""The hit prediction's shortcuts around its kernels (issue 27, third round) give the numbers of the
paths they skip, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

import arms
from dynshape import paper
from dynshape.analysis._crossing import BatView
from dynshape.analysis._noise_propagation import propagate
from dynshape.analysis._paddle_odds import turn_moments
from dynshape.analysis.covariance import linearise_steps
from dynshape.analysis.hit_prediction import _dynamics, _joint_names
from dynshape.motion import sample_motion
from dynshape.planning import plan_hit
from dynshape.planning.comparison import fig3_trajectory


@pytest.fixture(scope="module")
def steps():
    return linearise_steps(arms.reference(), sample_motion(arms.reference(), fig3_trajectory()))


def test_a_diagonal_noise_covariance_scales_g_as_the_product_does(steps):
    """A diagonal W takes G's columns scaled (and, held one step, an output the loop fills without a
    zero fill); the same W given per step (S, n, n) takes the matrix product: identical covariances."""
    W = np.diag([1.6, 0.4, 2.5e-3])
    per_step = np.broadcast_to(W, (steps.F.shape[0], 3, 3)).copy()
    hold = 1
    assert np.array_equal(propagate(steps, W, hold), propagate(steps, per_step, hold))
    full = W + 0.1 * np.ones((3, 3))  # not diagonal: the product
    assert np.array_equal(propagate(steps, full, hold),
                          propagate(steps, np.broadcast_to(full, per_step.shape).copy(), hold))


def test_held_noise_with_a_diagonal_covariance_equals_the_product(steps):
    W = np.diag([1.6, 0.4, 2.5e-3])
    per_step = np.broadcast_to(W, (steps.F.shape[0], 3, 3)).copy()
    assert np.array_equal(propagate(steps, W, 4), propagate(steps, per_step, 4))


def test_a_still_ball_is_built_once_per_batch_size_with_the_targets_numbers():
    arm = arms.reference()
    plan_geo = plan_hit(arm, paper.TARGET, paper.HIT_VELOCITY).bat(arm)
    view = BatView.of(_dynamics(arm), plan_geo)
    first = view.balls((7,), None)
    assert first.shape == (7, 2) and first.flags.c_contiguous and first.dtype == np.float64
    assert np.array_equal(first, np.broadcast_to(plan_geo.target, (7, 2)))
    assert view.balls((7,), np.arange(7.0)) is first  # a ball at rest: the times do not matter
    assert view.balls((2, 3), None).shape == (6, 2)


def test_the_turn_grid_cached_gives_the_moments_of_a_fresh_one():
    rng = np.random.default_rng(3)
    e = 0.2 * rng.standard_normal((5, 2))
    a = rng.standard_normal((5, 2, 2))
    cov = 1e-3 * a @ np.swapaxes(a, 1, 2)
    z, wz = np.polynomial.hermite_e.hermegauss(5)
    wz = wz / wz.sum()
    grid = np.stack(np.meshgrid(z, z, indexing="ij"), axis=-1).reshape(-1, 2)
    wg = np.outer(wz, wz).ravel()
    vals, vecs = np.linalg.eigh(cov)
    root = vecs * np.sqrt(np.maximum(vals, 0.0))[:, None, :]
    ang = np.arcsin(np.minimum(np.linalg.norm(e[:, None, :] + np.einsum("jab,gb->jga", root, grid), axis=-1),
                               1.0))
    mean, second = turn_moments(e, cov)
    assert np.array_equal(mean, ang @ wg) and np.array_equal(second, (ang**2) @ wg)
    assert np.array_equal(turn_moments(e, cov)[0], mean)  # the second call reads the same grid


def test_joint_names_are_the_arms():
    arm = arms.reference()
    assert _joint_names(arm) == tuple(arm.joint_names)
    assert _joint_names(arm) is _joint_names(arm)
