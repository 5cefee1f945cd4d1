"""Named test arms and scenarios, shared by tests, examples and benchmarks."""

from __future__ import annotations

import functools
import sysconfig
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
