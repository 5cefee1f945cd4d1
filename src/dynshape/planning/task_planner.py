"""The task planner: the most reliable hit of a user's task (docs/design.md §8).

:func:`plan_task` maximises the predicted success of a :class:`~dynshape.task.HitTask` (contact,
and the ball leaving within the task's direction tolerance; :func:`~dynshape.analysis.predict_hit`)
under the user's noise, over a swing richer than a quintic
(:class:`~dynshape.planning.swing.ShapedSwing`: the boundary quintic plus a B-spline that
vanishes at both ends). The decision variables:

- the hitting configuration, anywhere on the self-motion manifold at the target: a seed
  configuration plus a joint offset, moved back onto the target inside the joint limits
  (:func:`~dynshape.planning.ik.project_within_limits`);
- the null-space part of the hitting joint velocity, ``qd_h = J^+ v + (I - J^+ J) beta``
  (unbounded), and the hitting acceleration ``qdd_h`` (free);
- the swing's shape, ``knots`` B-spline coefficients per joint;
- the duration, on the control grid, within the task's window (fixed when the task fixes it);
- the start, where the task leaves it free (a seed start plus a joint offset).

Constraints, on the control grid (a candidate that breaks one scores ``-1 - violation``): joint
limits less :data:`LIMIT_MARGIN` on every sample, and at the hit at least
:data:`HIT_MARGIN_SIGMAS` predicted standard deviations from each limit (so a noisy trial does not
cross one at the hit); torque limits (samples and held torques); the joint velocity limits;
the task's minimum run-up (the task point's path length before the hit); clearance (the noise-free
bat stays :data:`CLEARANCE` clear of the ball before its final approach, and its first contact
there is a hit: :func:`~dynshape.planning.verify.clearance`).

Search: every seed (:mod:`~dynshape.planning._task_seeds`) as a plain quintic, then SLSQP on
forward differences (:mod:`~dynshape.planning._task_local`) or CMA-ES (:func:`solver_for`). Seeded
and deterministic. Ties at a saturated success are broken by the smaller lateral spread.
"""

from __future__ import annotations

import time

import numpy as np
from numpy.typing import NDArray

from dynshape.analysis import HitPrediction, predict_hit_from_nominal
from dynshape.analysis.bat import BatBall, plan_bat
from dynshape.control import Controller, as_controller
from dynshape.dynamics import Dynamics
from dynshape.errors import InfeasibleError, SimulationError
from dynshape.model import Arm, ModelUncertainty
from dynshape.model.model_error import as_model_error
from dynshape.motion import DEFAULT_CONTROL_PERIOD, SampledMotion
from dynshape.noise import GaussianWhiteNoise
from dynshape.planning._task_blas import one_blas_thread
from dynshape.planning._task_eval import SwingGrid, coasted, coefficients, swing_grid
from dynshape.planning._task_local import cma_search, local_search
from dynshape.planning._task_log import _Log, duration_curve
from dynshape.planning._task_seeds import (
    LIMIT_MARGIN,
    fitted_seed,
    hit_seeds,
    screened_seeds,
    start_seed,
    within_velocity_limits,
)
from dynshape.planning.details import TaskChoice
from dynshape.planning.ik import project_within_limits
from dynshape.planning.settings import PlannerSettings
from dynshape.planning.swing import ShapedSwing
from dynshape.planning.verify import swing_clearance
from dynshape.task import HitTask
from dynshape.validation import as_count

__all__ = ["CLEARANCE", "DEFAULT_BUDGET", "DEFAULT_BUDGET_3D", "DEFAULT_BUDGET_WINDOW", "DEFAULT_KNOTS",
           "FREE_DURATIONS", "HIT_MARGIN_SIGMAS", "LIMIT_MARGIN", "SOLVER", "TaskChoice", "default_budget",
           "plan_task_swing", "solver_for"]

Array = NDArray[np.float64]

