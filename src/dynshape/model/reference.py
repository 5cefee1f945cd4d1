"""The reference arm: the paper's three-revolute-joint planar arm, shipped with the package."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from dynshape.model.arm import Arm

__all__ = ["REFERENCE_TIP", "reference_arm", "reference_urdf_path"]

#: Name of the reference arm's task frame (the bat centre, the tip of link 3).
REFERENCE_TIP = "tip"


def reference_urdf_path() -> Path:
    """Path of the reference arm's URDF shipped inside the package (the paper's Fig. 2 arm)."""
    return Path(str(resources.files("dynshape") / "robots" / "reference_arm.urdf"))


def reference_arm(*, vertical: bool = False) -> Arm:
    """The paper's three-revolute-joint planar arm (docs/design.md §3) as an :class:`Arm`.

    It moves in the horizontal x-y plane, so it has no gravity, as in the paper. With
    ``vertical=True`` the same arm hangs in a vertical plane (gravity 9.81 m/s^2 along -y),
    which is useful to exercise the gravity terms of the analysis.
    """
    gravity = (0.0, -9.81, 0.0) if vertical else (0.0, 0.0, 0.0)
    return Arm(reference_urdf_path(), REFERENCE_TIP, task_axes=(0, 1), gravity=gravity)
