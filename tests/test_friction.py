"""Joint friction and armature (docs/design.md §8): one smooth law, in the model, Pinocchio's dynamics,
both engines and the linearisation, each checked against something independent (a closed form, finite
differences, the other engine)."""

from __future__ import annotations

import functools

import numpy as np
import pinocchio as pin
import pytest

import dynshape as ds
from arms import XARM7_URDF, example_robot_data_urdf, reference, ur5
from dynshape.analysis.covariance import linearise_steps
from dynshape.dynamics import Dynamics, chain_parameters
from dynshape.dynamics.friction import (
    VELOCITY_SCALE,
    check_friction_step,
    friction_rate,
    joint_friction_derivative,
    joint_friction_torque,
)
from dynshape.dynamics.planar import planar_chain
from dynshape.motion import sample_motion
from dynshape.noise import GaussianWhiteNoise
from dynshape.planning.comparison import fig3_trajectory
from dynshape.simulation import Brake
from dynshape.simulation.mujoco_engine import MujocoEngine
from dynshape.simulation.numba_engine import NumbaEngine
from dynshape.simulation.plant import build_model
from dynshape.trajectory import QuinticTrajectory

TOL = 1e-9  # rad, final joint states (the engines' agreement, issue 23)


def _frictional_reference() -> ds.Arm:
    return reference().with_joint_dynamics(damping=[0.5, 0.3, 0.1], friction=[1.0, 0.6, 0.3],
                                           armature=[0.02, 0.01, 0.005])


def _frictional_ur5() -> ds.Arm:
    return ur5().with_joint_dynamics(damping=[2.0, 2.0, 1.0, 0.5, 0.5, 0.2],
                                     friction=[1.5, 1.5, 1.0, 0.5, 0.5, 0.3],
                                     armature=[0.1, 0.1, 0.05, 0.02, 0.02, 0.02])


@functools.cache
def _xarm7() -> ds.Arm:
    """The xArm7 with its URDF damping and friction, modelled (the default), and a motor armature of
    0.02 kg m^2 per joint (without one its 1e-4 kg m^2 wrist cannot take a 1 ms RK4 step)."""
    urdf = example_robot_data_urdf(XARM7_URDF)
    return ds.Arm(urdf, "link_eef").with_joint_dynamics(armature=np.full(7, 0.02))


def _ur5_swing():
    q0 = np.array([0.2, -1.2, 1.0, -0.8, 0.6, 0.3])
    qf = np.array([0.9, -0.7, 1.6, -1.4, 1.2, -0.4])
    return sample_motion(ur5(), QuinticTrajectory.from_boundary(q0, qf, 0.25))


def _rk4(arm: ds.Arm, q, v, u, h):
    """One classical RK4 step on the Arm's validated forward dynamics (Pinocchio plus the friction)."""
    def f(q, v):
        return v, arm.forward_dynamics(q, v, u)
    k1 = f(q, v)
    k2 = f(q + 0.5 * h * k1[0], v + 0.5 * h * k1[1])
    k3 = f(q + 0.5 * h * k2[0], v + 0.5 * h * k2[1])
    k4 = f(q + h * k3[0], v + h * k3[1])
    return (q + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]),
            v + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]))