#: Interior knots of the swing's B-spline (docs/design.md §8: four get almost as far as six).
DEFAULT_KNOTS = 6
#: Predictions the search spends by default (:func:`default_budget`): on a planar task whose duration
#: is held (the reference arm's held task, 20 000 trials of benchmarks/task_speed.py: 250 give
#: 92.3 % contact / 84.5 % success, 300 92.1 / 84.6, 200 90.6 / 82.5, where issue 27's first search
#: gave 91.3 / 82.9 in 300 and the first round's CMA-ES 90.3 / 81.3 in 3000; on one BLAS thread with
#: the compiled projection 92.3 / 84.6 at 250), on a planar task whose duration is free or in a
#: window (the search first visits several durations; 600 gave the same 99.98 % success as 800 on the
#: held task's window, but 95.9 % against 97.35 % on reproduce's signal-dependent window plan, 2000
#: trials), and on a 3-D task (a prediction there costs 5-20 times more).
DEFAULT_BUDGET = 250
DEFAULT_BUDGET_WINDOW = 800
DEFAULT_BUDGET_3D = 300
#: The durations [s] a task that leaves the hit time free may take (a longer one: give a window).
FREE_DURATIONS = (0.05, 1.0)
#: At the hit, every joint stays this many predicted standard deviations from its limits.
HIT_MARGIN_SIGMAS = 3.0
#: The noise-free bat stays this far [m] from the ball before its final approach (the run of samples
#: over which its gap to the ball only falls, :func:`~dynshape.planning.verify.clearance`).
CLEARANCE = 0.005
_SEED_DURATIONS = 4  # durations searched within a window
_LIMIT_TOL = 1e-9  # relative excess over a torque or velocity limit taken as round-off (verify_plan's)
#: The share of the budget left after the seeds that the wide searches spend (initial step 1 x the
#: scales); the rest goes to a local search from the best found, initial step _LOCAL_SIGMA x the scales
#: (docs/design.md §8 "Real disturbances": under signal-dependent noise the best swing is a narrow
#: peak of low torque that the wide searches step over).
_WIDE_SHARE = 0.7
_LOCAL_SIGMA = 0.1
#: The search after the seeds (:func:`solver_for`): ``None`` (default) chooses by the arm, "slsqp"
#: (the gradient-based local search, :func:`~dynshape.planning._task_local.local_search`) or "cma"
#: (CMA-ES throughout, the first round's search; benchmarks/task_speed.py compares them).
SOLVER: str | None = None


