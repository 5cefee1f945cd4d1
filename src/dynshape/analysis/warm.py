"""The analysis's compiled kernels called once on a short nominal, to build them into numba's cache
ahead of a run (:mod:`dynshape.simulation.warmup` calls these in a forked process; results are
discarded)."""

from __future__ import annotations

import numpy as np

from dynshape.analysis._crossing import BatView, evaluate_near
from dynshape.analysis.covariance import linearise_steps, predict_errors, rollout_from
from dynshape.analysis.hit_prediction import _sample_flow
from dynshape.analysis.hitting import bat_and_ball
from dynshape.dynamics import Dynamics
from dynshape.model import Arm
from dynshape.noise import GaussianWhiteNoise
from dynshape.nominal import NominalTorque

__all__ = ["exercise_crossing", "exercise_linear"]


def exercise_linear(arm: Arm, nominal: NominalTorque) -> None:
    """The linear error prediction along ``nominal`` and the hit prediction's timing flow
    (:data:`dynshape.ahead.LINEAR`)."""
    steps = linearise_steps(arm, nominal)
    errors = predict_errors(arm, nominal, GaussianWhiteNoise.isotropic(1.0, arm.n), steps=steps)
    _sample_flow(errors, len(nominal.t) // 2, np.zeros(2 * arm.n))
    rollout_from(arm, nominal, 0, np.concatenate([nominal.q[0], nominal.qd[0]]), steps)


def exercise_crossing(arm: Arm, nominal: NominalTorque) -> None:
    """The bat-ball crossing along ``nominal``, a ball just off its start
    (:data:`dynshape.ahead.CROSSING`)."""
    q = nominal.q
    dyn = Dynamics(arm)
    view = BatView.of(dyn, bat_and_ball(arm, q[0], np.eye(arm.m)[0], target=dyn.position(q[:1])[0] + 0.01))
    a, d = view.track(q, np.zeros_like(q), np.zeros(1))
    view.local(q)
    view.gradients(q[:1])
    evaluate_near(nominal.t, a, d)
