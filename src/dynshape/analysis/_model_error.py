"""The prediction's model-error terms: the mean plant's noise-free motion and the parameter term.

Private to :mod:`dynshape.analysis.covariance` (docs/design.md §8). A model error
(:class:`~dynshape.model.ModelUncertainty`) makes every trial's plant a draw theta of independent
parameters of standard deviations sigma_j. To first order in theta - theta_bar:

- the mean motion is the noise-free rollout on the mean plant theta_bar (a friction drawn with a
  non-zero mean shifts it: a bias, not a spread);
- the state error adds ``sum_j (dx_k/dz_j)(dx_k/dz_j)^T`` to the noise's covariance, with z_j the
  parameter in units of its standard deviation: the columns ``L_k[:, j] = sigma_j dx_k/dtheta_j``, the
  factor of (dx/dtheta) Sigma_theta (dx/dtheta)^T, by central differences of the noise-free rollout
  at +-``STEP`` sigma_j (the plant's own RK4, compiled for a planar chain, Pinocchio's ABA else);
- being a constant of the trial, a parameter moves the state along the same columns at every
  sample: its cross-covariance between samples k and k* is ``L_k L_k*^T`` (not the noise's linear
  flow), which the hit prediction's timing regression needs.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from dynshape.analysis._closed_linearise import period_advance
from dynshape.analysis._closed_loop import FeedbackLaw, closed_roll
from dynshape.analysis._planar_linear import rollout_planar, scratch
from dynshape.analysis._rk4 import _rk4_step, rk4_rollout
from dynshape.dynamics.chain import chain_parameters
from dynshape.dynamics.planar import planar_chain
from dynshape.errors import SimulationError
from dynshape.model import Arm, ModelUncertainty, PlantParameters
from dynshape.model.model_error import perturbed
from dynshape.motion import SampledMotion

__all__ = ["STEP", "mean_arm", "parameter_factor", "plant_rollout"]

Array = NDArray[np.float64]
RK4Step = Callable[..., tuple[Array, Array]]
#: The central differences' step, in standard deviations of each parameter.
STEP = 1e-2


def mean_arm(arm: Arm, model_error: ModelUncertainty) -> Arm:
    """``arm`` with the mean plant's joint friction (the one parameter whose mean can move)."""
    mean = model_error.mean(arm).friction
    if np.array_equal(mean, PlantParameters.of(arm).friction):
        return arm
    return arm.with_joint_dynamics(friction=mean)


def _pin_model(arm: Arm, plant: PlantParameters) -> pin.Model:
    model = pin.Model(arm.model)
    for j in range(arm.n):
        model.inertias[j + 1] = pin.Inertia(float(plant.mass[j]), np.asarray(plant.com[j]),
                                            np.asarray(plant.inertia[j]))
    model.armature[:] = plant.armature
    return model


def plant_rollout(arm: Arm, plant: PlantParameters, nominal: SampledMotion, h: float, p: int,
                  step: RK4Step, law: FeedbackLaw | None = None) -> Array:
    """Noise-free states (K, 2n) of ``nominal.tau_hold`` on ``plant`` (one plant of ``arm``'s kinematics),
    by the plant's RK4 at step h [s], p steps per control period; ``step(model, data, q, v, tau, h,
    None, friction)`` is the general path's RK4 step on a Pinocchio model (the linearisation's), with
    ``friction`` = (damping, Coulomb level, velocity scale) or ``None``. ``law``: the closed loop's
    noise-free command instead of ``tau_hold`` (:mod:`._closed_loop`; the general path then takes
    :func:`._rk4._rk4_step` itself)."""
    n = arm.n
    x0 = np.concatenate([nominal.q[0], nominal.qd[0]]).astype(float)
    hold = np.ascontiguousarray(nominal.tau_hold, dtype=float)
    out = np.empty((nominal.t.size, 2 * n))
    chain = planar_chain(arm)
    if chain is not None:
        params = chain_parameters(arm)
        drive = params.drive.copy()
        drive[:, 0], drive[:, 2] = plant.armature, plant.friction
        params = replace(params, mass=np.array(plant.mass), com=np.array(plant.com),
                         inertia=np.array(plant.inertia), drive=drive)
        table = np.ascontiguousarray(params.planar_table())
        if law is not None:
            return _closed(law, period_advance(n, h, p, table, chain.gravity), x0, nominal)
        rollout_planar(table, chain.gravity, x0, hold, h, p, 0, nominal.n_steps * p, out, *scratch(n))
    else:
        model = _pin_model(arm, plant)
        data = model.createData()
        friction = None
        if np.any(arm.joint_damping) or np.any(plant.friction):
            friction = (arm.joint_damping, plant.friction, arm.friction_velocity_scale)
        if law is not None:
            return _closed(law, period_advance(n, h, p, model=model, friction=friction), x0, nominal)
        if step is _rk4_step:  # the same steps in one loop (bit for bit; a divergence is NaN from there)
            rk4_rollout(model, data, x0, hold, h, p, 0, nominal.n_steps * p, out, friction)
        else:
            q, v = x0[:n].copy(), x0[n:].copy()
            out[0] = x0
            for s in range(nominal.n_steps * p):
                q, v = step(model, data, q, v, hold[s // p], h, None, friction)
                if (s + 1) % p == 0:
                    out[(s + 1) // p] = np.concatenate([q, v])
    if not np.all(np.isfinite(out)):
        raise SimulationError("the noise-free rollout of a perturbed plant diverged")
    return out


def _closed(law: FeedbackLaw, advance: object, x0: Array, nominal: SampledMotion) -> Array:
    out = np.empty((nominal.t.size, x0.size))
    out[0] = x0
    if closed_roll(law, advance, out, 0, nominal.n_steps, law.hold[0])[3] >= 0:
        raise SimulationError("the noise-free closed-loop rollout of a perturbed plant diverged")
    return out


def parameter_factor(arm: Arm, model_error: ModelUncertainty, nominal: SampledMotion, h: float, p: int,
                     step: RK4Step, law: FeedbackLaw | None = None) -> tuple[Array, Array, tuple[str, ...]]:
    """(the mean plant's noise-free states (K, 2n), the factor L (K, 2n, P) of the parameter term, the
    P parameters' names such as ``"mass[1]"``, ``"com[0].y"``) (module docs); ``law``: each plant's
    rollout under the closed loop (the feedback acts on the parameter's effect too)."""
    mean = model_error.mean(arm)
    x_mean = plant_rollout(arm, mean, nominal, h, p, step, law)
    spreads = model_error.spreads(arm)
    L = np.zeros((nominal.t.size, 2 * arm.n, len(spreads)))
    names = []
    for col, (kind, joint, axis, sd) in enumerate(spreads):
        up = plant_rollout(arm, perturbed(mean, kind, joint, axis, STEP * sd), nominal, h, p, step, law)
        down = plant_rollout(arm, perturbed(mean, kind, joint, axis, -STEP * sd), nominal, h, p, step, law)
        L[:, :, col] = (up - down) / (2.0 * STEP)
        names.append(f"{kind}[{joint}]" + (f".{'xyz'[axis]}" if kind == "com" else ""))
    return x_mean, L, tuple(names)
