"""Path tracing on 3-D arms (issue 25): the UR5 with its last two wrist joints locked and the xArm7
with joints 3, 5 and 7 locked (one redundant joint each for a 3-D task), a 0.3 m line along y and
a 0.1 m-radius semicircle in the horizontal plane through a mid-workspace point, rest to rest in
0.5 s, open loop, sigma^2 = 16 N^2 m^2 every 0.1 ms, gravity on; shaped vs min-norm.

Run: python3 benchmarks/trace_paths_3d.py [--trials 2000]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

import dynshape as ds
from dynshape.path import PathRequest
from dynshape.planning.trace import trace_path
from dynshape.planning.trace_check import simulate_trace

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import arms


def _arms() -> dict[str, tuple[ds.Arm, np.ndarray]]:
    ur5 = ds.Arm(arms.example_robot_data_urdf(arms.UR5_URDF), "tool0", task_axes=(0, 1, 2),
                 lock={"wrist_2_joint": 0.0, "wrist_3_joint": 0.0})
    xarm = ds.Arm(arms.example_robot_data_urdf(arms.XARM7_URDF), "link_eef", task_axes=(0, 1, 2),
                  lock={"joint3": 0.0, "joint5": 0.0, "joint7": 0.0}, joint_dynamics="ignore")
    return {"ur5 (2 locked)": (ur5, np.array([0.0, -1.5, 2.0, -0.5])),
            "xarm7 (3 locked)": (xarm, np.array([0.0, 0.3, 0.8, 0.5]))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--trials", type=int, default=2000)
    args = parser.parse_args()
    for name, (arm, q_mid) in _arms().items():
        p0 = arm.position(q_mid)
        noise = ds.GaussianWhiteNoise(np.full(arm.n, 16.0), period=1e-4)
        dy, dx = np.array([0.0, 0.15, 0.0]), np.array([0.1, 0.0, 0.0])
        paths = {"line": PathRequest.line(p0 - dy, p0 + dy, duration=0.5),
                 "semicircle": PathRequest.arc(p0 - dx, 0.1, 0.0, np.pi, duration=0.5)}
        for pname, path in paths.items():
            for method in ("shaped", "min-norm"):
                clock = time.perf_counter()
                try:
                    tr = trace_path(arm, path, noise, method=method)
                except ds.DynshapeError as exc:
                    print(json.dumps({"arm": name, "path": pname, "method": method, "error": str(exc)}))
                    continue
                seconds = time.perf_counter() - clock
                sim = simulate_trace(arm, tr, noise, trials=args.trials, progress=False).summary()
                s = tr.summary()
                print(json.dumps({"arm": name, "path": pname, "method": method,
                                  "free_joint": arm.joint_names[tr.free_joint],
                                  "alignment_mean_deg": round(s["alignment_mean_deg"], 1),
                                  "pred_cross_mm": [round(s["cross_track_std_mm_mean"], 2),
                                                    round(s["cross_track_std_mm_worst"], 2)],
                                  "sim_cross_mm": [round(sim["cross_track_std_mm_mean"], 2),
                                                   round(sim["cross_track_std_mm_worst"], 2)],
                                  "sim_along_mm": [round(sim["along_track_std_mm_mean"], 2),
                                                   round(sim["along_track_std_mm_worst"], 2)],
                                  "peak_torque_ratio": round(float(np.max(np.abs(tr.nominal.tau)
                                                                          / arm.torque_limits)), 2),
                                  "planning_s": round(seconds, 2), "trials": args.trials}), flush=True)


if __name__ == "__main__":
    main()