class _Problem:
    """Builds and scores candidate swings of one task; remembers every evaluation."""

    def __init__(self, arm: Arm, task: HitTask, noise: GaussianWhiteNoise, dt: float, knots: int,
                 bounds: tuple[float, float]) -> None:
        self.arm, self.task, self.noise, self.dt, self.knots = arm, task, noise, dt, knots
        self.bounds = bounds
        self.model_error: ModelUncertainty | None = None  # a plant per trial (set by plan_task_swing)
        self.controller: Controller | None = None  # feedback on the plan's torque (set by plan_task_swing)
        self.dyn = Dynamics(arm)
        self.lo = arm.lower_limits + LIMIT_MARGIN
        self.hi = arm.upper_limits - LIMIT_MARGIN
        self.log = _Log()
        self._ik: dict[bytes, tuple[Array, Array, Array] | None] = {}  # shared by timed() copies
        n = arm.n
        # the layout of the search vector
        self.parts = {"q_hit": n, "null": n, "qdd_hit": n, "shape": knots * n,
                      "duration": 0 if bounds[0] == bounds[1] else 1,
                      "start": 0 if task.fixes_start else n}

    def timed(self, T: float) -> _Problem:
        """The same problem (sharing its log) with the duration held at ``T`` [s]."""
        other = _Problem.__new__(_Problem)
        other.__dict__.update(self.__dict__)
        other.bounds = (T, T)
        other.parts = {**self.parts, "duration": 0}
        return other

    def split(self, x: Array) -> dict[str, Array]:
        out, i = {}, 0
        for name, size in self.parts.items():
            out[name] = x[i:i + size]
            i += size
        return out

    def vector(self, **parts: Array) -> Array:
        return np.concatenate([np.resize(np.asarray(parts.get(name, np.zeros(size)), float), size)
                               for name, size in self.parts.items()])

    def scales(self, T: float) -> Array:
        """CMA-ES's initial standard deviation of each variable (rad, rad/s, rad/s^2, s) for swings
        of about ``T`` [s]: the shape's and the hitting acceleration's scale with the torque a swing
        of that duration can spend (as T^2 and 1/T, 0.15 rad and 15 rad/s^2 at 0.39 s)."""
        n = self.arm.n
        r = T / 0.39
        null = np.minimum(1.5, 0.5 * self.arm.velocity_limits)  # within what the motors may
        return self.vector(q_hit=np.full(n, 0.15), null=null, qdd_hit=np.full(n, 15.0 / r),
                           shape=np.full(self.knots * n, float(np.clip(0.15 * r**2, 0.005, 0.3))),
                           duration=np.array([0.25 * (self.bounds[1] - self.bounds[0]) + 1e-3]),
                           start=np.full(n, 0.15))

    def build(self, x: Array, seed: dict) -> tuple[ShapedSwing, float] | None:
        """The candidate swing and its duration, or None where the hitting configuration leaves
        the target or the limits."""
        parts = self.parts_of(x, seed)
        if parts is None:
            return None
        coeffs, steps = parts
        n = self.arm.n
        swing = ShapedSwing(q0=coeffs[0], qd0=coeffs[1], q_hit=coeffs[2], qd_hit=coeffs[3], qdd_hit=coeffs[4],
                            duration_s=steps * self.dt, shape=coeffs[5:].reshape(self.knots, n))
        return swing, steps * self.dt

    def parts_of(self, x: Array, seed: dict) -> tuple[Array, int] | None:
        """The candidate's coefficient stack (:func:`~dynshape.planning._task_eval.coefficients`) and
        its duration in control periods, or None where the hitting configuration leaves the target
        or the limits."""
        arm, task = self.arm, self.task
        v = self.split(x)
        q_guess = np.clip(seed["q_hit"] + v["q_hit"], arm.lower_limits, arm.upper_limits)
        hit = self._hit_state(q_guess)
        if hit is None:
            return None
        q_h, pinv, null = hit
        qd_h = pinv @ task.velocity + null @ v["null"]
        if task.fixes_start:
            q0, qd0 = task.start, task.start_velocity
        else:
            q0, qd0 = np.clip(seed["start"] + v["start"], self.lo, self.hi), np.zeros(arm.n)
        T = self.bounds[0] if not self.parts["duration"] else float(
            np.clip(seed["duration"] + v["duration"][0], *self.bounds))
        steps = max(4, round(T / self.dt))
        return coefficients(q0, qd0, q_h, qd_h, v["qdd_hit"], v["shape"].reshape(self.knots, arm.n)), steps

    def _hit_state(self, q_guess: Array) -> tuple[Array, Array, Array] | None:
        """The hitting configuration projected from ``q_guess``, its Jacobian's pseudo-inverse and
        null-space projector (remembered: the local search's differences repeat most guesses)."""
        key = q_guess.tobytes()
        if key not in self._ik:
            self.prefetch(q_guess[None])
        return self._ik[key]

    def prefetch(self, guesses: Array) -> None:
        """Project the hitting-configuration guesses (G, n) not remembered yet, in one batched call."""
        new = {g.tobytes(): g for g in guesses if g.tobytes() not in self._ik}
        if not new:
            return
        q_h, ok = project_within_limits(self.arm, np.array(list(new.values())), self.task.target)
        for key, q, good in zip(new, q_h, ok, strict=True):
            jac = self.dyn.jacobian(q)
            pinv = np.linalg.pinv(jac)
            self._ik[key] = (q, pinv, np.eye(self.arm.n) - pinv @ jac) if good else None
        while len(self._ik) > 4096:
            self._ik.pop(next(iter(self._ik)))

    def score(self, x: Array, seed: dict) -> float:
        """The objective to maximise: the predicted success, or ``-1 - violation``."""
        parts = self.parts_of(x, seed)
        if parts is None:
            return self._record(x, seed, np.nan, np.nan, None, {"target": 1.0})
        coeffs, steps = parts
        T = steps * self.dt
        grid = swing_grid(steps, self.dt, self.knots)
        samples = grid.samples(coeffs)
        broken, run_up = self.kinematic(samples)
        if _total(broken) > 0:
            return self._record(x, seed, T, run_up, None, broken)
        nominal, bat, _, _ = self.dynamics(grid, coeffs, samples, T, broken)
        if _total(broken) > 0:
            return self._record(x, seed, T, run_up, None, broken)
        pred = self.predict(nominal, bat)
        if pred is None:
            return self._record(x, seed, T, run_up, None, {"prediction": 1.0})
        self.hit_margin(pred, nominal.t.size - 1, coeffs[2], broken)
        return self._record(x, seed, T, run_up, pred, broken)

    def dynamics(self, grid: SwingGrid, coeffs: Array, samples: tuple[Array, Array, Array], T: float,
                 broken: dict[str, float]) -> tuple[SampledMotion, BatBall, float, bool]:
        """The candidate's noise-free motion (duration ``T`` [s]), its bat and ball, and its clearance
        (the gap [m] and whether its first contact is a hit,
        :func:`~dynshape.planning.verify.swing_clearance`); adds the torque-limit and clearance
        violations to ``broken``."""
        arm, task = self.arm, self.task
        nominal = grid.motion(self.dyn, coeffs, samples)
        bat = plan_bat(arm, coeffs[2], task.velocity, task.target, task.bat,
                       ball_velocity=task.ball_velocity, hit_time=T)
        gap, sound = swing_clearance(arm, nominal.t, nominal.q, nominal.qd[-1], nominal.t.size - 1, bat,
                                     position=self.dyn.position)
        self.limits(nominal, gap, sound, broken)
        return nominal, bat, gap, sound

    def limits(self, nominal: SampledMotion, gap: float, sound: bool, broken: dict[str, float]) -> None:
        """Adds the torque-limit and clearance violations of a motion and its clearance to ``broken``."""
        got = self.limits_batch(nominal.tau[None], nominal.tau_hold[None], np.array([gap]), sound)
        broken.update({name: float(value[0]) for name, value in got.items()})

    def limits_batch(self, tau: Array, tau_hold: Array, gap: Array, sound: bool) -> dict[str, Array]:
        """The torque-limit and clearance violations (L,) of L motions' torques (L, K, n) and gaps (L,)."""
        peak = np.maximum(np.abs(tau).max(axis=1), np.abs(tau_hold[:, :-1]).max(axis=1))
        clear = np.maximum(CLEARANCE - gap, 0.0) / CLEARANCE if sound else np.ones(len(gap))
        excess = np.maximum(peak / self.arm.torque_limits - 1 - _LIMIT_TOL, 0)
        return {"torque limits": np.sum(excess, axis=1), "clearance": clear}

    def predict(self, nominal: SampledMotion, bat: BatBall) -> HitPrediction | None:
        """The candidate's hit prediction under the problem's noise, model error and controller;
        ``None`` where it fails (the inputs were checked at the door: what fails is this candidate's)."""
        try:
            return predict_hit_from_nominal(self.arm, coasted(nominal), nominal.t.size - 1, bat,
                                            self.noise, direction_tolerance=self.task.direction_tolerance,
                                            model_error=self.model_error, controller=self.controller)
        except (InfeasibleError, SimulationError):
            return None

    def hit_margin(self, pred: HitPrediction, k: int, q_h: Array, broken: dict[str, float]
                   ) -> tuple[Array, Array]:
        """The predicted standard deviation of each joint at the hit (sample ``k``) and its room to
        the limits [rad]; adds the joint-margin violation (:data:`HIT_MARGIN_SIGMAS`) to ``broken``."""
        arm = self.arm
        sd = np.sqrt(np.maximum(np.diag(pred.errors.state_covariance[k])[:arm.n], 0))
        room = np.minimum(q_h - arm.lower_limits, arm.upper_limits - q_h)
        short = np.maximum(HIT_MARGIN_SIGMAS * sd - room, 0) / np.maximum(HIT_MARGIN_SIGMAS * sd, 1e-12)
        broken["joint margin at the hit"] = float(np.sum(short))
        return sd, room

    def kinematic(self, samples: tuple[Array, Array, Array]) -> tuple[dict[str, float], float]:
        """The constraints a swing's grid samples (q, qd, qdd) break before any dynamics (joint and
        velocity limits, run-up; dimensionless, rad for the joint limits) and its run-up [m]."""
        broken, run_up = self.kinematic_batch(samples[0][None], samples[1][None])
        kept = {name: float(v[0]) for name, v in broken.items() if name != "run-up" or v[0] > 0}
        return kept, float(run_up[0])

    def kinematic_batch(self, q: Array, qd: Array) -> tuple[dict[str, Array], Array]:
        """:meth:`kinematic` of L swings' samples q, qd (L, K, n): the violations (L,) and run-ups (L,)."""
        arm, task = self.arm, self.task
        broken = {
            "joint limits": np.sum(np.maximum(q - self.hi, 0) + np.maximum(self.lo - q, 0), axis=(1, 2)),
            "velocity limits": np.sum(np.maximum(
                np.abs(qd).max(axis=1) / arm.velocity_limits - 1 - _LIMIT_TOL, 0), axis=1),
        }
        pos = self.dyn.position(q.reshape(-1, arm.n)).reshape(*q.shape[:2], -1)
        run_up = np.linalg.norm(np.diff(pos, axis=1), axis=2).sum(axis=1)
        if task.run_up > 0:
            broken["run-up"] = np.maximum(task.run_up - run_up, 0) / task.run_up
        return broken, run_up

    def plain_ok(self, seed: dict) -> bool:
        """Whether the seed's plain swing keeps the joint and velocity limits and the run-up (no
        prediction spent)."""
        parts = self.parts_of(self.vector(**seed.get("init", {})), seed)
        if parts is None:
            return False
        coeffs, steps = parts
        return _total(self.kinematic(swing_grid(steps, self.dt, self.knots).samples(coeffs))[0]) == 0

    def _record(self, x: Array, seed: dict, T: float, run_up: float, pred: HitPrediction | None,
                broken: dict[str, float], eligible: bool = True) -> float:
        """Log a candidate and return its value; ``eligible``: whether it may be the best (a local
        search's first-order differences may not, :mod:`~dynshape.planning._task_grad`)."""
        violation = _total(broken)
        if violation > 0 and violation < self.log.least[0]:
            self.log.least = (violation, {k: v for k, v in broken.items() if v > 0})
        deep = violation > 0 and any(k not in _KINEMATIC for k in broken)  # kept the kinematic limits
        if deep and violation < self.log.least_deep[0]:
            self.log.least_deep = (violation, {k: v for k, v in broken.items() if v > 0})
        if violation > 0 or pred is None:
            value = -1.0 - violation
            contact = direction = success = np.nan
            valid = False
        else:
            contact, direction, success = _probabilities(pred)
            spread = float(np.hypot(pred.lateral_offset_std, pred.lateral_offset_mean))
            reach = self.task.bat.bat_width / 2 + self.task.bat.ball_diameter / 2
            value = success - 1e-3 * (spread / reach if np.isfinite(spread) else 1.0)
            valid = bool(pred.valid)
        self.log.history.append([T, run_up, contact, direction, success, violation, float(valid), value])
        if eligible and value > self.log.value:
            self.log.value = value
            self.log.best = {"x": x.copy(), "seed": seed, "pred": pred, "problem": self}
        return value


