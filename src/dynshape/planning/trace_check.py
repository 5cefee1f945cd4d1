"""A traced path judged by the Monte Carlo: the cross-track and along-track spread of noisy open-loop
trials along the path, beside the prediction (docs/design.md §8, issue 25).

Each trial's error at each control sample is its task point minus the path point there; its
**cross-track** part is the component normal to the path's tangent (for a 3-D path the whole normal
plane), its **along-track** part the component along the tangent (a timing slip). The standard
deviations over the trials (ddof = 1; the cross-track one the root of the normal plane's total
variance, as :func:`~dynshape.planning.trace.cross_track` predicts it) are accumulated in chunks of
trials, so a 10 000-trial run holds one chunk at a time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dynshape.errors import InvalidInputError
from dynshape.model import Arm
from dynshape.noise import NoiseModel
from dynshape.planning.trace import PathTrace
from dynshape.simulation.monte_carlo import monte_carlo
from dynshape.validation import as_count

__all__ = ["TraceErrors", "simulate_trace"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class TraceErrors:
    """The simulated spread along a traced path (module docs).

    Attributes
    ----------
    t, arc_length
        (K,) [s], [m].
    std_across, std_along
        Standard deviation of the cross-track and along-track error over the trials (K,) [m].
    mean_across
        The mean cross-track error's length (K,) [m] (the open-loop bias, tiny).
    trials, seed
        How many trials, from which seed.
    """

    t: Array
    arc_length: Array
    std_across: Array
    std_along: Array
    mean_across: Array
    trials: int
    seed: int

    def summary(self) -> dict[str, float | int]:
        """Mean and worst cross-track and along-track std along the path [mm], and the trials."""
        return {"trials": self.trials, "cross_track_std_mm_mean": float(1e3 * np.mean(self.std_across)),
                "cross_track_std_mm_worst": float(1e3 * np.max(self.std_across)),
                "along_track_std_mm_mean": float(1e3 * np.mean(self.std_along)),
                "along_track_std_mm_worst": float(1e3 * np.max(self.std_along))}


def simulate_trace(arm: Arm, trace: PathTrace, noise: NoiseModel, *, trials: int = 1000, seed: int = 0,
                   engine: str = "numba", chunk: int = 2000, progress: bool | None = None) -> TraceErrors:
    """Run ``trials`` noisy open-loop trials of ``trace.nominal`` (from its first state) and gather the
    cross-track and along-track spread along the path (module docs)."""
    count = as_count("trials", trials, minimum=2)
    size = as_count("chunk", chunk, minimum=2)
    if tuple(trace.joint_names) != tuple(arm.joint_names):
        raise InvalidInputError(f"the trace is for joints {list(trace.joint_names)}, the arm has "
                                f"{list(arm.joint_names)}")
    tg, path_p = trace.tangent, trace.p
    k, m = path_p.shape
    s_al, s_al2 = np.zeros(k), np.zeros(k)
    s_ac, s_ac2 = np.zeros((k, m)), np.zeros(k)
    done = 0
    while done < count:
        b = min(size, count - done)
        ens = monte_carlo(arm, trace.nominal, noise, trials=b, seed=seed, first_trial=done, engine=engine,
                          progress=progress)
        err = ens.position - path_p[None]
        along = np.einsum("bkm,km->bk", err, tg)
        across = err - along[..., None] * tg[None]
        s_al += along.sum(axis=0)
        s_al2 += (along**2).sum(axis=0)
        s_ac += across.sum(axis=0)
        s_ac2 += (across**2).sum(axis=(0, 2))
        done += b
    mean_al, mean_ac = s_al / count, s_ac / count
    var_al = (s_al2 - count * mean_al**2) / (count - 1)
    var_ac = (s_ac2 - count * np.sum(mean_ac**2, axis=1)) / (count - 1)
    return TraceErrors(t=trace.nominal.t.copy(), arc_length=trace.arc_length.copy(),
                       std_across=np.sqrt(np.maximum(var_ac, 0.0)),
                       std_along=np.sqrt(np.maximum(var_al, 0.0)),
                       mean_across=np.linalg.norm(mean_ac, axis=1), trials=count, seed=int(seed))
