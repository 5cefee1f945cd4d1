"""The fast hit evaluator against closed-form sweeps of a bat past a ball."""

from __future__ import annotations

import numpy as np
import pytest

import dynshape as ds
from arms import TARGET
from dynshape.analysis.hitting import BatBall, evaluate_hits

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


def test_bad_evaluator_input():
    with pytest.raises(ds.InvalidInputError, match="position"):
        z = np.zeros((2, 4, 2))
        evaluate_hits(np.arange(3.0), z, z, z, _geometry())


# -- 3-D: the square paddle and the sphere -----------------------------------------------------

TARGET3 = np.array([0.1, 0.45, 0.2])


def _paddle() -> BatBall:
    """Normal +x, face axis +y, side axis (normal x face) +z."""
    return BatBall(
        target=TARGET3.copy(), direction=np.array([1.0, 0.0, 0.0]), ball_radius=R, bat_width=W,
        bat_thickness=TH, normal_local=np.array([1.0, 0, 0]), axis_local=np.array([0, 1.0, 0]),
    )


def _paddle_sweeps(offsets, *, speed=2.0, dt=1e-3, along=0):
    """Paddles translating along world axis ``along`` at ``speed``, normal +x, face +y, shifted by
    ``offsets`` (B, 3) from the ball's line; the paddle centre starts 0.1 m before the ball."""
    t = np.arange(0.0, 0.1, dt)
    shifted = TARGET3 + np.asarray(offsets, dtype=float)[:, None, :]
    pos = np.broadcast_to(shifted, (len(offsets), len(t), 3)).copy()
    pos[:, :, along] += speed * t - 0.1
    normal = np.zeros_like(pos)
    normal[..., 0] = 1.0
    face = np.zeros_like(pos)
    face[..., 1] = 1.0
    return t, pos, normal, face


def test_paddle_face_hits_head_on_at_the_closed_form_time():
    offsets = [[0, 0, 0], [0, 0.011, -0.011], [0, -0.0119, 0.0119]]
    t, pos, nrm, face = _paddle_sweeps(offsets)
    out = evaluate_hits(t, pos, nrm, face, _paddle())
    assert out.hit.all() and out.ball_direction.shape == (3, 3) and out.lateral_offset.shape == (3, 2)
    np.testing.assert_allclose(out.contact_time, (0.1 - R) / 2.0, atol=1e-12)
    np.testing.assert_allclose(out.ball_direction, np.tile([1.0, 0, 0], (3, 1)), atol=1e-12)
    np.testing.assert_allclose(out.ball_angle, 0.0, atol=1e-7)
    np.testing.assert_allclose(out.pass_time, 0.1 / 2.0, atol=1e-12)
    np.testing.assert_allclose(out.lateral_offset, -np.asarray(offsets)[:, 1:], atol=1e-12)


@pytest.mark.parametrize("gap", [(5e-4, 0.0), (0.0, 3e-3), (2e-3, 3e-3), (-4e-3, -1e-3)])
def test_paddle_edge_and_corner_hits_leave_from_the_nearest_point(gap):
    # 10 mm per sample: the edge or corner touches the ball only between samples.
    g = np.array(gap)
    offsets = np.sign(g + 1e-12) * (W / 2 + np.abs(g)) * (g != 0)  # gap 0: centred on that axis
    t, pos, nrm, face = _paddle_sweeps([[0.0, *offsets]], speed=10.0)
    out = evaluate_hits(t, pos, nrm, face, _paddle())
    assert out.hit[0]
    across = np.sqrt(R**2 - g @ g)
    np.testing.assert_allclose(out.contact_time[0], (0.1 - across) / 10.0, atol=1e-12)
    # from the edge or corner to the ball centre: forward and away from the paddle
    np.testing.assert_allclose(out.ball_direction[0], np.array([across, *-g]) / R, atol=1e-12)
    np.testing.assert_allclose(out.ball_angle[0], np.arctan2(np.linalg.norm(g), across), atol=1e-9)


def test_paddle_side_face_pushes_the_ball_along_the_face():
    # moving edge-on along +y with the ball in the paddle's thickness: the side face touches it, a
    # contact (not from behind) that sends the ball along the face, never a success (docs/design.md §8)
    t, pos, nrm, face = _paddle_sweeps([[TH / 2, 0.0, 0.0]], speed=2.0, along=1)
    out = evaluate_hits(t, pos, nrm, face, _paddle())
    assert out.hit[0] and not out.foul[0] and not out.success(np.deg2rad(10.0))[0]
    np.testing.assert_allclose(out.contact_time[0], (0.1 - W / 2 - R) / 2.0, atol=1e-12)
    np.testing.assert_allclose(out.ball_direction[0], [0.0, 1.0, 0.0], atol=1e-12)
    assert np.isnan(out.pass_time[0])  # the face never crosses the ball's centre plane


