"""Phase 1: IK on the target, the randomized search and the scan of solution families."""

from __future__ import annotations

import functools

import numpy as np
import pytest

import arms
import dynshape as ds
from dynshape.planning import (
    NumericalIK,
    Planar2RIK,
    hitting_configurations,
)

EPS_DEG = 1e-3


@functools.cache
def scan():
    return hitting_configurations(arms.reference(), arms.TARGET, arms.HIT_VELOCITY, method="scan")


@functools.cache
def randomized():
    return hitting_configurations(arms.reference(), arms.TARGET, arms.HIT_VELOCITY,
                                  method="random", seed=0)


def test_closed_form_and_numerical_ik_agree_on_the_target():
    arm = arms.reference()
    closed, numeric = Planar2RIK(arm, arms.TARGET), NumericalIK(arm, arms.TARGET)
    for r_deg in (20.0, 64.34, 124.0):
        for branch in (0, 1):
            q = closed.solve(np.deg2rad(r_deg), branch)
            assert np.linalg.norm(arm.position(q) - arms.TARGET) < 1e-12
            assert q[0] == pytest.approx(np.deg2rad(r_deg))
            qn = numeric.solve(np.deg2rad(r_deg), branch, near=q + 0.05)
            assert np.max(np.abs(qn - q)) < 1e-9
    # the paper's q_f lies on branch 1 at theta_1 = 64.34 deg
    q = closed.solve(np.deg2rad(64.34), 1)
    assert np.max(np.abs(np.rad2deg(q) - arms.QF_DEG)) < 0.01
    # out of reach: theta_1 pointing away from the target
    assert np.all(np.isnan(closed.solve(np.deg2rad(-100.0), 0)))


def test_planar_ik_refuses_a_non_planar_arm():
    with pytest.raises(ds.ModelError, match="3-joint arm"):
        Planar2RIK(arms.ur5(), [0.3, 0.2, 0.4])


def test_scan_finds_every_family_each_on_target_and_aligned():
    arm = arms.reference()
    res = scan()
    assert len(res.families) == 2  # elbow + near theta_1 = 124 deg, elbow - near 19 deg
    u_t = arms.HIT_VELOCITY / np.linalg.norm(arms.HIT_VELOCITY)
    for fam in res.families:
        assert np.linalg.norm(arm.position(fam.q) - arms.TARGET) < 1e-12
        sd = ds.singular_directions(arm, fam.q)  # independent of the planner's kernel
        assert np.rad2deg(ds.axis_angle(sd.u_max, u_t)) < EPS_DEG
        assert fam.ratio == pytest.approx(float(sd.ratio), rel=1e-9)
        assert fam.within_limits == arm.within_limits(fam.q)
    params = sorted(np.rad2deg(f.parameter) for f in res.families)
    assert params == pytest.approx([19.04, 124.03], abs=0.01)


def test_random_search_finds_the_same_configurations_as_the_scan():
    a, b = scan(), randomized()
    assert len(b.families) == len(a.families)
    for fa in a.families:
        dist = [np.max(np.abs(np.rad2deg(fb.q - fa.q))) for fb in b.families]
        assert min(dist) < EPS_DEG
    # the paper's stopping rule by itself: each converged run has one unpolished step below eps
    below = int(np.sum(b.history.deviation < np.deg2rad(EPS_DEG)))
    assert below == sum(f.found for f in b.families) == 8


def test_random_history_descends_between_restarts_and_replays_from_its_seed():
    h = randomized().history
    assert h.q.shape == (h.parameter.size, 3) and h.u_max.shape == (h.parameter.size, 2)
    run_id = np.cumsum(h.restart)
    for run in np.unique(run_id):
        dev = h.deviation[run_id == run]
        assert np.all(np.diff(dev) < 0)  # step 3: only improvements are accepted
    again = hitting_configurations(arms.reference(), arms.TARGET, arms.HIT_VELOCITY,
                                   method="random", seed=0)
    assert np.array_equal(again.history.parameter, h.parameter)
    other = hitting_configurations(arms.reference(), arms.TARGET, arms.HIT_VELOCITY,
                                   method="random", seed=1, runs=2)
    assert not np.array_equal(other.history.parameter[:5], h.parameter[:5])


def test_step_is_the_papers_q_over_25():
    h = randomized().history
    i = int(np.flatnonzero(~h.restart)[3])
    assert not h.restart[i]
    assert abs(h.parameter[i] - h.parameter[i - 1]) == pytest.approx(h.deviation[i - 1] / 25)


def test_numerical_ik_gives_the_same_families():
    arm = arms.reference()
    res = hitting_configurations(arm, arms.TARGET, arms.HIT_VELOCITY,
                                 ik=NumericalIK(arm, arms.TARGET), grid_step=np.deg2rad(1.0))
    ref = scan()
    for fa in ref.families:
        assert min(np.max(np.abs(np.rad2deg(fb.q - fa.q))) for fb in res.families) < EPS_DEG


def test_no_configuration_within_the_iteration_cap():
    with pytest.raises(ds.InfeasibleError, match="within 5 iterations"):
        hitting_configurations(arms.reference(), arms.TARGET, arms.HIT_VELOCITY,
                               method="random", max_iterations=5)


def test_unknown_method_lists_the_choices():
    with pytest.raises(ds.InvalidInputError, match="scan, random"):
        hitting_configurations(arms.reference(), arms.TARGET, arms.HIT_VELOCITY, method="grid")


def test_zero_direction_is_rejected():
    with pytest.raises(ds.InvalidInputError, match="non-zero"):
        hitting_configurations(arms.reference(), arms.TARGET, [0.0, 0.0])
