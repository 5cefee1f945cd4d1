"""The bat and the ball: their sizes, where the bat sits on the arm and how it turns with it."""

from __future__ import annotations

import numpy as np
import pytest

import dynshape as ds
from arms import QF_DEG, TARGET, reference
from dynshape import paper
from dynshape.analysis.bat import BatBall, BatSize, bat_and_ball, bat_frames, plan_bat

R, W, TH = 0.005, 0.024, 0.002
TARGET3 = np.array([0.1, 0.45, 0.2])


def _paddle() -> BatBall:
    """Normal +x, face axis +y, side axis (normal x face) +z."""
    return BatBall(
        target=TARGET3.copy(), direction=np.array([1.0, 0.0, 0.0]), ball_radius=R, bat_width=W,
        bat_thickness=TH, normal_local=np.array([1.0, 0, 0]), axis_local=np.array([0, 1.0, 0]),
    )


def test_reference_bat_faces_the_hitting_direction_at_the_hit():
    arm = reference()
    q_hit = np.deg2rad(QF_DEG)
    geo = bat_and_ball(arm, q_hit, [2.0, 0.0], target=TARGET)
    normal, face = bat_frames(arm, geo, q_hit[None, :])
    np.testing.assert_allclose(normal[0], [1.0, 0.0], atol=1e-12)
    assert abs(face[0] @ normal[0]) < 1e-12
    # rigid on link 3: rotating the last joint by 10 degrees turns the normal by 10 degrees
    q2 = q_hit + np.deg2rad([0, 0, 10.0])
    n2, _ = bat_frames(arm, geo, q2[None, :])
    assert np.isclose(np.rad2deg(np.arctan2(n2[0, 1], n2[0, 0])), 10.0)


def test_closed_form_bat_frames_equal_pinocchio(monkeypatch):
    import dynshape.analysis.bat as bat

    arm = reference()
    q_hit = np.deg2rad(QF_DEG)
    geo = bat_and_ball(arm, q_hit, [2.0, 1.0], target=TARGET)
    qs = np.random.default_rng(1).uniform(-2, 2, (4, 30, 3))
    assert bat._turns_in_plane(arm)
    fast = bat_frames(arm, geo, qs)
    monkeypatch.setattr(bat, "_turns_in_plane", lambda arm: False)  # force the general path
    slow = bat_frames(arm, geo, qs)
    np.testing.assert_allclose(fast[0], slow[0], atol=1e-12)
    np.testing.assert_allclose(fast[1], slow[1], atol=1e-12)


def test_ur5_paddle_faces_the_hitting_direction_and_turns_with_the_tool():
    from arms import ur5

    arm = ur5()
    q_hit = np.array([0.3, -1.2, 1.5, -1.6, -1.57, 0.4])
    u = np.array([0.0, 2.0, 1.0])
    geo = bat_and_ball(arm, q_hit, u, target=arm.position(q_hit))
    assert geo.dim == 3 and geo.target.shape == (3,)
    normal, face = bat_frames(arm, geo, q_hit[None])
    np.testing.assert_allclose(normal[0], u / np.linalg.norm(u), atol=1e-12)
    assert abs(face[0] @ normal[0]) < 1e-12 and np.isclose(np.linalg.norm(face[0]), 1.0)
    # the face axis is the tool axis most orthogonal to u_t, projected into the face plane
    rot = arm.rotation(q_hit)
    pick = np.argmin(np.abs(rot.T @ normal[0]))
    projected = rot[:, pick] - (rot[:, pick] @ normal[0]) * normal[0]
    np.testing.assert_allclose(face[0], projected / np.linalg.norm(projected), atol=1e-12)
    # rigid on the tool, at any configuration (batched chain kinematics against Pinocchio)
    qs = np.random.default_rng(2).uniform(-3, 3, (5, 7, 6))
    n_all, f_all = bat_frames(arm, geo, qs)
    assert n_all.shape == f_all.shape == (5, 7, 3)
    for q, n_q, f_q in zip(qs.reshape(-1, 6), n_all.reshape(-1, 3), f_all.reshape(-1, 3)):
        rot = arm.rotation(q)
        np.testing.assert_allclose(n_q, rot @ geo.normal_local, atol=1e-12)
        np.testing.assert_allclose(f_q, rot @ geo.axis_local, atol=1e-12)


