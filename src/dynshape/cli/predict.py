"""``dynshape predict``: a plan's hit probability under torque noise, predicted (no Monte Carlo).

The plan is judged by its own task (:attr:`HittingPlan.task <dynshape.planning.HittingPlan.task>`),
or with ``--ball-velocity`` / ``--direction-tolerance-deg`` by another ball or success criterion
(:func:`~dynshape.cli.task_options.judged_task`); the flags that shape a swing are refused.
"""

from __future__ import annotations

import argparse
import time

from dynshape.cli.control_options import (
    add_controller_args,
    controller_from_args,
    controller_lines,
    controller_payload,
)
from dynshape.cli.options import (
    PAPER_VARIANCE,
    add_arm_args,
    add_bat_args,
    add_json_arg,
    add_model_error_arg,
    add_noise_args,
    add_plan_arg,
    model_error_from_args,
    noise_from_args,
    plan_from_args,
)
from dynshape.cli.output import emit, task_keys
from dynshape.cli.task_options import JUDGE_FLAGS, add_hit_task_args, judged_task, plan_geometry

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_plan_arg(p)
    add_noise_args(p, default=f"default {PAPER_VARIANCE[0]:g} for every joint, the paper's reading")
    add_model_error_arg(p, what="the prediction adds its mean shift and its spread: every trial")
    add_controller_args(p, what="the prediction assumes every trial")
    add_bat_args(p)
    add_hit_task_args(p, shown=JUDGE_FLAGS, where=" (the plan's own, unless given)", plan_file=True)
    add_arm_args(p)
    add_json_arg(p)


def _pct(x: float | None) -> float | None:
    return None if x is None else 100 * x


def run(args: argparse.Namespace) -> int:
    from dynshape.analysis import predict_hit
    from dynshape.progress import stage_display

    plan, arm = plan_from_args(args)
    noise = noise_from_args(args, arm.n, default=PAPER_VARIANCE, arm=arm)
    model_error = model_error_from_args(args)
    controller = controller_from_args(args, arm)
    task = judged_task(args, plan, arm, command="predict")
    # the bat faces u_t at the plan's own hitting configuration, as in the study
    geometry = plan_geometry(plan, arm, task)
    bar, on_stage = stage_display("predict", 1, lines=False)  # on a terminal only (compiling takes seconds)
    with bar:
        on_stage("[1/1] predicting")
        start = time.perf_counter()
        pred = predict_hit(arm, plan, geometry, noise, direction_tolerance=task.direction_tolerance,
                           model_error=model_error, controller=controller)
        seconds = time.perf_counter() - start
    payload = (task_keys(plan, task, pred.hit_probability, pred.direction_probability,
                         pred.success_probability) | pred.summary()
               | {"plan": str(args.plan), "noise": noise.describe(), "seconds": seconds}
               | ({} if model_error is None else {"model_error": model_error.describe()})
               | controller_payload(controller))
    s = payload
    lat, flags = s["lateral_offset_mm"], "; ".join(pred.flags) or "none"

    def num(x: float | None, spec: str) -> str:
        return "—" if x is None else format(x, spec)

    text = "\n".join([
        f"predicted P(hit) {100 * pred.hit_probability:.1f} %  ({'valid' if pred.valid else 'NOT VALID'}; "
        f"flags: {flags}); P(direction | hit) {num(_pct(pred.direction_probability), '.1f')} %, P(success) "
        f"{num(_pct(pred.success_probability), '.1f')} % within {s['task']['direction_tolerance_deg']:g} deg",
        f"swing {s['duration_s']:.3f} s, run-up {1e3 * s['run_up_m']:.0f} mm",
        f"lateral offset at the ball {num(lat['mean'], '.2f')} ± {num(lat['std'], '.2f')} mm, timing std "
        f"{num(s['timing_std_ms'], '.1f')} ms, ball direction std "
        f"{num(s['ball_direction_std_deg'], '.1f')} deg",
        f"noise direction vs u_max at the hit {num(s['noise_direction_vs_umax_deg'], '.1f')} deg; "
        f"predicted in {1e3 * seconds:.0f} ms",
    ] + ([] if model_error is None else [
        f"model error {model_error.spec()}: a plant per trial, the prediction about the mean plant "
        "(the lateral mean above) with the parameters' spread added"]) + controller_lines(controller))
    emit(args, payload, text)
    return 0
