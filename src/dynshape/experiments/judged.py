"""Plans judged once per run: a plan's Monte Carlo outcome and prediction under a noise, shared by
reproduce's sections that judge the same plan under the same noise on the same draws, and made on the
run's pool of worker processes.

"The paper's task, held" and "real disturbances" both judge the paper's plan and ``hit-config-only``
under the default noise and the hard reading (sigma^2 = 16 held 1 ms), with the same trials, seed
and engine: the same rollout and the same prediction, made once (:class:`Judged`). The key is the
plan object itself (judged at its own bat), the noise's description (Gaussian white or
signal-dependent: every parameter), the trials, the seed and the engine's name; a model-error
ensemble or any other noise is judged for its own objects only. Each verdict is a function of its
inputs alone, so it is the same wherever it is made.
"""

from __future__ import annotations

import json

from dynshape.analysis import HitPrediction, predict_hit
from dynshape.analysis.bat import BatBall
from dynshape.analysis.hitting import HitOutcome
from dynshape.experiments.experiment import MonteCarloSettings, coasting_outcome
from dynshape.experiments.parallel import JobPool, Pending
from dynshape.model import Arm
from dynshape.noise import GaussianWhiteNoise, NoiseModel, SignalDependentNoise
from dynshape.planning import HittingPlan
from dynshape.task import DEFAULT_DIRECTION_TOLERANCE

__all__ = ["Judged", "judge", "judge_job"]

Verdict = tuple[HitOutcome, HitPrediction]
_Job = tuple[Arm, HittingPlan, BatBall, NoiseModel, MonteCarloSettings]


def judge(arm: Arm, plan: HittingPlan, bat: BatBall, noise: NoiseModel, mc: MonteCarloSettings) -> Verdict:
    """``plan``'s coasting trials (``mc``, with its model-error ensemble where it has one) and their
    outcome at ``bat``, and the prediction of the same cell (success within the task's default
    tolerance)."""
    _, out = coasting_outcome(arm, plan, bat, noise, mc=mc)
    extra = {} if mc.model_error is None else {"model_error": mc.model_error}
    pred = predict_hit(arm, plan, bat, noise, direction_tolerance=DEFAULT_DIRECTION_TOLERANCE,
                       **extra)  # type: ignore[arg-type]
    return out, pred


def judge_job(job: _Job) -> Verdict:
    """:func:`judge` of ``job`` (a worker's entry point)."""
    return judge(*job)


class Judged:
    """The verdicts (:func:`judge`) of one run, each made once: on ``pool`` where one is given and the
    verdict was :meth:`submit`-ted, else where it is first asked for (:meth:`get`)."""

    def __init__(self, pool: JobPool | None = None) -> None:
        self._pool = pool
        self._made: list[tuple[HittingPlan, tuple, tuple, Pending[Verdict] | Verdict]] = []

    @staticmethod
    def _key(noise: NoiseModel, mc: MonteCarloSettings) -> tuple:
        if (type(noise) in (GaussianWhiteNoise, SignalDependentNoise) and mc.model_error is None
                and mc.controller is None and isinstance(mc.engine, str)):
            return (type(noise).__name__, json.dumps(noise.describe(), sort_keys=True), mc.trials, mc.seed,
                    mc.engine)
        # these objects (kept alive beside the verdict): the same noise and ensemble objects asked again
        return ("these objects", id(noise), id(mc.model_error), id(mc.controller), mc.trials, mc.seed,
                str(mc.engine))

    def _find(self, plan: HittingPlan, key: tuple) -> Pending[Verdict] | Verdict | None:
        return next((made for p, k, _, made in self._made if p is plan and k == key), None)

    def submit(self, arm: Arm, plan: HittingPlan, bat: BatBall, noise: NoiseModel,
               mc: MonteCarloSettings) -> None:
        """Start the verdict of ``plan`` under ``noise`` with ``mc`` on the pool (once)."""
        key = self._key(noise, mc)
        if self._find(plan, key) is None:
            made = (self._pool.submit(judge_job, [(arm, plan, bat, noise, mc)]) if self._pool is not None
                    else judge(arm, plan, bat, noise, mc))
            self._made.append((plan, key, (noise, mc), made))

    def get(self, arm: Arm, plan: HittingPlan, bat: BatBall, noise: NoiseModel, mc: MonteCarloSettings
            ) -> Verdict:
        """The verdict of ``plan`` under ``noise`` with ``mc``: submitted or made before in this run, or
        made now."""
        key = self._key(noise, mc)
        made = self._find(plan, key)
        if made is None:
            verdict = judge(arm, plan, bat, noise, mc)
            self._made.append((plan, key, (noise, mc), verdict))
            return verdict
        return made.result()[0] if isinstance(made, Pending) else made
