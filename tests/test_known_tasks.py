"""The known-good tasks of docs/arms.md: the page shows each task of ``arms.KNOWN_TASKS`` and each
command line, run as written, writes a plan that passes its own checks."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import arms
from dynshape.cli import main
from dynshape.planning import HittingPlan

ARMS_PAGE = Path(__file__).resolve().parents[1] / "docs" / "arms.md"


def _param(task: arms.KnownTask):
    marks = [pytest.mark.benchmark] if task.slow else []
    return pytest.param(task, id=task.name, marks=marks)


def test_the_page_lists_exactly_the_known_tasks():
    text = ARMS_PAGE.read_text(encoding="utf-8")
    shown = [line.strip() for line in text.splitlines() if line.strip().startswith("dynshape plan ")]
    assert shown == [task.command() for task in arms.KNOWN_TASKS]
    for task in arms.KNOWN_TASKS:
        assert re.search(rf"^## .*`{re.escape(task.name)}`", text, re.M), f"no section for {task.name}"


@pytest.mark.parametrize("task", [_param(t) for t in arms.KNOWN_TASKS])
def test_known_task_plans_and_passes_its_checks(task, tmp_path, capsys):
    robots = str(arms.example_robot_data_robots())
    out = tmp_path / f"{task.name}.npz"
    code = main(task.argv(robots=robots, out=str(out)))
    assert code == 0, capsys.readouterr().err
    plan = HittingPlan.load(out)
    arm = arms.ALL_ARMS[task.arm]()
    check = plan.verify(arm)
    assert check.ok, str(check)
    if task.objective is None:  # the paper planner's plan, with its alignment checks
        assert plan.details is not None
        assert {c.name for c in check.checks} >= {"alignment_mean", "hit_configuration"}
    else:
        assert plan.objective == task.objective


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_a_plan_file_carries_its_arm_to_predict(name, tmp_path, capsys):
    """``dynshape predict plan.npz`` needs no arm flags: the plan file records its arm (the Panda's
    locked fingers and ignored joint dynamics included); flags of another arm are refused, naming
    what differs."""
    task = next(t for t in arms.KNOWN_TASKS if t.name == name)
    out = tmp_path / f"{name}.npz"
    assert main(task.argv(robots=str(arms.example_robot_data_robots()), out=str(out))) == 0
    capsys.readouterr()
    assert main(["predict", str(out), "--json"]) == 0, capsys.readouterr().err
    assert '"hit_probability"' in capsys.readouterr().out
    ur5 = str(arms.example_robot_data_urdf(arms.UR5_URDF))
    other = ["--urdf", ur5, "--tip", "tool0"] + (["--task-axes", "xy"] if name == "ur5" else [])
    assert main(["predict", str(out), *other]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "was planned for another arm" in err and "--other-arm" in err, err