def test_sizes_default_to_the_papers_and_come_as_one_value_or_one_by_one():
    arm = reference()
    q_hit = np.deg2rad(QF_DEG)
    geo = bat_and_ball(arm, q_hit, [2.0, 0.0], target=TARGET)
    assert geo.size == BatSize() == BatSize(paper.BAT_WIDTH, paper.BALL_DIAMETER, paper.PADDLE_THICKNESS)
    assert geo.ball_radius == paper.BALL_DIAMETER / 2 and geo.bat_width == paper.BAT_WIDTH
    size = BatSize(bat_width=0.03, ball_diameter=0.02)
    by_value = bat_and_ball(arm, q_hit, [2.0, 0.0], target=TARGET, size=size)
    one_by_one = bat_and_ball(arm, q_hit, [2.0, 0.0], target=TARGET, bat_width=0.03, ball_diameter=0.02)
    assert by_value.size == one_by_one.size == size
    assert (by_value.ball_radius, by_value.bat_width) == (0.01, 0.03)
    np.testing.assert_array_equal(by_value.normal_local, geo.normal_local)


def test_plan_bat_is_the_plans_bat():
    arm = reference()
    plan = ds.plan_hit(arm, TARGET, [2.0, 0.0])
    q_hit = plan.q[plan.hit_index]
    bat = plan_bat(arm, q_hit, plan.hit_velocity, plan.target)
    ref = bat_and_ball(arm, q_hit, plan.hit_velocity, target=plan.target)
    for name in ("target", "direction", "normal_local", "axis_local"):
        np.testing.assert_array_equal(getattr(bat, name), getattr(ref, name))
    assert bat.size == BatSize()
    # at the plan's own hit the bat faces the hitting direction
    normal, _ = bat_frames(arm, bat, q_hit[None])
    np.testing.assert_allclose(normal[0], plan.hit_velocity / np.linalg.norm(plan.hit_velocity), atol=1e-12)
    wide = plan_bat(arm, q_hit, plan.hit_velocity, plan.target, BatSize(ball_diameter=0.02))
    assert wide.ball_radius == 0.01


def test_bad_bat_input():
    arm = reference()
    with pytest.raises(ds.InvalidInputError, match="non-zero"):
        bat_and_ball(arm, np.zeros(3), [0.0, 0.0], target=TARGET)
    with pytest.raises(ds.InvalidInputError, match="ball_diameter"):
        BatSize(ball_diameter=-0.01)
    with pytest.raises(ds.InvalidInputError, match="bat_width"):
        bat_and_ball(arm, np.zeros(3), [1.0, 0.0], target=TARGET, bat_width=0.0)
    with pytest.raises(ds.InvalidInputError, match="either `size` or 'bat_width'"):
        bat_and_ball(arm, np.zeros(3), [1.0, 0.0], target=TARGET, size=BatSize(), bat_width=0.03)
    with pytest.raises(ds.InvalidInputError, match="BatSize"):
        bat_and_ball(arm, np.zeros(3), [1.0, 0.0], target=TARGET, size=0.024)


def test_bad_3d_bat_input():
    from arms import ur5

    arm = ur5()
    with pytest.raises(ds.InvalidInputError, match="direction"):
        bat_and_ball(arm, np.zeros(6), [1.0, 0.0], target=TARGET3)
    with pytest.raises(ds.InvalidInputError, match=r"2 \(planar\) or 3"):
        BatBall(target=np.zeros(4), direction=np.zeros(4), ball_radius=R, bat_width=W, bat_thickness=TH,
                normal_local=np.array([1.0, 0, 0]), axis_local=np.array([0, 1.0, 0]))
    with pytest.raises(ds.InvalidInputError, match="task coordinates"):
        bat_frames(reference(), _paddle(), np.zeros(3))