#: The constraints :meth:`_Problem.kinematic` checks before any dynamics.
_KINEMATIC = ("joint limits", "velocity limits", "run-up", "target")


def _total(broken: dict[str, float]) -> float:
    return float(sum(broken.values()))


def _probabilities(pred: HitPrediction) -> tuple[float, float, float]:
    """(P(contact), P(direction | contact), P(success)) of a prediction."""
    return (float(pred.contact_probability), float(pred.direction_probability),
            float(pred.success_probability))


def default_budget(arm: Arm, task: HitTask | None = None) -> int:
    """The predictions the task planner spends on ``task`` for ``arm`` unless told:
    :data:`DEFAULT_BUDGET` for a planar task whose duration is held, :data:`DEFAULT_BUDGET_WINDOW` for
    a planar one whose duration is free or in a window (``task`` ``None``: free), and
    :data:`DEFAULT_BUDGET_3D` for a 3-D one."""
    if arm.m > 2:
        return DEFAULT_BUDGET_3D
    held = task is not None and task.duration_bounds is not None and np.ptp(task.duration_bounds) == 0
    return DEFAULT_BUDGET if held else DEFAULT_BUDGET_WINDOW


def solver_for(arm: Arm) -> str:
    """The search after the seeds: :data:`SOLVER` where set, else SLSQP (gradients by forward
    differences, :mod:`~dynshape.planning._task_local`) for a planar task and CMA-ES for a 3-D one.
    Chosen by measurement (benchmarks/task_speed.py, docs/guide/task.md): on the UR5's task of
    ``dynshape bench`` SLSQP predicts a higher success in 300 predictions (0.49 against 0.41) but
    takes longer (22 CPU-s against 10-17 with the batched gradients of issue 27's second search, 1.7
    times before them: its every candidate is predicted, where CMA-ES's break the kinematic limits
    and cost nothing), so 3-D tasks keep CMA-ES until the prediction there is cheaper."""
    if SOLVER is not None:
        return SOLVER
    return "slsqp" if arm.m <= 2 else "cma"


