"""The MuJoCo plant: actuators, brake dampers, sensors, and the relaxed joint check."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import dynshape as ds
from arms import Q0_FIG3_DEG, reference, ur5
from dynshape.simulation.plant import (
    TASK_SENSOR,
    TASK_SITE,
    brake_name,
    build_model,
    build_spec,
    motor_name,
    torque_sensor_name,
)


def _forward(mj, q, qd, ctrl):
    data = mujoco.MjData(mj)
    data.qpos[:], data.qvel[:], data.ctrl[:] = q, qd, ctrl
    mujoco.mj_forward(mj, data)
    return data


def test_default_plant_has_one_motor_per_joint_and_the_sensors():
    arm = reference()
    mj = build_model(arm)
    assert mj.nu == arm.n
    assert [mj.actuator(i).name for i in range(mj.nu)] == [motor_name(j) for j in arm.joint_names]
    assert mj.sensor(TASK_SENSOR).dim[0] == 3
    assert all(mj.sensor(torque_sensor_name(j)).dim[0] == 1 for j in arm.joint_names)
    assert mj.opt.timestep == 1e-3 and mj.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4


def test_sensors_read_the_task_point_and_the_applied_torque():
    arm = reference()
    mj = build_model(arm)
    q, qd, tau = np.deg2rad(Q0_FIG3_DEG), np.array([0.3, -0.2, 1.0]), np.array([500.0, -80.0, 9.0])
    data = _forward(mj, q, qd, tau)
    pos = data.sensordata[mj.sensor(TASK_SENSOR).adr[0] :][:3]
    np.testing.assert_allclose(pos, arm.position_3d(q), atol=1e-12)
    np.testing.assert_allclose(pos, data.site(TASK_SITE).xpos, atol=0)
    # torques beyond the URDF effort are applied unclamped (the noise is a disturbance)
    got = [data.sensordata[mj.sensor(torque_sensor_name(j)).adr[0]] for j in arm.joint_names]
    np.testing.assert_allclose(got, tau, atol=1e-12)
    np.testing.assert_allclose(data.qfrc_actuator, tau, atol=1e-12)


def test_brake_dampers_are_switchable_and_saturate_at_the_torque_limits():
    arm = reference()
    c_b = np.array([500.0, 250.0, 300.0])
    mj = build_model(arm, spec=build_spec(arm, brake_damping=c_b))
    assert mj.nu == 2 * arm.n
    assert [mj.actuator(arm.n + i).name for i in range(arm.n)] == [brake_name(j) for j in arm.joint_names]
    q = np.deg2rad(Q0_FIG3_DEG)
    for qd in (np.array([1e-3, -2e-4, 5e-3]), np.array([3.0, -5.0, 0.01])):
        off = _forward(mj, q, qd, np.zeros(2 * arm.n))
        np.testing.assert_array_equal(off.qfrc_actuator, 0.0)
        on = _forward(mj, q, qd, np.r_[np.zeros(arm.n), np.ones(arm.n)])
        want = -np.clip(c_b * qd, -arm.torque_limits, arm.torque_limits)
        np.testing.assert_allclose(on.qfrc_actuator, want, atol=1e-12)


def test_negative_brake_damping_is_rejected():
    with pytest.raises(ds.InvalidInputError, match="brake_damping"):
        build_spec(reference(), brake_damping=[1.0, -1.0, 0.0])


def test_a_scene_may_add_bodies_after_the_arm():
    arm = reference()
    spec = build_spec(arm)
    ball = spec.worldbody.add_body(name="ball", pos=[0.1, 0.45, 0.0])
    ball.add_freejoint(name="ball_free")
    ball.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.005, 0, 0], mass=0.002)
    mj = build_model(arm, spec=spec)
    assert mj.nv == arm.n + 6


def test_third_party_arm_builds_with_brakes():
    arm = ur5()
    mj = build_model(arm, spec=build_spec(arm, brake_damping=np.ones(arm.n)))
    assert mj.nu == 2 * arm.n and mj.nv == arm.n


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"integrator": "leapfrog"}, "unknown integrator"), ({"timestep": 0.0}, "timestep")],
)
def test_bad_plant_options(kwargs, match):
    with pytest.raises(ds.InvalidInputError, match=match):
        build_model(reference(), **kwargs)
