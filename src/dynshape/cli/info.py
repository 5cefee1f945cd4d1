"""``dynshape info``: the arm's joints, limits, link parameters and inertia maxima."""

from __future__ import annotations

import argparse

import numpy as np

from dynshape.cli.options import add_arm_args, add_json_arg, arm_from_args
from dynshape.cli.output import emit, fmt

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_arm_args(p)
    add_json_arg(p)


def run(args: argparse.Namespace) -> int:
    arm = arm_from_args(args)
    maxima = arm.mass_matrix_diagonal_maxima()
    links = arm.link_parameters()
    payload = {
        "urdf": str(arm.urdf_path),
        "tip_frame": arm.tip_frame,
        "task_axes": ["xyz"[a] for a in arm.task_axes],
        "gravity": arm.gravity.tolist(),
        "joints": [
            {
                "name": name,
                "lower_deg": float(np.rad2deg(lo)) if np.isfinite(lo) else None,  # None: unbounded
                "upper_deg": float(np.rad2deg(hi)) if np.isfinite(hi) else None,
                "torque_limit": float(tl),
                "mass": lp.mass,
                "com": lp.com.tolist(),
                "inertia_com": lp.inertia.tolist(),
                "offset": lp.offset.tolist(),
                "damping": float(b),  # the joint dynamics (docs/design.md §8): [N m s/rad], [N m], [kg m^2]
                "friction": float(f),
                "armature": float(a),
            }
            for name, lo, hi, tl, lp, b, f, a in zip(
                arm.joint_names, arm.lower_limits, arm.upper_limits, arm.torque_limits, links,
                arm.joint_damping, arm.joint_friction, arm.joint_armature,
            )
        ],
        "joint_dynamics": arm.joint_dynamics,
        "mass_matrix_diagonal_max": maxima.tolist(),
    }
    lines = [
        f"arm: {arm.urdf_path.name}  task frame '{arm.tip_frame}'  "
        f"task {''.join('xyz'[a] for a in arm.task_axes)}  gravity {fmt(arm.gravity, 2)} m/s^2",
        f"{'joint':<22}{'limits [deg]':>22}{'torque [N m]':>14}{'mass [kg]':>11}"
        f"{'offset [m]':>24}{'COM [m]':>24}",
    ]
    for j in payload["joints"]:
        lim = ("continuous" if j["lower_deg"] is None or j["upper_deg"] is None
               else f"{j['lower_deg']:.1f} .. {j['upper_deg']:.1f}")
        lines.append(
            f"{j['name']:<22}{lim:>22}{j['torque_limit']:>14.2f}{j['mass']:>11.3f}"
            f"{fmt(np.array(j['offset']), 3):>24}{fmt(np.array(j['com']), 3):>24}"
        )
    if arm.has_joint_dynamics:
        lines.append(f"joint friction -b q' - f tanh(q'/{arm.friction_velocity_scale:g} rad/s): "
                     f"b {fmt(arm.joint_damping, 3)} N m s/rad, f {fmt(arm.joint_friction, 3)} N m; "
                     f"armature {fmt(arm.joint_armature, 4)} kg m^2")
    lines.append(f"mass matrix diagonal maxima over the joint range: {fmt(maxima, 3)} kg m^2")
    emit(args, payload, "\n".join(lines))
    return 0
