"""`dynshape bench --quick --json` runs end to end with tiny sizes and reports the agreed keys."""

from __future__ import annotations

import json

from dynshape.bench_report import format_results
from dynshape.cli import main

KEYS = ("mc_fast", "mc_mujoco_rk4", "mc_pinocchio", "ratio_vs_mujoco_rk4", "plan_seconds",
        "mc_fast_model_error", "mc_fast_model_error_friction", "ratio_model_error",
        "ratio_model_error_friction",
        "plan_seconds_task", "plan_seconds_task_ur5",
        "plan_seconds_robust", "predict_seconds", "reproduce_seconds", "cold_start_seconds")


def test_bench_quick_json_has_the_keys(capsys):
    assert main(["bench", "--quick", "--json"]) == 0
    captured = capsys.readouterr()
    res = json.loads(captured.out)
    stages = [line.split(" (")[0] for line in captured.err.splitlines()]  # not a terminal: one line each
    assert stages[0] == "[1/5] the simulators on the reference arm"
    assert stages[-1] == "[5/5] the hit prediction" and len(stages) == 5
    for key in KEYS:
        assert key in res
    for key in ("mc_fast", "mc_mujoco_rk4", "mc_mujoco_euler_2threads", "mc_pinocchio"):
        stats = res[key]
        assert 0 < stats["min"] <= stats["median"] <= stats["max"]
    assert res["ratio_vs_mujoco_rk4"] > 0 and res["plan_seconds"] > 0
    assert res["predict_seconds"]["reference_shaped_hit"] > 0 and res["predict_seconds"]["ur5_errors"] > 0
    assert res["reproduce_seconds"] is None  # --quick skips the full study
    text = format_results(res)  # the table without --json: every arm's line of the disturbances' ratios
    arms = sum(1 for k in ("reference_arm", "six_joint_arm") if res.get(k))
    assert arms >= 1 and text.count("signal-dependent noise x") == arms
    assert res["cold_start_seconds"] is None
    assert res["reference_arm"]["fast_path"] == "planar"
    assert res["mc_fast_2threads"]["median"] > 0
    assert res["mc_fast_signal_dependent"]["median"] > 0 and res["mc_fast_gain_error"]["median"] > 0
    assert res["ratio_signal_dependent_vs_additive"] > 0 and res["ratio_gain_error_vs_additive"] > 0
    scaling = res["thread_scaling"]
    assert scaling["fast"] > 0 and scaling["mujoco_rk4"] > 0 and scaling["cores"] >= 1
    six = res["six_joint_arm"]
    if six is not None:  # example-robot-data installed
        assert six["ratio_vs_mujoco_rk4"] > 0 and six["fast_path"] == "general"
        assert six["thread_scaling"]["fast"] > 0
        assert res["plan_seconds_ur5"] > 0 and res["predict_seconds"]["ur5_hit"] > 0
