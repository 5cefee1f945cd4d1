"""``dynshape predict``: a plan's hit probability under torque noise, predicted (no Monte Carlo)."""

from __future__ import annotations

import argparse
import time

from dynshape.cli.options import (
    PAPER_VARIANCE,
    add_arm_args,
    add_bat_args,
    add_json_arg,
    add_noise_args,
    add_plan_arg,
    bat_size,
    noise_from_args,
    plan_from_args,
)
from dynshape.cli.output import emit

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_plan_arg(p)
    add_noise_args(p, default=f"default {PAPER_VARIANCE[0]:g} for every joint, the paper's reading")
    add_bat_args(p)
    add_arm_args(p)
    add_json_arg(p)


def run(args: argparse.Namespace) -> int:
    from dynshape.analysis import predict_hit
    from dynshape.progress import stage_display

    plan, arm = plan_from_args(args)
    noise = noise_from_args(args, arm.n, default=PAPER_VARIANCE)
    # the bat faces u_t at the plan's own hitting configuration, as in the study
    geometry = plan.bat(arm, bat_size(args))
    bar, on_stage = stage_display("predict", 1, lines=False)  # on a terminal only (compiling takes seconds)
    with bar:
        on_stage("[1/1] predicting")
        start = time.perf_counter()
        pred = predict_hit(arm, plan, geometry, noise)
        seconds = time.perf_counter() - start
    payload = pred.summary() | {"plan": str(args.plan), "noise": noise.describe(), "seconds": seconds}
    s = payload
    lat, flags = s["lateral_offset_mm"], "; ".join(pred.flags) or "none"

    def num(x: float | None, spec: str) -> str:
        return "—" if x is None else format(x, spec)

    text = "\n".join([
        f"predicted P(hit) {100 * pred.hit_probability:.1f} %  ({'valid' if pred.valid else 'NOT VALID'}; "
        f"flags: {flags})",
        f"lateral offset at the ball {num(lat['mean'], '.2f')} ± {num(lat['std'], '.2f')} mm, timing std "
        f"{num(s['timing_std_ms'], '.1f')} ms, ball direction std "
        f"{num(s['ball_direction_std_deg'], '.1f')} deg",
        f"noise direction vs u_max at the hit {num(s['noise_direction_vs_umax_deg'], '.1f')} deg; "
        f"predicted in {1e3 * seconds:.0f} ms",
    ])
    emit(args, payload, text)
    return 0
