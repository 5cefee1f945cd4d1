"""Named test arms and scenarios, shared by tests, examples and benchmarks."""

from __future__ import annotations

import functools
import sysconfig
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import dynshape as ds

#: The paper's Fig. 3 comparison motion and hitting configuration, in degrees.
Q0_FIG3_DEG = np.array([26.85, 118.0, 16.25])
QF_DEG = np.array([64.34, 70.35, -95.07])
TARGET = np.array([0.1, 0.45])
HIT_VELOCITY = np.array([2.0, 0.0])


def example_robot_data_urdf(relative: str) -> Path:
    """Path of a URDF shipped by the ``example-robot-data`` package (no loader in this version)."""
    candidates = [
        Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix" / "share" / "example-robot-data",
        Path(sysconfig.get_paths()["data"]) / "share" / "example-robot-data",
    ]
    for base in candidates:
        path = base / "robots" / relative
        if path.is_file():
            return path
    raise FileNotFoundError(f"example-robot-data URDF '{relative}' not found under {candidates}")


UR5_URDF = "ur_description/urdf/ur5_joint_limited_robot.urdf"
PANDA_URDF = "panda_description/urdf/panda.urdf"
KINOVA_URDF = "kinova_description/robots/kinova.urdf"
XARM7_URDF = "xarm_description/urdf/xarm7.urdf"
Z1_URDF = "z1_description/urdf/z1.urdf"
#: The Panda's fingers, half open (panda_finger_joint2 mimics joint1 and follows it).
PANDA_FINGERS = {"panda_finger_joint1": 0.02}


@functools.cache
def reference() -> ds.Arm:
    return ds.reference_arm()


@functools.cache
def reference_vertical() -> ds.Arm:
    return ds.reference_arm(vertical=True)


@functools.cache
def ur5() -> ds.Arm:
    return ds.Arm(example_robot_data_urdf(UR5_URDF), "tool0", task_axes=(0, 1, 2))


def fig3_case() -> tuple[ds.Arm, ds.SampledMotion]:
    """The reference arm and the paper's Fig. 3 comparison motion, sampled (the engines' tests)."""
    from dynshape.planning.comparison import fig3_trajectory

    arm = reference()
    return arm, ds.sample_motion(arm, fig3_trajectory())


def ur5_swing(arm: ds.Arm | None = None) -> tuple[ds.Arm, ds.SampledMotion]:
    """The UR5 (``arm``: a variant of it, e.g. with joint dynamics) and a 0.25 s quintic swing of it
    under gravity, well inside its +-180 deg joint limits (the engines' agreement tests)."""
    arm = ur5() if arm is None else arm
    q0 = np.array([0.2, -1.2, 1.0, -0.8, 0.6, 0.3])
    qf = np.array([0.9, -0.7, 1.6, -1.4, 1.2, -0.4])
    return arm, ds.sample_motion(arm, ds.QuinticTrajectory.from_boundary(q0, qf, 0.25))


@functools.cache
def ur5_fast(factor: float = 3.0) -> ds.Arm:
    """The UR5 with every joint velocity limit ``factor`` times its URDF's (the paper's plans run its
    wrist at 1.3-2.4x the real ones): for the tests of what a 3-D study or map computes on the plans
    it judges."""
    import re
    import tempfile

    text = re.sub(r'velocity="([0-9.eE+-]+)"', lambda m: f'velocity="{factor * float(m.group(1)):g}"',
                  example_robot_data_urdf(UR5_URDF).read_text())
    path = Path(tempfile.mkdtemp(prefix="dynshape-ur5-fast-")) / "ur5_fast.urdf"
    path.write_text(text)
    return ds.Arm(path, "tool0", task_axes=(0, 1, 2))


@functools.cache
def panda() -> ds.Arm:
    """Franka Panda, 7 joints, fingers locked half open; its joint damping (0.003) ignored."""
    return ds.Arm(example_robot_data_urdf(PANDA_URDF), "panda_hand_tcp", task_axes=(0, 1, 2),
                  lock=PANDA_FINGERS, joint_dynamics="ignore")


