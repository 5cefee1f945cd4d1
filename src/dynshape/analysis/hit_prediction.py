"""The probability of a hit, predicted from the linear covariance and the exact bat-ball geometry.

What decides a hit is the lateral offset of the ball on the bat face when the face reaches the
ball's plane (the evaluator's quantity, :func:`~dynshape.analysis.hitting.evaluate_hits`):
P_hit = P(|offset| <= w/2 + r), edges included. The *dynamics* linearise well, but a first-order map
of the *crossing* does not (docs/design.md §7): noise makes the arm arrive early or late by tens of
milliseconds while the bat turns, so the offset gains a one-signed term ~ kappa tau^2. The
prediction therefore splits the error (docs/design.md §7; compare NASA CARA's ``Pc2D_Foster``, which
projects the covariance on the encounter plane and integrates over the hard-body radius):

1. the linear state covariance Sigma_k along the coasting swing (:func:`predict_errors`);
2. at the nominal crossing sample k*, the scalar *timing* variable s = d / sigma_d, with d the
   error of the bat's normal distance to the ball; every state error splits into its regression on
   s, ``m_k s`` (m_k = cov(x_k, s): the linear flow after k*, the cross-covariance before), and a
   remainder independent of s;
3. s is integrated by Gauss-Hermite quadrature (``nodes`` nodes): each node's motion
   ``x_nom + m_k s_j`` goes through the exact kinematics, bat frames and crossing of the evaluator;
   a node that never reaches the ball's plane within the window is a miss;
4. the remainder moves the crossing offset by a Gaussian shift whose variance is the remainder's
   covariance at the node's crossing, mapped by the crossing's own first-order sensitivity. In 3-D
   the offset is (a, b) on the paddle's (face, side) axes, the shift a 2-D Gaussian, and a hit a
   centre inside the face grown by the ball's radius (a square with rounded corners; see
   :func:`~dynshape.analysis._paddle_odds.paddle_probability`).

The ball's direction (docs/design.md §8): on the face the ball leaves along the bat normal, on the
rounded edge deflected by asin((|a| - w/2) / r) from it; each node's offset and normal angle are a
joint Gaussian (their remainders), so ``success_probability`` = P(contact and the ball within the
tolerance) integrates both per node, and ``direction_probability`` is its share of the contacts. A
moving ball is where it is at each sample time (the timing error moves it along its own path).

A :class:`HitPrediction` carries a validity verdict and the flags that decided it. What it cannot
judge is flagged: a swing that starts on the ball, or whose noise-free bat passes the ball within a
few predicted standard deviations before the crossing it integrates (an early touch, a foul or an
early hit, that it does not model).
"""

from __future__ import annotations

import threading
import weakref
from typing import Protocol

import numpy as np
from numpy.typing import NDArray
from scipy.special import ndtr

from dynshape.analysis._crossing import _FD_STEP, BatView, evaluate_near
from dynshape.analysis._model_error import mean_arm
from dynshape.analysis._paddle_prediction import predict_paddle
from dynshape.analysis._planar_nodes import lin_table, node_terms, nominal_pass
from dynshape.analysis._prediction_steps import hermite, mixture, planar_success, sample_flow, verdict
from dynshape.analysis.bat import BatBall, bat_frames
from dynshape.analysis.controllability import axis_angle
from dynshape.analysis.covariance import ErrorPrediction, LinearSteps, _predict_errors
from dynshape.analysis.hitting import DEFAULT_DIRECTION_TOLERANCE
from dynshape.analysis.prediction_result import HitPrediction, no_crossing_prediction
from dynshape.control import Controller
from dynshape.dynamics import Dynamics
from dynshape.errors import InfeasibleError, InvalidInputError
from dynshape.model import Arm, ModelUncertainty
from dynshape.motion import SampledMotion
from dynshape.validation import as_count

__all__ = [
    "DEFAULT_NODES",
    "TURN_NODES",
    "HitPrediction",
    "PlannedSwing",
    "predict_hit",
    "predict_hit_from_nominal",
]

Array = NDArray[np.float64]
#: Gauss-Hermite nodes of the timing variable (docs/design.md §7: about 60).
DEFAULT_NODES = 60
#: 3-D: Gauss-Hermite nodes of the bat normal's turn, the optional second variable through the exact
#: geometry (1: none, the turn stays in the Gaussian remainder; see
#: :func:`~dynshape.analysis._paddle_prediction.predict_paddle`).
TURN_NODES = 1