# -- the law -----------------------------------------------------------------------------------------
def test_the_law_is_viscous_plus_smooth_coulomb_and_its_derivative_matches_finite_differences():
    v = np.linspace(-1.0, 1.0, 41)
    b, f = np.array(0.7), np.array(1.3)
    tau = joint_friction_torque(v, b, f)
    np.testing.assert_allclose(tau, -0.7 * v - 1.3 * np.tanh(v / 0.1), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(joint_friction_torque(-v, b, f), -tau)  # odd: it opposes the motion
    assert VELOCITY_SCALE == 0.1
    assert abs(joint_friction_torque(0.3, 0.0, 1.0) + 1.0) < 5e-3  # saturated at 3 v_s
    eps = 1e-6
    fd = (joint_friction_torque(v + eps, b, f) - joint_friction_torque(v - eps, b, f)) / (2 * eps)
    np.testing.assert_allclose(joint_friction_derivative(v, b, f), fd, rtol=1e-7, atol=1e-7)
    assert joint_friction_derivative(0.0, b, f) == pytest.approx(-0.7 - 13.0)


def test_the_kernels_branch_free_tanh_is_libms_to_rounding():
    from dynshape.dynamics.lane_math import tanh_array

    x = np.concatenate([np.linspace(-30.0, 30.0, 20001), np.geomspace(1e-300, 1.0, 2000),
                        -np.geomspace(1e-300, 1.0, 2000), [0.0]])
    ref = np.tanh(x)
    rel = np.abs(tanh_array(x) - ref) / np.maximum(np.abs(ref), 1e-300)
    assert rel.max() < 2e-15
    assert tanh_array(np.array([40.0, -1e300]))[0] == 1.0 and tanh_array(np.array([-1e300]))[0] == -1.0


# -- the model and Pinocchio's dynamics ------------------------------------------------------------------
def test_with_joint_dynamics_gives_a_new_arm_and_pinocchio_takes_the_armature_on_m_diagonal():
    plain, arm = ur5(), _frictional_ur5()
    assert not plain.has_joint_dynamics and arm.has_joint_dynamics and arm.urdf_text == plain.urdf_text
    assert not np.any(plain.joint_armature) and not np.any(plain.model.armature)  # the original is untouched
    with pytest.raises(ValueError):
        arm.joint_damping[0] = 1.0  # read-only
    with pytest.raises(ds.InvalidInputError, match="`friction` must be >= 0"):
        plain.with_joint_dynamics(friction=[-1, 0, 0, 0, 0, 0])
    rng = np.random.default_rng(3)
    q, qd, qdd = rng.uniform(-2, 2, 6), rng.uniform(-2, 2, 6), rng.uniform(-5, 5, 6)
    np.testing.assert_allclose(arm.mass_matrix(q) - plain.mass_matrix(q), np.diag(arm.joint_armature),
                               rtol=0, atol=1e-14)
    expect = plain.inverse_dynamics(q, qd, qdd) + arm.joint_armature * qdd + arm.joint_damping * qd \
        + arm.joint_friction * np.tanh(qd / 0.1)
    np.testing.assert_allclose(arm.inverse_dynamics(q, qd, qdd), expect, rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(arm.forward_dynamics(q, qd, arm.inverse_dynamics(q, qd, qdd)), qdd, rtol=0,
                               atol=1e-10)
    # Pinocchio 4's armature in ABA and its derivatives, against central differences of ABA itself
    model, data = arm.model, arm.model.createData()
    tau = rng.uniform(-10, 10, 6)
    d_q, d_v, d_tau = (np.array(x) for x in pin.computeABADerivatives(model, data, q, qd, tau))
    np.testing.assert_allclose(d_tau, np.linalg.inv(arm.mass_matrix(q)), rtol=1e-10, atol=1e-10)
    eps, cols_q, cols_v = 1e-6, [], []
    for i in range(6):
        e = np.eye(6)[i] * eps
        cols_q.append((pin.aba(model, data, q + e, qd, tau) - pin.aba(model, data, q - e, qd, tau)) / 2 / eps)
        cols_v.append((pin.aba(model, data, q, qd + e, tau) - pin.aba(model, data, q, qd - e, tau)) / 2 / eps)
    np.testing.assert_allclose(d_q, np.array(cols_q).T, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(d_v, np.array(cols_v).T, rtol=1e-6, atol=1e-6)
    # the planner's Dynamics (Pinocchio path) with the friction's slope in dq''/dq'
    dyn = Dynamics(arm, compiled=False)
    _, dv, _ = dyn.forward_dynamics_derivatives(q, qd, tau)
    fd = np.array([(arm.forward_dynamics(q, qd + np.eye(6)[i] * eps, tau)
                    - arm.forward_dynamics(q, qd - np.eye(6)[i] * eps, tau)) / (2 * eps) for i in range(6)]).T
    np.testing.assert_allclose(dv, fd, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("make", [_frictional_reference, _frictional_ur5], ids=["planar", "chain"])
def test_the_compiled_dynamics_carry_the_friction_and_armature_as_pinocchio_does(make):
    arm = make()
    dyn, ref = Dynamics(arm), Dynamics(arm, compiled=False)
    if arm.n == 3:
        assert planar_chain(arm) is not None and dyn.planar is not None  # its own check against Pinocchio
    else:
        assert dyn.compiled and chain_parameters(arm).has_drive
    rng = np.random.default_rng(5)
    q, qd, qdd = (rng.uniform(-2, 2, (8, arm.n)) for _ in range(3))
    np.testing.assert_allclose(dyn.mass_matrix(q), np.array([ref.mass_matrix(r) for r in q]), rtol=1e-12,
                               atol=1e-12)
    tau = dyn.inverse_dynamics(q, qd, qdd)
    np.testing.assert_allclose(tau, np.array([arm.inverse_dynamics(*x) for x in zip(q, qd, qdd)]),
                               rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(dyn.forward_dynamics(q, qd, tau), qdd, rtol=1e-8, atol=1e-8)


# -- the engines -------------------------------------------------------------------------------------------
def _compare(fast, plant):
    np.testing.assert_allclose(fast.q[:, -1], plant.q[:, -1], rtol=0, atol=TOL)
    np.testing.assert_allclose(fast.q, plant.q, rtol=0, atol=TOL)
    np.testing.assert_allclose(fast.qd, plant.qd, rtol=0, atol=1e-7)
    np.testing.assert_allclose(fast.torque, plant.torque, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("path", ["planar", "general"])
def test_reference_arm_with_friction_and_armature_agrees_with_mujoco_with_braking(path):
    arm = _frictional_reference()
    nom = sample_motion(reference(), fig3_trajectory())  # planned without: the friction is a mismatch here
    w = GaussianWhiteNoise([4.0, 4.0, 4.0]).sample_trials(2, nom.n_steps, 1e-3, trials=4)
    brake, times = Brake.for_arm(arm), np.array([np.inf, 0.0, 0.15, 0.3])
    fast = NumbaEngine(arm, path=path).rollout(nom, w, brake=brake, brake_times=times)
    plant = MujocoEngine(arm, threads=2).rollout(nom, w, brake=brake, brake_times=times)
    _compare(fast, plant)
    free = NumbaEngine(reference(), path=path).rollout(nom, w)
    assert np.abs(free.q[0, -1] - fast.q[0, -1]).max() > 0.1  # the friction moves the swing


@pytest.mark.parametrize("kind", ["damping", "friction", "armature"])
def test_six_joint_arm_agrees_with_mujoco_under_each_joint_dynamics(kind):
    """Viscous friction (MuJoCo's damping), the smooth Coulomb term (the plant's passive callback) and
    armature (MuJoCo's), each alone, on the UR5 under gravity."""
    arm = ur5().with_joint_dynamics(**{kind: getattr(_frictional_ur5(), f"joint_{kind}")})
    nom = _ur5_swing()
    w = GaussianWhiteNoise.isotropic(4.0, 6).sample_trials(3, nom.n_steps, 1e-3, trials=3)
    _compare(NumbaEngine(arm).rollout(nom, w), MujocoEngine(arm, threads=1).rollout(nom, w))


def test_the_plant_reads_damping_and_armature_from_the_arm_and_never_frictionloss():
    arm = _xarm7()
    mj = build_model(arm)
    np.testing.assert_array_equal(mj.dof_damping, [10, 10, 5, 5, 5, 2, 2])
    np.testing.assert_array_equal(mj.dof_armature, np.full(7, 0.02))
    assert not np.any(mj.dof_frictionloss)  # MuJoCo's constraint friction is not the smooth law
    mj = build_model(ds.Arm(example_robot_data_urdf(XARM7_URDF), "link_eef", joint_dynamics="ignore"))
    assert not np.any(mj.dof_damping) and not np.any(mj.dof_armature)


def test_a_plant_step_that_rk4_cannot_take_on_the_friction_is_refused_naming_the_joint():
    bare = ds.Arm(example_robot_data_urdf(XARM7_URDF), "link_eef")  # the URDF's values, no armature
    rate, joint = friction_rate(bare)
    assert bare.joint_names[joint] == "joint7" and rate * 1e-3 > 2.785
    for make in (NumbaEngine, MujocoEngine):
        with pytest.raises(ds.InvalidInputError, match=r"joint friction of 'joint7'.*armature"):
            make(bare)
    check_friction_step(bare, 0.5 * 2.785 / rate)  # a short enough step is taken
    check_friction_step(_xarm7(), 1e-3)


# -- the linearisation -------------------------------------------------------------------------------------
@pytest.mark.parametrize("make", [_frictional_reference, _frictional_ur5], ids=["planar", "general"])
def test_linearised_step_matches_finite_differences_of_the_rk4_step_with_friction(make):
    arm = make()
    if arm.n == 3:
        nom = sample_motion(reference(), fig3_trajectory())
    else:
        nom = _ur5_swing()
    steps = linearise_steps(arm, nom)
    n, eps = arm.n, 1e-6
    for s in (0, steps.F.shape[0] // 2):  # from rest (the friction's steepest slope) and mid-swing
        x = steps.x[s]
        u = nom.tau_hold[s]
        F = np.empty((2 * n, 2 * n))
        for j in range(2 * n):
            e = np.eye(2 * n)[j] * eps
            hi = np.concatenate(_rk4(arm, *np.split(x + e, 2), u, steps.timestep))
            lo = np.concatenate(_rk4(arm, *np.split(x - e, 2), u, steps.timestep))
            F[:, j] = (hi - lo) / (2 * eps)
        G = np.empty((2 * n, n))
        for j in range(n):  # a larger step: the q rows of G are ~h^2 M^-1 / 2, 1e-7 here
            e = np.eye(n)[j] * 1e-3
            G[:, j] = (np.concatenate(_rk4(arm, *np.split(x, 2), u + e, steps.timestep))
                       - np.concatenate(_rk4(arm, *np.split(x, 2), u - e, steps.timestep))) / 2e-3
        np.testing.assert_allclose(steps.F[s], F, rtol=1e-6, atol=1e-8)
        np.testing.assert_allclose(steps.G[s], G, rtol=1e-6, atol=1e-10)
    plain = linearise_steps(reference() if arm.n == 3 else ur5(), nom)
    assert np.abs(plain.F[0] - steps.F[0]).max() > 1e-4  # the friction is in F


# -- a real arm: the xArm7's URDF friction in every engine alike -------------------------------------------
@functools.cache
def _xarm7_plan():
    return ds.plan_hit(_xarm7(), target=[0.215, -0.618, 0.244], velocity=[0.3536, 0.3536, 0.0])


def test_xarm7_plans_with_its_friction_and_its_noise_free_replay_hits_the_target_in_both_engines():
    arm, plan = _xarm7(), _xarm7_plan()
    check = {c.name: c for c in plan.verify(arm).checks}
    assert check["inverse_dynamics"].passed and check["hit_position"].passed  # the torque pays the friction
    nom = plan.nominal
    silent = np.zeros((1, NumbaEngine(arm).plant_steps(nom), arm.n))
    fast = NumbaEngine(arm).rollout(nom, silent)
    plant = MujocoEngine(arm, threads=1).rollout(nom, silent)
    _compare(fast, plant)
    k = int(np.argmin(np.abs(nom.t - plan.t_hit)))
    assert np.linalg.norm(fast.position[0, k] - plan.target) < 1e-4
    # the same torque on the arm without its friction (the model told wrong): the swing misses
    ignored = ds.Arm(example_robot_data_urdf(XARM7_URDF), "link_eef", joint_dynamics="ignore")
    other = NumbaEngine(ignored.with_joint_dynamics(armature=np.full(7, 0.02))).rollout(nom, silent)
    assert np.linalg.norm(other.position[0, k] - plan.target) > 0.01


def test_a_plan_file_keeps_the_joint_dynamics_it_was_planned_with(tmp_path):
    plan = _xarm7_plan()
    plan.save(tmp_path / "x.npz")
    again = ds.HittingPlan.load(tmp_path / "x.npz")
    built = again.arm.build()
    np.testing.assert_array_equal(built.joint_armature, np.full(7, 0.02))
    np.testing.assert_array_equal(built.joint_damping, [10, 10, 5, 5, 5, 2, 2])
    assert not again.arm.differences(_xarm7())
    said = again.arm.differences(ds.Arm(example_robot_data_urdf(XARM7_URDF), "link_eef"))
    assert said == ["its joint armature is [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0] kg m^2, recorded "
                    "[0.02, 0.02, 0.02, 0.02, 0.02, 0.02, 0.02] kg m^2"]


def test_the_linearisation_at_rest_carries_the_friction_slope():
    from dynshape.analysis.controllability import linearise

    arm, q, eps = _frictional_ur5(), np.array([0.2, -1.0, 1.2, -0.5, 0.4, 0.1]), 1e-7
    fd = np.array([(arm.forward_dynamics(q, np.eye(6)[i] * eps, np.zeros(6))
                    - arm.forward_dynamics(q, -np.eye(6)[i] * eps, np.zeros(6))) / (2 * eps)
                   for i in range(6)]).T
    np.testing.assert_allclose(linearise(arm, q).A[6:, 6:], fd, rtol=1e-6, atol=1e-6)


def test_the_cli_reads_armature_and_shows_the_joint_dynamics(capsys):
    import json

    from dynshape.cli import main

    urdf = str(example_robot_data_urdf(XARM7_URDF))
    assert main(["info", "--urdf", urdf, "--tip", "link_eef", "--armature", "0.02", "--json"]) == 0
    joints = json.loads(capsys.readouterr().out)["joints"]
    assert [j["armature"] for j in joints] == [0.02] * 7 and joints[0]["damping"] == 10.0
    assert main(["info", "--urdf", urdf, "--tip", "link_eef", "--armature", "0.02", "0.01"]) == 2
    assert "--armature needs one value or 7" in capsys.readouterr().err
    assert main(["info", "--urdf", urdf, "--tip", "link_eef", "--joint-dynamics", "ignore", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["joints"][0]["damping"] == 0.0