@functools.cache
def kinova() -> ds.Arm:
    """Kinova j2s6s200, 6 joints, three of them continuous (joints 1, 4, 6)."""
    return ds.Arm(example_robot_data_urdf(KINOVA_URDF), "j2s6s200_end_effector", task_axes=(0, 1, 2))


@functools.cache
def xarm7() -> ds.Arm:
    """UFactory xArm7, 7 joints; its joint damping and friction ignored in every engine."""
    return ds.Arm(example_robot_data_urdf(XARM7_URDF), "link_eef", task_axes=(0, 1, 2),
                  joint_dynamics="ignore")


ALL_ARMS = {"reference": reference, "reference_vertical": reference_vertical, "ur5": ur5, "panda": panda,
            "kinova": kinova, "xarm7": xarm7}


# -- known-good tasks (docs/arms.md lists them; tests/test_known_tasks.py plans each) ------------------
@dataclass(frozen=True)
class KnownTask:
    """A task ``dynshape plan`` solves on one arm, with a plan that passes its own checks.

    ``urdf`` is a path inside example-robot-data (None: the bundled reference arm); ``target`` [m] and
    ``velocity`` [m/s] have one number per task coordinate; ``objective`` is the planner's (None:
    the paper's, whose plan also passes the alignment checks); ``slow`` marks a task whose plan takes
    more than a few seconds (its test is a benchmark).
    """

    name: str
    arm: str  #: the factory in :data:`ALL_ARMS`
    target: tuple[float, ...]
    velocity: tuple[float, ...]
    urdf: str | None = None
    tip: str | None = None
    task_axes: str | None = None
    gravity: tuple[float, ...] | None = None
    lock: tuple[tuple[str, float], ...] = ()
    joint_dynamics: str | None = None
    objective: str | None = None  #: None: the paper's planner (the default of ``dynshape plan``)
    slow: bool = False

    def argv(self, *, robots: str = "$ERD", out: str | None = None) -> list[str]:
        """The ``dynshape plan`` arguments of this task (``robots``: example-robot-data's robots folder)."""
        words = ["plan"]
        if self.urdf is not None:
            words += ["--urdf", f"{robots}/{self.urdf}", "--tip", str(self.tip)]
        if self.task_axes is not None:
            words += ["--task-axes", self.task_axes]
        if self.gravity is not None:
            words += ["--gravity", *(f"{g:g}" for g in self.gravity)]
        for joint, value in self.lock:
            words += ["--lock", f"{joint}={value:g}"]
        if self.joint_dynamics is not None:
            words += ["--joint-dynamics", self.joint_dynamics]
        words += ["--target", *(f"{x:g}" for x in self.target)]
        words += ["--velocity", *(f"{v:g}" for v in self.velocity)]
        if self.objective is not None:
            words += ["--objective", self.objective]
        return [*words, "--out", out or f"{self.name}.npz"]

    def command(self) -> str:
        """The command line docs/arms.md shows for this task."""
        return " ".join(["dynshape", *self.argv()])


def example_robot_data_robots() -> Path:
    """example-robot-data's ``robots`` folder (what ``$ERD`` stands for in docs/arms.md)."""
    return example_robot_data_urdf(UR5_URDF).parents[2]


KNOWN_TASKS = (
    KnownTask("reference", "reference", target=(0.1, 0.45), velocity=(2.0, 0.0)),
    KnownTask("reference-vertical", "reference_vertical", target=(0.3, 0.3), velocity=(1.0607, -1.0607),
              gravity=(0.0, -9.81, 0.0)),
    KnownTask("ur5", "ur5", target=(0.3743, 0.1914, 0.2304), velocity=(1.0607, 1.0607, 0.0),
              urdf=UR5_URDF, tip="tool0"),
    KnownTask("panda", "panda", target=(0.249, -0.014, 1.126), velocity=(0.3536, 0.3536, 0.0),
              urdf=PANDA_URDF, tip="panda_hand_tcp", lock=tuple(PANDA_FINGERS.items()),
              joint_dynamics="ignore"),
    KnownTask("xarm7", "xarm7", target=(0.215, -0.618, 0.244), velocity=(0.3536, 0.3536, 0.0),
              urdf=XARM7_URDF, tip="link_eef", joint_dynamics="ignore"),
)
