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


@functools.cache
def reference() -> ds.Arm:
    return ds.reference_arm()


@functools.cache
def reference_vertical() -> ds.Arm:
    return ds.reference_arm(vertical=True)


@functools.cache
def ur5() -> ds.Arm:
    return ds.Arm(example_robot_data_urdf(UR5_URDF), "tool0", task_axes=(0, 1, 2))


ALL_ARMS = {"reference": reference, "reference_vertical": reference_vertical, "ur5": ur5}
