"""A plan file records the arm it was planned for (issue 21): the arm comes back from the file, a
given arm is checked against it, and a file from before the record still loads."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import arms
import dynshape as ds
from dynshape.planning import HittingPlan, PlannedArm, load_plan_arm, plan_arm, plan_from_trajectory


@pytest.fixture(scope="module")
def reference_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("plan") / "shaped.npz"
    ds.plan_hit(arms.reference(), arms.TARGET, arms.HIT_VELOCITY).save(path)
    return path


@pytest.fixture(scope="module")
def ur5_file(tmp_path_factory) -> Path:
    """A UR5 swing (a quintic to a hitting state), braked and saved like any plan."""
    arm = arms.ur5()
    q0 = np.array([0.0, -1.5, 2.0, -0.5, 0.0, 0.0])
    q1 = q0 + np.array([0.3, -0.1, -0.2, 0.1, 0.0, 0.0])
    qd1 = np.array([1.0, -0.3, -0.6, 0.3, 0.0, 0.0])
    swing = ds.QuinticTrajectory.from_boundary(q0, q1, 0.3, qdf=qd1)
    plan = plan_from_trajectory(arm, swing, name="quintic", target=arm.position(q1),
                                hit_velocity=arm.jacobian(q1) @ qd1)
    path = tmp_path_factory.mktemp("plan") / "ur5.npz"
    plan.save(path)
    return path


def _arrays(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def _without_record(path: Path, out: Path) -> Path:
    np.savez(out, **{k: v for k, v in _arrays(path).items() if not k.startswith("arm_")})
    return out


@pytest.mark.parametrize(("which", "make"), [("reference_file", arms.reference), ("ur5_file", arms.ur5)])
def test_the_arm_comes_back_from_the_file(request, which, make):
    path = request.getfixturevalue(which)
    arm = make()
    plan = HittingPlan.load(path)
    assert isinstance(plan.arm, PlannedArm) and plan.arm.urdf_text == arm.urdf_text
    assert plan.arm.spec.tip_frame == arm.tip_frame and plan.arm.spec.task_axes == arm.task_axes
    back = load_plan_arm(path)
    assert back.urdf_text == arm.urdf_text and back.joint_names == arm.joint_names
    assert back.tip_frame == arm.tip_frame and back.task_axes == arm.task_axes
    np.testing.assert_array_equal(back.gravity, arm.gravity)
    np.testing.assert_array_equal(back.torque_limits, arm.torque_limits)
    q = plan.q[plan.hit_index]
    np.testing.assert_array_equal(back.position(q), arm.position(q))
    np.testing.assert_array_equal(back.mass_matrix(q), arm.mass_matrix(q))
    assert plan_arm(plan, arm) is arm  # the same arm, given: accepted as it is
    assert plan.verify(plan_arm(plan)).ok


def test_a_plan_records_its_arm_before_any_file(reference_file):
    plan = ds.plan_hit(arms.reference(), arms.TARGET, arms.HIT_VELOCITY)
    assert plan.arm == PlannedArm.of(arms.reference())
    assert HittingPlan.load(reference_file).arm == plan.arm


def test_a_locked_arm_records_its_locks(tmp_path):
    arm = ds.Arm(arms.example_robot_data_urdf(arms.UR5_URDF), "tool0", task_axes=(0, 1, 2),
                 lock={"wrist_3_joint": 0.25})
    q0 = np.array([0.0, -1.5, 2.0, -0.5, 0.0])
    swing = ds.QuinticTrajectory.from_boundary(q0, q0 + 0.1, 0.2)
    plan = plan_from_trajectory(arm, swing, name="rest", target=arm.position(q0 + 0.1),
                                hit_velocity=np.zeros(3))
    back = load_plan_arm(plan.save(tmp_path / "locked.npz"))
    assert dict(back.locked) == {"wrist_3_joint": 0.25} and back.n == 5
    assert back.urdf_text == arm.urdf_text


def test_another_arm_is_refused_saying_what_differs(reference_file, ur5_file):
    plan = HittingPlan.load(reference_file)
    gravity = r"gravity is \[0.0, -9.81, 0.0\] m/s\^2, recorded \[0.0, 0.0, 0.0\]"
    with pytest.raises(ds.InvalidInputError, match=rf"another arm: .*{gravity}.*allow_other_arm=True"):
        plan_arm(plan, arms.reference_vertical(), source=f"'{reference_file}'")
    ur5 = HittingPlan.load(ur5_file)
    base = arms.example_robot_data_urdf(arms.UR5_URDF)
    other_tip = ds.Arm(base, "wrist_3_link", task_axes=(0, 1, 2))
    with pytest.raises(ds.InvalidInputError, match="tip frame is 'wrist_3_link', recorded 'tool0'"):
        plan_arm(ur5, other_tip)
    planar = ds.Arm(base, "tool0", task_axes=(0, 1))
    with pytest.raises(ds.InvalidInputError, match="task axes are xy, recorded xyz"):
        plan_arm(ur5, planar)
    locked = ds.Arm(base, "tool0", task_axes=(0, 1, 2), lock={"wrist_3_joint": 0.0})
    locks = r"locks are \{'wrist_3_joint': 0.0\}, recorded none"
    with pytest.raises(ds.InvalidInputError, match=rf"effective URDF text .*{locks}"):
        plan_arm(ur5, locked, override="--other-arm")
    with pytest.raises(ds.InvalidInputError, match="--other-arm"):
        plan_arm(ur5, locked, override="--other-arm")
    # told otherwise: another arm with the plan's joints is taken, one with other joints never
    assert plan_arm(plan, arms.reference_vertical(), allow_other_arm=True) is arms.reference_vertical()
    assert plan_arm(ur5, other_tip, allow_other_arm=True) is other_tip
    with pytest.raises(ds.InvalidInputError, match="is a plan for joints"):
        plan_arm(ur5, locked, allow_other_arm=True)


def test_an_old_file_without_the_record_still_loads(reference_file, tmp_path):
    old = _without_record(reference_file, tmp_path / "old.npz")
    plan = HittingPlan.load(old)
    assert plan.arm is None and plan.details is not None
    np.testing.assert_array_equal(plan.tau_hold, HittingPlan.load(reference_file).tau_hold)
    with pytest.raises(ds.InvalidInputError, match=r"does not record the arm .* give the arm"):
        load_plan_arm(old)
    with pytest.raises(ds.InvalidInputError, match="does not record the arm"):
        plan_arm(plan)
    arm = arms.reference()
    assert plan_arm(plan, arm) is arm
    with pytest.raises(ds.InvalidInputError, match="is a plan for joints"):
        plan_arm(plan, arms.ur5())
    # and saved again it stays without a record (nothing invented)
    assert HittingPlan.load(plan.save(tmp_path / "again.npz")).arm is None


def test_a_record_that_no_longer_builds_the_same_arm_is_refused(reference_file, tmp_path):
    a = _arrays(reference_file)
    a["arm_urdf_text"] = np.array(str(a["arm_urdf_text"]).replace("<robot", "<robot data='x'", 1))
    np.savez(tmp_path / "moved.npz", **a)
    with pytest.raises(ds.InvalidInputError, match="no longer builds to the effective URDF"):
        load_plan_arm(tmp_path / "moved.npz")


def test_the_cli_reads_old_and_damaged_records_with_clear_errors(reference_file, ur5_file, tmp_path, capsys):
    """An old reference plan (no record) predicts on the reference arm; an old UR5 plan names the
    flags it needs; a record that no longer builds names the override."""
    from dynshape.cli import main

    assert main(["predict", str(_without_record(reference_file, tmp_path / "old.npz"))]) == 0
    capsys.readouterr()
    assert main(["predict", str(_without_record(ur5_file, tmp_path / "old-ur5.npz"))]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "records no arm" in err and "--urdf and --tip" in err, err
    a = _arrays(ur5_file)
    a["arm_urdf_text"] = np.array("<robot name='x'><link name='a'/></robot>")
    np.savez(tmp_path / "edited.npz", **a)
    assert main(["predict", str(tmp_path / "edited.npz")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no longer builds" in err and "--other-arm" in err, err
