"""Hostile input and faults, second round (issue 26): one regression test per finding.

Each test names its finding. Commands run in this process (``main``) where that is enough and in a
real process where the finding is about one (signals, Dask, a crash). No test touches a real device
node: FIFOs are made in a temporary folder. Where a user's earlier file is at stake, the test checks
its bytes.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import arms
import dynshape
from dynshape.cli import main
from dynshape.errors import InvalidInputError, ModelError, OutputError
from dynshape.model import Arm, reference_urdf_path
from dynshape.planning import HittingPlan, plan_hit

#: The source folder of the dynshape under test (the worktree's, or main's with PYTHONPATH).
SRC = str(Path(dynshape.__file__).resolve().parents[1])
REFERENCE = reference_urdf_path().read_text()
PLAN = ["plan", "--target", "0.1", "0.45", "--velocity", "2", "0"]
EARLIER = b"the user's earlier file, not to be lost\n"


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": SRC, "MPLBACKEND": "Agg"}


def _one_line(capsys, argv, match, code=2):
    got = main(argv)
    err = capsys.readouterr().err
    assert got == code, err
    assert err.count("\n") == 1 and match in err, err
    assert "Traceback" not in err
    return err


def _urdf(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("plan") / "p.npz"
    plan_hit(arms.reference(), arms.TARGET, arms.HIT_VELOCITY).save(path)
    return path


# -- finding: a kinematic cycle crashed info and plan (segfault, exit 139) ------------------------
CYCLE = REFERENCE.replace("</robot>", '<joint name="closing" type="revolute"><parent link="link3"/>'
                          '<child link="link1"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="5" '
                          'velocity="1"/></joint></robot>')


@pytest.mark.parametrize("command", [["info"], [*PLAN, "--out", "p.npz"]])
def test_a_kinematic_cycle_is_one_line_in_a_real_process(tmp_path, command):
    path = _urdf(tmp_path, "cycle.urdf", CYCLE)
    argv = [sys.executable, "-m", "dynshape.cli", *command, "--urdf", str(path), "--tip", "tip"]
    proc = subprocess.run(argv, cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and "child of 2 joints" in proc.stderr, proc.stderr


# -- finding: URDF numbers accepted as if valid (velocity 0, effort 1e308) -------------------------
REV1 = 'effort="170" velocity="20"'


@pytest.mark.parametrize(("old", "new", "words"), [
    (REV1, 'effort="170" velocity="0"', "velocity limit must be a number > 0"),
    (REV1, 'effort="170" velocity="-3"', "velocity limit must be a number > 0"),
    (REV1, 'effort="170" velocity="nan"', "velocity limit"),
    (REV1, 'effort="170" velocity="1e308"', "at most 10000 rad/s"),
    (REV1, 'effort="1e308" velocity="20"', "at most 1e+06 N m"),
    ('<mass value="10.0"/>', '<mass value="1e308"/>', "from 0 to 10000 kg"),
    ('izz="0.976"', 'izz="1e300"', "within ±10000 kg m^2"),
    ('<origin xyz="0.2 0 0" rpy="0 0 0"/>', '<origin xyz="1e308 0 0" rpy="0 0 0"/>', "xyz within ±1000 m"),
    ('<origin xyz="0.18 0 0" rpy="0 0 0"/>', '<origin xyz="nan 0 0" rpy="0 0 0"/>', "<inertial> has <origin"),
    ('lower="-3.14159265358979"', 'lower="-1e308"', "within ±1000"),
])
def test_urdf_sanity_bounds(tmp_path, old, new, words):
    assert old in REFERENCE
    path = _urdf(tmp_path, "arm.urdf", REFERENCE.replace(old, new, 1))
    with pytest.raises(ModelError, match=re.escape(words)):
        Arm(path, "tip", task_axes=(0, 1))


def test_urdf_velocity_zero_is_refused_by_plan(tmp_path, capsys):
    path = _urdf(tmp_path, "arm.urdf", REFERENCE.replace(REV1, 'effort="170" velocity="0"'))
    out = tmp_path / "p.npz"
    _one_line(capsys, [*PLAN, "--urdf", str(path), "--tip", "tip", "--task-axes", "xy", "--gravity", "0", "0",
                       "0", "--out", str(out)], "velocity limit must be a number > 0")
    assert not out.exists()


# -- finding: SO-101's URDF refused (a 1e-9 kg point mass with zero inertia on a frame link) ------
SO101_FRAME = ('<link name="tip"/><joint name="gripper_frame_joint" type="fixed"><parent link="tip"/>'
               '<child link="gripper_frame_link"/><origin xyz="0.01 0 0" rpy="0 0 0"/></joint>'
               '<link name="gripper_frame_link"><inertial><origin xyz="0 0 0" rpy="0 0 0"/>'
               '<mass value="1e-9"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>'
               '</link>')


def test_a_near_massless_frame_link_with_zero_inertia_is_accepted(tmp_path, capsys):
    path = _urdf(tmp_path, "so101ish.urdf", REFERENCE.replace('<link name="tip"/>', SO101_FRAME))
    arm = Arm(path, "gripper_frame_link", task_axes=(0, 1), gravity=(0, 0, 0))
    reference = arms.reference()
    q = np.array([0.3, 0.8, -0.5])
    tip = reference.position(q) + reference.rotation(q)[:2, 0] * 0.01
    assert np.allclose(arm.position(q), tip, atol=1e-12)  # the frame 10 mm past the reference tip
    assert np.allclose(arm.mass_matrix(q), reference.mass_matrix(q), atol=1e-8)  # 1e-9 kg changes nothing
    out = tmp_path / "p.npz"
    assert main([*PLAN, "--urdf", str(path), "--tip", "gripper_frame_link", "--task-axes", "xy", "--gravity",
                 "0", "0", "0", "--out", str(out)]) == 0, capsys.readouterr().err
    capsys.readouterr()
    # the MuJoCo plant builds from it too: a few trials on that engine
    assert main(["simulate", str(out), "--trials", "4", "--engine", "mujoco", "--json"]) == 0
    assert "Traceback" not in capsys.readouterr().err


def test_the_so101_urdf_of_example_robot_data_builds():
    """The real SO-101 (example-robot-data, installed with the tests' dependencies): its
    gripper_frame_link carries 1e-9 kg and zero inertia."""
    try:
        path = arms.example_robot_data_urdf("so_arm_description/urdf/so101.urdf")
    except FileNotFoundError:
        pytest.skip("example-robot-data has no SO-101 here")
    arm = Arm(path, "gripper_frame_link", task_axes=(0, 1, 2), lock={"gripper": 0.0})
    assert arm.n == 5 and np.all(np.isfinite(arm.mass_matrix(arm.range_middle)))


def test_a_zero_inertia_link_of_real_mass_is_still_refused(tmp_path):
    text = REFERENCE.replace('<link name="tip"/>', SO101_FRAME.replace('value="1e-9"', 'value="2"'))
    with pytest.raises(ModelError, match="not positive definite"):
        Arm(_urdf(tmp_path, "a.urdf", text), "gripper_frame_link", task_axes=(0, 1))


# -- finding: plan on a continuous-joint URDF: OverflowError in phase 1 ---------------------------
def test_plan_on_a_continuous_joint_urdf(tmp_path, capsys):
    text = REFERENCE.replace('<joint name="joint1" type="revolute">',
                             '<joint name="joint1" type="continuous">')
    path = _urdf(tmp_path, "cont.urdf", text)
    out = tmp_path / "p.npz"
    code = main([*PLAN, "--urdf", str(path), "--tip", "tip", "--task-axes", "xy", "--gravity", "0", "0", "0",
                 "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 0 and "Traceback" not in err, err
    plan = HittingPlan.load(out)
    arm = Arm(path, "tip", task_axes=(0, 1), gravity=(0, 0, 0))
    assert np.linalg.norm(arm.position(plan.q[plan.hit_index]) - arms.TARGET) < 1e-4


# -- finding: data lost (--ros-json over --out), partial output (a read-only --ros-json folder) ---
def _earlier(path: Path) -> Path:
    path.write_bytes(EARLIER)
    return path


@pytest.mark.parametrize(("flags", "match"), [
    (["--out", "{d}/p.npz", "--ros-json", "{d}/p.npz"], "--ros-json '{d}/p.npz' ends in '.npz'"),
    (["--out", "{d}/plan", "--ros-json", "{d}/plan"], "is the same file as --out"),
    (["--out", "{d}/plan", "--csv", "{d}/./plan"], "is the same file as --out"),
    (["--out", "{d}/plan", "--csv", "{d}/link"], "is the same file as --out"),
    (["--out", "{d}/x.csv"], "--out '{d}/x.csv' ends in '.csv' but is written as NPZ"),
    (["--out", "{d}/p.npz", "--csv", "{d}/p.json"], "--csv '{d}/p.json' ends in '.json'"),
])
def test_outputs_of_one_plan_are_distinct_and_of_their_format(tmp_path, capsys, flags, match):
    d = str(tmp_path)
    for name in ("p.npz", "plan", "x.csv", "p.json"):
        _earlier(tmp_path / name)
    os.link(tmp_path / "plan", tmp_path / "link")
    argv = [*PLAN, *(f.format(d=d) for f in flags)]
    _one_line(capsys, argv, match.format(d=d))
    for name in ("p.npz", "plan", "x.csv", "p.json", "link"):
        assert (tmp_path / name).read_bytes() == EARLIER


def test_plan_out_with_a_trailing_slash_writes_nothing(tmp_path, capsys):
    _one_line(capsys, [*PLAN, "--out", f"{tmp_path}/p.npz/"], "it names a folder")
    assert list(tmp_path.iterdir()) == []


def _read_only_folder(path: Path):
    """A folder this process cannot write in, even as root (chattr +i), or None."""
    path.mkdir()
    if os.geteuid() != 0:
        path.chmod(0o555)
        return path
    made = shutil.which("chattr") and subprocess.run(["chattr", "+i", str(path)], capture_output=True)
    if made and made.returncode == 0:
        return path
    return None


def test_ros_json_in_a_read_only_folder_writes_nothing(tmp_path, capsys):
    out = _earlier(tmp_path / "p.npz")
    ro = _read_only_folder(tmp_path / "ro")
    if ro is None:
        pytest.skip("no way to make a read-only folder here")
    try:
        _one_line(capsys, [*PLAN, "--out", str(out), "--ros-json", str(ro / "x.json")], "--ros-json")
        assert out.read_bytes() == EARLIER  # the plan was not written either
        assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no temporary left
    finally:
        subprocess.run(["chattr", "-i", str(ro)], capture_output=True)
        ro.chmod(0o755)


def test_all_outputs_are_written_together_or_none(tmp_path, plan_file):
    from dynshape.fileio import atomic_write_all

    plan = HittingPlan.load(plan_file)
    first, second = _earlier(tmp_path / "a.npz"), _earlier(tmp_path / "b.csv")

    def broken(fh):
        fh.write(b"half")
        raise OSError(28, "No space left on device")

    with pytest.raises(OutputError, match="No space left on device"):
        atomic_write_all([(first, plan.npz_writer()), (second, broken)])
    assert first.read_bytes() == EARLIER and second.read_bytes() == EARLIER
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.npz", "b.csv"]  # no temporary left
    atomic_write_all([(first, plan.npz_writer()), (second, plan.csv_writer())])
    assert HittingPlan.load(first).t.size == plan.t.size
    assert second.read_text().startswith("t,q_joint1")


def test_a_fifo_as_one_of_the_outputs_writes_nothing(tmp_path, capsys):
    out = _earlier(tmp_path / "p.npz")
    os.mkfifo(tmp_path / "pipe.json")
    _one_line(capsys, [*PLAN, "--out", str(out), "--ros-json", str(tmp_path / "pipe.json")], "FIFO")
    assert out.read_bytes() == EARLIER


# -- finding: raw exceptions of the commands ------------------------------------------------------
@pytest.mark.parametrize(("flags", "match"), [
    (["--fps", "0"], "`--fps` must be > 0"),
    (["--fps", "-1"], "`--fps` must be > 0"),
    (["--fps", "nan"], "`--fps` must be finite"),
    (["--fps", "inf"], "`--fps` must be finite"),
    (["--fps", "1e9"], "`--fps` must be at most 100"),
    (["--frame-period", "0"], "`--frame-period` must be > 0"),
    (["--frame-period", "1e308"], "`--frame-period` must be at most 10 s"),
    (["--frame-period", "nan"], "`--frame-period` must be finite"),
    (["--trials", "100000000", "--noise-variance", "1"], "`--trials` must be an integer from 0 to 1000"),
])
def test_animate_bounds_up_front(tmp_path, capsys, plan_file, flags, match):
    """Checked before anything else, the output included: the --out here is a FIFO (which the
    command would refuse next), so no drawing ever starts."""
    os.mkfifo(tmp_path / "a.gif")
    _one_line(capsys, ["animate", str(plan_file), *flags, "--out", str(tmp_path / "a.gif")], match)
    assert [p.name for p in tmp_path.iterdir()] == ["a.gif"]


def test_animate_frame_count_is_bounded(plan_file):
    from dynshape.report.animation import MAX_FRAMES, check_frame_count, frame_count

    plan = HittingPlan.load(plan_file)
    assert frame_count(plan.t.size, 1, 100.0) <= MAX_FRAMES  # the finest frames at the fastest rate fit
    with pytest.raises(InvalidInputError, match=f"more than the {MAX_FRAMES} allowed"):
        check_frame_count(frame_count(10**6, 1, 100.0), "--frame-period", "--fps")


@pytest.mark.parametrize(("argv", "match"), [
    (["singular", "--q-deg", "10", "20", "30", "--horizon", "1e308"], "`horizon` must be at most 1000 s"),
    ([*PLAN, "--objective", "robust", "--bat-width", "1e308"], "`bat_width` must be from 1e-06 to 10 m"),
    ([*PLAN, "--objective", "robust", "--ball-diameter", "1e-300"], "`ball_diameter` must be from 1e-06"),
    (["study", "--target", "0.1", "0.45", "--velocity", "2", "0", "--check-trials", "1000000000000",
      "--quiet"], "`check_trials` must be an integer from 1 to 1000000"),
    (["study", "--target", "0.1", "0.45", "--velocity", "2", "0", "--threads", "100000", "--quiet"],
     "`threads` must be an integer from 1 to 256"),
    (["simulate", "PLAN", "--threads", "100000"], "`threads` must be an integer from 1 to 256"),
    (["study", "--target", "0.1", "0.45", "--velocity", "2", "0", "--trials", "1000000", "--quiet"],
     "the study's Monte Carlo: 1000000 trials x at least 200 steps would need about"),
])
def test_counts_rates_and_sizes_bounded_up_front(tmp_path, capsys, plan_file, argv, match):
    """A study's --out is a folder of the user's (which the study refuses after its other checks):
    the bound must come first, and no study starts."""
    argv = [str(plan_file) if a == "PLAN" else a for a in argv]
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "keep.txt").write_bytes(EARLIER)
    if argv[0] in ("plan",):
        argv += ["--out", str(tmp_path / "p.npz")]
    if argv[0] == "study":
        argv += ["--out", str(mine)]
    _one_line(capsys, argv, match)
    assert [p.name for p in tmp_path.iterdir()] == ["mine"] and (mine / "keep.txt").read_bytes() == EARLIER


def test_predict_refuses_a_huge_bat(capsys, plan_file):
    _one_line(capsys, ["predict", str(plan_file), "--bat-width", "1e308"], "`bat_width` must be from")


def test_ros_json_nested_deeply_is_one_error(tmp_path):
    from dynshape.planning.ros import RosJointTrajectory

    path = tmp_path / "deep.json"
    path.write_text("[" * 200_000 + "]" * 200_000)
    with pytest.raises(InvalidInputError, match="nested too deeply"):
        RosJointTrajectory.load(path)
    path.write_text('{"joint_names": ["a"], "points": ' + "[" * 100_000 + "]" * 100_000 + "}")
    with pytest.raises(InvalidInputError):
        RosJointTrajectory.load(path)


# -- finding: raw exceptions in the API -----------------------------------------------------------
RAGGED = [[0.1, 0.2], [0.3]]


def test_ragged_and_mistyped_api_inputs_are_invalid_input(plan_file):
    from dynshape.analysis import plan_bat, predict_hit, singular_directions
    from dynshape.noise import GaussianWhiteNoise
    from dynshape.simulation import monte_carlo

    arm = arms.reference()
    plan = HittingPlan.load(plan_file)
    geometry = plan_bat(arm, plan.q[plan.hit_index], plan.hit_velocity, plan.target)
    noise = GaussianWhiteNoise([16.0] * 3)
    calls = {
        "singular_directions": lambda: singular_directions(arm, RAGGED),
        "singular_directions 2": lambda: singular_directions(arm, [0.1, [0.2, 0.3], 0.4]),
        "predict_hit": lambda: predict_hit(arm, plan, geometry, GaussianWhiteNoise(RAGGED)),
        "plan_hit": lambda: plan_hit(arm, RAGGED, [1.0, 0.0]),
        "task_axes='xy'": lambda: Arm(reference_urdf_path(), "tip", task_axes="xy"),
        "task_axes=None": lambda: Arm(reference_urdf_path(), "tip", task_axes=None),
        "task_axes=[0, [1]]": lambda: Arm(reference_urdf_path(), "tip", task_axes=[0, [1]]),
        "monte_carlo q0=b'x'": lambda: monte_carlo(arm, plan.nominal, noise, trials=4, q0=b"x"),
        "monte_carlo q0 ragged": lambda: monte_carlo(arm, plan.nominal, noise, trials=4, q0=RAGGED),
        "monte_carlo qd0='abc'": lambda: monte_carlo(arm, plan.nominal, noise, trials=4, qd0="abc"),
    }
    for name, call in calls.items():
        with pytest.raises(InvalidInputError) as info:
            call()
        assert "\n" not in str(info.value), (name, str(info.value))


def test_a_scalar_noise_variance_says_how_to_give_it():
    from dynshape.noise import GaussianWhiteNoise

    with pytest.raises(InvalidInputError, match=re.escape("GaussianWhiteNoise.isotropic(16.0, n)")):
        GaussianWhiteNoise(16.0)
    assert np.array_equal(GaussianWhiteNoise.isotropic(16.0, 3).variance, [16.0] * 3)


# -- finding: a plan file whose target, torques or q disagree with its own motion loads ------------
@pytest.mark.parametrize(("key", "edit", "words"), [
    ("target", lambda a: a + np.array([0.05, 0.0]), "the tip at t_hit is"),
    ("tau", lambda a: a * 1.01, "the stored torques `tau` are off the inverse dynamics"),
    ("q", lambda a: np.where(np.arange(a.shape[0])[:, None] == 100, a + 0.01, a), "`q` disagrees with"),
    ("p", lambda a: a + 1e-3, "the stored task points `p`"),
    ("achieved_velocity", lambda a: a * 1.1, "`achieved_velocity`"),
])
def test_a_plan_file_inconsistent_with_itself_is_refused(tmp_path, plan_file, key, edit, words):
    with np.load(plan_file) as z:
        arrays = {k: z[k] for k in z.files}
    arrays[key] = edit(arrays[key])
    path = tmp_path / "edited.npz"
    np.savez(path, **arrays)
    with pytest.raises(InvalidInputError, match=re.escape(words)):
        HittingPlan.load(path)


def test_every_plan_the_project_writes_loads(tmp_path, capsys):
    """The load checks pass for the paper's plan, the robust one, and one kept with failed checks."""
    runs = [[*PLAN], [*PLAN, "--objective", "robust", "--budget", "60"],
            ["plan", "--target", "0.3", "0.3", "--velocity", "0.1", "0", "--allow-failed-checks"]]
    for i, argv in enumerate(runs):
        out = tmp_path / f"p{i}.npz"
        assert main([*argv, "--out", str(out)]) == 0, capsys.readouterr().err
        HittingPlan.load(out)
    capsys.readouterr()


# -- finding: Ctrl-C during start-up printed a KeyboardInterrupt traceback ------------------------
@pytest.mark.parametrize(("sig", "code", "word"), [(signal.SIGINT, 130, "interrupted"),
                                                   (signal.SIGTERM, 143, "terminated")])
def test_a_signal_during_the_start_up_imports_is_one_line(tmp_path, sig, code, word):
    """The signal is sent once the child has imported the first of NumPy's modules (``-X importtime``
    says when): it lands in the middle of the imports of the start-up, which were unguarded."""
    argv = [sys.executable, "-X", "importtime", "-c", "import sys; from dynshape.cli import main; "
            "sys.exit(main())", *PLAN, "--out", str(tmp_path / "p.npz")]
    proc = subprocess.Popen(argv, env=_env(), cwd=tmp_path, stderr=subprocess.PIPE, stdout=subprocess.PIPE,
                            text=True)
    assert proc.stderr is not None
    lines = []
    for line in proc.stderr:
        lines.append(line)
        if re.search(r"\|\s+numpy\.", line.rstrip()):  # NumPy is being imported: the first of its modules
            proc.send_signal(sig)
            break
    _, rest = proc.communicate(timeout=300)
    lines += rest.splitlines(keepends=True)
    told = [line for line in lines if not line.startswith("import time:")]
    assert proc.returncode == code, "".join(told)
    assert told == [f"dynshape plan: {word}\n"], "".join(told)


def test_the_entry_point_imports_nothing_heavy():
    proc = subprocess.run([sys.executable, "-X", "importtime", "-c", "import dynshape.cli"], env=_env(),
                          capture_output=True, text=True, timeout=120)
    heavy = [line for line in proc.stderr.splitlines()
             if re.search(r"\|\s+(numpy|pinocchio|mujoco|numba|scipy)$", line)]
    assert proc.returncode == 0 and heavy == [], heavy


# -- findings of the map store ----------------------------------------------------------------------
MAP = ["map", "--x", "0.1", "0.1", "1", "--y", "0.45", "0.45", "1", "--directions-deg", "0", "--speed", "2",
       "--planners", "paper", "--trials", "40", "--quiet"]


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    """A finished one-cell map store, made by a real ``dynshape map`` process (its stderr kept)."""
    folder = tmp_path_factory.mktemp("store")
    proc = subprocess.run([sys.executable, "-m", "dynshape.cli", *MAP, "--workers", "1", "--out", "m.zarr"],
                          cwd=folder, env=_env(), capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return folder / "m.zarr", proc.stderr


def _copy(store, tmp_path) -> Path:
    path = tmp_path / "m.zarr"
    shutil.copytree(store[0], path)
    return path


def test_a_normal_map_exit_is_quiet(store):
    assert store[1] == "", store[1]  # no worker-kill warnings of Dask on every normal exit


def test_a_resume_of_a_finished_store_is_the_same_map(store, tmp_path, capsys):
    path = _copy(store, tmp_path)
    assert main([*MAP, "--out", str(path), "--json"]) == 0
    assert '"feasible_cells": 1' in capsys.readouterr().out


ARM2 = REFERENCE.replace('<origin xyz="0.2 0 0" rpy="0 0 0"/>\n    <axis xyz="0 0 1"/>\n    <limit '
                         'lower="-2.79252680319093" upper="2.79252680319093" effort="6.3"',
                         '<origin xyz="0.3 0 0" rpy="0 0 0"/>\n    <axis xyz="0 0 1"/>\n    <limit '
                         'lower="-2.79252680319093" upper="2.79252680319093" effort="6.3"')


@pytest.mark.parametrize(("flags", "words"), [
    # the paper's noise given: a URDF arm's map defaults to per-motor noise, which would differ first
    (["--urdf", "ARM2", "--tip", "tip", "--task-axes", "xy", "--gravity", "0", "0", "0",
      "--noise-variance", "16"], "its effective URDF (sha256) is"),
    (["--gravity", "0", "-9.81", "0"], "its gravity is [0.0, 0.0, 0.0], asked [0.0, -9.81, 0.0]"),
    (["--trials", "41"], "its trials is 40, asked 41"),
    (["--seed", "3"], "its seed is 0, asked 3"),
    (["--noise-variance", "3"], "its noise is"),
    (["--direction-tolerance-deg", "20"], "its task is"),
])
def test_a_resume_that_differs_is_refused_naming_the_difference(store, tmp_path, capsys, flags, words):
    assert ARM2 != REFERENCE
    arm2 = _urdf(tmp_path, "arm2.urdf", ARM2)
    path = _copy(store, tmp_path)
    argv = [*MAP, *(str(arm2) if f == "ARM2" else f for f in flags), "--out", str(path)]  # the last flag wins
    _one_line(capsys, argv, words)


def _no_chunk(path):
    (path / "paper_simulated" / "0.0.0.0").unlink()


def _no_chunks(path):
    for var in path.glob("paper_*"):
        for chunk in var.glob("0.*"):
            chunk.unlink()


def _bad_attrs(path):
    (path / ".zattrs").write_text('{"noise": ')
    (path / ".zmetadata").unlink(missing_ok=True)


def _bad_chunk(path):
    (path / "paper_simulated" / "0.0.0.0").write_bytes(b"garbage garbage garbage")


def _foreign(path):
    shutil.rmtree(path)
    path.mkdir()
    (path / ".zgroup").write_text('{"zarr_format": 2}')


def _truncated_metadata(path):
    meta = path / ".zmetadata"
    meta.write_bytes(meta.read_bytes()[:100])


@pytest.mark.parametrize(("damage", "words"), [
    (_no_chunk, "has missing or damaged data at the target x = 0.1, y = 0.45"),
    (_no_chunks, "has missing or damaged data"),
    (_bad_attrs, "cannot be read as a map"),
    (_bad_chunk, "has damaged data"),
    (_foreign, "records no map definition"),
    (_truncated_metadata, "cannot be read as a map"),
])
def test_a_damaged_incomplete_or_foreign_store_is_refused(store, tmp_path, capsys, damage, words):
    path = _copy(store, tmp_path)
    damage(path)
    _one_line(capsys, [*MAP, "--out", str(path)], words)


@pytest.mark.parametrize(("flags", "words"), [
    (["--workers", "0"], "`--workers` must be an integer from 1 to 64, got 0"),
    (["--workers", "100000"], "`--workers` must be an integer from 1 to 64"),
    (["--scheduler", "nonsense"], "--scheduler 'nonsense' is not an address of a Dask scheduler"),
    (["--trials", "999999"], "would need about"),
    (["--trials", "1000000000000"], "`--trials` must be an integer from 1 to 1000000"),
])
def test_map_options_are_one_line_before_any_work(tmp_path, capsys, flags, words):
    """The --out is a file of the user's (which the map refuses after its other checks): each bound
    must come first, and no cluster starts."""
    mine = _earlier(tmp_path / "mine.zarr")
    _one_line(capsys, [*MAP, *flags, "--out", str(mine)], words)
    assert [p.name for p in tmp_path.iterdir()] == ["mine.zarr"] and mine.read_bytes() == EARLIER


def test_map_out_under_a_missing_folder_creates_nothing(tmp_path, capsys):
    _one_line(capsys, [*MAP, "--out", str(tmp_path / "no" / "such" / "m.zarr")], "does not exist")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("delay", [1.0, 2.0])
def test_sigterm_while_the_map_cluster_starts_is_one_line(tmp_path, delay):
    """SIGTERM a second or two after the template is written: while the LocalCluster starts (main
    printed the 28-line traceback of Dask's exit handler there, and the scheduler's warnings)."""
    proc = subprocess.Popen([sys.executable, "-m", "dynshape.cli", *MAP, "--x", "0.1", "0.2", "2", "--out",
                             "t.zarr"], cwd=tmp_path, env=_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not (tmp_path / "t.zarr" / ".zgroup").exists() and time.monotonic() < deadline:
        time.sleep(0.05)  # the template is written just before the cluster starts
    time.sleep(delay)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert err == "dynshape map: terminated\n", err


def test_dask_logging_is_kept_off_the_terminal():
    """The worker-kill warnings Dask prints at a normal close (from the nanny, in this process) and
    any worker's warnings (in its own process) are not shown once the map has quietened Dask."""
    code = ("import logging\n"
            "from dynshape.cli.map import quiet_dask\n"
            "quiet_dask()\n"
            "from distributed import Client, LocalCluster\n"
            "cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=True,\n"
            "                       dashboard_address=':0')\n"
            "client = Client(cluster)\n"
            "client.run(lambda: logging.getLogger('distributed.worker').warning('a worker warning'))\n"
            "logging.getLogger('distributed.nanny').warning('Worker process still alive after 4.0 seconds, "
            "killing')\n"
            "client.close()\n"
            "cluster.close()\n")
    proc = subprocess.run([sys.executable, "-c", code], env=_env(), capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr


def test_map_scheduler_that_does_not_answer_is_one_line(tmp_path, capsys):
    _one_line(capsys, [*MAP, "--scheduler", "tcp://127.0.0.1:9", "--out", str(tmp_path / "m.zarr")],
              "--scheduler 'tcp://127.0.0.1:9': cannot reach a Dask scheduler there")


_LOST_SIGNAL = r"""
import gc, os, signal, sys, weakref
from dynshape.cli.guard import run_guarded

def run():
    class Box:
        pass
    def callback(ref):  # the handler runs in here, where Python only reports what it raises
        os.kill(os.getpid(), signal.SIG{name})
        for _ in range(100000):
            pass
    box = Box()
    ref = weakref.ref(box, callback)
    del box
    gc.collect()
    print("went on", file=sys.stderr)
    return 0

sys.exit(run_guarded("x", run))
"""


@pytest.mark.parametrize(("name", "code", "word"), [("TERM", 143, "terminated"), ("INT", 130, "interrupted")])
def test_a_signal_whose_exception_a_callback_swallows_still_ends_the_command(name, code, word):
    """The race the start-up signal test above hit once in CI: a signal handled inside a weakref
    callback of the import system raised its exception where Python only reports it ("Exception
    ignored in ..."), and the command went on to exit 0. Made deterministic here: the command ends
    with the signal's code and its one line, after what it was doing."""
    proc = subprocess.run([sys.executable, "-c", _LOST_SIGNAL.replace("{name}", name)], env=_env(),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == code, proc.stderr
    assert proc.stderr == f"went on\ndynshape x: {word}\n"