def predict_hit_from_nominal(
    arm: Arm,
    nominal: SampledMotion,
    hit_index: int,
    geometry: BatBall,
    noise: object,
    *,
    nodes: int = DEFAULT_NODES,
    timestep: float | None = None,
    steps: LinearSteps | None = None,
    turn_nodes: int = TURN_NODES,
    direction_tolerance: float = DEFAULT_DIRECTION_TOLERANCE,
    model_error: ModelUncertainty | None = None,
    controller: Controller | None = None,
) -> HitPrediction:
    """Predict the hit of open-loop trials of ``nominal`` (swing, then coasting) at ``geometry``.

    Parameters
    ----------
    arm
        The robot, a planar (2 task axes) or 3-D task.
    nominal
        What the controller sends (K samples): the swing up to ``hit_index``, then the coasting
        window in which the bat may still reach the ball.
    hit_index
        The nominal hitting sample, 0 < hit_index < K - 1.
    geometry
        The bat and ball.
    noise
        The noise model for ``arm.n`` joints: any model :func:`~dynshape.analysis.predict_errors` takes
        (white, signal-dependent, gain error, their sum).
    nodes
        Gauss-Hermite nodes of the timing variable.
    timestep
        Plant step [s] (default: the control period).
    steps
        The nominal's linearisation, when the caller has it (see :func:`predict_errors`).
    turn_nodes
        3-D only: Gauss-Hermite nodes of the bat normal's turn taken through the exact geometry
        beside the timing's (1: none; see
        :func:`~dynshape.analysis._paddle_prediction.predict_paddle` for what each choice gets right).
    direction_tolerance
        The success criterion's angle [rad] (default ±10°): ``success_probability`` is P(contact and
        the ball within it of the hitting direction).
    model_error
        A :class:`~dynshape.model.ModelUncertainty` (every trial its own plant, as the Monte Carlo
        draws them; docs/design.md §8): the prediction is made about the mean plant's noise-free swing
        (a friction of non-zero mean moves it: ``lateral_offset_mean``, ``timing_mean``), with the
        parameter term added to the noise's spread (``errors.parameter_covariance``). ``steps`` must
        then be the mean plant's linearisation.
    controller
        A feedback :class:`~dynshape.control.Controller` (the law of :mod:`dynshape.control.controller`):
        the prediction is made about the noise-free closed-loop swing, the noise through the closed loop
        (:func:`~dynshape.analysis.predict_errors`); a torque-rate limit within reach is flagged.
        ``steps`` must then be the linearisation under it. ``None`` (default): open loop.
    """
    if not isinstance(arm, Arm):
        raise InvalidInputError(f"`arm` must be a dynshape.Arm, got {type(arm).__name__}")
    if not isinstance(geometry, BatBall):
        raise InvalidInputError(
            f"`geometry` must be a BatBall (see bat_and_ball), got {type(geometry).__name__}"
        )
    if geometry.dim != arm.m:
        raise InvalidInputError(
            f"the geometry has {geometry.dim} task coordinates, the arm has {arm.m} task axes"
        )
    count = as_count("nodes", nodes, minimum=3)
    tol = float(direction_tolerance)
    if not 0 < tol <= np.pi:
        raise InvalidInputError(f"`direction_tolerance` must be in (0, pi] rad, got {direction_tolerance!r}")
    turns = as_count("turn_nodes", turn_nodes, minimum=1)
    dyn = _dynamics(arm)
    errors = _predict_errors(arm, nominal, noise, timestep, steps, dyn, model_error, controller)
    if errors.model_error is not None:  # everything below about the mean plant (the same kinematics)
        arm = mean_arm(arm, errors.model_error)
        dyn = _dynamics(arm)
    K, n = errors.t.size, arm.n
    if not (isinstance(hit_index, (int, np.integer)) and 0 < hit_index < K - 1):
        raise InvalidInputError(
            f"`hit_index` must be a sample strictly inside the motion (1 .. {K - 2}), got {hit_index!r}; "
            "a plan without a hit cannot be predicted"
        )
    view = BatView.of(dyn, geometry)
    q_nom = errors.state[:, :n]
    flags: list[str] = []
    grad_nom = None  # the compiled planar path: d's gradient along the nominal, for the crossing's bounds
    if view.bases is not None:
        a_nom, d_nom, grad_nom = nominal_pass(view, q_nom, errors.t)
    else:
        a_nom, d_nom, _ = view.local(q_nom, errors.t, angle=False)
    crossing = np.flatnonzero((d_nom[:-1] > 0) & (d_nom[1:] <= 0))
    h = int(hit_index)
    task_at_hit = errors.task_covariance[h]
    angle_hit = float(errors.angle_to_u_max[h])  # axis_angle(noise direction, u_max), NaN if still
    if not np.isfinite(angle_hit):
        angle_hit = float(axis_angle(errors.noise_direction[h], errors.u_max[h]))
    if crossing.size == 0:
        return no_crossing_prediction(errors, task_at_hit, angle_hit, tol)
    k_star = int(crossing[np.argmin(np.abs(crossing - h))])
    # the timing variable: the normal distance's error at the crossing sample
    _, grad_d, _ = view.gradients(q_nom[k_star][None], errors.t[k_star:k_star + 1])
    c = np.concatenate([grad_d[0], np.zeros(n)])
    var_d = float(c @ errors.state_covariance[k_star] @ c)
    if not var_d > 0:
        raise InfeasibleError("P_hit cannot be predicted: the noise does not move the bat towards the ball "
                              "(P_hit is 0 or 1)")
    m = sample_flow(errors, k_star, c) / np.sqrt(var_d)  # (K, 2n): state error per unit s
    if geometry.dim == 3:
        return predict_paddle(arm, view, errors, nominal, geometry, flags, m, k_star, count, var_d,
                              task_at_hit, angle_hit, turns, tol)
    lin = None if grad_nom is None else lin_table(d_nom, grad_nom, m[:, :n])
    return _predict_planar(arm, view, errors, nominal, geometry, flags, m, k_star, count, var_d,
                           task_at_hit, angle_hit, tol, (a_nom, d_nom), lin)


