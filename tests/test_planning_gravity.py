"""Settings sized from the arm, and phase 2 and braking under gravity (docs/design.md §7)."""

from __future__ import annotations

import time

import mujoco
import numpy as np
import pytest

import dynshape as ds
from arms import TARGET, reference, reference_vertical, ur5
from dynshape.dynamics import Dynamics
from dynshape.errors import InvalidInputError
from dynshape.paper import BRAKE_DAMPING, PATH_DAMPING
from dynshape.planning import DEFAULT_SETTINGS, PlannerSettings, braking_motion, reference_path
from dynshape.planning.braking import brake_torque
from dynshape.planning.ik import project_to_target
from dynshape.planning.settings import REFERENCE_INERTIA_MAXIMA
from dynshape.simulation.plant import build_model

#: A UR5 pose near the middle of its workspace (not singular), and a target it is moved onto.
UR5_GUESS = np.array([0.0, -1.2, 1.5, -1.8, -1.57, 0.0])
UR5_TARGET = np.array([0.4, 0.2, 0.4])


@pytest.fixture(scope="module")
def ur5_on_target():
    return project_to_target(ur5(), UR5_GUESS, UR5_TARGET)


# -- settings --------------------------------------------------------------------------------------
def test_for_arm_gives_the_papers_settings_on_the_reference_arm():
    assert PlannerSettings.for_arm(reference()) == DEFAULT_SETTINGS
    assert PlannerSettings.for_arm(reference_vertical()) == DEFAULT_SETTINGS


def test_for_arm_sizes_the_damping_per_joint_from_the_inertia():
    arm = ur5()
    s = PlannerSettings.for_arm(arm, runs=3)
    assert s.runs == 3 and len(s.path_damping) == len(s.brake_damping) == 6
    mmax = arm.mass_matrix_diagonal_maxima()
    like = (0, 0, 1, 1, 2, 2)  # shoulder, shoulder, elbow, elbow, wrist, wrist
    rate = np.array(BRAKE_DAMPING) / np.array(REFERENCE_INERTIA_MAXIMA)
    np.testing.assert_allclose(s.brake_damping, rate[list(like)] * mmax, rtol=5e-3)
    assert s.path_damping[:4] == (0.0,) * 4 and min(s.path_damping[4:]) > 0  # C_p on the wrist only
    assert PATH_DAMPING[:2] == (0.0, 0.0)
    _, reach = arm.reach()
    assert s.max_distance == pytest.approx(0.7 * reach, rel=5e-3)


def test_settings_of_another_arm_are_refused_naming_the_setting():
    arm = ur5()
    with pytest.raises(InvalidInputError, match=r"`path_damping` has 3 values, the arm has 6 joints; "
                                                r"use PlannerSettings\.for_arm\(arm\)"):
        ds.plan_hit(arm, UR5_TARGET, (0.0, 1.5, 0.0), settings=DEFAULT_SETTINGS)
    with pytest.raises(InvalidInputError, match="path_damping"):
        reference_path(arm, UR5_GUESS, (0.0, 1.5, 0.0))  # the paper's three-joint default
    with pytest.raises(InvalidInputError, match="brake_damping"):
        braking_motion(arm, UR5_GUESS, np.zeros(6))
    bad = PlannerSettings.for_arm(arm, brake_damping=(1.0,) * 5)
    with pytest.raises(InvalidInputError, match="`brake_damping` has 5 values"):
        bad.check(arm)


# -- gravity compensation ----------------------------------------------------------------------------
@pytest.mark.parametrize("make", [reference_vertical, ur5], ids=["vertical", "ur5"])
def test_brake_torque_at_rest_is_mujocos_gravity_bias(make):
    """At zero velocity the brake holds exactly g(q): Pinocchio's, checked against MuJoCo's."""
    arm = make()
    model = build_model(arm)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(3)
    dyn = Dynamics(arm)
    for _ in range(5):
        q = rng.uniform(np.maximum(arm.lower_limits, -np.pi), np.minimum(arm.upper_limits, np.pi))
        data.qpos[:], data.qvel[:] = q, 0.0
        mujoco.mj_forward(model, data)
        tau = brake_torque(dyn, q, np.zeros(arm.n), np.ones(arm.n), np.full(arm.n, np.inf))
        np.testing.assert_allclose(tau, data.qfrc_bias, atol=1e-10)
        np.testing.assert_allclose(tau, arm.gravity_torque(q), atol=1e-12)


