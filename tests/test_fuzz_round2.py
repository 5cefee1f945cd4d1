"""Fuzz, second round (issue 26; hypothesis, derandomised, bounded): the commands and API entry
points added since issue 13 -- predict, animate, study, map, ROS JSON, plan's new options (--budget,
--objective, the task flags) -- with ragged and mistyped inputs.

Every input must end in exit 0 or 2 (or a usage error) with no traceback, and every API call in a
result or an :class:`~dynshape.errors.InvalidInputError` / :class:`~dynshape.errors.DynshapeError`,
never a raw exception. The counts per entry point are printed at the end (``-s`` to see them).
Inputs that would do real work for long (a whole study, a map's cells) end at the output check,
which each command makes after checking every other flag.
"""

from __future__ import annotations

import collections
import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import arms
from dynshape.cli import main
from dynshape.errors import DynshapeError
from dynshape.planning import HittingPlan, plan_hit

COUNTS: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
FAST = settings(deadline=None, suppress_health_check=list(HealthCheck), derandomize=True, database=None)


@pytest.fixture(scope="module", autouse=True)
def _report_counts():
    yield
    for target, counter in sorted(COUNTS.items()):
        print(
            f"\nfuzz {target}: {sum(counter.values())} inputs, "
            + ", ".join(f"{k}: {v}" for k, v in sorted(counter.items()))
        )


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("fuzz2") / "p.npz"
    plan_hit(arms.reference(), arms.TARGET, arms.HIT_VELOCITY).save(path)
    return path


# -- command lines -----------------------------------------------------------------------------
NUMBER = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-(10**12), 10**12).map(str),
    st.sampled_from(
        [
            "0",
            "-0",
            "1",
            "2",
            "0.5",
            "1e308",
            "-1e308",
            "nan",
            "inf",
            "1e-300",
            "abc",
            "",
            " ",
            "0x10",
            "1_000",
            "٣",
        ]
    ),
)
SMALL = st.sampled_from(["0", "1", "3", "8", "40", "-1", "1e3", "100000", "1000000000000", "x"])
TEXT = st.one_of(st.text(max_size=8), st.sampled_from(["tip", "xy", "xyz", "", "paper", "robust", "a,b"]))
TASK = [
    ("--start-deg", 3, NUMBER),
    ("--start-deg", 2, NUMBER),
    ("--start-velocity-deg", 3, NUMBER),
    ("--hit-time", 1, NUMBER),
    ("--hit-time-window", 2, NUMBER),
    ("--min-run-up", 1, NUMBER),
    ("--ball-velocity", 2, NUMBER),
    ("--ball-velocity", 3, NUMBER),
    ("--direction-tolerance-deg", 1, NUMBER),
]
NOISE = [("--noise-variance", 1, NUMBER), ("--noise-variance", 3, NUMBER), ("--noise-period", 1, NUMBER)]
BAT = [("--bat-width", 1, NUMBER), ("--ball-diameter", 1, NUMBER)]
OPTIONS = {
    "plan": [
        ("--objective", 1, st.sampled_from(["paper", "robust", "hit-probability", "x"])),
        ("--budget", 1, SMALL),
        ("--seed", 1, SMALL),
        ("--method", 1, st.sampled_from(["scan", "random"])),
        *TASK,
        *NOISE,
        *BAT,
        ("--task-axes", 1, TEXT),
    ],
    "predict": [*TASK, *NOISE, *BAT, ("--other-arm", 0, None), ("--task-axes", 1, TEXT), ("--json", 0, None)],
    "animate": [
        ("--fps", 1, NUMBER),
        ("--frame-period", 1, NUMBER),
        ("--trials", 1, SMALL),
        ("--seed", 1, SMALL),
        *NOISE,
        *BAT,
        *TASK[:3],
    ],
    "study": [
        ("--trials", 1, SMALL),
        ("--check-trials", 1, SMALL),
        ("--threads", 1, SMALL),
        ("--seed", 1, SMALL),
        ("--engine", 1, st.sampled_from(["numba", "mujoco", "x"])),
        ("--no-robust", 0, None),
        *TASK,
        *NOISE,
        *BAT,
    ],
    "map": [
        ("--x", 3, NUMBER),
        ("--y", 3, NUMBER),
        ("--z", 3, NUMBER),
        ("--directions-deg", 1, NUMBER),
        ("--speed", 1, NUMBER),
        ("--planners", 1, TEXT),
        ("--trials", 1, SMALL),
        ("--seed", 1, SMALL),
        ("--robust-budget", 1, SMALL),
        ("--workers", 1, SMALL),
        ("--scheduler", 1, TEXT),
        *TASK[3:],
        *NOISE,
    ],
}
EXAMPLES = {"plan": 40, "predict": 100, "animate": 30, "study": 60, "map": 80}
BASE = {
    "plan": ["--target", "0.1", "0.45", "--velocity", "2", "0"],
    "predict": [],
    "animate": [],
    "study": ["--target", "0.1", "0.45", "--velocity", "2", "0"],
    "map": ["--x", "0.1", "0.2", "2", "--y", "0.45", "0.45", "1", "--directions-deg", "0", "--speed", "2"],
}


