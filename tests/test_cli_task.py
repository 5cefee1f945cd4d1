"""The task flags at the command line (docs/design.md §8): parsed the same in every command, bad
values refused in one line with exit code 2, the flags a mode has no use for refused with the reason,
and the plan file that records the task."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import arms
from dynshape.cli import build_parser, main
from dynshape.cli.task_options import HIT_TASK_FLAGS, MIN_RUN_UP_HELP, task_from_args
from dynshape.errors import InvalidInputError
from dynshape.planning import HittingPlan, plan_hit
from dynshape.task import DEFAULT_MIN_RUN_UP, HitTask

#: Each command that takes the task flags, with the rest of a command line it parses.
COMMANDS = {
    "plan": ["--target", "0.1", "0.45", "--velocity", "2", "0", "--out", "p.npz"],
    "predict": ["p.npz"],
    "simulate": ["p.npz"],
    "animate": ["p.npz", "--out", "a.gif"],
    "study": ["--target", "0.1", "0.45", "--velocity", "2", "0"],
    "map": ["--x", "0", "0.2", "2", "--y", "0.4", "0.5", "2", "--directions-deg", "0", "--speed", "2",
            "--out", "m.zarr"],
}
#: Every task flag given, and the values they must parse to.
TASK_ARGV = ["--start-deg", "26.85", "118", "16.25", "--start-velocity-deg", "0", "1.5", "-2",
             "--hit-time-window", "0.1", "0.39", "--min-run-up", "0.05", "--ball-velocity", "0", "1",
             "--direction-tolerance-deg", "7.5"]
PARSED = {"start_deg": [26.85, 118.0, 16.25], "start_velocity_deg": [0.0, 1.5, -2.0], "hit_time": None,
          "hit_time_window": [0.1, 0.39], "min_run_up": 0.05, "ball_velocity": [0.0, 1.0],
          "direction_tolerance_deg": 7.5}


@pytest.mark.parametrize("command", list(COMMANDS))
def test_the_task_flags_parse_the_same_in_every_command(command):
    parse = build_parser([command]).parse_args
    given = parse([command, *COMMANDS[command], *TASK_ARGV])
    assert {dest: getattr(given, dest) for dest in HIT_TASK_FLAGS} == PARSED
    bare = parse([command, *COMMANDS[command]])
    assert all(getattr(bare, dest) is None for dest in HIT_TASK_FLAGS)  # not given: the task's default
    assert parse([command, *COMMANDS[command], "--hit-time", "0.3"]).hit_time == 0.3


def test_the_flags_make_the_task_in_si_units():
    arm = arms.reference()
    args = build_parser(["plan"]).parse_args(["plan", *COMMANDS["plan"], *TASK_ARGV])
    task = task_from_args(args, arm)
    np.testing.assert_allclose(np.rad2deg(task.start), PARSED["start_deg"])
    np.testing.assert_allclose(np.rad2deg(task.start_velocity), PARSED["start_velocity_deg"])
    assert task.hit_time_window == (0.1, 0.39) and task.min_run_up == 0.05
    np.testing.assert_array_equal(task.ball_velocity, [0.0, 1.0])
    assert task.direction_tolerance == pytest.approx(np.deg2rad(7.5))
    bare = task_from_args(build_parser(["plan"]).parse_args(["plan", *COMMANDS["plan"]]), arm)
    assert not bare.constrained and bare.run_up == DEFAULT_MIN_RUN_UP
    assert float(MIN_RUN_UP_HELP) == DEFAULT_MIN_RUN_UP  # the --help text states the library's default


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("task") / "p.npz"
    plan_hit(arms.reference(), arms.TARGET, arms.HIT_VELOCITY).save(path)
    return path


PLAN = ["plan", "--target", "0.1", "0.45", "--velocity", "2", "0", "--out", "OUT"]
ROBUST = [*PLAN, "--objective", "robust"]


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        ([*ROBUST, "--start-deg", "26.85", "nan", "16.25"], "--start-deg must be finite numbers in deg"),
        ([*ROBUST, "--start-deg", "26.85", "118"], "--start-deg takes 3 numbers in deg, one per joint"),
        ([*ROBUST, "--start-deg", "26.85", "118", "170"],
         "--start-deg is outside the joint limits: joint3 170"),
        ([*ROBUST, "--hit-time-window", "0.39", "0.1"],
         "--hit-time-window 0.39 0.1 must be T0 T1 with T0 <= T1"),
        ([*ROBUST, "--hit-time", "0.3", "--hit-time-window", "0.1", "0.3"],
         "give the hit time once: --hit-time T (fixed) or --hit-time-window T0 T1, not both"),
        ([*ROBUST, "--hit-time", "nan"], "--hit-time must be a finite number in s"),
        ([*ROBUST, "--hit-time", "0"], "--hit-time must be > 0"),
        ([*ROBUST, "--hit-time", "9"], "--hit-time 9 s is longer than any hit"),
        ([*ROBUST, "--min-run-up", "-0.1"], "--min-run-up must be >= 0"),
        ([*ROBUST, "--ball-velocity", "1", "2", "3"], "--ball-velocity takes 2 numbers in m/s, one per task"),
        ([*ROBUST, "--direction-tolerance-deg", "0"], "--direction-tolerance-deg must be in (0, 180] deg"),
        ([*ROBUST, "--start-velocity-deg", "0", "0", "0"], "--start-velocity-deg needs --start-deg"),
        ([*ROBUST, "--start-deg", "26.85", "118", "16.25", "--start-velocity-deg", "0", "0", "1e6"],
         "--start-velocity-deg is over the joint velocity limits"),
        ([*PLAN, "--start-deg", "26.85", "118", "16.25"],
         "--start-deg: the paper's planner (--objective paper) chooses its own start; --start-deg goes with "
         "--objective robust"),
        ([*PLAN, "--ball-velocity", "0", "1"],
         "the paper's planner (--objective paper) plans for a ball at rest"),
        (["predict", "PLAN", "--hit-time", "0.3"], "--hit-time shapes a swing, and the swing in"),
        (["simulate", "PLAN", "--start-deg", "1", "2", "3"],
         "Plan another with 'dynshape plan ... --start-deg"),
        (["simulate", "PLAN", "--direction-tolerance-deg", "nan"],
         "--direction-tolerance-deg must be a finite"),
        (["animate", "PLAN", "--out", "OUT.gif", "--direction-tolerance-deg", "5"],
         "--direction-tolerance-deg: 'dynshape animate' draws the swing in"),
        (["study", "--target", "0.1", "0.45", "--velocity", "2", "0", "--start-deg", "1", "2"],
         "--start-deg takes 3 numbers"),
    ],
)
def test_bad_task_values_are_one_line_and_exit_2(capsys, tmp_path, plan_file, argv, match):
    argv = [str(plan_file) if a == "PLAN" else str(tmp_path / a) if a.startswith("OUT") else a for a in argv]
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 2 and out == "", err
    assert err.count("\n") == 1 and match in err and "Traceback" not in err, err
    assert not (tmp_path / "OUT").exists()


def test_a_plan_records_its_task_and_its_json_the_swing(capsys, tmp_path):
    out = tmp_path / "p.npz"
    assert main([*PLAN[:-1], str(out), "--direction-tolerance-deg", "7.5", "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    plan = HittingPlan.load(out)
    assert plan.task is not None and plan.task.direction_tolerance == pytest.approx(np.deg2rad(7.5))
    assert payload["task"] == plan.task.summary()
    path = plan.p[: plan.hit_index + 1]
    assert payload["run_up_m"] == pytest.approx(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))
    assert 0.3 < payload["run_up_m"] < 0.6  # the paper's swing: about 420 mm (issue 22)
    assert payload["duration_s"] == pytest.approx(plan.swing_duration)
    assert payload["p_contact"] is payload["p_direction"] is payload["p_success"] is None  # paper: no noise
    assert main(["predict", str(out), "--json"]) == 0
    pred = json.loads(capsys.readouterr().out)
    assert 0.5 < pred["p_contact"] <= 1 and pred["run_up_m"] == payload["run_up_m"]
    assert pred["task"]["direction_tolerance_deg"] == pytest.approx(7.5)  # judged by the plan's own task


def test_the_plan_file_round_trips_its_task(tmp_path):
    arm = arms.reference()
    plan = plan_hit(arm, arms.TARGET, arms.HIT_VELOCITY)
    task = HitTask.for_arm(arm, arms.TARGET, arms.HIT_VELOCITY, start=np.deg2rad([26.85, 118, 16.25]),
                           start_velocity=[0.0, 0.1, -0.2], hit_time_window=(0.1, 0.39), min_run_up=0.05,
                           ball_velocity=[0.0, 1.0], direction_tolerance=0.1,
                           bat=dataclasses.replace(task_bat := HitTask(arms.TARGET, arms.HIT_VELOCITY).bat,
                                                   bat_width=0.03))
    assert task_bat.bat_width != 0.03
    back = HittingPlan.load(dataclasses.replace(plan, task=task).save(tmp_path / "t.npz")).task
    assert back is not None and back.summary() == task.summary()
    np.testing.assert_array_equal(back.start, task.start)
    np.testing.assert_array_equal(back.start_velocity, task.start_velocity)
    assert back.bat == task.bat and back.hit_time is None and back.hit_time_window == (0.1, 0.39)
    fixed = HitTask(arms.TARGET, arms.HIT_VELOCITY, hit_time=0.39)  # no start, a fixed hit time
    again = HittingPlan.load(dataclasses.replace(plan, task=fixed).save(tmp_path / "f.npz")).task
    assert again.start is None and again.hit_time == 0.39 and again.min_run_up is None
    old = plan.save(tmp_path / "old.npz")  # a plan without a task: no task keys, loads with None
    assert not any(k.startswith("task_") for k in np.load(old).files)
    assert HittingPlan.load(old).task is None
    with pytest.raises(InvalidInputError, match="asks another hit"):
        dataclasses.replace(plan, task=HitTask([0.1, 0.4], arms.HIT_VELOCITY))


def test_the_task_planner_from_the_command_line_keeps_the_start_and_the_hit_time(capsys, tmp_path):
    out = tmp_path / "task.npz"
    start = ["26.85", "118", "16.25"]
    assert main([*ROBUST[:-3], str(out), "--objective", "robust", "--start-deg", *start, "--hit-time", "0.39",
                 "--noise-period", "1e-3", "--direction-tolerance-deg", "12", "--budget", "40",
                 "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    plan = HittingPlan.load(out)
    np.testing.assert_allclose(plan.q[0], np.deg2rad([float(q) for q in start]), atol=1e-12)
    assert payload["start_configuration_deg"] == pytest.approx([float(q) for q in start])
    assert payload["duration_s"] == pytest.approx(0.39) and plan.swing_duration == pytest.approx(0.39)
    c = plan.robust  # the task planner's choice, read back from the file
    assert (payload["p_contact"], payload["p_direction"], payload["p_success"]) == pytest.approx(
        (c.predicted_contact, c.predicted_direction, c.predicted_success))
    assert 0 < payload["p_success"] <= payload["p_contact"] <= 1
    assert payload["run_up_m"] == pytest.approx(c.run_up, rel=1e-6)  # from plan.p, as the planner measured
    assert plan.task.hit_time == 0.39 and plan.task.direction_tolerance == pytest.approx(np.deg2rad(12))
    assert payload["task"] == plan.task.summary()
