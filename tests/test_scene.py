"""The MuJoCo bat and ball against the fast evaluator on noise-free swings (planar and 3-D)."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pytest

import dynshape as ds
from arms import Q0_FIG3_DEG, QF_DEG, reference
from dynshape.analysis.bat import bat_and_ball, bat_frames
from dynshape.analysis.hitting import evaluate_hits
from dynshape.experiments.scene import BALL_BODY, add_bat_and_ball
from dynshape.motion import sample_motion
from dynshape.simulation.plant import TASK_SITE, build_model, build_spec


def test_mujoco_contact_matches_the_fast_evaluator_on_a_swing():
    arm = reference()
    q_hit = np.deg2rad(QF_DEG)
    target = arm.position(q_hit)
    qd_hit = np.linalg.pinv(arm.jacobian(q_hit)) @ np.array([2.0, 0.0])
    swing = ds.QuinticTrajectory.from_boundary(np.deg2rad(Q0_FIG3_DEG), q_hit, 0.3, qdf=qd_hit)
    nt = sample_motion(arm, swing)
    geo = bat_and_ball(arm, q_hit, [2.0, 0.0], target=target)
    mj = build_model(arm, spec=add_bat_and_ball(build_spec(arm), arm, geo))
    data = mujoco.MjData(mj)
    data.qpos[: arm.n] = nt.q[0]
    mujoco.mj_forward(mj, data)
    np.testing.assert_allclose(data.body(BALL_BODY).xpos[:2], target, atol=1e-12)
    first_contact, q_log, p_log = None, [nt.q[0]], [data.site(TASK_SITE).xpos[:2].copy()]
    for k in range(nt.n_steps + 20):
        data.ctrl[:] = nt.tau_hold[k] if k < nt.n_steps else 0.0
        mujoco.mj_step(mj, data)
        if first_contact is None and data.ncon:
            first_contact = data.time
        q_log.append(data.qpos[: arm.n].copy())
        p_log.append(data.site(TASK_SITE).xpos[:2].copy())
    ball_v = data.qvel[arm.n : arm.n + 2]
    t = np.arange(len(q_log)) * 1e-3
    normal, face = bat_frames(arm, geo, np.array(q_log))
    fast = evaluate_hits(t, np.array(p_log)[None], normal[None], face[None], geo)
    assert fast.hit[0] and first_contact is not None
    # MuJoCo detects contact at the end of the step in which the bat reaches the ball
    assert 0 <= first_contact - fast.contact_time[0] <= 1.0e-3 + 1e-12
    assert abs(fast.contact_time[0] - (0.3 - geo.ball_radius / 2.0)) < 2e-4
    mj_angle = np.arctan2(ball_v[1], ball_v[0])
    assert np.linalg.norm(ball_v) > 2.0  # the ball leaves at least at the bat's speed
    assert abs(np.rad2deg(mj_angle - fast.ball_angle[0])) < 1.0


# -- 3-D: the UR5's square paddle and a sphere, under gravity ----------------------------------------

UR5_Q_HIT = np.array([0.3, -1.2, 1.5, -1.6, -1.57, 0.4])
UR5_VELOCITY = np.array([0.0, 2.0, 0.0])


def _ur5_swing():
    """A quintic to UR5_Q_HIT in 0.3 s ending with qd = J^+ v (no planner), then a 30 ms coast."""
    from arms import ur5
    from dynshape.motion import coast_after

    arm = ur5()
    qd_hit = np.linalg.pinv(arm.jacobian(UR5_Q_HIT)) @ UR5_VELOCITY
    swing = ds.QuinticTrajectory.from_boundary(UR5_Q_HIT - 0.12 * qd_hit, UR5_Q_HIT, 0.3, qdf=qd_hit)
    return arm, coast_after(sample_motion(arm, swing), window=0.03)


def _mujoco_replay(arm, nt, geo, *, timestep, contact_timeconst):
    """Step the plant with the paddle and ball through ``nt``'s held torques, logging every step.

    Returns (times (S,), q (S, n), task points (S, 3), first contact time, final ball velocity (3,)).
    """
    spec = add_bat_and_ball(build_spec(arm), arm, geo, contact_timeconst=contact_timeconst)
    mj = build_model(arm, spec=spec, timestep=timestep)
    data = mujoco.MjData(mj)
    data.qpos[: arm.n] = nt.q[0]
    data.qvel[: arm.n] = nt.qd[0]
    mujoco.mj_forward(mj, data)
    np.testing.assert_allclose(data.body(BALL_BODY).xpos, geo.target, atol=1e-12)
    sub = round(nt.control_period / timestep)
    first, q_log, p_log = None, [nt.q[0].copy()], [data.site(TASK_SITE).xpos.copy()]
    for k in range(nt.n_steps):
        data.ctrl[: arm.n] = nt.tau_hold[k]
        for _ in range(sub):
            mujoco.mj_step(mj, data)
            if first is None and data.ncon:
                first = data.time
            q_log.append(data.qpos[: arm.n].copy())
            p_log.append(data.site(TASK_SITE).xpos.copy())
    t = np.arange(len(q_log)) * timestep
    return t, np.array(q_log), np.array(p_log), first, data.qvel[arm.n : arm.n + 3].copy()


def _angle(a, b):
    return np.rad2deg(np.arctan2(np.linalg.norm(np.cross(a, b)), a @ b))


def test_ur5_paddle_hit_in_mujoco_leaves_along_the_normal_as_the_fast_evaluator_says():
    arm, nt = _ur5_swing()
    geo = bat_and_ball(arm, UR5_Q_HIT, UR5_VELOCITY, target=arm.position(UR5_Q_HIT))
    t, q, p, first, ball_v = _mujoco_replay(arm, nt, geo, timestep=1e-3, contact_timeconst=2e-3)
    normal, face = bat_frames(arm, geo, q)
    fast = evaluate_hits(t, p[None], normal[None], face[None], geo)
    assert fast.hit[0] and first is not None
    # the face reaches the ball 2.5 mm (r / speed) before the nominal hit; MuJoCo sees it at the step's end
    assert abs(fast.contact_time[0] - (0.3 - geo.ball_radius / 2.0)) < 1e-4
    assert 0 <= first - fast.contact_time[0] <= 1e-3 + 1e-12
    assert np.linalg.norm(ball_v) > 2.0
    assert _angle(fast.ball_direction[0], geo.direction) < 1.0  # the normal turns 0.45 deg in 2.5 ms
    assert _angle(ball_v, fast.ball_direction[0]) < 0.5  # MuJoCo: 0.13 deg
    np.testing.assert_allclose(fast.lateral_offset[0], 0.0, atol=1e-5)


@pytest.mark.parametrize("where", ["edge", "side edge", "corner"])
def test_ur5_paddle_edge_and_corner_hits_agree_with_a_stiff_mujoco_contact(where):
    arm, nt = _ur5_swing()
    geo = bat_and_ball(arm, UR5_Q_HIT, UR5_VELOCITY, target=arm.position(UR5_Q_HIT))
    normal, face = bat_frames(arm, geo, UR5_Q_HIT[None])
    side = np.cross(normal[0], face[0])
    reach = geo.bat_width / 2
    shift = {"edge": (reach + 0.6 * geo.ball_radius) * face[0],
             "side edge": -(reach + 0.6 * geo.ball_radius) * side,
             "corner": (reach + 0.5 * geo.ball_radius) * (face[0] + side)}[where]
    geo = replace(geo, target=geo.target + shift)  # the ball off the paddle's centre
    # a stiff contact (0.2 ms) approaches the impulse model; the default 2 ms one turns the normal
    # by ~6-8 deg while the edge slides along the ball
    t, q, p, first, ball_v = _mujoco_replay(arm, nt, geo, timestep=1e-4, contact_timeconst=2e-4)
    n_all, f_all = bat_frames(arm, geo, q)
    fast = evaluate_hits(t, p[None], n_all[None], f_all[None], geo)
    assert fast.hit[0] and first is not None
    assert 0 <= first - fast.contact_time[0] <= 1e-4 + 1e-12
    assert _angle(fast.ball_direction[0], geo.direction) > 30.0  # clearly off the normal
    assert _angle(ball_v, fast.ball_direction[0]) < 2.5


def test_ur5_ball_just_off_the_corner_is_missed_by_both():
    arm, nt = _ur5_swing()
    geo = bat_and_ball(arm, UR5_Q_HIT, UR5_VELOCITY, target=arm.position(UR5_Q_HIT))
    normal, face = bat_frames(arm, geo, UR5_Q_HIT[None])
    diagonal = face[0] + np.cross(normal[0], face[0])
    geo = replace(geo, target=geo.target + (geo.bat_width / 2 + 0.75 * geo.ball_radius) * diagonal)
    t, q, p, first, ball_v = _mujoco_replay(arm, nt, geo, timestep=1e-3, contact_timeconst=2e-3)
    n_all, f_all = bat_frames(arm, geo, q)
    fast = evaluate_hits(t, p[None], n_all[None], f_all[None], geo)
    assert not fast.hit[0] and first is None and np.linalg.norm(ball_v) == 0.0
