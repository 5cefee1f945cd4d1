"""A traced path judged by the Monte Carlo: the cross-track and along-track spread of noisy open-loop
trials along the path, beside the prediction (docs/design.md §8, issue 25).

Each trial's task point x at each control sample k is referred to the path by its **foot point**, the
nearest point of the path, at arc length sigma* (found by Gauss-Newton steps
``sigma <- sigma + (x - g(sigma)) . t(sigma)`` from the sample's own arc length sigma_k): its
**cross-track** error is ``x - g(sigma*)``, normal to the tangent there (signed by the normal for a
planar path), its **along-track** error the slip ``sigma* - sigma_k``. On a curved path this is not the
error's component normal to the nominal tangent (``normal``, also gathered): a trial that slipped
along an arc of radius R by d lies ~ d^2 / 2R off the nominal tangent while still on the path. To
first order all agree with the linear prediction (:func:`~dynshape.planning.trace.cross_track`).
The standard deviations over the trials (ddof = 1; for a 3-D path the cross-track one is the root of
the normal plane's total variance) are accumulated in chunks of trials, so a 10 000-trial run holds
one chunk at a time.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from dynshape.errors import InvalidInputError
from dynshape.model import Arm
from dynshape.motion import SampledMotion
from dynshape.noise import NoiseModel
from dynshape.path import PathRequest
from dynshape.simulation.monte_carlo import monte_carlo
from dynshape.validation import as_count

__all__ = ["TraceErrors", "TracedMotion", "simulate_trace"]

Array = NDArray[np.float64]


class TracedMotion(Protocol):
    """What :func:`simulate_trace` reads of a trace (a :class:`~dynshape.planning.trace.PathTrace` is
    one): the joints, the motion, the path and the path point, tangent and arc length per sample."""

    @property
    def joint_names(self) -> tuple[str, ...]: ...

    @property
    def nominal(self) -> SampledMotion: ...

    @property
    def path(self) -> PathRequest: ...

    @property
    def p(self) -> Array: ...

    @property
    def tangent(self) -> Array: ...

    @property
    def arc_length(self) -> Array: ...


@dataclass(frozen=True)
class TraceErrors:
    """The simulated spread along a traced path (module docs).

    Attributes
    ----------
    t, arc_length
        (K,) [s], [m].
    std_across, std_along
        Standard deviation of the cross-track and along-track error over the trials (K,) [m].
    std_normal
        Standard deviation of the error's component normal to the nominal tangent (K,) [m].
    mean_across
        The mean cross-track error's length (K,) [m] (the open-loop bias, tiny).
    trials, seed
        How many trials, from which seed.
    """

    t: Array
    arc_length: Array
    std_across: Array
    std_along: Array
    std_normal: Array
    mean_across: Array
    trials: int
    seed: int

    def summary(self) -> dict[str, float | int]:
        """Mean and worst cross-track, along-track and normal-to-the-nominal-tangent std along the path
        [mm], and the trials."""
        return {"trials": self.trials, "cross_track_std_mm_mean": float(1e3 * np.mean(self.std_across)),
                "cross_track_std_mm_worst": float(1e3 * np.max(self.std_across)),
                "along_track_std_mm_mean": float(1e3 * np.mean(self.std_along)),
                "along_track_std_mm_worst": float(1e3 * np.max(self.std_along)),
                "normal_std_mm_mean": float(1e3 * np.mean(self.std_normal)),
                "normal_std_mm_worst": float(1e3 * np.max(self.std_normal))}


def simulate_trace(arm: Arm, trace: TracedMotion, noise: NoiseModel, *, trials: int = 1000, seed: int = 0,
                   engine: str = "numba", chunk: int = 2000, progress: bool | None = None) -> TraceErrors:
    """Run ``trials`` noisy open-loop trials of ``trace.nominal`` (from its first state) and gather the
    cross-track and along-track spread along the path (module docs)."""
    count = as_count("trials", trials, minimum=2)
    size = as_count("chunk", chunk, minimum=2)
    if tuple(trace.joint_names) != tuple(arm.joint_names):
        raise InvalidInputError(f"the trace is for joints {list(trace.joint_names)}, the arm has "
                                f"{list(arm.joint_names)}")
    tg, path_p, sigma = trace.tangent, trace.p, trace.arc_length
    k, m = path_p.shape
    sums = {key: np.zeros(k) for key in ("al", "al2", "ac2", "no2")}
    s_ac, s_no = np.zeros((k, m)), np.zeros((k, m))
    done = 0
    while done < count:
        b = min(size, count - done)
        ens = monte_carlo(arm, trace.nominal, noise, trials=b, seed=seed, first_trial=done, engine=engine,
                          progress=progress)
        normal = ens.position - path_p[None]
        normal -= np.einsum("bkm,km->bk", normal, tg)[..., None] * tg[None]
        across, along = _foot(trace.path, ens.position, sigma)
        sums["al"] += along.sum(axis=0)
        sums["al2"] += (along**2).sum(axis=0)
        s_ac += across.sum(axis=0)
        sums["ac2"] += (across**2).sum(axis=(0, 2))
        s_no += normal.sum(axis=0)
        sums["no2"] += (normal**2).sum(axis=(0, 2))
        done += b
    mean_al, mean_ac, mean_no = sums["al"] / count, s_ac / count, s_no / count

    def std(total: Array, mean_sq: Array) -> Array:
        return np.sqrt(np.maximum((total - count * mean_sq) / (count - 1), 0.0))

    return TraceErrors(t=trace.nominal.t.copy(), arc_length=sigma.copy(),
                       std_across=std(sums["ac2"], np.sum(mean_ac**2, axis=1)),
                       std_along=std(sums["al2"], mean_al**2),
                       std_normal=std(sums["no2"], np.sum(mean_no**2, axis=1)),
                       mean_across=np.linalg.norm(mean_ac, axis=1), trials=count, seed=int(seed))


def _foot(path: PathRequest, x: Array, sigma: Array, *, steps: int = 12) -> tuple[Array, Array]:
    """(cross-track error (B, K, m), along-track slip (B, K)) of task points ``x`` (B, K, m) about the
    path's foot points, from the samples' arc lengths ``sigma`` (K,) (module docs). Past its ends the
    path goes on along its end tangents (a trial that overshoots the end has slipped along it)."""
    b, k, m = x.shape
    flat = x.reshape(-1, m)
    s0 = np.tile(sigma, b)
    s = s0.copy()
    h = 1e-4 * path.length
    for _ in range(steps):
        g, t = _extended(path, s)
        d = flat - g
        _, tp = _extended(path, s + h)
        _, tm = _extended(path, s - h)
        curv = np.sum(d * (tp - tm), axis=1) / (2 * h)  # (x - g) . dt/ds
        denom = np.where(1.0 - curv > 0.2, 1.0 - curv, 1.0)  # Newton, Gauss-Newton past the centre
        s = s + np.sum(d * t, axis=1) / denom
    g, _ = _extended(path, s)
    return (flat - g).reshape(b, k, m), (s - s0).reshape(b, k)


def _extended(path: PathRequest, s: Array) -> tuple[Array, Array]:
    """Point and tangent at arc lengths ``s``, the path continued along its end tangents."""
    L = path.length
    g, t = path.at_length(s)
    over = np.where(s < 0.0, s, np.where(s > L, s - L, 0.0))
    return g + over[:, None] * t, t
