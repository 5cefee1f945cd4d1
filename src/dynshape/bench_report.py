"""The plain-text table of ``dynshape bench`` (:func:`format_results` of
:func:`dynshape.bench.run_benchmarks`' result; ``--json`` prints the result itself)."""

from __future__ import annotations

from dynshape import paper

__all__ = ["ROBUST_PERIOD", "VARIANCE", "format_results"]

#: The noise of every benchmark: the paper's variance on every joint [N^2 m^2], drawn every
#: ``paper.NOISE_PERIOD``; the robust planner's is drawn every ROBUST_PERIOD [s], where it has
#: something to win (named here, where the table states them; :mod:`dynshape.bench` measures with them).
VARIANCE = paper.NOISE_VARIANCE[0]
ROBUST_PERIOD = 1e-3


def _fmt(t: dict[str, float]) -> str:
    return f"{t['median']:10.3g}  [{t['min']:.3g} .. {t['max']:.3g}]"


def format_results(res: dict[str, object]) -> str:
    """A plain-text table of :func:`run_benchmarks`' result."""
    lines = []
    for key in ("reference_arm", "six_joint_arm"):
        case = res.get(key)
        if not case:
            continue
        lines.append(f"{case['arm']} arm ({case['joints']} joints, {case['steps']} steps of 1 ms, RK4, noise "
                     f"included) — trial-steps/s, median [min .. max]:")
        for name, value in case.items():
            if name.startswith("mc_"):
                lines.append(f"  {name:<28}{_fmt(value)}")
        lines.append(f"  fast / mujoco rk4 (1 thread): {case['ratio_vs_mujoco_rk4']:.1f}x;  "
                     f"fast / pinocchio loop: {case['ratio_vs_pinocchio']:.0f}x")
        lines.append(f"  a plant per trial (model error): x{case['ratio_model_error']:.2f} of mc_fast, with "
                     f"friction x{case['ratio_model_error_friction']:.2f}; signal-dependent noise "
                     f"x{case['ratio_signal_dependent_vs_additive']:.2f}, gain error "
                     f"x{case['ratio_gain_error_vs_additive']:.2f} of the additive")
        scaling = case["thread_scaling"]
        mj = scaling["mujoco_rk4"]
        lines.append(f"  1 -> 2 threads: fast x{scaling['fast']:.2f}"
                     + ("" if mj is None else f", mujoco rk4 x{mj:.2f}"))
        if case.get("fraction_of_arithmetic_limit") is not None:
            lines.append(f"  {100 * case['fraction_of_arithmetic_limit']:.1f} % of the ~1e8 trial-steps/s "
                         "arithmetic limit of one core")
    lines.append(f"planning the reference hit (warm): {1e3 * res['plan_seconds']:.1f} ms; for the task "
                 f"planner (sigma^2 = {VARIANCE:g} per {1e3 * ROBUST_PERIOD:g} ms): nothing held "
                 f"{res['plan_seconds_robust']:.2f} s, start and hit time held "
                 f"{res['plan_seconds_task']:.2f} s")
    if res.get("plan_seconds_task_ur5") is not None:
        lines.append(f"the task planner on the UR5 from a ready pose: {res['plan_seconds_task_ur5']:.2f} s")
    if res.get("plan_seconds_ur5") is not None:
        lines.append(f"planning the UR5 hit (warm): {1e3 * res['plan_seconds_ur5']:.1f} ms")
    pred = res["predict_seconds"]

    def ms(value: float | None) -> str:
        return "n/a" if value is None else f"{1e3 * value:.1f} ms"

    lines.append(f"predicting the reference shaped hit (warm): {ms(pred['reference_shaped_hit'])}; "
                 f"UR5 error covariance of a 0.4 s swing: {ms(pred['ur5_errors'])}; UR5 shaped hit: "
                 f"{ms(pred.get('ur5_hit'))}")
    scaling = res["thread_scaling"]
    lines.append(f"thread scaling on {scaling['cores']} cores, load average {scaling['load_average_before']} "
                 f"before, {scaling['load_average_after']} after (the second core is shared)")
    for key, label in (("reproduce_seconds", "dynshape reproduce (defaults, warm)"),
                       ("cold_start_seconds", "dynshape reproduce, empty compile cache")):
        value = res[key]
        lines.append(f"{label}: " + ("not run" if value is None else f"{value:.1f} s"))
    return "\n".join(lines)
