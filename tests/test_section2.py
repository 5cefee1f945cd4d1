"""Section II-B reproduced: the error cloud's principal axis lies along u_max."""

from __future__ import annotations

import numpy as np
import pytest

import dynshape as ds
from arms import Q0_FIG3_DEG, QF_DEG, reference, ur5
from dynshape.experiments.section2 import reproduce_section2
from dynshape.planning.comparison import fig3_trajectory


def test_fig3_trajectory_is_the_papers():
    traj = fig3_trajectory()
    ends = traj.evaluate([0.0, 0.3])
    np.testing.assert_allclose(np.rad2deg(ends.q), [Q0_FIG3_DEG, QF_DEG], atol=1e-12)
    np.testing.assert_allclose(ends.qd, 0.0, atol=1e-12)


def test_with_2000_trials_the_error_lies_along_u_max():
    result = reproduce_section2(reference(), trials=2000, seed=0)
    assert [p.label for p in result.points] == ["t018", "goal"]
    for point in result.points:
        assert point.angle_deg < 3.0, point
        assert point.std_along >= 3.0 * point.std_across, point
    assert result.ensemble.trials == 2000
    assert result.point("t018").t == pytest.approx(0.18) and result.goal.t == pytest.approx(0.3)


def test_paper_sized_study_is_a_complete_result():
    result = reproduce_section2(trials=50, seed=0)
    k = result.nominal.t.shape[0]
    assert result.path_u_max.shape == (k, 2)
    assert np.all(np.sum(result.path_u_max[1:] * result.path_u_max[:-1], axis=1) > 0)
    goal = result.goal
    np.testing.assert_allclose(goal.u_max, ds.singular_directions(reference(), result.nominal.q[-1]).u_max)
    np.testing.assert_allclose(goal.nominal_position, reference().position(np.deg2rad(QF_DEG)), atol=1e-12)
    summary = result.summary()
    assert set(summary) == {"t018", "goal", "ensemble"}
    assert summary["goal"]["axis_vs_umax_deg"] == goal.angle_deg
    assert summary["ensemble"]["noise"]["variance_N2m2"] == [4.0, 4.0, 4.0]
    assert summary["ensemble"]["noise"]["period_s"] == 1e-4
    again = reproduce_section2(trials=50, seed=0)
    np.testing.assert_array_equal(again.ensemble.position, result.ensemble.position)
    assert again.goal.angle_deg == goal.angle_deg


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"trials": 1}, "trials"),
        ({"trials": 0}, "trials"),
        ({"times": (0.1805,)}, "control samples"),
        ({"times": (0.5,)}, "control samples"),
    ],
)
def test_bad_requests(kwargs, match):
    with pytest.raises(ds.InvalidInputError, match=match):
        reproduce_section2(**kwargs)


def test_needs_a_three_joint_arm():
    with pytest.raises(ds.InvalidInputError, match="3-joint"):
        reproduce_section2(ur5(), trials=2)
