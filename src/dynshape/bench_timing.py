"""The timing half of the benchmarks: the planners, the hit prediction and ``dynshape reproduce``.

Each function returns wall seconds of warm calls (the best of ``repeats`` after one warm-up, or one
call after a warm-up of a small budget); :func:`dynshape.bench.run_benchmarks` puts them under its
``plan_seconds*``, ``predict_seconds``, ``reproduce_seconds`` and ``cold_start_seconds`` keys.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from dynshape import paper
from dynshape.bench_report import VARIANCE as _VARIANCE

__all__ = ["UR5_READY", "best_seconds", "plan_seconds", "plan_seconds_task", "plan_seconds_task_ur5",
           "plan_seconds_ur5", "predict_seconds", "reproduce_seconds", "ur5_arm", "ur5_request"]

#: The UR5 of ``example-robot-data`` the bench times (its path under the package's robots folder).
UR5_URDF = "ur_description/urdf/ur5_joint_limited_robot.urdf"


def ur5_arm():
    """The UR5 of ``example-robot-data`` (tool0, a 3-D task), None where that package is not installed."""
    from dynshape.model import Arm

    for base in (Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix",
                 Path(sysconfig.get_paths()["data"])):
        path = base / "share" / "example-robot-data" / "robots" / UR5_URDF
        if path.is_file():
            return Arm(path, "tool0", task_axes=(0, 1, 2))
    return None


def plan_seconds(repeats: int, **objective: object) -> float:
    """Warm time [s] of planning the reference hit (with ``objective``: the robust planner)."""
    from dynshape.model import reference_arm
    from dynshape.planning import plan_hit

    arm = reference_arm()
    return best_seconds(lambda: plan_hit(arm, paper.TARGET, paper.HIT_VELOCITY, **objective), repeats)


def plan_seconds_task(noise: object, budget: int | None) -> float:
    """Warm time [s] of the task planner on the reference arm's task held at the paper plan's start
    and duration, in ``budget`` predictions (``None``: its default)."""
    from dynshape.model import reference_arm
    from dynshape.planning import plan_hit, plan_task
    from dynshape.task import HitTask

    arm = reference_arm()
    shaped = plan_hit(arm, paper.TARGET, paper.HIT_VELOCITY)
    task = HitTask.for_arm(arm, paper.TARGET, paper.HIT_VELOCITY, start=shaped.q[0],
                           hit_time=round(shaped.swing_duration, 3))
    return _once_warm(lambda b: plan_task(arm, task, noise, paper=shaped, budget=b), budget)  # type: ignore[arg-type]


#: The UR5's ready pose of the task benchmark [rad].
UR5_READY = np.deg2rad([0.0, -90.0, 90.0, -90.0, -90.0, 0.0])


def plan_seconds_task_ur5(ur5, budget: int | None) -> float | None:
    """Warm time [s] of the task planner on the UR5 hit of :func:`ur5_request` from the ready pose
    :data:`UR5_READY`, the hit time free in [0.1, 1.5] s, under the paper's variance every 0.1 ms."""
    from dynshape.noise import GaussianWhiteNoise
    from dynshape.planning import plan_task
    from dynshape.task import HitTask

    if ur5 is None:
        return None
    target, velocity = ur5_request(ur5)
    task = HitTask.for_arm(ur5, target, velocity, start=UR5_READY, hit_time_window=(0.1, 1.5))
    noise = GaussianWhiteNoise.isotropic(_VARIANCE, ur5.n, period=paper.NOISE_PERIOD)
    return _once_warm(lambda b: plan_task(ur5, task, noise, budget=b), budget)


def _once_warm(plan: Callable[[int | None], object], budget: int | None) -> float:
    """Wall time [s] of ``plan(budget)`` once, after a warm-up of ``plan(8)`` (its kernels compiled);
    a search that ends without a feasible swing (a small budget) is timed the same."""
    from dynshape.errors import InfeasibleError

    for count in (8, budget):
        start = time.perf_counter()
        try:
            plan(count)
        except InfeasibleError:
            pass
    return time.perf_counter() - start


