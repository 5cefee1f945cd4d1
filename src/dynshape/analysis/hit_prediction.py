"""The probability of a hit, predicted from the linear covariance and the exact bat-ball geometry.

What decides a hit is the lateral offset of the ball on the bat face when the face reaches the
ball's plane (the evaluator's quantity, :func:`~dynshape.analysis.hitting.evaluate_hits`):
P_hit = P(|offset| <= w/2 + r), edges included. The *dynamics* linearise well, but a first-order map
of the *crossing* does not (DESIGN §7): noise makes the arm arrive early or late by tens of
milliseconds while the bat turns, so the offset gains a one-signed term ~ kappa tau^2. The
prediction therefore splits the error (DESIGN §7; compare NASA CARA's ``Pc2D_Foster``, which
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

A :class:`HitPrediction` carries a validity verdict and the flags that decided it.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray
from scipy.special import ndtr

from dynshape.analysis._crossing import BatView, evaluate_near
from dynshape.analysis._paddle_odds import paddle_probability, turn_moments
from dynshape.analysis._planar_linear import flow_columns
from dynshape.analysis.bat import BatBall
from dynshape.analysis.controllability import axis_angle
from dynshape.analysis.covariance import ErrorPrediction, LinearSteps, _predict_errors, rollout_from
from dynshape.dynamics import Dynamics
from dynshape.errors import InvalidInputError
from dynshape.model import Arm
from dynshape.motion import SampledMotion
from dynshape.validation import as_count

if TYPE_CHECKING:  # the plan is planning's result; this layer only reads it
    from dynshape.planning.result import HittingPlan

__all__ = ["HitPrediction", "predict_hit", "predict_hit_from_nominal"]

Array = NDArray[np.float64]
#: Gauss-Hermite nodes of the timing variable (DESIGN §7: about 60).
DEFAULT_NODES = 60
#: The verdict's limits: joint-angle error std at the crossing [rad] beyond which the linear
#: covariance is not trusted, and the share of nodes' weight that may fail to reach the ball.
MAX_NO_CROSSING = 0.02
#: Where the linear flow is checked against the real one: the timing variable's +-2 sigma nodes, from
#: 10 samples before their crossing; a gap beyond this share of (w/2 + r) makes the verdict invalid.
CHECK_NODES = (-2.0, 2.0)
MAX_FLOW_GAP = 0.25
#: 3-D: the rms angle [rad] of the bat normal to the hitting direction at the crossing beyond which
#: the verdict is invalid (measured: up to 40 deg the default prediction is within ~3 pp of the Monte
#: Carlo, at 48-65 deg high by 6-8 pp; see :func:`_predict_paddle`).
MAX_TURN = np.deg2rad(40.0)
#: 3-D: Gauss-Hermite nodes of the bat normal's turn, the optional second variable through the exact
#: geometry (1: none, the turn stays in the Gaussian remainder; see :func:`_predict_paddle`).
TURN_NODES = 1


@dataclass(frozen=True)
class HitPrediction:
    """The predicted outcome of noisy swings of one motion at one ball.

    Attributes
    ----------
    hit_probability
        Predicted P_hit in [0, 1].
    lateral_offset_mean, lateral_offset_std
        Of the ball's offset along the bat face at the crossing [m], over trials that cross (3-D:
        along the paddle's ``face`` axis; ``side_offset_*`` along its ``side`` axis).
    timing_mean, timing_std
        When the bat's face reaches the ball's plane [s] (absolute), over trials that cross.
    ball_direction_mean, ball_direction_std
        Of the bat normal's angle to the desired direction at the crossing [rad], over hits: the
        ball's direction for a hit on the face (3-D: the unsigned angle, over each node's Gaussian
        remainder).
    no_crossing
        Probability that the bat never reaches the ball's plane within the window.
    task_covariance_at_hit
        (m, m) [m^2] at the nominal hitting sample.
    noise_direction_vs_umax
        Angle [rad] between the predicted noise direction and eq. (2)'s u_max at the nominal hit.
    valid
        Whether the linear method can be trusted here (see ``flags``).
    flags
        Why not, or what to watch: short sentences.
    nodes, weights, node_offset, node_hit_probability, node_pass_time
        The quadrature: timing variable values (J,) (3-D: (J, 2), the timing and the turn of the
        normal, see ``turn_nodes``), their weights (J,) summing to 1, each node's
        crossing offset [m] ((J,) planar, (J, 2) on (face, side) in 3-D, as
        :attr:`~dynshape.analysis.hitting.HitOutcome.lateral_offset`; NaN: no crossing), its hit
        probability and its crossing time [s].
    errors
        The linear covariance the prediction was built on.
    side_offset_mean, side_offset_std
        3-D: of the offset along the paddle's side axis [m] (NaN for a planar task).
    """

    hit_probability: float
    lateral_offset_mean: float
    lateral_offset_std: float
    timing_mean: float
    timing_std: float
    ball_direction_mean: float
    ball_direction_std: float
    no_crossing: float
    task_covariance_at_hit: Array
    noise_direction_vs_umax: float
    valid: bool
    flags: tuple[str, ...]
    nodes: Array
    weights: Array
    node_offset: Array
    node_hit_probability: Array
    node_pass_time: Array
    errors: ErrorPrediction
    side_offset_mean: float = float("nan")
    side_offset_std: float = float("nan")

    def summary(self) -> dict[str, object]:
        """JSON-ready: probability, offsets [mm], timing [ms], direction [deg], covariance, verdict."""
        def f(x: float) -> float | None:
            return float(x) if np.isfinite(x) else None

        return {
            "hit_probability": float(self.hit_probability),
            "lateral_offset_mm": {"mean": f(1e3 * self.lateral_offset_mean),
                                  "std": f(1e3 * self.lateral_offset_std)},
            **({"side_offset_mm": {"mean": f(1e3 * self.side_offset_mean),
                                   "std": f(1e3 * self.side_offset_std)}}
               if np.isfinite(self.side_offset_mean) else {}),
            "timing_std_ms": f(1e3 * self.timing_std),
            "ball_direction_std_deg": f(np.rad2deg(self.ball_direction_std)),
            "no_crossing": float(self.no_crossing),
            "task_covariance_at_hit": self.task_covariance_at_hit.tolist(),
            "noise_direction_vs_umax_deg": f(np.rad2deg(self.noise_direction_vs_umax)),
            "valid": bool(self.valid),
            "flags": list(self.flags),
        }


def _sample_flow(errors: ErrorPrediction, k_star: int, c: Array) -> Array:
    """m_k = cov(x_k, c^T x_{k*}) (K, 2n): the linear flow after k*, the cross-covariance before
    (compiled: :func:`~dynshape.analysis._planar_linear.flow_columns`)."""
    steps = errors.steps
    out = np.empty(errors.state.shape)
    flow_columns(np.ascontiguousarray(steps.F), np.ascontiguousarray(errors.state_covariance),
                 steps.steps_per_sample, int(k_star), np.ascontiguousarray(c, dtype=float), out)
    return out


@functools.lru_cache(maxsize=8)
def _hermite(count: int) -> tuple[Array, Array]:
    """Gauss-Hermite nodes (probabilists') and weights summing to 1, read-only (cached)."""
    s, w = np.polynomial.hermite_e.hermegauss(count)
    w = w / w.sum()
    s.flags.writeable = False
    w.flags.writeable = False
    return s, w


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
        A :class:`~dynshape.noise.GaussianWhiteNoise` for ``arm.n`` joints.
    nodes
        Gauss-Hermite nodes of the timing variable.
    timestep
        Plant step [s] (default: the control period).
    steps
        The nominal's linearisation, when the caller has it (see :func:`predict_errors`).
    turn_nodes
        3-D only: Gauss-Hermite nodes of the bat normal's turn taken through the exact geometry
        beside the timing's (1: none; see :func:`_predict_paddle` for what each choice gets right).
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
    turns = as_count("turn_nodes", turn_nodes, minimum=1)
    dyn = Dynamics(arm)
    errors = _predict_errors(arm, nominal, noise, timestep, steps, dyn)
    K, n = errors.t.size, arm.n
    if not (isinstance(hit_index, (int, np.integer)) and 0 < hit_index < K - 1):
        raise InvalidInputError(
            f"`hit_index` must be a sample strictly inside the motion (1 .. {K - 2}), got {hit_index!r}; "
            "a plan without a hit cannot be predicted"
        )
    view = BatView.of(dyn, geometry)
    q_nom, qd_nom = errors.state[:, :n], errors.state[:, n:]
    flags: list[str] = []
    _, d_nom, _ = view.local(q_nom, angle=False)
    crossing = np.flatnonzero((d_nom[:-1] > 0) & (d_nom[1:] <= 0))
    h = int(hit_index)
    task_at_hit = errors.task_covariance[h]
    angle_hit = float(axis_angle(errors.noise_direction[h], errors.u_max[h]))
    if crossing.size == 0:
        return _no_crossing(errors, task_at_hit, angle_hit)
    k_star = int(crossing[np.argmin(np.abs(crossing - h))])
    # the timing variable: the normal distance's error at the crossing sample
    _, grad_d, _ = view.gradients(q_nom[k_star][None])
    c = np.concatenate([grad_d[0], np.zeros(n)])
    var_d = float(c @ errors.state_covariance[k_star] @ c)
    if not var_d > 0:
        raise InvalidInputError("the noise does not move the bat towards the ball: P_hit is 0 or 1")
    m = _sample_flow(errors, k_star, c) / np.sqrt(var_d)  # (K, 2n): state error per unit s
    if geometry.dim == 3:
        return _predict_paddle(arm, view, errors, nominal, geometry, flags, m, k_star, count, var_d,
                               task_at_hit, angle_hit, turns)
    s, w = _hermite(count)
    out = evaluate_near(errors.t, *view.track(q_nom, m[:, :n], s))  # the motions q_nom + s_j m_k
    offset, t_pass = out.lateral_offset, out.pass_time
    crossed = np.isfinite(t_pass)
    # the remainder at each node's crossing: covariance Sigma_k - m_k m_k^T, mapped by the crossing
    dt = errors.t[1] - errors.t[0]
    k_pass = np.clip(np.floor((np.where(crossed, t_pass, errors.t[0]) - errors.t[0]) / dt + 1e-9).astype(int),
                     0, K - 1)
    qj = s[:, None] * m[k_pass, :n] + q_nom[k_pass]
    qdj = qd_nom[k_pass] + s[:, None] * m[k_pass, n:]
    ga, gd, gang = view.gradients(qj)
    rate_a = np.sum(ga * qdj, axis=1)
    rate_d = np.sum(gd * qdj, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(np.abs(rate_d) > 0, rate_a / rate_d, 0.0)
        ratio_ang = np.where(np.abs(rate_d) > 0, np.sum(gang * qdj, axis=1) / rate_d, 0.0)
    g = ga - ratio[:, None] * gd  # the offset at the (shifted) crossing, to first order
    g_ang = gang - ratio_ang[:, None] * gd
    rem = errors.state_covariance[k_pass][:, :n, :n] - m[k_pass][:, :n, None] * m[k_pass][:, None, :n]
    var_r = np.maximum(np.einsum("ji,jik,jk->j", g, rem, g), 0.0)
    var_ang = np.maximum(np.einsum("ji,jik,jk->j", g_ang, rem, g_ang), 0.0)
    reach = geometry.bat_width / 2 + geometry.ball_radius
    sd = np.sqrt(var_r)
    with np.errstate(invalid="ignore", divide="ignore"):
        p_node = np.where(sd > 0, ndtr((reach - offset) / sd) - ndtr((-reach - offset) / sd),
                          (np.abs(offset) <= reach).astype(float))
    p_node = np.where(crossed, p_node, 0.0)
    p_hit = float(np.sum(w * p_node))
    w_cross = np.where(crossed, w, 0.0)
    no_cross = float(1.0 - w_cross.sum())
    lat_mean, lat_std = _mixture(w_cross, np.where(crossed, offset, 0.0), var_r)
    t_mean, t_std = _mixture(w_cross, np.where(crossed, t_pass, 0.0), np.zeros(count))
    _, _, ang_nodes = view.local(qj)
    dir_mean, dir_std = _mixture(w * p_node, ang_nodes, var_ang)
    _verdict(flags, arm, view, errors, nominal, geometry, m, k_star, no_cross, var_d,
             float(rate_d[count // 2]), t_std, reach)
    valid = not flags
    return HitPrediction(
        hit_probability=p_hit, lateral_offset_mean=lat_mean, lateral_offset_std=lat_std,
        timing_mean=t_mean, timing_std=t_std, ball_direction_mean=dir_mean, ball_direction_std=dir_std,
        no_crossing=no_cross, task_covariance_at_hit=task_at_hit, noise_direction_vs_umax=angle_hit,
        valid=valid, flags=tuple(flags), nodes=s.copy(), weights=w.copy(),
        node_offset=np.where(crossed, offset, np.nan),
        node_hit_probability=p_node, node_pass_time=np.where(crossed, t_pass, np.nan), errors=errors,
    )


def _verdict(flags: list[str], arm: Arm, view: BatView, errors: ErrorPrediction, nominal: SampledMotion,
             geometry: BatBall, m: Array, k_star: int, no_cross: float, var_d: float, rate_d: float,
             t_std: float, reach: float) -> None:
    """Append the verdict's flags: misses by no crossing, a nonlinear crossing time, a nonlinear flow."""
    if no_cross > MAX_NO_CROSSING:
        flags.append(f"{100 * no_cross:.1f} % of the trials never reach the ball's plane within the window "
                     "(counted as misses; such arrivals go far from the linearised motion)")
    lin_t = np.sqrt(var_d) / max(abs(rate_d), 1e-12)
    if t_std > 1.5 * lin_t or t_std < lin_t / 1.5:
        flags.append(f"the timing spread ({1e3 * t_std:.1f} ms) is far from its linear value "
                     f"({1e3 * lin_t:.1f} ms): strongly nonlinear crossing")
    gap = _flow_gap(arm, view, errors, nominal, geometry, m, k_star)
    if not gap <= MAX_FLOW_GAP * reach:
        miss = f"by {1e3 * gap:.1f} mm" if np.isfinite(gap) else "entirely (one of them never crosses)"
        flags.append(f"at 2 sigma of the timing the linear flow misses the real one's crossing {miss}: "
                     "the dynamics are nonlinear over the timing spread")


def _flow_gap(arm: Arm, view: BatView, errors: ErrorPrediction, nominal: SampledMotion, geometry: BatBall,
              m: Array, k_star: int) -> float:
    """Largest gap [m] between the crossing offsets of the linear and the real (RK4) motion at the
    timing nodes :data:`CHECK_NODES` (inf where one of them does not cross)."""
    n, K = arm.n, errors.t.size
    worst = 0.0
    a_lin, d_lin = view.track(errors.state[:, :n], m[:, :n], np.array(CHECK_NODES))  # state + s m
    for j, s in enumerate(CHECK_NODES):
        lin = errors.state + s * m
        out = evaluate_near(errors.t, a_lin[j:j + 1], d_lin[j:j + 1])
        t_lin = out.pass_time[0]
        if not np.isfinite(t_lin):
            return float("inf")
        k_lin = int(np.floor((t_lin - errors.t[0]) / (errors.t[1] - errors.t[0])))
        k0 = max(0, min(k_lin, k_star) - 10)
        k_end = min(K - 1, max(k_lin, k_star) + 40)
        real = rollout_from(arm, nominal, k0, lin[k0], errors.steps, k_end)
        ref = evaluate_near(errors.t[k0:k_end + 1], *view.local(real[None, :, :n], angle=False)[:2])
        gap = float(np.linalg.norm(np.atleast_1d(ref.lateral_offset[0] - out.lateral_offset[0])))
        worst = max(worst, gap if np.isfinite(gap) else float("inf"))
    return worst


def predict_hit(
    arm: Arm,
    plan: HittingPlan,
    geometry: BatBall,
    noise: object,
    *,
    window: float | None = None,
    nodes: int = DEFAULT_NODES,
    timestep: float | None = None,
    steps: LinearSteps | None = None,
    turn_nodes: int = TURN_NODES,
) -> HitPrediction:
    """Predict the hit of noisy open-loop swings of ``plan`` at ``geometry`` under ``noise``.

    The swing is the experiment's: ``tau_hold`` up to the nominal hit, then the arm coasts for
    ``window`` [s] (default :data:`~dynshape.motion.COAST_WINDOW`), as
    :func:`~dynshape.experiments.experiment.run_experiment` runs it. ``noise`` is the same
    :class:`~dynshape.noise.GaussianWhiteNoise` a Monte Carlo takes. ``steps``: the coasting
    nominal's :func:`~dynshape.analysis.covariance.linearise_steps`, when the caller predicts the
    same plan under several noise models. ``turn_nodes``: see :func:`predict_hit_from_nominal`.

    Raises
    ------
    InvalidInputError
        A plan for another arm, a non-Gaussian noise model, a plan without a hit inside its motion.
    """
    coasting = getattr(plan, "coasting", None)
    if not callable(coasting):
        raise InvalidInputError(f"`plan` must be a HittingPlan, got {type(plan).__name__}")
    if tuple(plan.joint_names) != tuple(arm.joint_names):
        raise InvalidInputError(
            f"the plan is for joints {list(plan.joint_names)}, the arm has {list(arm.joint_names)}"
        )
    nominal = coasting() if window is None else coasting(window=window)
    return predict_hit_from_nominal(arm, nominal, plan.hit_index, geometry, noise, nodes=nodes,
                                    timestep=timestep, steps=steps, turn_nodes=turn_nodes)


def _predict_paddle(arm: Arm, view: BatView, errors: ErrorPrediction, nominal: SampledMotion,
                    geometry: BatBall, flags: list[str], m: Array, k_star: int, count: int, var_d: float,
                    task_at_hit: Array, angle_hit: float, turns: int) -> HitPrediction:
    """Steps 3 and 4 of :func:`predict_hit_from_nominal` for a 3-D task.

    Besides the timing variable s, the paddle's turn is nonlinear too: the light wrist joints turn
    the bat's normal by tens of degrees, and a bat turned that far may pass the ball without its face
    ever reaching the ball's plane. With ``turns`` > 1 a second variable z, the remainder's main turn
    of the normal at the crossing sample (independent of s), is integrated by ``turns``
    Gauss-Hermite nodes through the exact geometry too: the nodes are the (s, z) grid, each motion
    ``x_nom + m_k s + m2_k z``. The rest is a 2-D Gaussian shift of each node's crossing offset
    (a, b), integrated over the grown paddle (:func:`~dynshape.analysis._paddle_odds.paddle_probability`).

    Measured (UR5 and Panda shaped plans, 10-30 and 3-10 per 1 ms, 1000-2000 trials): with
    ``turns=12`` the no-crossing share, the lateral spreads and the ball's direction follow the
    Monte Carlo, and P_hit equals the share of trials whose centre crosses inside the grown face;
    but the Monte Carlo's contact test also counts a fast-turning paddle that clips the ball with
    its edge before the centre reaches the plane (4 % of the crossing trials, 25 % of the others
    on the UR5 at 20 per 1 ms), so P_hit is low by 2-10 pp, and it costs 4-7x (2-3 s a
    prediction). ``turns=1`` (default) misses those no-crossings and those edge hits both, which
    nearly cancel: high by 0-8 pp, 0.3-0.7 s.
    """
    n, K = arm.n, errors.t.size
    q_nom, qd_nom = errors.state[:, :n], errors.state[:, n:]
    s1, w1 = _hermite(count)
    sig = errors.state_covariance[k_star]
    rem_star = sig - np.outer(m[k_star], m[k_star])
    _, _, ge0 = view.gradients(q_nom[k_star][None])
    ce = np.zeros((2 * n, 2))
    ce[:n] = ge0[0]
    vals, vecs = np.linalg.eigh(ce.T @ rem_star @ ce)
    c2 = ce @ vecs[:, -1]
    beta = float(c2 @ m[k_star])
    var2 = float(c2 @ sig @ c2) - beta**2
    if turns > 1 and var2 > 0 and vals[-1] > 0:
        m2 = (_sample_flow(errors, k_star, c2) - beta * m) / np.sqrt(var2)
        z1, wz = _hermite(turns)
    else:
        m2, z1, wz = np.zeros_like(m), np.zeros(1), np.ones(1)
    s, z = np.repeat(s1, z1.size), np.tile(z1, count)
    w = np.outer(w1, wz).ravel()
    P = s.size
    dev = s[:, None, None] * m[None] + z[:, None, None] * m2[None]  # (P, K, 2n)
    q_nodes = q_nom[None] + dev[:, :, :n]
    out = evaluate_near(errors.t, *view.local(q_nodes, angle=False)[:2])
    offset, t_pass = out.lateral_offset, out.pass_time
    crossed = np.isfinite(t_pass)
    dt = errors.t[1] - errors.t[0]
    k_pass = np.clip(np.floor((np.where(crossed, t_pass, errors.t[0]) - errors.t[0]) / dt + 1e-9).astype(int),
                     0, K - 1)
    rows = np.arange(P)
    qj = q_nodes[rows, k_pass]
    qdj = qd_nom[k_pass] + dev[rows, k_pass, n:]
    ga, gd, ge = view.gradients(qj)
    mq, m2q = m[k_pass][:, :n], m2[k_pass][:, :n]
    rem = (errors.state_covariance[k_pass][:, :n, :n] - mq[:, :, None] * mq[:, None, :]
           - m2q[:, :, None] * m2q[:, None, :])
    middle = (count // 2) * z1.size + z1.size // 2
    nodes = np.stack([s, z], axis=1)
    return _finish_paddle(arm, view, errors, nominal, geometry, flags, m, k_star, nodes, w, offset, t_pass,
                          crossed, qj, qdj, ga, gd, ge, rem, middle, var_d, task_at_hit, angle_hit)


def _finish_paddle(arm: Arm, view: BatView, errors: ErrorPrediction, nominal: SampledMotion,
                   geometry: BatBall, flags: list[str], m: Array, k_star: int, nodes: Array, w: Array,
                   offset: Array, t_pass: Array, crossed: NDArray[np.bool_], qj: Array, qdj: Array,
                   ga: Array, gd: Array, ge: Array, rem: Array, middle: int, var_d: float,
                   task_at_hit: Array, angle_hit: float) -> HitPrediction:
    """Step 4 and the summary for a 3-D task, over the P nodes: ``ga``, ``ge`` (P, n, 2), ``gd``
    (P, n) the gradients at the nodes' crossings, ``rem`` (P, n, n) the remainder's joint covariance
    there, ``middle`` the node nearest the nominal motion."""
    count = w.size
    rate_ab = np.einsum("jik,ji->jk", ga, qdj)
    rate_d = np.sum(gd * qdj, axis=1)
    rate_e = np.einsum("jik,ji->jk", ge, qdj)
    with np.errstate(invalid="ignore", divide="ignore"):
        nz = (np.abs(rate_d) > 0)[:, None]
        ratio = np.where(nz, rate_ab / rate_d[:, None], 0.0)
        ratio_e = np.where(nz, rate_e / rate_d[:, None], 0.0)
    # (a, b) and the direction error at the (shifted) crossing, to first order: (J, 2, n) each
    g = np.transpose(ga, (0, 2, 1)) - ratio[:, :, None] * gd[:, None, :]
    g_e = np.transpose(ge, (0, 2, 1)) - ratio_e[:, :, None] * gd[:, None, :]
    cov = np.einsum("jai,jik,jbk->jab", g, rem, g)
    cov_e = np.einsum("jai,jik,jbk->jab", g_e, rem, g_e)
    half, radius = geometry.bat_width / 2, geometry.ball_radius
    ab = np.where(crossed[:, None], offset, 0.0)
    p_node = np.where(crossed, paddle_probability(ab, cov, half, radius), 0.0)
    p_hit = float(np.sum(w * p_node))
    w_cross = np.where(crossed, w, 0.0)
    no_cross = float(1.0 - w_cross.sum())
    lat_mean, lat_std = _mixture(w_cross, ab[:, 0], np.maximum(cov[:, 0, 0], 0.0))
    side_mean, side_std = _mixture(w_cross, ab[:, 1], np.maximum(cov[:, 1, 1], 0.0))
    t_mean, t_std = _mixture(w_cross, np.where(crossed, t_pass, 0.0), np.zeros(count))
    # the ball's direction: the unsigned angle of the normal to u_t, over each node's remainder
    _, _, e_nodes = view.local(qj)
    hw = w * p_node
    if hw.sum() > 0:
        mean_j, second_j = turn_moments(e_nodes, cov_e)
        dir_mean = float(np.sum(hw * mean_j) / hw.sum())
        dir_rms = float(np.sqrt(np.sum(hw * second_j) / hw.sum()))
        dir_std = float(np.sqrt(max(dir_rms**2 - dir_mean**2, 0.0)))
    else:
        dir_mean = dir_std = dir_rms = float("nan")
    if dir_rms > MAX_TURN:
        flags.append(f"the paddle's normal is {np.rad2deg(dir_rms):.0f} deg rms off the hitting direction at "
                     "the crossing: a paddle turned that far clips the ball with its edge or passes it "
                     "without its face reaching the ball's plane, which the prediction does not follow")
    _verdict(flags, arm, view, errors, nominal, geometry, m, k_star, no_cross, var_d,
             float(rate_d[middle]), t_std, half + radius)
    return HitPrediction(
        hit_probability=p_hit, lateral_offset_mean=lat_mean, lateral_offset_std=lat_std,
        timing_mean=t_mean, timing_std=t_std, ball_direction_mean=dir_mean, ball_direction_std=dir_std,
        no_crossing=no_cross, task_covariance_at_hit=task_at_hit, noise_direction_vs_umax=angle_hit,
        valid=not flags, flags=tuple(flags), nodes=nodes, weights=w,
        node_offset=np.where(crossed[:, None], offset, np.nan), node_hit_probability=p_node,
        node_pass_time=np.where(crossed, t_pass, np.nan), errors=errors,
        side_offset_mean=side_mean, side_offset_std=side_std,
    )


def _mixture(w: Array, mean: Array, var: Array) -> tuple[float, float]:
    """Mean and std of the mixture sum_j w_j N(mean_j, var_j) (weights need not sum to 1)."""
    total = float(np.sum(w))
    if total <= 0:
        return float("nan"), float("nan")
    mu = float(np.sum(w * mean) / total)
    second = float(np.sum(w * (var + mean**2)) / total)
    return mu, float(np.sqrt(max(second - mu * mu, 0.0)))


def _no_crossing(errors: ErrorPrediction, task: Array, angle: float) -> HitPrediction:
    nan = float("nan")
    empty = np.zeros(0)
    return HitPrediction(
        hit_probability=0.0, lateral_offset_mean=nan, lateral_offset_std=nan, timing_mean=nan,
        timing_std=nan, ball_direction_mean=nan, ball_direction_std=nan, no_crossing=1.0,
        task_covariance_at_hit=task, noise_direction_vs_umax=angle, valid=False,
        flags=("the noise-free motion never reaches the ball's plane",), nodes=empty, weights=empty,
        node_offset=empty, node_hit_probability=empty, node_pass_time=empty, errors=errors,
    )
