"""Phase 1 on spatial arms: the 'manifold' search over r = n - m redundancy coordinates.

UR5 (r = 3) and xArm7 (r = 4) under gravity with a 3-D task; the planar reference arm as a
cross-check against the paper's scan; a 4-joint UR5 (r = 1, where u_max cannot reach a 3-D
direction exactly) for the local-minimum check; joint-limit-aware IK on the Panda's tight limits.
"""

from __future__ import annotations

import functools
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import arms
import dynshape as ds
from dynshape.dynamics import Dynamics
from dynshape.planning import NumericalIK, hitting_configurations
from dynshape.planning import self_motion as sm
from dynshape.planning.ik import project_within_limits

EPS = np.deg2rad(1e-3)
#: UR5 target: the tip at q = (0, -1.5, 2.0, -0.5, 0, 0) rad; hit horizontally at 45 deg azimuth.
UR5_Q = np.array([0.0, -1.5, 2.0, -0.5, 0.0, 0.0])
UR5_DIRECTION = np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)
#: xArm7 target: the tip at a comfortable configuration; hit along +x.
XARM_Q = np.array([0.0, 0.3, 0.0, 1.2, 0.0, 0.9, 0.0])


def _copy(tmp: Path, relative: str, name: str, edit) -> Path:
    out = tmp / name
    out.write_text(edit(arms.example_robot_data_urdf(relative).read_text()))
    return out