def _duration_bounds(task: HitTask) -> tuple[float, float]:
    """The durations the search may take: the task's, else :data:`FREE_DURATIONS`."""
    return task.duration_bounds if task.duration_bounds is not None else FREE_DURATIONS


def plan_task_swing(arm: Arm, task: HitTask, noise: GaussianWhiteNoise, *, budget: int,
                    seed: int = 0, control_period: float = DEFAULT_CONTROL_PERIOD, knots: int = DEFAULT_KNOTS,
                    settings: PlannerSettings | None = None, paper: SampledMotion | None = None,
                    model_error: ModelUncertainty | None = None,
                    controller: Controller | None = None) -> tuple[ShapedSwing, TaskChoice]:
    """The swing of ``task`` (checked for ``arm``) that maximises its predicted success under
    ``noise`` (module docs), and what was chosen. ``paper``: the paper plan's swing up to its hit
    (its last sample the hit), when known: its hitting configuration seeds the search, its start
    does where the task leaves the start free, and where the task allows its start and duration the
    swing itself is a seed, fitted by the quintic and the B-spline (:func:`fitted_seed`), so that
    the search starts no worse than (nearly) the paper's plan. ``model_error``: the success predicted
    with it (a plant per trial: its mean and its spread, :func:`~dynshape.analysis.predict_hit`).
    ``controller``: the success predicted under it (feedback on top of the candidate's own torque, the
    gains given; :func:`~dynshape.analysis.predict_hit`).

    Raises
    ------
    InfeasibleError
        If no candidate respects the task's constraints.
    """
    with one_blas_thread():  # its linear algebra is small: threads only wait (planning/_task_blas.py)
        return _plan_task_swing(arm, task, noise, budget=budget, seed=seed, control_period=control_period,
                                knots=knots, settings=settings, paper=paper, model_error=model_error,
                                controller=controller)


