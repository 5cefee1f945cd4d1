"""Fuzz tests (issue 13, hypothesis, bounded): random command lines, damaged URDFs, mutated plan files.

Every input must end in exit 0 or 2 (or a library error), never a traceback. The counts of inputs
and outcomes per target are printed at the end of the module (run with ``-s`` to see them).
"""

from __future__ import annotations

import collections
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import arms
from dynshape.cli import main
from dynshape.errors import DynshapeError, InvalidInputError, ModelError
from dynshape.model import Arm, reference_urdf_path
from dynshape.planning import HittingPlan, plan_hit

COUNTS: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
FAST = settings(deadline=None, suppress_health_check=list(HealthCheck), derandomize=True, database=None)


@pytest.fixture(scope="module", autouse=True)
def _report_counts():
    yield
    for target, counter in sorted(COUNTS.items()):
        print(f"\nfuzz {target}: {sum(counter.values())} inputs, " + ", ".join(
            f"{k}: {v}" for k, v in sorted(counter.items())))


# -- command lines -----------------------------------------------------------------------------
NUMBER = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-10**12, 10**12).map(str),
    st.sampled_from(["0", "-0", "1e308", "-1e308", "nan", "inf", "1e-300", "0.5", "abc", "", " "]),
)
TEXT = st.one_of(st.text(max_size=8), st.sampled_from(["tip", "xy", "xyz", "", "zz", "universe"]))
COMMON = [("--gravity", 3, NUMBER), ("--task-axes", 1, TEXT), ("--tip", 1, TEXT), ("--json", 0, None)]
OPTIONS = {
    "info": COMMON,
    "singular": [("--q-deg", 3, NUMBER), ("--q-deg", 2, NUMBER), ("--horizon", 1, NUMBER),
                 ("--noise-variance", 1, NUMBER), ("--noise-period", 1, NUMBER), *COMMON],
    "plan": [("--target", 2, NUMBER), ("--velocity", 2, NUMBER), ("--method", 1, st.just("random")),
             ("--seed", 1, NUMBER), ("--k", 1, NUMBER), ("--noise-period", 1, NUMBER),
             ("--bat-width", 1, NUMBER), *COMMON],
    "predict": [("--noise-variance", 1, NUMBER), ("--noise-period", 1, NUMBER), ("--bat-width", 1, NUMBER),
                ("--ball-diameter", 1, NUMBER), *COMMON],
    "reproduce": [("--trials", 1, NUMBER), ("--seed", 1, NUMBER), ("--noise-variance", 1, NUMBER),
                  ("--noise-period", 1, NUMBER), ("--brake-trigger", 1, TEXT), ("--engine", 1, TEXT),
                  ("--force", 0, None)],
}
EXAMPLES = {"info": 60, "singular": 60, "plan": 40, "predict": 40, "reproduce": 40}


@st.composite
def argv_for(draw, command: str) -> list[str]:
    argv = [command]
    for flag, nargs, values in draw(st.lists(st.sampled_from(OPTIONS[command]), max_size=5)):
        argv.append(flag)
        argv.extend(draw(values) for _ in range(nargs))
    if command == "plan" and draw(st.booleans()):  # often a well-formed request, to reach the planner
        argv += ["--target", "0.1", "0.45", "--velocity", draw(st.sampled_from(["2", "0.5", "9"])), "0"]
    return argv


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("fuzzplan") / "p.npz"
    plan_hit(arms.reference(), arms.TARGET, arms.HIT_VELOCITY).save(path)
    return path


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
    mine = tmp_path / "mine"  # reproduce: an existing folder that is not a report (never a 2-minute run)
    mine.mkdir(exist_ok=True)
    (mine / "keep.txt").write_text("keep")

    @settings(FAST, max_examples=EXAMPLES[command])
    @given(argv=argv_for(command))
    def check(argv):
        if command == "plan":
            argv = [*argv, "--out", str(tmp_path / "p.npz")]
        elif command == "predict":
            argv = [argv[0], str(plan_file), *argv[1:]]
        elif command == "reproduce":
            argv = [*argv, "--out", str(mine), "--quiet"]
        _run(capsys, command, argv)

    check()
    assert (mine / "keep.txt").read_text() == "keep"


# -- damaged URDFs -----------------------------------------------------------------------------
REFERENCE = reference_urdf_path().read_text()


def _sub(pattern: str, repl: str, count: int = 1):
    return lambda text, which: re.sub(pattern, repl, text, count=count)


def _nth(pattern: str, repl: str):
    def apply(text: str, which: int) -> str:
        hits = list(re.finditer(pattern, text))
        m = hits[which % len(hits)]
        return text[: m.start()] + m.expand(repl) + text[m.end():]
    return apply


BRANCH = ('<joint name="side" type="revolute"><parent link="link1"/><child link="side_link"/>'
          '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="5" velocity="1"/></joint>'
          '<link name="side_link"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" '
          'iyy="0.1" iyz="0" izz="0.1"/></inertial></link></robot>')