def test_paddle_misses_just_outside_the_grown_box():
    corner = (W / 2 + 0.75 * R)  # inside the bounding box, but 1.06 R from the corner
    offsets = [[0, W / 2 + R + 1e-5, 0], [0, 0, -(W / 2 + R + 1e-5)], [0, corner, corner],
               [0.001 - R - 1e-5, 0, 0]]  # the last one stops 10 um short of the ball (t ends at 0.099 s)
    t, pos, nrm, face = _paddle_sweeps(offsets, speed=1.0)
    out = evaluate_hits(t, pos, nrm, face, _paddle())
    assert not out.hit.any() and np.isnan(out.ball_direction).all() and np.isnan(out.ball_angle).all()
    # a touching corner (0.99 R) is found
    inside = W / 2 + 0.7 * R
    t, pos, nrm, face = _paddle_sweeps([[0, inside, inside]], speed=2.0)
    assert evaluate_hits(t, pos, nrm, face, _paddle()).hit[0]


def test_paddle_segment_starting_inside_is_a_foul():
    # ball centre inside the plate itself, and inside a grown front corner, at the first sample:
    # a swing that starts on the ball is no hit (docs/design.md §8)
    t, pos, nrm, face = _paddle_sweeps([[0.1 - TH / 2, 0, 0], [0.1 - 0.5 * R, W / 2 + 0.3 * R, 0]])
    out = evaluate_hits(t, pos, nrm, face, _paddle())
    assert not out.hit.any() and out.foul.all()
    assert np.isnan(out.contact_time).all() and np.isnan(out.ball_angle).all()


def _planar_motions(rng, b=400, k=80):
    """Random planar bats (B, K, 2) turning and moving past the ball at TARGET."""
    t = np.arange(k) * 1e-3
    start = TARGET + np.column_stack([rng.uniform(-0.12, -0.08, b), rng.uniform(-0.03, 0.03, b)])
    vel = np.column_stack([rng.uniform(1.0, 3.0, b), rng.uniform(-0.5, 0.5, b)])
    pos = start[:, None] + vel[:, None] * t[None, :, None]
    angle = rng.uniform(-0.4, 0.4, b)[:, None] + rng.uniform(-8, 8, b)[:, None] * t[None]
    normal = np.stack([np.cos(angle), np.sin(angle)], axis=-1)
    face = np.stack([-np.sin(angle), np.cos(angle)], axis=-1)  # z x normal, as bat_and_ball's
    return t, pos, normal, face


def test_paddle_in_a_plane_agrees_with_the_planar_evaluator():
    t, pos, nrm, face = _planar_motions(np.random.default_rng(3))
    planar = evaluate_hits(t, pos, nrm, face, _geometry())
    embed = lambda a: np.concatenate([a, np.zeros((*a.shape[:2], 1))], axis=-1)  # noqa: E731
    geo3 = BatBall(target=np.r_[TARGET, 0.0], direction=np.array([1.0, 0, 0]), ball_radius=R, bat_width=W,
                   bat_thickness=TH, normal_local=np.array([1.0, 0, 0]), axis_local=np.array([0, 1.0, 0]))
    spatial = evaluate_hits(t, embed(pos), embed(nrm), embed(face), geo3)
    assert 50 < planar.hits < 350  # a mix of face, edge and corner hits and misses
    assert np.count_nonzero(planar.hit & (np.abs(planar.lateral_offset) > W / 2)) > 5  # edge hits
    np.testing.assert_array_equal(spatial.hit, planar.hit)
    np.testing.assert_allclose(spatial.contact_time, planar.contact_time, atol=1e-12)
    np.testing.assert_allclose(spatial.ball_direction[:, :2], planar.ball_direction, atol=1e-12)
    np.testing.assert_allclose(spatial.ball_direction[planar.hit, 2], 0.0, atol=0)
    np.testing.assert_allclose(spatial.ball_angle, np.abs(planar.ball_angle), atol=1e-12)
    np.testing.assert_allclose(spatial.lateral_offset[:, 0], planar.lateral_offset, atol=1e-12)
    np.testing.assert_allclose(spatial.pass_time, planar.pass_time, atol=1e-12)


def test_bad_3d_evaluator_input():
    with pytest.raises(ds.InvalidInputError, match="position"):
        z = np.zeros((2, 4, 2))
        evaluate_hits(np.arange(4.0), z, z, z, _paddle())
