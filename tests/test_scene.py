"""The MuJoCo bat and ball against the fast evaluator on one noise-free swing."""

from __future__ import annotations

import mujoco
import numpy as np

import dynshape as ds
from arms import Q0_FIG3_DEG, QF_DEG, reference
from dynshape.analysis.hitting import bat_and_ball, bat_frames, evaluate_hits
from dynshape.experiments.scene import BALL_BODY, add_bat_and_ball
from dynshape.nominal import nominal_torque
from dynshape.simulation.plant import TASK_SITE, build_model, build_spec


def test_mujoco_contact_matches_the_fast_evaluator_on_a_swing():
    arm = reference()
    q_hit = np.deg2rad(QF_DEG)
    target = arm.position(q_hit)
    qd_hit = np.linalg.pinv(arm.jacobian(q_hit)) @ np.array([2.0, 0.0])
    swing = ds.QuinticTrajectory.from_boundary(np.deg2rad(Q0_FIG3_DEG), q_hit, 0.3, qdf=qd_hit)
    nt = nominal_torque(arm, swing)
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
