"""The hit prediction's steps 3 and 4 for a 3-D task: the square paddle and the sphere.

The offset at the crossing is (a, b) on the paddle's (face, side) axes, each node's shift a 2-D
Gaussian, and a hit a centre inside the face grown by the ball's radius (a square with rounded
corners; :func:`~dynshape.analysis._paddle_odds.paddle_probability`). Private to
:mod:`dynshape.analysis.hit_prediction`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from dynshape.analysis._crossing import BatView
from dynshape.analysis._paddle_odds import paddle_probability, turn_moments
from dynshape.analysis._prediction_steps import hermite, mixture, sample_flow, verdict
from dynshape.analysis.bat import BatBall, bat_frames
from dynshape.analysis.covariance import ErrorPrediction
from dynshape.analysis.prediction_result import HitPrediction
from dynshape.model import Arm
from dynshape.motion import SampledMotion

__all__ = ["MAX_TURN", "predict_paddle"]

Array = NDArray[np.float64]
#: 3-D: the rms angle [rad] of the bat normal to the hitting direction at the crossing beyond which
#: the verdict is invalid (measured: up to 40 deg the default prediction is within ~3 pp of the Monte
#: Carlo, at 48-65 deg high by 6-8 pp; see :func:`predict_paddle`).
MAX_TURN = np.deg2rad(40.0)


def predict_paddle(arm: Arm, view: BatView, errors: ErrorPrediction, nominal: SampledMotion,
                    geometry: BatBall, flags: list[str], m: Array, k_star: int, count: int, var_d: float,
                    task_at_hit: Array, angle_hit: float, turns: int, tolerance: float) -> HitPrediction:
    """Steps 3 and 4 of :func:`~dynshape.analysis.hit_prediction.predict_hit_from_nominal` for a 3-D task.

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
    s1, w1 = hermite(count)
    sig = errors.state_covariance[k_star]
    rem_star = sig - np.outer(m[k_star], m[k_star])
    _, _, ge0 = view.gradients(q_nom[k_star][None], errors.t[k_star:k_star + 1])
    ce = np.zeros((2 * n, 2))
    ce[:n] = ge0[0]
    vals, vecs = np.linalg.eigh(ce.T @ rem_star @ ce)
    c2 = ce @ vecs[:, -1]
    beta = float(c2 @ m[k_star])
    var2 = float(c2 @ sig @ c2) - beta**2
    if turns > 1 and var2 > 0 and vals[-1] > 0:
        m2 = (sample_flow(errors, k_star, c2) - beta * m) / np.sqrt(var2)
        z1, wz = hermite(turns)
    else:
        m2, z1, wz = np.zeros_like(m), np.zeros(1), np.ones(1)
    s, z = np.repeat(s1, z1.size), np.tile(z1, count)
    w = np.outer(w1, wz).ravel()
    P = s.size
    # the node motions' joint deviations (P, K, n) (their rates only at the crossings, below)
    # (one (P, K, n) buffer: without the turn's nodes, z = 0, its term adds zeros and is left out, and
    # IEEE addition commutes, so the numbers of q_nom + (s m + z m2))
    q_nodes = s[:, None, None] * m[None, :, :n]
    if z.any():
        q_nodes += z[:, None, None] * m2[None, :, :n]
    q_nodes += q_nom[None]
    # the nominal's view and bound table, once for the crossings and the verdict (None: not bounded)
    nom = view.nominal_table(q_nom, errors.t)
    table = None if nom is None else nom[2]
    out = view.cross(q_nodes, q_nom, errors.t, table=table)  # evaluate_near over the nodes' motions
    offset, t_pass = out.lateral_offset, out.pass_time
    crossed = np.isfinite(t_pass)
    dt = errors.t[1] - errors.t[0]
    k_pass = np.clip(np.floor((np.where(crossed, t_pass, errors.t[0]) - errors.t[0]) / dt + 1e-9).astype(int),
                     0, K - 1)
    rows = np.arange(P)
    qj = q_nodes[rows, k_pass]
    qdj = qd_nom[k_pass] + (s[:, None] * m[k_pass, n:] + z[:, None] * m2[k_pass, n:])
    ga, gd, ge = view.gradients(qj, errors.t[k_pass])
    mq, m2q = m[k_pass][:, :n], m2[k_pass][:, :n]
    rem = (errors.state_covariance[k_pass][:, :n, :n] - mq[:, :, None] * mq[:, None, :]
           - m2q[:, :, None] * m2q[:, None, :])
    middle = (count // 2) * z1.size + z1.size // 2
    nodes = np.stack([s, z], axis=1)
    return _finish_paddle(arm, view, errors, nominal, geometry, flags, m, k_star, nodes, w, offset, t_pass,
                          crossed, qj, qdj, ga, gd, ge, rem, middle, var_d, task_at_hit, angle_hit, tolerance,
                          errors.t[k_pass], nom)


def _finish_paddle(arm: Arm, view: BatView, errors: ErrorPrediction, nominal: SampledMotion,
                   geometry: BatBall, flags: list[str], m: Array, k_star: int, nodes: Array, w: Array,
                   offset: Array, t_pass: Array, crossed: NDArray[np.bool_], qj: Array, qdj: Array,
                   ga: Array, gd: Array, ge: Array, rem: Array, middle: int, var_d: float,
                   task_at_hit: Array, angle_hit: float, tolerance: float, t_nodes: Array,
                   nom: tuple[Array, Array, Array] | None = None) -> HitPrediction:
    """Step 4 and the summary for a 3-D task, over the P nodes: ``ga``, ``ge`` (P, n, 2), ``gd``
    (P, n) the gradients at the nodes' crossings, ``rem`` (P, n, n) the remainder's joint covariance
    there, ``middle`` the node nearest the nominal motion; ``nom`` :meth:`BatView.nominal_table`'s
    along the nominal (or ``None``)."""
    count = w.size
    rate_ab = np.einsum("jik,ji->jk", ga, qdj)
    rate_d = np.sum(gd * qdj, axis=1)
    rate_e = np.einsum("jik,ji->jk", ge, qdj)
    if geometry.moving:  # the ball's own motion moves the offset and the normal distance too
        normal, face = bat_frames(arm, geometry, qj)
        rate_ab = rate_ab + np.stack([face @ geometry.ball_velocity,
                                      np.cross(normal, face) @ geometry.ball_velocity], axis=1)
        rate_d = rate_d + normal @ geometry.ball_velocity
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
    lat_mean, lat_std = mixture(w_cross, ab[:, 0], np.maximum(cov[:, 0, 0], 0.0))
    side_mean, side_std = mixture(w_cross, ab[:, 1], np.maximum(cov[:, 1, 1], 0.0))
    t_mean, t_std = mixture(w_cross, np.where(crossed, t_pass, 0.0), np.zeros(count))
    # the ball's direction: the unsigned angle of the normal to u_t, over each node's remainder
    _, _, e_nodes = view.local(qj, t_nodes)
    hw = w * p_node
    if hw.sum() > 0:
        mean_j, second_j = turn_moments(e_nodes, cov_e)
        dir_mean = float(np.sum(hw * mean_j) / hw.sum())
        dir_rms = float(np.sqrt(np.sum(hw * second_j) / hw.sum()))
        dir_std = float(np.sqrt(max(dir_rms**2 - dir_mean**2, 0.0)))
    else:
        dir_mean = dir_std = dir_rms = float("nan")
    # the normal at the node's crossing sample (turning it back to the contact, as the planar
    # prediction does, measured worse on the Panda: 15 % against 30 %; docs/design.md §8)
    p_ok = np.where(crossed, paddle_success(p_node, e_nodes, cov_e, tolerance), 0.0)
    p_success = float(np.sum(w * p_ok))
    if dir_rms > MAX_TURN:
        flags.append(f"the paddle's normal is {np.rad2deg(dir_rms):.0f} deg rms off the hitting direction at "
                     "the crossing: a paddle turned that far clips the ball with its edge or passes it "
                     "without its face reaching the ball's plane, which the prediction does not follow")
    verdict(flags, arm, view, errors, nominal, geometry, m, k_star, no_cross, var_d,
             float(rate_d[middle]), t_std, half + radius, nominal_local=None if nom is None else nom[:2],
             lin=None if nom is None else nom[2])
    return HitPrediction(
        hit_probability=p_hit, lateral_offset_mean=lat_mean, lateral_offset_std=lat_std,
        timing_mean=t_mean, timing_std=t_std, ball_direction_mean=dir_mean, ball_direction_std=dir_std,
        no_crossing=no_cross, task_covariance_at_hit=task_at_hit, noise_direction_vs_umax=angle_hit,
        valid=not flags, flags=tuple(flags), nodes=nodes, weights=w,
        node_offset=np.where(crossed[:, None], offset, np.nan), node_hit_probability=p_node,
        node_pass_time=np.where(crossed, t_pass, np.nan), errors=errors,
        side_offset_mean=side_mean, side_offset_std=side_std,
        success_probability=p_success, direction_tolerance=tolerance,
    )


#: The polar rule's radial and angular points over the tolerance's disc in :func:`_disc_mass`.
_DISC_RADII = 10
_DISC_ANGLES = 24
#: Their Gauss-Legendre nodes and weights on [-1, 1], computed once (read-only).
_DISC_LEGENDRE = np.polynomial.legendre.leggauss(_DISC_RADII)
for _part in _DISC_LEGENDRE:
    _part.flags.writeable = False


def paddle_success(p_contact: Array, e: Array, cov_e: Array, tolerance: float) -> Array:
    """P(contact and the ball within ``tolerance`` [rad] of u_t) (J,): the nodes' contact probability
    ``p_contact`` (J,) times the probability that the normal's components e ~ N(e, cov_e) (J, 2),
    (J, 2, 2) on two fixed axes orthogonal to u_t lie within sin(tolerance) (the ball leaves along
    the normal, taken independent of where it meets the paddle).

    Measured against the Monte Carlo (docs/design.md §8), the finer models were worse where the
    paddle meets the ball turned far (the Panda case, 30 % success simulated): the rim's
    straight-approach tilt asin(|x| / r), the turn taken given the offset, or the normal turned
    back to the contact each put it at 7-15 %; this product 30 % (UR5: 25 % against 26 %).
    """
    if tolerance >= np.pi / 2:  # every forward direction
        return np.asarray(p_contact, dtype=float).copy()
    keep = np.ones((e.shape[0], 1, 1))
    ok = _disc_mass(e[:, None, None, :], keep, cov_e, float(np.sin(tolerance)))[:, 0, 0]
    return np.clip(p_contact * ok, 0.0, 1.0)


def _disc_mass(mean: Array, keep: Array, cov_e: Array, rho: float) -> Array:
    """P(|X| <= rho) for X ~ N(mean, keep^2 cov_e) (mean (J, P, P, 2), keep (J, P, P), cov_e (J, 2, 2)):
    a polar Gauss-Legendre (radius) by trapezoid (angle) rule over the disc; where the Gaussian is
    narrow against the disc (its largest standard deviation below rho / 8) the indicator of its mean."""
    u, wu = _DISC_LEGENDRE
    rad = rho * (u + 1) / 2
    w_rad = rho / 2 * wu * rad  # the polar area element r dr
    ang = 2 * np.pi * np.arange(_DISC_ANGLES) / _DISC_ANGLES
    pts = (rad[:, None, None] * np.stack([np.cos(ang), np.sin(ang)], axis=-1)[None]).reshape(-1, 2)
    wts = (w_rad[:, None] * np.full(_DISC_ANGLES, 2 * np.pi / _DISC_ANGLES)[None]).ravel()
    vals = np.linalg.eigvalsh(cov_e)
    big = np.sqrt(np.maximum(vals[:, -1], 0.0))[:, None, None] * keep  # (J, P, P)
    narrow = big < rho / 8
    cov = keep[..., None, None] ** 2 * cov_e[:, None, None] + (rho / 8) ** 2 * 1e-6 * np.eye(2)
    det = cov[..., 0, 0] * cov[..., 1, 1] - cov[..., 0, 1] ** 2
    inv00, inv11, inv01 = cov[..., 1, 1] / det, cov[..., 0, 0] / det, -cov[..., 0, 1] / det
    dx = pts[:, 0] - mean[..., 0, None]  # (J, P, P, G)
    dy = pts[:, 1] - mean[..., 1, None]
    quad = inv00[..., None] * dx**2 + 2 * inv01[..., None] * dx * dy + inv11[..., None] * dy**2
    mass = np.sum(wts * np.exp(-0.5 * quad), axis=-1) / (2 * np.pi * np.sqrt(det))
    point = (np.hypot(mean[..., 0], mean[..., 1]) <= rho).astype(float)
    return np.where(narrow, point, np.clip(mass, 0.0, 1.0))
