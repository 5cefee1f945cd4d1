"""Warm time of the paper planner (``plan_seconds``, ``plan_seconds_ur5`` of ``dynshape bench``) with
its phases, in wall and in CPU time (the process's, every thread: phase 2 shares its families with a
helper thread on two cores), to compare two versions of the code (issue 27, item 3). ``thread`` is
the calling thread's CPU time alone (``time.thread_time``): the work left on the plan's own thread
when the helper thread takes its share, the wall time of an idle two-core machine less its waits.

Run: ``PYTHONPATH=src python3 benchmarks/plan_speed.py [--repeats 30] [--json out.json]``. The CPU
time (``time.process_time``) is the steadier figure on a shared machine; ``bench``'s figure is the
best wall time. The reference hit is ``plan_hit(reference_arm(), paper.TARGET,
paper.HIT_VELOCITY)``, the UR5 hit ``dynshape.bench_timing``'s ``ur5_request``. Prints the load average.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from dynshape import paper
from dynshape.model import reference_arm
from dynshape.planning import plan_hit

try:  # the UR5 case's public home since main be0c31c; older trees (to alternate against) keep it in bench
    from dynshape.bench_timing import ur5_arm as _ur5_arm
    from dynshape.bench_timing import ur5_request as _ur5_request
except ImportError:
    from dynshape.bench import _ur5_arm, _ur5_request  # type: ignore[attr-defined,no-redef]


def _time(arm, target, velocity, repeats: int) -> dict[str, object]:
    """Best and median wall and CPU times [s] of ``repeats`` warm plans, and the phases of the
    plan with the best CPU time (``PlanDetails.seconds``, wall)."""
    plan_hit(arm, target, velocity)  # warm: the kernels compiled or loaded
    wall, cpu, thread, phases = [], [], [], []
    for _ in range(max(1, repeats)):
        start, start_cpu, start_thread = time.perf_counter(), time.process_time(), time.thread_time()
        plan = plan_hit(arm, target, velocity)
        thread.append(time.thread_time() - start_thread)
        cpu.append(time.process_time() - start_cpu)
        wall.append(time.perf_counter() - start)
        phases.append(plan.details.seconds)
    best = int(np.argmin(cpu))
    return {"wall_best": min(wall), "wall_median": float(np.median(wall)), "cpu_best": min(cpu),
            "cpu_median": float(np.median(cpu)), "thread_best": min(thread),
            "thread_median": float(np.median(thread)), "phases": phases[best]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--json", metavar="PATH")
    args = parser.parse_args()
    out: dict[str, object] = {"load_average": os.getloadavg()[0]}
    out["reference"] = _time(reference_arm(), paper.TARGET, paper.HIT_VELOCITY, args.repeats)
    ur5 = _ur5_arm()
    if ur5 is not None:
        out["ur5"] = _time(ur5, *_ur5_request(ur5), max(1, args.repeats // 3))
    out["load_average_after"] = os.getloadavg()[0]
    for name in ("reference", "ur5"):
        if name in out:
            r = out[name]
            phases = ", ".join(f"{k} {1e3 * v:.1f}" for k, v in r["phases"].items())  # type: ignore[index]
            print(f"{name:9s} wall best {1e3 * r['wall_best']:6.1f} ms median {1e3 * r['wall_median']:6.1f}"  # type: ignore[index]
                  f" | cpu best {1e3 * r['cpu_best']:6.1f} ms median {1e3 * r['cpu_median']:6.1f}"  # type: ignore[index]
                  f" | thread best {1e3 * r['thread_best']:6.1f} median {1e3 * r['thread_median']:6.1f}"  # type: ignore[index]
                  f" | phases [ms] {phases}")
    print(f"load average {out['load_average']:.2f} -> {out['load_average_after']:.2f}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