@pytest.fixture(scope="module")
def tmp(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("urdf")


@pytest.fixture(scope="module")
def xarm7(tmp) -> ds.Arm:
    # joint damping/friction tags dropped until the model supports them
    path = _copy(tmp, "xarm_description/urdf/xarm7.urdf", "xarm7.urdf",
                 lambda t: re.sub(r"<dynamics[^>]*/>", "", t))
    return ds.Arm(path, "link_eef")


@pytest.fixture(scope="module")
def panda(tmp) -> ds.Arm:
    def edit(t: str) -> str:  # fingers fixed (no lock= yet), no damping tags
        t = re.sub(r"<dynamics[^>]*/>", "", re.sub(r"<mimic[^>]*/>", "", t))
        return re.sub(r'(<joint name="panda_finger_joint\d" type=")prismatic', r"\1fixed", t)

    return ds.Arm(_copy(tmp, "panda_description/urdf/panda.urdf", "panda.urdf", edit), "panda_hand_tcp")


@pytest.fixture(scope="module")
def ur5_4(tmp) -> ds.Arm:
    def edit(t: str) -> str:
        return re.sub(r'(<joint name="wrist_[23]_joint" type=")revolute', r"\1fixed", t)

    return ds.Arm(_copy(tmp, arms.UR5_URDF, "ur5_4.urdf", edit), "tool0")


@functools.cache
def ur5_result(seed: int = 0):
    arm = arms.ur5()
    return hitting_configurations(arm, arm.position(UR5_Q), UR5_DIRECTION, seed=seed)


def _check_families(arm: ds.Arm, res, target: np.ndarray, direction: np.ndarray) -> None:
    assert res.method == "manifold" and res.redundancy == arm.n - arm.m
    assert len(res.families) >= 1
    cont = sm.continuous_joints(arm)
    for f in res.families:
        assert np.linalg.norm(arm.position(f.q) - target) <= 1e-9
        assert f.within_limits and arm.within_limits(f.q, tol=0.0)
        sd = ds.singular_directions(arm, f.q)  # independent of the planner's kernel
        assert ds.axis_angle(sd.u_max, direction) < EPS
        assert f.deviation < EPS and np.isnan(f.parameter)
    for i, a in enumerate(res.families):
        for b in res.families[i + 1:]:
            assert sm.joint_distance(a.q, b.q, cont) >= 0.5  # distinct families


def test_ur5_families_on_target_within_limits_and_aligned():
    arm = arms.ur5()
    res = ur5_result()
    _check_families(arm, res, arm.position(UR5_Q), UR5_DIRECTION)
    assert len(res.families) >= 2
    assert res.evaluations < 2000  # bound the work


def test_same_seed_same_families_other_seed_still_valid():
    a, b = ur5_result(), hitting_configurations(arms.ur5(), arms.ur5().position(UR5_Q), UR5_DIRECTION,
                                                 seed=0)
    assert len(a.families) == len(b.families)
    for fa, fb in zip(a.families, b.families):
        assert np.array_equal(fa.q, fb.q) and fa.found == fb.found
    assert np.array_equal(a.history.q, b.history.q)
    other = ur5_result(seed=1)
    _check_families(arms.ur5(), other, arms.ur5().position(UR5_Q), UR5_DIRECTION)


def test_seven_joint_arm(xarm7):
    target = xarm7.position(XARM_Q)
    res = hitting_configurations(xarm7, target, [1.0, 0.0, 0.0], seed=0)
    _check_families(xarm7, res, target, np.array([1.0, 0.0, 0.0]))
    assert res.redundancy == 4


def test_manifold_finds_the_papers_families_on_the_reference_arm():
    arm = arms.reference()
    scan = hitting_configurations(arm, arms.TARGET, arms.HIT_VELOCITY)
    assert scan.method == "scan"  # 'auto' keeps the paper's search on the reference arm
    res = hitting_configurations(arm, arms.TARGET, arms.HIT_VELOCITY, method="manifold")
    assert len(res.families) == len(scan.families) == 2
    for fs in scan.families:
        assert min(np.max(np.abs(np.rad2deg(fm.q - fs.q))) for fm in res.families) < 1e-5


def test_no_redundancy_is_refused_with_the_way_out():
    arm = ds.Arm(ds.reference_urdf_path(), arms.reference().tip_frame, task_axes=(0, 1, 2),
                 gravity=(0.0, 0.0, 0.0))
    with pytest.raises(ds.InfeasibleError, match=r"3 coordinates \(xyz\) leaves no redundancy on a "
                                                  r"3-joint arm.*fewer axes \(`task_axes`"):
        hitting_configurations(arm, [0.1, 0.45, 0.0], [1.0, 0.0, 0.0])


def test_ik_never_leaves_the_joint_limits(panda):
    rng = np.random.default_rng(7)
    lo, hi = panda.lower_limits, panda.upper_limits
    target = panda.position(np.array([0.0, 0.0, 0.0, -1.8, 0.0, 1.8, 0.8]))
    seeds = rng.uniform(lo - 1.0, hi + 1.0, size=(48, panda.n))  # some seeds outside the limits
    q, ok = project_within_limits(panda, seeds, target)
    assert np.all(q >= lo) and np.all(q <= hi)
    assert ok.sum() >= 24
    assert np.max(np.linalg.norm(panda.position_batch(q[ok]) - target, axis=1)) < 1e-12
    ik = NumericalIK(panda, target, free_joint=0)
    for r in np.linspace(lo[0], hi[0], 15):
        for b in range(ik.n_branches):
            sol = ik.solve(r, b)
            assert np.all(np.isnan(sol)) or (panda.within_limits(sol, tol=0.0)
                                              and np.linalg.norm(panda.position(sol) - target) < 1e-11)


def test_minimum_above_zero_is_a_true_local_minimum(ur5_4):
    arm = ur5_4
    target = arm.position(np.array([0.0, -1.5, 2.0, -0.5]))
    u_t = np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)
    with pytest.raises(ds.InfeasibleError, match=r"1-dimensional self-motion manifold.*a larger `eps`"):
        hitting_configurations(arm, target, u_t, starts=3)
    res = hitting_configurations(arm, target, u_t, eps=np.deg2rad(89.0), starts=3)
    dyn = Dynamics(arm)
    dev = sm.Deviation(dyn, u_t)
    for f in res.families:
        assert f.deviation > 1e-3  # not reachable exactly with r = 1 and a 3-D direction
        z = sm.null_space(dyn.jacobian(f.q))
        for h in (1e-4, -1e-4, 1e-3, -1e-3):
            qh, ok = project_within_limits(arm, f.q + h * z[:, 0], target, tol=1e-13)
            assert ok[0]
            assert dev(qh)[1][0] >= f.deviation - 1e-12


def test_unlimited_joints_are_sampled_in_a_two_pi_window_and_compared_modulo_two_pi():
    fake = SimpleNamespace(n=3, lower_limits=np.array([-np.inf, 0.5, -1.0]),
                           upper_limits=np.array([np.inf, np.inf, 1.0]))
    lo, hi = sm.sampling_box(fake)
    assert np.allclose(lo, [-np.pi, 0.5, -1.0]) and np.allclose(hi, [np.pi, 0.5 + 2 * np.pi, 1.0])
    cont = sm.continuous_joints(fake)
    assert cont.tolist() == [True, True, False]
    assert sm.joint_distance(np.array([3.1, 0.0, 0.0]), np.array([-3.1, 0.0, 0.0]), cont) == \
        pytest.approx(2 * np.pi - 6.2)
    assert sm.joint_distance(np.array([0.0, 0.0, 3.1]), np.array([0.0, 0.0, -3.1]), cont) == \
        pytest.approx(6.2)


def test_plan_names_the_joint_outside_its_limits():
    from dynshape.planning.ik import limit_violations

    arm = arms.reference()
    q = np.deg2rad([10.0, 170.0, -20.0])
    assert limit_violations(arm, q) == [
        f"{arm.joint_names[1]} at 170.00 deg is 10.00 deg above its upper limit 160.00 deg"]
