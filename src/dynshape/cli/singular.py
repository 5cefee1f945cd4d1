"""``dynshape singular``: sigma, u_max and the task point at a configuration (and the noise direction)."""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from dynshape.cli.options import add_arm_args, add_json_arg, add_noise_args, arm_from_args, noise_from_args
from dynshape.cli.output import emit, fmt
from dynshape.errors import InvalidInputError

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--q-deg", type=float, nargs="+", required=True, metavar="Q",
                   help="joint angles in degrees")
    p.add_argument("--horizon", type=float, default=None, metavar="SECONDS",
                   help="also the noise direction: the top axis of the task error that white torque "
                        "noise builds from rest over this horizon in s")
    add_noise_args(p, default="for --horizon; W = variance x period; default: W = identity N^2 m^2 s",
                   models=False)
    add_arm_args(p)
    add_json_arg(p)


def run(args: argparse.Namespace) -> int:
    from dynshape.analysis import singular_directions

    arm = arm_from_args(args)
    q = np.deg2rad(arm.check_q(args.q_deg, "--q-deg"))  # the library's check names the flag
    if args.horizon is None and (args.noise_variance is not None or args.noise_period is not None):
        raise InvalidInputError("--noise-variance and --noise-period need --horizon")
    nd = None
    if args.horizon is not None:
        from dynshape.analysis.noise_at_rest import noise_direction
        from dynshape.validation import as_positive

        horizon = as_positive("--horizon", args.horizon)
        nd = noise_direction(arm, q, horizon, noise=noise_from_args(args, arm.n))
    sd = singular_directions(arm, q)
    pos = arm.position(q)
    payload: dict[str, Any] = {
        "q_deg": list(map(float, args.q_deg)),
        "position": pos.tolist(),
        "sigma": sd.sigma.tolist(),
        "u_max": sd.u_max.tolist(),
        "ratio": float(sd.ratio) if np.isfinite(sd.ratio) else None,
    }
    lines = [
        f"task point  {fmt(pos)} m",
        f"sigma       {fmt(sd.sigma)}",
        f"u_max       {fmt(sd.u_max)}",
        f"sigma1/sigma2 {float(sd.ratio):.3f}",
    ]
    if nd is not None:
        payload["noise_direction"] = {
            "horizon_s": nd.horizon,
            "direction": nd.direction.tolist(),
            "std_m": nd.std.tolist(),
            "covariance_m2": nd.covariance.tolist(),
            "angle_to_u_max_deg": float(np.rad2deg(nd.angle_to_u_max)),
        }
        lines += [
            f"noise dir   {fmt(nd.direction)}  (white torque noise from rest over {nd.horizon:g} s)",
            f"noise std   {fmt(nd.std * 1e3, 3)} mm  {np.rad2deg(nd.angle_to_u_max):.2f} deg from u_max",
        ]
    emit(args, payload, "\n".join(lines))
    return 0