@st.composite
def argv_for(draw, command: str) -> list[str]:
    argv = [command, *BASE[command]]
    for flag, nargs, values in draw(st.lists(st.sampled_from(OPTIONS[command]), max_size=4)):
        argv.append(flag)
        argv.extend(draw(values) for _ in range(nargs))
    return argv


def _run(capsys, target: str, argv: list[str]) -> None:
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's usage errors
        code = exc.code
    err = capsys.readouterr().err
    assert code in (0, 2), (argv, code, err)
    assert "Traceback" not in err and "Warning" not in err, (argv, err)
    if code == 2 and "usage:" not in err:
        assert err.count("\n") == 1, (argv, err)
    COUNTS[target]["exit 0" if code == 0 else "usage error" if "usage:" in err else "exit 2"] += 1


@pytest.mark.parametrize("command", list(OPTIONS))
def test_random_command_lines(command, capsys, tmp_path, plan_file):
    mine = tmp_path / "mine"  # an existing folder that is no report: a study ends at its check
    mine.mkdir(exist_ok=True)
    (mine / "keep.txt").write_text("keep")
    not_a_store = tmp_path / "file.zarr"  # a file that is no store: a map ends at its check
    not_a_store.write_text("keep")

    @settings(FAST, max_examples=EXAMPLES[command])
    @given(argv=argv_for(command), robust_budget=st.sampled_from(["8", "12"]))
    def check(argv, robust_budget):
        if command == "plan":
            if "robust" in argv or "hit-probability" in argv:  # a robust plan in a few predictions
                argv = [*argv, "--budget", robust_budget]
            argv = [*argv, "--out", str(tmp_path / "p.npz")]
        elif command == "predict":
            argv = [argv[0], str(plan_file), *argv[1:]]
        elif command == "animate":  # a few frames at most: the frame period given last wins
            argv = [
                argv[0],
                str(plan_file),
                *argv[1:],
                "--frame-period",
                "0.2",
                "--out",
                str(tmp_path / "a.gif"),
            ]
        elif command == "study":
            argv = [*argv, "--out", str(mine), "--quiet"]
        elif command == "map":
            argv = [*argv, "--out", str(not_a_store), "--quiet"]
        _run(capsys, command, argv)

    check()
    assert (mine / "keep.txt").read_text() == "keep" and not_a_store.read_text() == "keep"


# -- ROS JSON ------------------------------------------------------------------------------------
JSON = st.recursive(
    st.one_of(
        st.none(),
        st.booleans(),
        st.integers(-(10**20), 10**20),
        st.floats(allow_nan=False),
        st.text(max_size=5),
    ),
    lambda children: st.one_of(
        st.lists(children, max_size=4),
        st.dictionaries(
            st.sampled_from(
                [
                    "joint_names",
                    "points",
                    "header",
                    "positions",
                    "velocities",
                    "accelerations",
                    "effort",
                    "time_from_start",
                    "sec",
                    "nanosec",
                    "x",
                ]
            ),
            children,
            max_size=5,
        ),
    ),
    max_leaves=25,
)


