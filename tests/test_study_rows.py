"""Every row of a study on its own (docs/design.md §8 "Rows"): a planner that cannot plan the task, a
comparison built from an infeasible plan and a plan over the arm's limits each say why, with no hit
rate, and the study goes on."""

from __future__ import annotations

import json

import numpy as np
import pytest

from arms import reference, ur5
from dynshape.analysis.bat import BatSize
from dynshape.errors import InvalidInputError
from dynshape.experiments.arm_study import ROWS, ArmStudyConfig, run_arm_study
from dynshape.experiments.experiment import MonteCarloSettings
from dynshape.experiments.rows import limit_breaches
from dynshape.planning import plan_from_trajectory
from dynshape.report.arm_report import write_arm_report
from dynshape.task import HitTask
from dynshape.trajectory import QuinticTrajectory

SMALL = dict(mc=MonteCarloSettings(trials=8), check_trials=2, robust_budget=8)


def _row_line(text: str, name: str) -> str:
    return next(line for line in text.splitlines() if line.startswith(f"| {name} |"))


def test_the_ur5_study_the_papers_phase_1_cannot_plan_is_not_refused(tmp_path):
    """Issue 22's case: phase 1 ends 40.2° from the direction. The study runs: the paper's rows say why
    not, and the robust row (the task planner, which needs no paper plan) is planned and judged."""
    result = run_arm_study(ur5(), ArmStudyConfig(target=(0.4, 0.2, 0.3), velocity=(0.0, 0.8, 0.0), **SMALL))
    s = result.summary()
    assert list(s["rows"]) == list(ROWS)
    assert s["rows"]["shaped"]["reason"].startswith("phase 1 found no configuration")
    assert "40.2 deg" in s["rows"]["shaped"]["reason"]
    for name in ("baseline", "hit-config-only"):
        assert s["rows"][name]["reason"].endswith("and the paper plan is infeasible")
    for name in ("shaped", "baseline", "hit-config-only"):
        assert not s["rows"][name]["feasible"] and name not in s["results"]
    assert s["rows"]["robust"] == {"feasible": True, "reason": None}
    assert set(s["results"]) == {"robust"} and s["results"]["robust"]["trials"] == 8
    assert s["replay_error_m"] is None and s["families"] == []
    out = write_arm_report(result, tmp_path / "ur5")
    text = (out / "report.md").read_text()
    assert "| shaped | infeasible: phase 1 found no configuration" in text
    assert "/8 |" in _row_line(text, "robust")
    assert json.loads((out / "summary.json").read_text())["rows"]["shaped"]["feasible"] is False


def test_a_plan_over_the_limits_is_infeasible_with_the_excess_never_a_hit_rate(tmp_path):
    """The UR5 task of the known tasks: the paper's plan runs wrist_1 at 1.58x its URDF velocity limit,
    the baseline needs 4.34x wrist_2's torque limit; each row holds the excess and no hit rate."""
    cfg = ArmStudyConfig(target=(0.3743, 0.1914, 0.2304), velocity=(1.0607, 1.0607, 0.0), robust=False,
                         **SMALL)
    result = run_arm_study(ur5(), cfg)
    s = result.summary()
    base = s["rows"]["baseline"]["reason"]
    assert base.startswith("over the limits: torque 4.34x the limit on wrist_2_joint")
    assert "joint velocity" in base
    assert s["rows"]["shaped"]["reason"].startswith("over the limits: joint velocity 1.58x the limit on "
                                                    "wrist_1_joint")
    assert s["rows"]["robust"]["reason"] == "not asked for"
    assert "baseline" not in s["results"] and "baseline" not in s["prediction"]
    assert s["plans"]["baseline"]["over_limits"] == base
    out = write_arm_report(result, tmp_path / "ur5")
    line = _row_line((out / "report.md").read_text(), "baseline")
    assert "torque 4.34x" in line and "%" not in line  # the excess, and no rate
    assert (out / "plans" / "baseline.npz").is_file()  # kept for inspection, never simulated