def _plan_task_swing(arm: Arm, task: HitTask, noise: GaussianWhiteNoise, *, budget: int, seed: int,
                     control_period: float, knots: int, settings: PlannerSettings | None,
                     paper: SampledMotion | None, model_error: ModelUncertainty | None,
                     controller: Controller | None) -> tuple[ShapedSwing, TaskChoice]:
    """:func:`plan_task_swing` (on one BLAS thread)."""
    clock = time.perf_counter()
    count = as_count("budget", budget, minimum=8)
    settings = settings or PlannerSettings.for_arm(arm)
    bounds = _duration_bounds(task)
    prob = _Problem(arm, task, noise, control_period, as_count("knots", knots, minimum=1, maximum=32),
                    bounds)
    prob.model_error = as_model_error(model_error)
    ctl = as_controller(controller, arm)
    prob.controller = None if ctl.is_open_loop else ctl
    paper_start = None if paper is None else paper.q[0]
    q_seeds = hit_seeds(arm, task, settings, seed, [] if paper is None else [paper.q[-1]])
    if not q_seeds:
        raise InfeasibleError("no configuration on the target inside the joint limits was found "
                              "(limit-respecting IK from a spread of configurations)")
    if bounds[0] == bounds[1]:
        durations = [bounds[0]]
    else:
        durations = list(np.geomspace(max(bounds[0], 4 * control_period), bounds[1], _SEED_DURATIONS))
    seeds = []
    for i, q_h in enumerate(q_seeds):  # the paper's start goes with the paper's hitting configuration
        own = paper_start if i == 0 and paper is not None else None
        init = within_velocity_limits(arm, q_h, task.velocity)
        for T in durations:
            seeds.append({"q_hit": q_h, "start": start_seed(arm, task, q_h, T, own), "duration": T,
                          **({"init": init} if init else {})})
    if not any(prob.timed(sd["duration"]).plain_ok(sd) for sd in seeds):  # screen more, no prediction
        extra = screened_seeds(arm, task, prob, settings, seed, bounds)
        seeds = extra + seeds
        durations += sorted({sd["duration"] for sd in extra} - set(durations))
    fitted = None if paper is None else fitted_seed(arm, task, paper, bounds, prob.knots)
    if fitted is not None:
        seeds.append(fitted)
        if fitted["duration"] not in durations:
            durations.append(fitted["duration"])
    log = prob.log
    if len(seeds) > count:  # the budget caps the seeds too (the paper's fitted swing kept)
        seeds = seeds[:count - 1] + seeds[-1:] if fitted is not None else seeds[:count]
    values = np.array([prob.score(prob.vector(**s.get("init", {})), s) for s in seeds])
    if solver_for(arm) == "slsqp":
        local_search(prob, seeds, values, durations, count, seed, CLEARANCE, HIT_MARGIN_SIGMAS)
    elif bounds[0] == bounds[1]:
        cma_search(prob, seeds[int(np.argmax(values))], int(_WIDE_SHARE * (count - len(log.history))), seed,
                   bounds[0])
        if log.best is not None:  # then a local search from the best
            cma_search(prob, log.best["seed"], count - len(log.history), seed + 1, bounds[0],
                       x0=log.best["x"], sigma=_LOCAL_SIGMA)
    else:  # a search at each duration seed, then a local one with the duration free from the best
        share = int(_WIDE_SHARE * (count - len(log.history)) / len(durations))
        for i, T in enumerate(durations):
            at_T = [j for j, s in enumerate(seeds) if s["duration"] == T]
            if not at_T:
                continue
            base = seeds[max(at_T, key=lambda j: values[j])]
            cma_search(prob.timed(T), base, share, seed + i, T)
        if log.best is not None:  # from the best so far, its duration now a variable around its own
            where = log.best["problem"]
            built = where.build(log.best["x"], log.best["seed"])
            assert built is not None
            base = {**log.best["seed"], "duration": built[1]}
            x0 = prob.vector(**{**where.split(log.best["x"]), "duration": np.zeros(1)})
            cma_search(prob, base, count - len(log.history), seed + len(durations), base["duration"], x0=x0,
                       sigma=_LOCAL_SIGMA)
    value, best = log.value, log.best
    if best is None or value <= -1.0:
        raise InfeasibleError("no swing of this task keeps the joint, velocity and torque limits, the "
                              f"run-up and the clearance; {log.reason()}")
    prob = best["problem"]
    built = prob.build(best["x"], best["seed"])
    assert built is not None
    swing, T = built
    pred: HitPrediction = best["pred"]
    contact, direction, success = _probabilities(pred)
    history = np.array(log.history, dtype=float)
    choice = TaskChoice(
        q_start=swing.q0, qd_start=swing.qd0, q_hit=swing.q_hit, qd_hit=swing.qd_hit,
        qdd_hit=swing.qdd_hit, shape=swing.shape, duration=T,
        run_up=float(history[np.argmax(history[:, 7]), 1]), predicted_contact=contact,
        predicted_direction=direction, predicted_success=success, prediction_valid=bool(pred.valid),
        duration_curve=duration_curve(history, control_period), history=history,
        seconds=time.perf_counter() - clock,
    )
    return swing, choice
