"""The analysis's compiled kernels called once on a tiny input, to build them into numba's cache
ahead of a run (:mod:`dynshape.simulation.warmup` calls it in a forked process)."""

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

__all__ = ["exercise_prediction"]


def exercise_prediction(arm: Arm, nominal: NominalTorque) -> None:
    """The linear error prediction along ``nominal`` (a short one) and the bat-ball crossing about
    its start: the kernels of :func:`~dynshape.analysis.predict_hit`; results discarded."""
    q, zeros = nominal.q, np.zeros_like(nominal.q)
    steps = linearise_steps(arm, nominal)
    errors = predict_errors(arm, nominal, GaussianWhiteNoise.isotropic(1.0, arm.n), steps=steps)
    _sample_flow(errors, len(nominal.t) // 2, np.zeros(2 * arm.n))
    rollout_from(arm, nominal, 0, np.concatenate([q[0], nominal.qd[0]]), steps)
    dyn = Dynamics(arm)
    target = dyn.position(q[:1])[0] + 0.01
    view = BatView.of(dyn, bat_and_ball(arm, q[0], np.eye(arm.m)[0], target=target))
    a, d = view.track(q, zeros, np.zeros(1))
    view.local(q)
    view.gradients(q[:1])
    evaluate_near(nominal.t, a, d)