_EVALUATORS = threading.local()


def _dynamics(arm: Arm) -> Dynamics:
    """The arm's evaluator, one per arm and thread (a :class:`~dynshape.dynamics.Dynamics` is not
    thread-safe; built once instead of at every prediction of the task planner's inner loop)."""
    cache = getattr(_EVALUATORS, "by_arm", None)
    if cache is None:
        cache = _EVALUATORS.by_arm = weakref.WeakKeyDictionary()
    dyn = cache.get(arm)
    if dyn is None:
        dyn = cache[arm] = Dynamics(arm)
    return dyn


_NAMES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _joint_names(arm: Arm) -> tuple[str, ...]:
    """``arm.joint_names``, read once per arm (Pinocchio's list is converted at every read)."""
    names = _NAMES.get(arm)
    if names is None:
        names = _NAMES[arm] = tuple(arm.joint_names)
    return names


class PlannedSwing(Protocol):
    """What :func:`predict_hit` reads of a plan (a :class:`~dynshape.planning.HittingPlan` is one):
    its ``joint_names``, its nominal hitting sample ``hit_index``, and ``coasting(window=...)``, the
    sampled motion of the swing that coasts on past the hit."""

    joint_names: tuple[str, ...]
    hit_index: int

    def coasting(self, *, window: float = ...) -> SampledMotion: ...


def predict_hit(
    arm: Arm,
    plan: PlannedSwing,
    geometry: BatBall,
    noise: object,
    *,
    window: float | None = None,
    nodes: int = DEFAULT_NODES,
    timestep: float | None = None,
    steps: LinearSteps | None = None,
    turn_nodes: int = TURN_NODES,
    direction_tolerance: float = DEFAULT_DIRECTION_TOLERANCE,
    model_error: ModelUncertainty | None = None,
    controller: Controller | None = None,
) -> HitPrediction:
    """Predict the hit of noisy open-loop swings of ``plan`` at ``geometry`` under ``noise``.

    The swing is the experiment's: ``tau_hold`` up to the nominal hit, then the arm coasts for
    ``window`` [s] (default :data:`~dynshape.motion.COAST_WINDOW`), as
    :func:`~dynshape.experiments.experiment.run_experiment` runs it. ``noise`` is the same noise
    model a Monte Carlo takes (:func:`~dynshape.analysis.predict_errors` says which ones).
    ``steps``: the coasting nominal's :func:`~dynshape.analysis.covariance.linearise_steps`, when
    the caller predicts the same plan under several noise models. ``turn_nodes`` and
    ``direction_tolerance`` [rad] (the success criterion, default ±10°), ``model_error`` (a plant
    per trial) and ``controller`` (feedback on top of the plan's torque, tracking the swing up to the
    hit): see
    :func:`predict_hit_from_nominal`. A moving ball is the geometry's (``geometry.ball_velocity``,
    ``geometry.hit_time``).

    ``plan`` is read through three attributes only (:class:`PlannedSwing`): ``joint_names``,
    ``hit_index`` and ``coasting(window=...)``; :func:`predict_hit_from_nominal` takes the sampled
    motion and the hitting sample directly.

    Raises
    ------
    InvalidInputError
        A plan for another arm, a noise model the prediction cannot take, a plan without a hit inside
        its motion.
    """
    coasting = getattr(plan, "coasting", None)
    if not callable(coasting) or not hasattr(plan, "joint_names") or not hasattr(plan, "hit_index"):
        raise InvalidInputError(f"`plan` must be a HittingPlan (joint_names, hit_index, coasting()), "
                                f"got {type(plan).__name__}")
    if tuple(plan.joint_names) != _joint_names(arm):
        raise InvalidInputError(
            f"the plan is for joints {list(plan.joint_names)}, the arm has {list(arm.joint_names)}"
        )
    nominal = coasting() if window is None else coasting(window=window)
    return predict_hit_from_nominal(arm, nominal, plan.hit_index, geometry, noise, nodes=nodes,
                                    timestep=timestep, steps=steps, turn_nodes=turn_nodes,
                                    direction_tolerance=direction_tolerance, model_error=model_error,
                                    controller=controller)


