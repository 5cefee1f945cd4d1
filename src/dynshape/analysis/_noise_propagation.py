"""How the torque noise enters the linear covariance (:mod:`dynshape.analysis.covariance`; docs/design.md
§7 and §8): each noise model as its per-step covariance blocks (:class:`NoiseBlocks`), their
propagation along the linearised plant step (:func:`propagate`), and a gain error's state sensitivity
(a per-trial constant, carried as a factor beside a model error's parameters).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dynshape.analysis._planar_errors import propagate_symmetric
from dynshape.analysis._planar_linear import propagate_white
from dynshape.analysis.linear_steps import LinearSteps
from dynshape.errors import InvalidInputError
from dynshape.noise import GaussianWhiteNoise, NoiseModel, SignalDependentNoise, noise_parts

__all__ = ["NoiseBlocks", "propagate"]

Array = NDArray[np.float64]
_RATIO_TOL = 1e-9


@dataclass(frozen=True)
class NoiseBlocks:
    """What the linear prediction takes of a noise model on a plant-step grid (docs/design.md §8).

    Attributes
    ----------
    W
        Covariance of one noise sample on the step grid: (n, n) for every step alike, or (S, n, n) per
        plant step (signal-dependent noise: the held nominal torque's; a held sample's row is the
        sample's own at every step it covers).
    hold
        Plant steps r one sample is held for (1: a fresh sample every step).
    gain
        Covariance (n, n) of the per-trial gain error delta, or ``None``: the torque perturbation
        ``delta * tau_s`` it makes is exactly linear in delta (a constant per trial), carried as
        ``D_{s+1} = F_s D_s + G_s diag(tau_s)``, Sigma += D cov(delta) D^T.
    torque
        The held nominal torque on the step grid (S, n) [N m] (for the gain error).
    """

    W: Array
    hold: int
    gain: Array | None = None
    torque: Array | None = None


_PREDICTABLE = ("the linear prediction needs Gaussian white noise or a model built on it "
                "(dynshape.GaussianWhiteNoise, SignalDependentNoise, GainError or a NoiseSum of them)")


def _noise_blocks(noise: object, n: int, h: float, torque: Array | None = None) -> NoiseBlocks:
    """The noise ``noise`` on the grid of step ``h`` [s] under the held nominal ``torque`` (S, n) [N m]
    (needed by the torque-dependent models)."""
    if not isinstance(noise, NoiseModel):
        raise InvalidInputError(f"{_PREDICTABLE}, got {type(noise).__name__}")
    if noise.n != n:
        raise InvalidInputError(f"`noise` is for {noise.n} joints, the arm has {n}")
    stream, spread = noise_parts(noise)
    if stream is not None and not isinstance(stream, (GaussianWhiteNoise, SignalDependentNoise)):
        raise InvalidInputError(f"{_PREDICTABLE}, got {type(stream).__name__}")
    if noise.uses_torque and torque is None:
        raise InvalidInputError(f"{type(noise).__name__} depends on the nominal torque: give the prediction "
                                "a sampled nominal")
    gain = None if spread is None else np.diag(spread**2)
    if stream is None:
        return NoiseBlocks(np.zeros((n, n)), 1, gain, torque)
    if h >= stream.period * (1.0 - _RATIO_TOL):
        if isinstance(stream, GaussianWhiteNoise):
            return NoiseBlocks(np.diag(stream.step_variance(h)), 1, gain, torque)
        var = stream.step_std(torque, h) ** 2  # (S, n): the step's own sigma^2 period / h
        return NoiseBlocks(var[:, :, None] * np.eye(n), 1, gain, torque)
    ratio = stream.period / h
    r = round(ratio)
    if abs(ratio - r) > _RATIO_TOL * ratio:
        raise InvalidInputError(
            f"the noise period {stream.period:g} s must be a whole number of plant steps ({h:g} s) "
            "when it is longer than the step"
        )
    if isinstance(stream, GaussianWhiteNoise):
        return NoiseBlocks(np.diag(stream.variance), int(r), gain, torque)
    # sample j starts at step j r and keeps the sigma of that step's torque over the r steps it covers
    starts = (np.arange(torque.shape[0]) // r) * r
    var = stream.variance_at(torque[starts])
    return NoiseBlocks(var[:, :, None] * np.eye(n), int(r), gain, torque)


def propagate(steps: LinearSteps, W: Array, hold: int = 1, *, gain: Array | None = None,
              torque: Array | None = None) -> Array:
    """State covariance (K, 2n, 2n) at every control sample, from zero at the first.

    ``W`` is the covariance of one noise sample on the step grid, (n, n) for every step or (S, n, n)
    per step, held over ``hold`` steps (1: a fresh sample every step). ``gain``: the covariance
    (n, n) of a per-trial gain error delta on the held torque ``torque`` (S, n) [N m] (the torque
    perturbation ``delta * torque[s]``), added as ``D cov(delta) D^T`` with
    ``D_{s+1} = F_s D_s + G_s diag(torque[s])`` (exactly linear in delta; independent of the noise).
    """
    S, n2, _ = steps.F.shape
    p = steps.steps_per_sample
    sigma = np.zeros((n2, n2))
    # (S, 2n, n): cov(x_{s+1}, w_s) added by step s; a diagonal W scales G's columns (the product's
    # numbers exactly: each of its sums has one non-zero term)
    gw = steps.G * np.diagonal(W) if W.ndim == 2 and not np.any(W - np.diag(np.diagonal(W))) else steps.G @ W
    if hold == 1 and gain is None:  # symmetrised in the compiled loop (the same numbers as below)
        out = np.empty((S // p + 1, n2, n2))  # the loop writes every sample
        added = np.ascontiguousarray(gw @ np.swapaxes(steps.G, 1, 2))
        propagate_symmetric(np.ascontiguousarray(steps.F), added, p, out)
        return out
    out = np.zeros((S // p + 1, n2, n2))
    if hold == 1:  # a fresh sample every step: Sigma <- F Sigma F^T + G W G^T (compiled loop)
        added = np.ascontiguousarray(gw @ np.swapaxes(steps.G, 1, 2))
        propagate_white(np.ascontiguousarray(steps.F), added, p, out)
    else:
        cross = np.zeros((n2, W.shape[-1]))  # cov(x, the held sample)
        for s in range(S):
            F, G = steps.F[s], steps.G[s]
            if s % hold == 0:
                cross = np.zeros_like(cross)
            fc = F @ cross
            sigma = F @ sigma @ F.T + fc @ G.T + G @ fc.T + gw[s] @ G.T
            cross = fc + gw[s]
            if (s + 1) % p == 0:
                out[(s + 1) // p] = sigma
    if gain is not None:
        if torque is None or torque.shape != (S, n2 // 2):
            raise InvalidInputError(f"a gain error needs the held torque ({S}, {n2 // 2}) [N m] of the steps")
        out += _gain_covariance(steps, np.asarray(gain, dtype=np.float64), torque)
    return 0.5 * (out + np.swapaxes(out, 1, 2))


def _gain_covariance(steps: LinearSteps, gain: Array, torque: Array) -> Array:
    """D_k cov(delta) D_k^T (K, 2n, 2n) at every control sample, D the state's sensitivity (2n, n) to
    the per-trial gain error delta (:func:`_gain_sensitivity`)."""
    D = _gain_sensitivity(steps, torque)
    return D @ gain @ np.swapaxes(D, 1, 2)


def _gain_sensitivity(steps: LinearSteps, torque: Array) -> Array:
    """D_k (K, 2n, n): the state's sensitivity to the per-trial gain error delta at every control
    sample, D_0 = 0, D_{s+1} = F_s D_s + G_s diag(torque[s])."""
    S, n2, _ = steps.F.shape
    p = steps.steps_per_sample
    out = np.zeros((S // p + 1, n2, n2 // 2))
    gt = steps.G * torque[:, None, :]  # G_s diag(tau_s)
    D = np.zeros((n2, n2 // 2))
    for s in range(S):
        D = steps.F[s] @ D + gt[s]
        if (s + 1) % p == 0:
            out[(s + 1) // p] = D
    return out