def test_random_ros_messages(plan_file, tmp_path):
    from dynshape.planning.ros import RosJointTrajectory

    good = HittingPlan.load(plan_file).to_joint_trajectory()

    @settings(FAST, max_examples=200)
    @given(
        message=JSON,
        mutate=st.booleans(),
        key=st.sampled_from(["joint_names", "points", "header"]),
        depth=st.integers(0, 3),
        as_text=st.sampled_from([None, "deep", "bytes", "nan"]),
    )
    def check(message, mutate, key, depth, as_text):
        if mutate:  # a real message with one field replaced, at some depth
            msg = json.loads(json.dumps(good))
            if key == "points" and depth:
                point = msg["points"][depth % len(msg["points"])]
                point[sorted(point)[depth % len(point)]] = message
            else:
                msg[key] = message
            message = msg
        path = tmp_path / "m.json"
        if as_text == "deep":
            path.write_text("[" * (1000 * (depth + 1)) + "]" * (1000 * (depth + 1)))
        elif as_text == "bytes":
            path.write_bytes(json.dumps(message).encode()[: 7 * (depth + 1)] + b"\xff\xfe")
        elif as_text == "nan":
            path.write_text(json.dumps(message).replace("0", "NaN", 1))
        else:
            path.write_text(json.dumps(message))
        for call in (lambda: RosJointTrajectory.from_message(message), lambda: RosJointTrajectory.load(path)):
            try:
                call()
                outcome = "read"
            except DynshapeError:
                outcome = "InvalidInputError"
            COUNTS["ROS JSON"][outcome] += 1

    check()


# -- the API: ragged and mistyped inputs -------------------------------------------------------------
LEAF = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**30), 10**30),
    st.none(),
    st.text(max_size=3),
    st.binary(max_size=3),
    st.booleans(),
    st.complex_numbers(max_magnitude=1e3),
)
RAGGED = st.recursive(LEAF, lambda c: st.lists(c, max_size=4) | st.tuples(c, c), max_leaves=10)


def test_random_api_inputs(plan_file):
    import dynshape as ds
    from dynshape.analysis import plan_bat
    from dynshape.noise import GaussianWhiteNoise
    from dynshape.simulation import monte_carlo

    arm = arms.reference()
    plan = HittingPlan.load(plan_file)
    geometry = plan_bat(arm, plan.q[plan.hit_index], plan.hit_velocity, plan.target)
    noise = GaussianWhiteNoise([16.0] * 3)
    calls = {
        "singular_directions(q)": lambda x: ds.singular_directions(arm, x),
        "noise_direction(q)": lambda x: ds.noise_direction(arm, x, 0.1),
        "predict_hit(noise variance)": lambda x: ds.predict_hit(arm, plan, geometry, GaussianWhiteNoise(x)),
        "GaussianWhiteNoise(variance, period)": lambda x: GaussianWhiteNoise([1.0, 1.0, 1.0], period=x),
        "Arm(task_axes)": lambda x: ds.Arm(ds.reference_urdf_path(), "tip", task_axes=x),
        "Arm(gravity)": lambda x: ds.Arm(ds.reference_urdf_path(), "tip", task_axes=(0, 1), gravity=x),
        "monte_carlo(q0)": lambda x: monte_carlo(arm, plan.nominal, noise, trials=3, q0=x),
        "monte_carlo(qd0)": lambda x: monte_carlo(arm, plan.nominal, noise, trials=3, qd0=x),
        "BatSize(bat_width)": lambda x: ds.BatSize(bat_width=x),
        "HitTask(start)": lambda x: ds.HitTask(target=arms.TARGET, velocity=arms.HIT_VELOCITY, start=x).check(
            arm
        ),
    }

    @settings(FAST, max_examples=400)
    @given(name=st.sampled_from(sorted(calls)), value=RAGGED)
    def check(name, value):
        try:
            with np.errstate(all="ignore"):
                calls[name](value)
            outcome = "result"
        except DynshapeError as exc:
            assert "\n" not in str(exc) and str(exc), (name, value, exc)
            outcome = "InvalidInputError"
        COUNTS[f"API {name}"][outcome] += 1

    check()
    assert math.isfinite(sum(sum(c.values()) for c in COUNTS.values()))