def _predict_planar(arm: Arm, view: BatView, errors: ErrorPrediction, nominal: SampledMotion,
                    geometry: BatBall, flags: list[str], m: Array, k_star: int, count: int, var_d: float,
                    task_at_hit: Array, angle_hit: float, tolerance: float,
                    nominal_local: tuple[Array, Array], lin: Array | None) -> HitPrediction:
    """Steps 3 and 4 of :func:`predict_hit_from_nominal` for a planar task: ``count`` nodes of the
    timing variable through the exact crossing, each shifted by a 1-D Gaussian along the bat face
    (jointly with the bat normal's angle for the ball's direction, :func:`planar_success`).
    ``nominal_local``: the offset and normal distance (K,) each of the noise-free swing; ``lin``: the
    crossing bounds' table along it (:func:`~dynshape.analysis._crossing.lin_table`) or ``None``."""
    n = arm.n
    q_nom = errors.state[:, :n]
    s, w = hermite(count)
    out = evaluate_near(errors.t, *view.track(q_nom, m[:, :n], s, errors.t, lin=lin))  # q_nom + s_j m_k
    offset, t_pass = out.lateral_offset, out.pass_time
    crossed = np.isfinite(t_pass)
    reach = geometry.bat_width / 2 + geometry.ball_radius
    if view.bases is not None:  # the compiled loop over the nodes (module docs of _planar_nodes)
        rate_d, var_r, var_ang, cov_ang, p_node, ang_nodes, ang_contact = (np.empty(count) for _ in range(7))
        chain = view.dyn.planar
        node_terms(chain.table, chain.tip, view.bases, np.array(geometry.direction, dtype=float), errors.t,
                   np.ascontiguousarray(q_nom), np.ascontiguousarray(errors.state[:, n:]), m,
                   errors.state_covariance, s, t_pass, offset,
                   np.ascontiguousarray(view.balls((errors.t.size,), errors.t), dtype=float),
                   np.asarray(geometry.ball_velocity if geometry.moving else np.zeros(2), dtype=float),
                   _FD_STEP, reach, float(geometry.ball_radius), np.empty(count, dtype=np.int64), rate_d,
                   var_r, var_ang, cov_ang, p_node, ang_nodes, ang_contact)
    else:
        rate_d, var_r, var_ang, cov_ang, p_node, ang_nodes, ang_contact = _node_terms(
            arm, view, errors, geometry, m, s, t_pass, offset, reach)
    p_hit = float(np.sum(w * p_node))
    w_cross = np.where(crossed, w, 0.0)
    no_cross = float(1.0 - w_cross.sum())
    lat_mean, lat_std = mixture(w_cross, np.where(crossed, offset, 0.0), var_r)
    t_mean, t_std = mixture(w_cross, np.where(crossed, t_pass, 0.0), np.zeros(count))
    dir_mean, dir_std = mixture(w * p_node, ang_nodes, var_ang)
    half = geometry.bat_width / 2
    p_ok = planar_success(np.where(crossed, offset, 0.0), var_r, ang_contact, var_ang, cov_ang, half,
                          geometry.ball_radius, tolerance)
    p_ok = np.where(crossed, p_ok, 0.0)
    p_success = float(np.sum(w * p_ok))
    verdict(flags, arm, view, errors, nominal, geometry, m, k_star, no_cross, var_d,
            float(rate_d[count // 2]), t_std, reach, nominal_local=nominal_local, lin=lin)
    valid = not flags
    return HitPrediction(
        hit_probability=p_hit, lateral_offset_mean=lat_mean, lateral_offset_std=lat_std,
        timing_mean=t_mean, timing_std=t_std, ball_direction_mean=dir_mean, ball_direction_std=dir_std,
        no_crossing=no_cross, task_covariance_at_hit=task_at_hit, noise_direction_vs_umax=angle_hit,
        valid=valid, flags=tuple(flags), nodes=s.copy(), weights=w.copy(),
        node_offset=np.where(crossed, offset, np.nan),
        node_hit_probability=p_node, node_pass_time=np.where(crossed, t_pass, np.nan), errors=errors,
        success_probability=p_success, direction_tolerance=tolerance,
    )


def _node_terms(arm: Arm, view: BatView, errors: ErrorPrediction, geometry: BatBall, m: Array, s: Array,
                t_pass: Array, offset: Array, reach: float) -> tuple[Array, ...]:
    """:func:`~dynshape.analysis._planar_nodes.node_terms` in NumPy (the planar chains whose bat does
    not turn by the sum of the joint angles): (rate_d, var_r, var_ang, cov_ang, p_node, ang_nodes,
    ang_contact) (J,) each."""
    n, K = arm.n, errors.t.size
    q_nom, qd_nom = errors.state[:, :n], errors.state[:, n:]
    crossed = np.isfinite(t_pass)
    # the remainder at each node's crossing: covariance Sigma_k - m_k m_k^T, mapped by the crossing
    dt = errors.t[1] - errors.t[0]
    k_pass = np.clip(np.floor((np.where(crossed, t_pass, errors.t[0]) - errors.t[0]) / dt + 1e-9).astype(int),
                     0, K - 1)
    qj = s[:, None] * m[k_pass, :n] + q_nom[k_pass]
    qdj = qd_nom[k_pass] + s[:, None] * m[k_pass, n:]
    t_nodes = errors.t[k_pass]
    ga, gd, gang = view.gradients(qj, t_nodes)
    rate_a = np.sum(ga * qdj, axis=1)
    rate_d = np.sum(gd * qdj, axis=1)
    if geometry.moving:  # the ball's own motion moves the offset and the normal distance too
        normal, face = bat_frames(arm, geometry, qj)
        rate_a = rate_a + face @ geometry.ball_velocity
        rate_d = rate_d + normal @ geometry.ball_velocity
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(np.abs(rate_d) > 0, rate_a / rate_d, 0.0)
        ratio_ang = np.where(np.abs(rate_d) > 0, np.sum(gang * qdj, axis=1) / rate_d, 0.0)
    g = ga - ratio[:, None] * gd  # the offset at the (shifted) crossing, to first order
    g_ang = gang - ratio_ang[:, None] * gd
    rem = errors.state_covariance[k_pass][:, :n, :n] - m[k_pass][:, :n, None] * m[k_pass][:, None, :n]
    var_r = np.maximum(np.einsum("ji,jik,jk->j", g, rem, g), 0.0)
    var_ang = np.maximum(np.einsum("ji,jik,jk->j", g_ang, rem, g_ang), 0.0)
    cov_ang = np.einsum("ji,jik,jk->j", g, rem, g_ang)
    sd = np.sqrt(var_r)
    with np.errstate(invalid="ignore", divide="ignore"):
        p_node = np.where(sd > 0, ndtr((reach - offset) / sd) - ndtr((-reach - offset) / sd),
                          (np.abs(offset) <= reach).astype(float))
    p_node = np.where(crossed, p_node, 0.0)
    _, _, ang_nodes = view.local(qj, t_nodes)
    # the ball leaves along the normal at the contact, about r / |rate_d| before the crossing (the
    # node's sample k_pass is up to a control period before it): the normal turned back to then
    with np.errstate(invalid="ignore", divide="ignore"):
        lead = np.where(rate_d < 0, geometry.ball_radius / rate_d, 0.0)
    back = np.where(crossed, t_pass, t_nodes) - t_nodes + lead
    ang_contact = ang_nodes + np.sum(gang * qdj, axis=1) * back
    return rate_d, var_r, var_ang, cov_ang, p_node, ang_nodes, ang_contact
