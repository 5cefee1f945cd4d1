"""Plans judged once per run: a plan's Monte Carlo outcome and prediction under a white noise, shared
by reproduce's sections that judge the same plan under the same noise on the same draws.

"The paper's task, held" and "real disturbances" both judge the paper's plan and ``hit-config-only``
under the default noise and the hard reading (sigma^2 = 16 held 1 ms), with the same trials, seed
and engine: the same rollout and the same prediction, made once (:class:`Judged`). The key is the
plan object itself, the noise's variances and period, the trials, the seed and the engine's name; a
noise of another kind, a model-error ensemble or a controller is never shared.
"""

from __future__ import annotations

from dynshape.analysis import HitPrediction, predict_hit
from dynshape.analysis.bat import BatBall
from dynshape.analysis.hitting import HitOutcome
from dynshape.experiments.experiment import MonteCarloSettings, coasting_outcome
from dynshape.model import Arm
from dynshape.noise import GaussianWhiteNoise, NoiseModel
from dynshape.planning import HittingPlan
from dynshape.task import DEFAULT_DIRECTION_TOLERANCE

__all__ = ["Judged", "judge"]

Verdict = tuple[HitOutcome, HitPrediction]


def judge(arm: Arm, plan: HittingPlan, bat: BatBall, noise: NoiseModel, mc: MonteCarloSettings) -> Verdict:
    """``plan``'s coasting trials (``mc``) and their outcome at ``bat``, and the prediction of the
    same cell (success within the task's default tolerance)."""
    _, out = coasting_outcome(arm, plan, bat, noise, mc=mc)
    pred = predict_hit(arm, plan, bat, noise, direction_tolerance=DEFAULT_DIRECTION_TOLERANCE)
    return out, pred


class Judged:
    """The verdicts (:func:`judge`) made so far in one run, each made once."""

    def __init__(self) -> None:
        self._made: list[tuple[HittingPlan, tuple, Verdict]] = []

    @staticmethod
    def _key(noise: NoiseModel, mc: MonteCarloSettings) -> tuple | None:
        if (type(noise) is not GaussianWhiteNoise or mc.model_error is not None or mc.controller is not None
                or not isinstance(mc.engine, str)):
            return None
        return (tuple(noise.variance.tolist()), noise.period, noise.per_motor_relative, mc.trials, mc.seed,
                mc.engine)

    def get(self, arm: Arm, plan: HittingPlan, bat: BatBall, noise: NoiseModel, mc: MonteCarloSettings
            ) -> Verdict:
        """The verdict of ``plan`` under ``noise`` with ``mc``: made before in this run, or now."""
        key = self._key(noise, mc)
        if key is not None:
            for made_plan, made_key, verdict in self._made:
                if made_plan is plan and made_key == key:
                    return verdict
        verdict = judge(arm, plan, bat, noise, mc)
        if key is not None:
            self._made.append((plan, key, verdict))
        return verdict