def best_seconds(run: Callable[[], object], repeats: int) -> float:
    run()  # warm
    best = np.inf
    for _ in range(max(1, repeats)):
        start = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - start)
    return float(best)


def ur5_request(ur5) -> tuple[np.ndarray, np.ndarray]:
    """The UR5 hit of ``benchmarks/arms_table.py``: the tip of q = (0, -1.5, 2, -0.5, 0, 0) rad at
    1.5 m/s along (1, 1, 0)."""
    target = ur5.position(np.array([0.0, -1.5, 2.0, -0.5, 0.0, 0.0]))
    return target, 1.5 * np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)


def plan_seconds_ur5(ur5, repeats: int) -> float | None:
    """Warm time [s] of planning the UR5 hit of :func:`ur5_request` (paper's planner)."""
    from dynshape.planning import plan_hit

    if ur5 is None:
        return None
    target, velocity = ur5_request(ur5)
    return best_seconds(lambda: plan_hit(ur5, target, velocity), repeats)


def predict_seconds(ur5, repeats: int) -> dict[str, float | None]:
    """Warm time [s] of the hit prediction of the reference shaped plan, of the error prediction
    (linear covariance) of a 0.4 s UR5 swing, and of the 3-D hit prediction of the UR5's shaped
    plan (:func:`ur5_request`)."""
    from dynshape.analysis import predict_errors, predict_hit
    from dynshape.model import reference_arm
    from dynshape.motion import sample_motion
    from dynshape.noise import GaussianWhiteNoise
    from dynshape.planning import plan_hit
    from dynshape.trajectory import QuinticTrajectory

    arm = reference_arm()
    plan = plan_hit(arm, paper.TARGET, paper.HIT_VELOCITY)
    geo = plan.bat(arm)
    noise = GaussianWhiteNoise.isotropic(_VARIANCE, arm.n, period=paper.NOISE_PERIOD)
    reference = best_seconds(lambda: predict_hit(arm, plan, geo, noise), repeats)
    out: dict[str, float | None] = {"reference_shaped_hit": reference}
    if ur5 is None:
        return out | {"ur5_errors": None, "ur5_hit": None}
    swing = QuinticTrajectory.from_boundary(np.zeros(ur5.n), np.full(ur5.n, 0.5), 0.4)
    nominal = sample_motion(ur5, swing)
    ur5_noise = GaussianWhiteNoise.isotropic(_VARIANCE, ur5.n, period=paper.NOISE_PERIOD)
    out["ur5_errors"] = best_seconds(lambda: predict_errors(ur5, nominal, ur5_noise), repeats)
    ur5_plan = plan_hit(ur5, *ur5_request(ur5))
    ur5_geo = ur5_plan.bat(ur5)
    out["ur5_hit"] = best_seconds(lambda: predict_hit(ur5, ur5_plan, ur5_geo, ur5_noise),
                                  max(1, repeats // 2))
    return out


def reproduce_seconds(*, cold: bool = False) -> float:
    """Wall time [s] of ``dynshape reproduce`` on its defaults, in a fresh process; with ``cold``,
    numba's compile cache is an empty temporary folder (what a first run after installing pays)."""
    folder = Path(tempfile.mkdtemp(prefix="dynshape-bench-"))
    env = dict(os.environ) | ({"NUMBA_CACHE_DIR": str(folder / "numba-cache")} if cold else {})
    try:
        cmd = [sys.executable, "-c", "from dynshape.cli import main; raise SystemExit(main())",
               "reproduce", "--out", str(folder / "report"), "--quiet"]
        start = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=env)
        return time.perf_counter() - start
    finally:
        shutil.rmtree(folder, ignore_errors=True)