def test_the_limit_rule_measures_each_kind_of_excess():
    """A quintic swung 4x faster than the torque limits allow: torque and velocity over, each named
    with its joint and ratio; its 0.39-s twin keeps every limit."""
    arm = reference()
    q0, q1 = np.deg2rad([0.0, 60.0, -40.0]), np.deg2rad([90.0, 10.0, 40.0])
    plans = {T: plan_from_trajectory(arm, QuinticTrajectory.from_boundary(q0, q1, T), name="q",
                                     target=arm.position(q1), hit_velocity=[1.0, 0.0]) for T in (0.39, 0.02)}
    assert limit_breaches(arm, plans[0.39]) == ()
    fast = limit_breaches(arm, plans[0.02])
    h = plans[0.02].hit_index
    ratio = np.abs(np.vstack([plans[0.02].tau[:h], plans[0.02].tau_hold[:h]])).max(0) / arm.torque_limits
    assert fast[0] == (f"torque {ratio.max():.3g}x the limit on {arm.joint_names[int(ratio.argmax())]} "
                       f"({(ratio * arm.torque_limits).max():.4g} N m, limit "
                       f"{arm.torque_limits[int(ratio.argmax())]:.4g})")
    vel = np.abs(plans[0.02].qd).max(0) / arm.velocity_limits
    assert any(b.startswith(f"joint velocity {vel.max():.3g}x") for b in fast) == (vel.max() > 1)


def test_the_task_goes_to_the_robust_row_and_into_the_summary():
    """The task's hit time reaches the robust row (the task planner keeps it; the paper's rows choose
    their own duration); the task is in the summary, success judged at its tolerance."""
    task = HitTask(target=np.array([0.1, 0.45]), velocity=np.array([2.0, 0.0]), hit_time=0.3,
                   direction_tolerance=np.deg2rad(5.0))
    cfg = ArmStudyConfig.for_task(task, **SMALL)
    result = run_arm_study(reference(), cfg)
    s = result.summary()
    assert s["task"] == task.summary()
    assert s["rows"]["robust"]["feasible"] and result.plans["robust"].swing_duration == pytest.approx(0.3)
    assert result.plans["shaped"].swing_duration != pytest.approx(0.3)
    assert s["rows"]["shaped"] == {"feasible": True, "reason": None}
    assert s["results"]["shaped"]["trials"] == 8
    with pytest.raises(InvalidInputError, match="for_task"):
        ArmStudyConfig(target=(0.1, 0.4), velocity=(2.0, 0.0), task=task)  # not the task's target
    assert ArmStudyConfig(target=(0.1, 0.45), velocity=(2.0, 0.0)).hit_task().bat == BatSize()


def test_reproduces_study_records_the_task_and_marks_no_limit_on_the_reference_arm():
    """The paper's rows on the reference arm keep every limit (so no number of reproduce moves); a
    task with another bat is refused before any work (the study's bat is the paper's)."""
    from dynshape.experiments.rows import breach_reason
    from dynshape.experiments.study import run_study
    from dynshape.planning import comparison_plan, plan_hit

    arm = reference()
    shaped = plan_hit(arm, [0.1, 0.45], [2.0, 0.0])
    for plan in (shaped, *(comparison_plan(arm, n, shaped) for n in ("baseline", "hit-config-only", "fig3"))):
        assert breach_reason(arm, plan) is None, plan.name
    task = HitTask(target=np.array([0.1, 0.45]), velocity=np.array([2.0, 0.0]), bat=BatSize(bat_width=0.03))
    with pytest.raises(InvalidInputError, match="paper's"):
        run_study(task=task)
    with pytest.raises(InvalidInputError, match="hit time"):  # the quintic robust plan cannot keep it
        run_study(task=HitTask(target=np.array([0.1, 0.45]), velocity=np.array([2.0, 0.0]), hit_time=0.3))
