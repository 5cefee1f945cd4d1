"""The fast hit evaluator against closed-form sweeps of a bat past a ball."""

from __future__ import annotations

import numpy as np
import pytest

import dynshape as ds
from arms import QF_DEG, TARGET, reference
from dynshape.analysis.hitting import BatBall, bat_and_ball, bat_frames, evaluate_hits

R, W, TH = 0.005, 0.024, 0.002


def _geometry() -> BatBall:
    return BatBall(
        target=TARGET.copy(), direction=np.array([1.0, 0.0]), ball_radius=R, bat_width=W,
        bat_thickness=TH, normal_local=np.array([1.0, 0, 0]), axis_local=np.array([0, 1.0, 0]),
    )


def _straight_sweeps(offsets, *, speed=2.0, dt=1e-3):
    """Bats translating along +x at ``speed``, face normal +x, shifted sideways by ``offsets``."""
    t = np.arange(0.0, 0.1, dt)
    pos = np.zeros((len(offsets), len(t), 2))
    pos[:, :, 0] = speed * t
    pos[:, :, 1] = TARGET[1] + np.asarray(offsets)[:, None]
    normal = np.zeros_like(pos)
    normal[..., 0] = 1.0
    face = np.zeros_like(pos)
    face[..., 1] = 1.0
    return t, pos, normal, face


def test_face_hits_leave_along_the_normal_at_the_closed_form_time():
    t, pos, nrm, face = _straight_sweeps([0.0, 0.011, -0.0119])
    out = evaluate_hits(t, pos, nrm, face, _geometry())
    assert out.hit.all() and out.hits == 3 and out.hit_rate == 1.0
    np.testing.assert_allclose(out.contact_time, (TARGET[0] - R) / 2.0, atol=1e-12)
    np.testing.assert_allclose(out.ball_angle, 0.0, atol=1e-12)
    np.testing.assert_allclose(out.pass_time, TARGET[0] / 2.0, atol=1e-12)
    np.testing.assert_allclose(out.lateral_offset, [0.0, -0.011, 0.0119], atol=1e-12)


@pytest.mark.parametrize("offset", [0.0125, 0.014, 0.0168])
def test_edge_hits_between_samples_are_found(offset):
    # The corner touches the ball only between samples when the bat moves 10 mm per sample.
    t, pos, nrm, face = _straight_sweeps([offset], speed=10.0)
    out = evaluate_hits(t, pos, nrm, face, _geometry())
    assert out.hit[0]
    gap = offset - W / 2
    x_contact = TARGET[0] - np.sqrt(R**2 - gap**2)  # corner (x, W/2) meets the circle
    np.testing.assert_allclose(out.contact_time[0], x_contact / 10.0, atol=1e-12)
    # the ball leaves from the corner towards its centre: sideways and forward
    expected = np.arctan2(-gap, np.sqrt(R**2 - gap**2))
    np.testing.assert_allclose(out.ball_angle[0], expected, atol=1e-9)


def test_a_bat_wide_of_the_ball_misses():
    t, pos, nrm, face = _straight_sweeps([W / 2 + R + 1e-4, -(W / 2 + R + 1e-3)])
    out = evaluate_hits(t, pos, nrm, face, _geometry())
    assert not out.hit.any() and np.isnan(out.ball_angle).all()
    np.testing.assert_allclose(out.trigger_time, out.pass_time)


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


def test_bad_geometry_input():
    arm = reference()
    with pytest.raises(ds.InvalidInputError, match="non-zero"):
        bat_and_ball(arm, np.zeros(3), [0.0, 0.0], target=TARGET)
    with pytest.raises(ds.InvalidInputError, match="position"):
        z = np.zeros((2, 4, 2))
        evaluate_hits(np.arange(3.0), z, z, z, _geometry())


def test_closed_form_bat_frames_equal_pinocchio(monkeypatch):
    import dynshape.analysis.hitting as hitting

    arm = reference()
    q_hit = np.deg2rad(QF_DEG)
    geo = bat_and_ball(arm, q_hit, [2.0, 1.0], target=TARGET)
    qs = np.random.default_rng(1).uniform(-2, 2, (4, 30, 3))
    assert hitting._turns_in_plane(arm)
    fast = bat_frames(arm, geo, qs)
    monkeypatch.setattr(hitting, "_turns_in_plane", lambda arm: False)  # force the general path
    slow = bat_frames(arm, geo, qs)
    np.testing.assert_allclose(fast[0], slow[0], atol=1e-12)
    np.testing.assert_allclose(fast[1], slow[1], atol=1e-12)
