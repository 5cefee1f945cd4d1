"""The softest feedback that still hits: the lowest gain scale whose predicted success reaches a target.

:func:`lowest_gain_scale` bisects the gain scale s of a feedback controller (docs/design.md §8 "Closed
loop") on a logarithmic axis with the linear-covariance prediction (:func:`~dynshape.analysis.predict_hit`):
the plan's feedforward is fixed, the gains are ``controller``'s times s. It assumes that the predicted
success grows with s over the bracket (it says so when the bracket's ends disagree); confirm its answer by
a Monte Carlo, as :mod:`dynshape.experiments.gain_section` does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dynshape.analysis import predict_hit
from dynshape.analysis.bat import BatBall
from dynshape.control import Controller
from dynshape.errors import InvalidInputError
from dynshape.model import Arm
from dynshape.planning.result import HittingPlan
from dynshape.validation import as_count, as_positive

__all__ = ["GainSearch", "lowest_gain_scale"]


@dataclass(frozen=True)
class GainSearch:
    """The answer of :func:`lowest_gain_scale`.

    Attributes
    ----------
    scale
        The lowest gain scale found whose predicted success reaches ``target`` (to ``rtol`` on a log
        axis); 0.0 when open loop already does; ``None`` when even the bracket's top does not.
    success
        The predicted success at ``scale`` (at the bracket's top when ``scale`` is ``None``).
    target
        The success asked for.
    evaluations
        Predictions made: (scale, predicted success) in the order made.
    """

    scale: float | None
    success: float
    target: float
    evaluations: tuple[tuple[float, float], ...]

    def summary(self) -> dict[str, object]:
        """JSON-ready."""
        return {"scale": self.scale, "predicted_success": self.success, "target": self.target,
                "evaluations": [list(e) for e in self.evaluations]}


def lowest_gain_scale(arm: Arm, plan: HittingPlan, geometry: BatBall, noise: object, controller: Controller,
                      *, target: float = 0.99, bracket: tuple[float, float] = (1e-4, 10.0),
                      rtol: float = 0.05, max_evaluations: int = 24, **predict: object) -> GainSearch:
    """The lowest gain scale of ``controller`` at which ``plan``'s predicted success reaches ``target``.

    ``bracket`` (lo, hi) > 0 is searched on a log axis until hi / lo <= 1 + ``rtol``; scale 0 (the
    plan's feedforward alone) is tried first. ``predict`` goes to :func:`~dynshape.analysis.predict_hit`
    (e.g. ``direction_tolerance``, ``model_error``).

    Raises
    ------
    InvalidInputError
        An open-loop ``controller`` (it has no gains to scale), a target outside (0, 1), a bad bracket.
    """
    if not isinstance(controller, Controller) or controller.is_open_loop:
        raise InvalidInputError("the gain search needs a feedback controller ('pd' or 'computed-torque')")
    if not 0.0 < float(target) < 1.0:
        raise InvalidInputError(f"`target` must be a success in (0, 1), got {target!r}")
    lo, hi = (as_positive("bracket[0]", bracket[0]), as_positive("bracket[1]", bracket[1]))
    if not lo < hi:
        raise InvalidInputError(f"`bracket` must be (lo, hi) with 0 < lo < hi, got {bracket!r}")
    as_positive("rtol", rtol)
    budget = as_count("max_evaluations", max_evaluations, minimum=3)
    seen: list[tuple[float, float]] = []

    def success(scale: float) -> float:
        got = predict_hit(arm, plan, geometry, noise, controller=controller.with_gain_scale(scale), **predict)
        value = float(got.success_probability)
        seen.append((scale, value))
        return value

    if (at := success(0.0)) >= target:
        return GainSearch(0.0, at, float(target), tuple(seen))
    top = success(hi)
    if top < target:
        return GainSearch(None, top, float(target), tuple(seen))
    best = top
    while hi / lo > 1.0 + rtol and len(seen) < budget:
        mid = float(np.sqrt(lo * hi))
        if (value := success(mid)) >= target:
            hi, best = mid, value
        else:
            lo = mid
    return GainSearch(hi, best, float(target), tuple(seen))