DEFECTS = {
    "negative mass": (_nth(r'<mass value="[^"]*"/>', '<mass value="-1.0"/>'), "mass"),
    "NaN mass": (_nth(r'<mass value="[^"]*"/>', '<mass value="nan"/>'), "mass"),
    "zero axis": (_nth(r'<axis xyz="[^"]*"/>', '<axis xyz="0 0 0"/>'), "axis"),
    "lower > upper": (_nth(r'lower="([^"]*)" upper="([^"]*)"', r'lower="\2" upper="\1"'), "lower < upper"),
    "zero effort": (_nth(r'effort="[^"]*"', 'effort="0"'), "effort"),
    "negative effort": (_nth(r'effort="[^"]*"', 'effort="-3"'), "effort"),
    "inertia not PD": (_nth(r'izz="[^"]*"', 'izz="-0.1"'), "positive definite"),
    "triangle": (_nth(r'izz="[^"]*"', 'izz="9"'), "triangle"),
    "NaN inertia": (_nth(r'ixx="[^"]*"', 'ixx="nan"'), "inertia"),
    "branch": (_sub(r"</robot>", BRANCH), "serial chain"),
    "tip on the world": (_sub(r'<parent link="link3"/>\s*<child link="tip"/>',
                              '<parent link="base"/><child link="tip"/>'), "no joint moves it"),
    "ambiguous tip": (_sub(r'<link name="tip"/>', '<link name="tip"/><joint name="tip" type="fixed">'
                           '<parent link="link2"/><child link="tip2"/></joint><link name="tip2"/>'),
                      "frames are called 'tip'"),
    "not XML": (_sub(r"</robot>", "<robot"), "malformed URDF"),
}


@pytest.mark.parametrize("defect", list(DEFECTS))
def test_each_urdf_defect_is_a_model_error(defect, tmp_path):
    mutate, words = DEFECTS[defect]
    path = tmp_path / "arm.urdf"
    path.write_text(mutate(REFERENCE, 0))
    with pytest.raises(ModelError, match=re.escape(words)):
        Arm(path, "tip", task_axes=(0, 1))


def test_a_one_joint_urdf_for_a_planar_task(tmp_path):
    text = re.sub(r'<joint name="joint2".*?<link name="tip"/>',
                  '<joint name="tip_joint" type="fixed"><parent link="link1"/><child link="tip"/>'
                  '<origin xyz="0.5 0 0"/></joint><link name="tip"/>', REFERENCE, flags=re.S)
    path = tmp_path / "one.urdf"
    path.write_text(text)
    with pytest.raises(ModelError, match="needs at least 2"):
        Arm(path, "tip", task_axes=(0, 1))


def test_random_urdf_defects(tmp_path, capsys):
    @settings(FAST, max_examples=60)
    @given(defect=st.sampled_from(list(DEFECTS)), which=st.integers(0, 5))
    def check(defect, which):
        mutate, _ = DEFECTS[defect]
        path = tmp_path / "arm.urdf"
        path.write_text(mutate(REFERENCE, which))
        with pytest.raises(ModelError):
            Arm(path, "tip", task_axes=(0, 1))
        assert capsys.readouterr().err == ""  # the parser's complaints are not left on stderr
        COUNTS["urdf"][f"ModelError ({defect})"] += 1

    check()


# -- mutated plan files ------------------------------------------------------------------------
def test_mutated_plan_files(plan_file, tmp_path):
    with np.load(plan_file) as z:
        base = {k: z[k] for k in z.files}
    raw = plan_file.read_bytes()
    keys = sorted(base)

    @settings(FAST, max_examples=120)
    @given(kind=st.sampled_from(["drop", "nan", "reshape", "scale", "bytes", "truncate", "dtype"]),
           key=st.sampled_from(keys), pos=st.floats(0, 1), value=st.floats(allow_nan=True))
    def check(kind, key, pos, value):
        path = tmp_path / "m.npz"
        if kind in ("bytes", "truncate"):
            i = int(pos * (len(raw) - 1))
            data = raw[:i] if kind == "truncate" else raw[:i] + bytes([raw[i] ^ 0xFF]) + raw[i + 1:]
            path.write_bytes(data)
        else:
            a = dict(base)
            arr = np.asarray(a[key])
            if kind == "drop":
                del a[key]
            elif kind == "nan" and arr.dtype.kind == "f" and arr.size:
                arr = arr.copy()
                arr.flat[int(pos * (arr.size - 1))] = value
                a[key] = arr
            elif kind == "reshape":
                a[key] = arr.reshape(-1)[:-1] if arr.size > 1 else np.zeros((2, 2))
            elif kind == "scale" and arr.dtype.kind == "f":
                a[key] = arr * value
            elif kind == "dtype":
                a[key] = np.array(["x"] * max(arr.size, 1))
            np.savez(path, **a)
        try:
            HittingPlan.load(path)
            outcome = "loaded"
        except InvalidInputError:
            outcome = "InvalidInputError"
        except DynshapeError as exc:  # pragma: no cover - would be a wrong kind of error
            raise AssertionError(f"{kind} {key}: {type(exc).__name__}: {exc}") from None
        COUNTS["plan load"][outcome] += 1

    check()