def test_braking_holds_a_slow_arm_where_it_is(ur5_on_target):
    """Nudged (2 mm/s at the tool) at a non-singular pose, the compensated brake stops it in place
    (a pure damper lets the arm sink at about g / C_b: the UR5 ended at 0.073 m/s)."""
    arm = ur5()
    q = ur5_on_target
    qd = np.linalg.pinv(arm.jacobian(q)) @ np.array([0.0, 0.0, 2e-3])
    s = PlannerSettings.for_arm(arm)
    b = braking_motion(arm, q, qd, damping=s.brake_damping)
    assert b.t[-1] - b.t[0] < 0.05
    assert np.abs(b.q[-1] - q).max() < 1e-4
    c_b = np.array(s.brake_damping)
    np.testing.assert_allclose(b.tau[-1] + c_b * b.qd[-1], arm.gravity_torque(b.q[-1]), atol=1e-9)


@pytest.mark.parametrize("make", [reference_vertical, ur5], ids=["vertical", "ur5"])
def test_braking_under_gravity_stops_within_the_limits(make, ur5_on_target):
    arm = make()
    if arm.n == 3:
        q = np.deg2rad([17.9, 89.7, -9.1])
        v = np.array([2.0, 0.0])
    else:
        q, v = ur5_on_target, np.array([0.0, 2.0, 0.0])
    qd = np.linalg.pinv(arm.jacobian(q)) @ v
    s = PlannerSettings.for_arm(arm)
    b = braking_motion(arm, q, qd, damping=s.brake_damping, speed_tol=s.stop_speed)
    assert np.linalg.norm(arm.jacobian(b.q[-1]) @ b.qd[-1]) < s.stop_speed
    assert 0.005 < b.t[-1] < 0.5
    limits = arm.torque_limits * (1 + 1e-12)
    assert np.all(np.abs(b.tau) <= limits) and np.all(np.abs(b.tau_hold) <= limits)
    assert np.isclose(np.abs(b.tau).max(axis=0) / arm.torque_limits, 1.0).any()  # it saturates
    c_b = np.array(s.brake_damping)
    np.testing.assert_allclose(b.tau[-1] + c_b * b.qd[-1], arm.gravity_torque(b.q[-1]), atol=1e-9)


def test_braking_without_gravity_is_still_the_papers_damper():
    arm = reference()
    q = np.deg2rad([64.34, 70.35, -95.07])
    qd = np.linalg.pinv(arm.jacobian(q)) @ np.array([2.0, 0.0])
    b = braking_motion(arm, q, qd)
    np.testing.assert_array_equal(b.tau, np.clip(-np.array(BRAKE_DAMPING) * b.qd, -arm.torque_limits,
                                                 arm.torque_limits))


# -- phase 2 --------------------------------------------------------------------------------------
def test_phase2_under_gravity_terminates_with_a_reason(ur5_on_target):
    arm = reference_vertical()
    q_hit = np.deg2rad([17.9, 89.7, -9.1])
    path = reference_path(arm, project_to_target(arm, q_hit, TARGET), (1.5, 0.0))
    assert path.stop_reason == "distance" and not path.saturated and 0 < path.peak_torque_ratio < 1
    # held up by g(q): without it the path would fall away from p_h under ~30 N m on joint 1
    assert np.linalg.norm(path.p[-1] - TARGET) == pytest.approx(0.42, abs=1e-6)
    short = reference_path(arm, project_to_target(arm, q_hit, TARGET), (1.5, 0.0), max_time=0.5)
    assert short.stop_reason == "time" and short.t[-1] == pytest.approx(0.5)

    u = ur5()
    s = PlannerSettings.for_arm(u)
    clock = time.perf_counter()
    path = reference_path(u, ur5_on_target, (0.0, 1.5, 0.0), damping=s.path_damping,
                          max_distance=s.max_distance)
    assert time.perf_counter() - clock < 5.0  # ~0.3 s warm
    assert path.stop_reason in ("distance", "stall", "time") or path.stop_reason.startswith("joint limit")
    assert path.length > 0.1 and path.peak_torque_ratio < 1


def test_vertical_arm_plans_and_brakes_to_rest():
    arm = reference_vertical()
    velocity = 1.5 * np.array([np.cos(np.deg2rad(-45.0)), np.sin(np.deg2rad(-45.0))])
    plan = ds.plan_hit(arm, (0.3, 0.3), velocity)
    check = plan.verify(arm)
    assert check.ok, str(check)
    assert np.linalg.norm(arm.jacobian(plan.q[-1]) @ plan.qd[-1]) < DEFAULT_SETTINGS.stop_speed
    assert plan.peak_torque_ratio.max() <= 1.0 + 1e-9
