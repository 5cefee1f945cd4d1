"""Linear covariance along a trajectory: how torque noise spreads the state and the task point.

The plant's own discrete step is linearised along a nominal (docs/design.md §7): RK4 at the plant step
``h`` with the torque held over the step, ``x_{s+1} = f(x_s, tau_s + w_s)``, ``x = (q, q')``. Its
Jacobians ``F_s = df/dx`` and ``G_s = df/dw`` are exact derivatives of that RK4 step, chained through
its four stages from the analytic ABA derivatives (gravity and velocity terms included; compiled for
a serial chain, :mod:`~dynshape.analysis._chain_rk4`, else Pinocchio's), and taken at the noise-free
states the plant itself reaches (not the planned ones), so the linear model is the one the Monte
Carlo's mean follows.

Gaussian white noise (:class:`~dynshape.noise.GaussianWhiteNoise`), per-joint variance
sigma^2 held over Delta_n, enters as the simulator applies it (docs/design.md §4):

- ``Delta_n <= h``: one independent sample per step of variance ``sigma^2 Delta_n / h`` (the period
  average), ``Sigma_{s+1} = F Sigma F^T + G W G^T``;
- ``Delta_n > h`` (a whole number r of steps): one sample held over r steps; the state is augmented
  with the held sample, whose cross-covariance with the state is carried until the next sample.

The other models (docs/design.md §8): signal-dependent noise
(:class:`~dynshape.noise.SignalDependentNoise`) is the same with a per-step W_s, the variance of the
held nominal torque at that step (exact: the noise is on the nominal command, not on the noisy one);
a per-trial gain error (:class:`~dynshape.noise.GainError`) is the constant torque perturbation
``delta * tau_s``, carried by its own sensitivity ``D_{s+1} = F_s D_s + G_s diag(tau_s)`` and added as
``D cov(delta) D^T``; a :class:`~dynshape.noise.NoiseSum` adds the two (independent) terms.

:func:`predict_errors` returns the state covariance at every control sample, the task-error
covariance ``J Sigma_qq J^T``, its principal axis (the *noise direction*), its angle to eq. (2)'s
u_max, and the standard deviations along and across the path, in an :class:`ErrorPrediction`.

A model error (:class:`~dynshape.model.ModelUncertainty`, every trial its own plant; docs/design.md
§8) moves the mean and adds a spread, reported apart (:mod:`dynshape.analysis._model_error`): the
mean is the noise-free motion of the mean plant (``state``; ``mean_offset`` its shift from the arm's
own), the noise is linearised along it, and the parameter term (dx/dtheta) Sigma_theta
(dx/dtheta)^T (``parameter_covariance``) is added to the noise's covariance in ``state_covariance``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dynshape import ahead
from dynshape.analysis._chain_rk4 import chain_linearise, chain_rollout, table_of
from dynshape.analysis._closed_linearise import closed_rollout_from, linearise_closed
from dynshape.analysis._closed_loop import (
    FeedbackLaw,
    closed_gain_sensitivity,
    closed_propagate,
    rate_flags,
    same_controller,
)
from dynshape.analysis._model_error import mean_arm, parameter_factor
from dynshape.analysis._noise_propagation import NoiseBlocks, _gain_sensitivity, _noise_blocks, propagate
from dynshape.analysis._planar_errors import task_spread
from dynshape.analysis._planar_linear import linearise_planar, rollout_planar, scratch
from dynshape.analysis._rk4 import _friction, _hold, _rk4_jacobians, _rk4_step, rk4_rollout, rk4_sweep
from dynshape.analysis.controllability import axis_angle
from dynshape.analysis.linear_steps import LinearSteps
from dynshape.control import Controller, as_controller
from dynshape.dynamics import Dynamics, canonical_sign
from dynshape.dynamics.planar import planar_chain
from dynshape.errors import InvalidInputError, SimulationError
from dynshape.model import Arm, ModelUncertainty
from dynshape.model.model_error import as_model_error
from dynshape.motion import SampledMotion
from dynshape.noise import NoiseModel
from dynshape.validation import as_positive

__all__ = ["ErrorPrediction", "LinearSteps", "NoiseBlocks", "linearise_steps", "predict_errors", "propagate",
           "rollout_from"]

Array = NDArray[np.float64]
_RATIO_TOL = 1e-9


def _steps_per_sample(nominal: SampledMotion, timestep: float | None) -> tuple[float, int]:
    dt = nominal.control_period
    h = dt if timestep is None else as_positive("timestep", timestep)
    ratio = dt / h
    p = round(ratio)
    if p < 1 or abs(ratio - p) > _RATIO_TOL * ratio:
        raise InvalidInputError(f"`timestep` {h:g} s must divide the control period {dt:g} s")
    return h, int(p)


def _feedback(controller: object, arm: Arm) -> Controller | None:
    """``controller`` checked against ``arm``; ``None`` for none or open loop."""
    if controller is None:  # (as_controller's open loop, without building it)
        return None
    ctl = as_controller(controller, arm)
    return None if ctl.is_open_loop else ctl


def linearise_steps(arm: Arm, nominal: SampledMotion, *, timestep: float | None = None,
                    path: str = "auto", controller: Controller | None = None) -> LinearSteps:
    """Roll the noise-free RK4 step along ``nominal.tau_hold`` and linearise it (see the module docs).

    Parameters
    ----------
    arm
        The robot.
    nominal
        The nominal torque (K samples); the plant starts at its first sample.
    timestep
        Plant step h [s] (default: the control period, as the compiled engine and MuJoCo run it).
    path
        ``'auto'`` (default: ``'planar'`` for a planar chain, else ``'general'``), ``'planar'``
        (the compiled closed forms of :mod:`dynshape.analysis._planar_linear`, a planar chain only)
        or ``'general'`` (the ABA derivatives, any arm: compiled where the chain kernel runs it,
        :mod:`dynshape.analysis._chain_rk4`, else Pinocchio's). They give the same F and G to
        rounding (about 1e-13 relative).
    controller
        A feedback :class:`~dynshape.control.Controller`: x is the noise-free closed-loop rollout and
        ``loop`` the augmented closed loop (:mod:`dynshape.analysis._closed_loop`); ``None`` or open
        loop (default): the open-loop linearisation, bit for bit today's.
    """
    ahead.wait_for(ahead.LINEAR)  # a process compiling the kernels ahead (dynshape.ahead.build)
    if path not in ("auto", "planar", "general"):
        raise InvalidInputError(f"unknown path {path!r}; choose one of auto, planar, general")
    if not isinstance(nominal, SampledMotion):
        raise InvalidInputError(f"`nominal` must be a SampledMotion, got {type(nominal).__name__}")
    if nominal.q.shape[1] != arm.n:
        raise InvalidInputError(f"the nominal torque has {nominal.q.shape[1]} joints, the arm has {arm.n}")
    if nominal.n_steps < 1:
        raise InvalidInputError("the nominal torque needs at least 2 samples (one control period)")
    h, p = _steps_per_sample(nominal, timestep)
    n, S = arm.n, nominal.n_steps * p
    chain = planar_chain(arm) if path != "general" else None
    if path == "planar" and chain is None:
        raise InvalidInputError("path 'planar' needs a planar chain (revolute joints about z, task x-y)")
    ctl = _feedback(controller, arm)
    if ctl is not None:
        return linearise_closed(arm, nominal, ctl, h, p, "general" if chain is None else "planar")
    if chain is not None:  # the compiled closed forms (module docs of _planar_linear)
        x = np.empty((nominal.t.size, 2 * n))
        F, G = np.empty((S, 2 * n, 2 * n)), np.empty((S, 2 * n, n))
        start = np.concatenate([nominal.q[0], nominal.qd[0]]).astype(float)
        bad = linearise_planar(chain.table, chain.gravity, start, _hold(nominal), h, p, x, F, G, *scratch(n))
        if bad >= 0:
            raise SimulationError(
                f"the noise-free rollout of the nominal diverged at t = {nominal.t[0] + bad * h:g} s"
            )
        return LinearSteps(timestep=h, steps_per_sample=p, x=x, F=F, G=G)
    table = table_of(arm)
    if table is not None:  # compiled (module docs of _chain_rk4)
        x = np.empty((nominal.t.size, 2 * n))
        F, G = np.empty((S, 2 * n, 2 * n)), np.empty((S, 2 * n, n))
        start = np.concatenate([nominal.q[0], nominal.qd[0]]).astype(float)
        bad = chain_linearise(table, _friction(arm), start, _hold(nominal), h, p, x, F, G)
        if bad >= 0:
            raise SimulationError(
                f"the noise-free rollout of the nominal diverged at t = {nominal.t[0] + bad * h:g} s"
            )
        return LinearSteps(timestep=h, steps_per_sample=p, x=x, F=F, G=G)
    model, data = arm.model, arm.model.createData()
    stages = np.empty((S, 4, 3, n, n))  # d qdd / dq, d qdd / dqd, d qdd / dtau at every stage
    x = np.empty((nominal.t.size, 2 * n))
    x[0] = np.concatenate([nominal.q[0], nominal.qd[0]]).astype(float)
    bad = rk4_sweep(model, data, x[0], _hold(nominal), h, p, 0, S, x, stages, _friction(arm))
    if bad >= 0:
        raise SimulationError(
            f"the noise-free rollout of the nominal diverged at t = {nominal.t[0] + bad * h:g} s"
        )
    F, G = _rk4_jacobians(stages[:, :, 0], stages[:, :, 1], stages[:, :, 2], h)
    return LinearSteps(timestep=h, steps_per_sample=p, x=x, F=F, G=G)


def rollout_from(arm: Arm, nominal: SampledMotion, k0: int, x0: Array, steps: LinearSteps,
                 k_end: int | None = None) -> Array:
    """Noise-free states (k_end + 1 - k0, 2n) of the plant's RK4 from state ``x0`` (2n,) at sample
    ``k0`` to sample ``k_end`` (default the last)."""
    n, h, p = arm.n, steps.timestep, steps.steps_per_sample
    last = nominal.n_steps if k_end is None else int(k_end)
    out = np.empty((last + 1 - k0, 2 * n))
    chain = planar_chain(arm)
    if chain is not None:
        rollout_planar(chain.table, chain.gravity, np.asarray(x0, dtype=float), _hold(nominal), h, p,
                       k0 * p, last * p, out, *scratch(n))
        return out
    table = table_of(arm)
    if table is not None:
        chain_rollout(table, _friction(arm), np.asarray(x0, dtype=float), _hold(nominal), h, p, k0 * p,
                      last * p, out)
        return out
    rk4_rollout(arm.model, arm.model.createData(), np.asarray(x0, dtype=float), _hold(nominal), h, p, k0 * p,
                last * p, out, _friction(arm))
    return out


@dataclass(frozen=True)
class ErrorPrediction:
    """The predicted spread of noisy open-loop trials about the noise-free motion, K samples.

    Attributes
    ----------
    t
        Sample times (K,) [s].
    state
        Noise-free states (q, q') at the samples, (K, 2n) [rad, rad/s] (the mean to first order).
    position
        Noise-free task point (K, m) [m].
    state_covariance
        (K, 2n, 2n) [rad^2, rad^2/s, rad^2/s^2].
    task_covariance
        Task-point error covariance J Sigma_qq J^T (K, m, m) [m^2].
    noise_direction
        Principal axis of ``task_covariance`` (K, m), unit, largest-magnitude component positive.
    u_max
        Eq. (2)'s u_max at the noise-free configurations (K, m), same sign convention.
    angle_to_u_max
        Sign-free angle between them (K,) [rad]; NaN where the covariance is zero.
    std_along, std_across
        Standard deviation [m] along and across the path tangent (K,) each; NaN where the arm is
        still (task speed below 1e-9 m/s).
    steps
        The linearisation the prediction was built on (under a model error: on the mean plant).
    model_error
        The model error predicted (``None``: the arm is the plant; the fields below are then ``None``).
    mean_offset
        (K, 2n): the mean plant's noise-free states minus the arm's own: the model error's bias.
    parameter_covariance
        (K, 2n, 2n): the term of what is constant over a trial, (dx/dtheta) Sigma_theta (dx/dtheta)^T
        (a gain error's delta and a model error's parameters), included in ``state_covariance``
        (which is the per-step noise's plus this); ``None`` without either.
    parameter_factor
        (K, 2n, P): its factor L, ``parameter_covariance = L L^T``, one column per parameter (the state's
        sensitivity to it times its standard deviation; cross-covariance of samples k, j: L_k L_j^T).
    parameter_names
        (P,): the parameters of the columns, e.g. ``"gain[0]"``, ``"mass[0]"``, ``"com[1].x"``,
        ``"friction[2]"``.
    controller
        The feedback controller predicted (``None``: open loop); ``state`` is then the noise-free
        closed-loop rollout.
    augmented_covariance
        Under a feedback controller, the per-step noise's covariance (K, N, N) of the augmented state
        (x, the delayed measurements, the held command; :mod:`dynshape.analysis._closed_loop`), whose
        (2n, 2n) corner is the noise's part of ``state_covariance``; ``None`` in open loop.
    flags
        What the linearisation cannot judge (a torque-rate limit within reach), read by the hit
        prediction's verdict.
    """

    t: Array
    state: Array
    position: Array
    state_covariance: Array
    task_covariance: Array
    noise_direction: Array
    u_max: Array
    angle_to_u_max: Array
    std_along: Array
    std_across: Array
    steps: LinearSteps
    model_error: ModelUncertainty | None = None
    mean_offset: Array | None = None
    parameter_covariance: Array | None = None
    parameter_factor: Array | None = None
    parameter_names: tuple[str, ...] | None = None
    controller: Controller | None = None
    augmented_covariance: Array | None = None
    flags: tuple[str, ...] = ()

    def index(self, t: float) -> int:
        """The sample nearest to time ``t`` [s]."""
        k = int(np.argmin(np.abs(self.t - float(t))))
        if abs(self.t[k] - float(t)) > 0.5 * (self.t[1] - self.t[0]) + 1e-12:
            raise InvalidInputError(
                f"t = {t:g} s is outside the prediction [{self.t[0]:g}, {self.t[-1]:g}] s"
            )
        return k


def _principal_axis(task: Array) -> Array:
    """Unit principal axis (K, m) of the symmetric (K, m, m): for m = 2 in closed form (numpy's
    ``eigh`` to rounding, and like it (0, 1) for a multiple of the identity), else from ``eigh``."""
    if task.shape[-1] != 2:
        return np.linalg.eigh(task)[1][:, :, -1]
    a, b, c = task[:, 0, 0], task[:, 0, 1], task[:, 1, 1]
    psi = 0.5 * np.arctan2(2.0 * b, a - c)
    out = np.stack([np.cos(psi), np.sin(psi)], axis=1)
    out[(b == 0) & (a == c)] = (0.0, 1.0)
    return out


def _check_steps(steps: object, arm: Arm, nominal: SampledMotion, h: float,
                 controller: Controller | None = None) -> None:
    if not isinstance(steps, LinearSteps):
        raise InvalidInputError(f"`steps` must be a LinearSteps, got {type(steps).__name__}")
    loop = steps.loop
    if (controller is None) != (loop is None) or (
            loop is not None and not same_controller(loop.law.controller, controller)):
        raise InvalidInputError("`steps` is the linearisation under another controller")
    n = arm.n
    start = np.concatenate([nominal.q[0], nominal.qd[0]])
    same = (steps.x.shape == (nominal.t.size, 2 * n) and abs(steps.timestep - h) <= _RATIO_TOL * h
            and np.array_equal(steps.x[0], start))
    if same:  # and the first control period under this nominal's torque lands where they say
        if loop is None:
            first = rollout_from(arm, nominal, 0, start, steps, 1)[1]
        else:
            first = closed_rollout_from(arm, 0, start[None], steps, 1)[1]
        same = bool(np.allclose(first, steps.x[1], rtol=0.0, atol=1e-12))
    if not same:
        raise InvalidInputError("`steps` is the linearisation of another nominal or plant step")


def predict_errors(arm: Arm, nominal: SampledMotion, noise: object, *, timestep: float | None = None,
                   steps: LinearSteps | None = None, model_error: ModelUncertainty | None = None,
                   controller: Controller | None = None) -> ErrorPrediction:
    """Predict the error covariance of trials of ``nominal`` under ``noise`` (module docs), open loop or
    under a feedback ``controller``.

    Parameters
    ----------
    arm
        The robot.
    nominal
        What the controller sends (K samples), e.g. ``plan.nominal`` or
        ``plan.coasting()`` (:meth:`~dynshape.planning.HittingPlan.coasting`).
    noise
        A :class:`~dynshape.noise.GaussianWhiteNoise`, :class:`~dynshape.noise.SignalDependentNoise`,
        :class:`~dynshape.noise.GainError` or a :class:`~dynshape.noise.NoiseSum` of them for
        ``arm.n`` joints, the same object a Monte Carlo would take.
    timestep
        Plant step h [s] (default: the control period).
    steps
        ``linearise_steps(arm, nominal, timestep=timestep)`` when the caller already has it (the
        linearisation does not depend on the noise, so predictions of one nominal under several
        noise models can share it); checked against the nominal's size, start, plant step and first
        control period only. Under a model error, the linearisation of the mean plant
        (``dynshape.analysis._model_error.mean_arm``).
    model_error
        A :class:`~dynshape.model.ModelUncertainty`: every trial its own plant, as
        :func:`~dynshape.simulation.monte_carlo` draws them. The mean and the parameter term are
        added (the module docs); default ``None``: the arm is the plant.
    controller
        A feedback :class:`~dynshape.control.Controller` (:mod:`dynshape.analysis._closed_loop`): the
        mean is the noise-free closed-loop rollout, the noise (torque and measurement) and what is
        constant over a trial (a gain error, a model error) go through the closed loop; ``flags``
        names a torque-rate limit within reach. ``steps`` must then be the linearisation under it.
        ``None`` or open loop (default): today's prediction, bit for bit.

    Raises
    ------
    InvalidInputError
        A nominal for another arm, a noise model the prediction cannot take (module docs), a step that
        does not divide the control period, ``steps`` of another nominal.
    """
    ahead.wait_for(ahead.LINEAR)  # a process compiling the kernels ahead (dynshape.ahead.build)
    if not isinstance(arm, Arm):
        raise InvalidInputError(f"`arm` must be a dynshape.Arm, got {type(arm).__name__}")
    return _predict_errors(arm, nominal, noise, timestep, steps, Dynamics(arm), model_error, controller)


def _predict_errors(arm: Arm, nominal: SampledMotion, noise: object, timestep: float | None,
                    steps: LinearSteps | None, dyn: Dynamics,
                    model_error: ModelUncertainty | None = None,
                    controller: Controller | None = None) -> ErrorPrediction:
    """:func:`predict_errors` with the arm's evaluator ``dyn`` given (the hit prediction's)."""
    ctl = _feedback(controller, arm)
    h, p = _steps_per_sample(nominal, timestep) if isinstance(nominal, SampledMotion) else (0.0, 0)
    torque = None
    if p and isinstance(noise, NoiseModel) and noise.uses_torque:  # the held nominal torque, step by step
        torque = np.repeat(np.asarray(nominal.tau_hold[:-1], dtype=np.float64), p, axis=0)
    blocks = _noise_blocks(noise, arm.n, h if h else nominal.control_period, torque)
    model_arm, spread = arm, _as_model_error(model_error)
    if spread is not None:
        model_arm, arm = arm, mean_arm(arm, spread)  # the noise is linearised along the mean plant
    if steps is None or not isinstance(nominal, SampledMotion):
        steps = linearise_steps(arm, nominal, timestep=timestep, controller=ctl)
    else:
        _check_steps(steps, arm, nominal, h, ctl)
    # the per-step noise propagates; what is constant over a trial (a gain error, a model error) is a
    # factor L, its covariance L L^T and its cross-covariance between samples L_k L_j^T
    extra: dict[str, object] = {}
    if ctl is None:
        sigma = propagate(steps, blocks.W, blocks.hold)
    else:  # the augmented closed loop (x, delayed measurements, held command)
        augmented = closed_propagate(steps.loop, steps.steps_per_sample, blocks.W, blocks.hold)
        n2 = 2 * arm.n
        sigma = np.ascontiguousarray(augmented[:, :n2, :n2])
        extra = {"controller": ctl, "augmented_covariance": augmented,
                 "flags": tuple(rate_flags(steps.loop, augmented, nominal.t))}
    factors: list[Array] = []
    names: list[str] = []
    if blocks.gain is not None:
        if blocks.torque is None:
            raise InvalidInputError("a gain error needs the nominal's held torque")
        sens = (_gain_sensitivity(steps, blocks.torque) if ctl is None
                else closed_gain_sensitivity(steps.loop, steps.steps_per_sample))
        factors.append(sens * np.sqrt(np.diag(blocks.gain)))
        names += [f"gain[{i}]" for i in range(arm.n)]
    if spread is not None:
        law = None if ctl is None else FeedbackLaw.of(model_arm, nominal, ctl)
        _, L, model_names = parameter_factor(model_arm, spread, nominal, steps.timestep,
                                             steps.steps_per_sample, _rk4_step, law)
        factors.append(L)
        names += list(model_names)
        if arm is model_arm:
            own = steps.x
        elif ctl is None:
            own = rollout_from(model_arm, nominal, 0, steps.x[0], steps)
        else:
            own = closed_rollout_from(model_arm, 0, steps.x[:1], steps, nominal.n_steps)
        extra |= {"model_error": spread, "mean_offset": steps.x - own}
    if factors:
        L = np.concatenate(factors, axis=2)
        param = L @ np.swapaxes(L, 1, 2)
        param = 0.5 * (param + np.swapaxes(param, 1, 2))
        sigma = sigma + param
        extra |= {"parameter_covariance": param, "parameter_factor": L, "parameter_names": tuple(names)}
    n = arm.n
    q, qd = steps.x[:, :n], steps.x[:, n:]
    if dyn.planar is not None:  # the compiled per-sample loop (module docs of _planar_errors)
        return ErrorPrediction(t=nominal.t.copy(), state=steps.x, state_covariance=sigma, steps=steps,
                               **_planar_spread(dyn, steps.x, sigma), **extra)
    # the task points, Jacobians and u_max in one pass of the chain kernel where it runs the arm
    position, jac, u_max = dyn.task_terms(q)
    task = jac @ sigma[:, :n, :n] @ np.swapaxes(jac, 1, 2)
    task = 0.5 * (task + np.swapaxes(task, 1, 2))
    direction = canonical_sign(_principal_axis(task))
    still = np.trace(task, axis1=1, axis2=2) <= 0
    angle = np.where(still, np.nan, axis_angle(direction, u_max))
    vel = np.einsum("kmn,kn->km", jac, qd)  # dyn.task_velocity's sum
    speed = np.linalg.norm(vel, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        tangent = vel / speed[:, None]
    along = np.einsum("ki,kij,kj->k", tangent, task, tangent)
    across = np.trace(task, axis1=1, axis2=2) - along
    moving = speed > 1e-9
    return ErrorPrediction(
        t=nominal.t.copy(), state=steps.x, position=position, state_covariance=sigma,
        task_covariance=task, noise_direction=direction, u_max=u_max, angle_to_u_max=angle,
        std_along=np.where(moving, np.sqrt(np.maximum(along, 0.0)), np.nan),
        std_across=np.where(moving, np.sqrt(np.maximum(across, 0.0)), np.nan), steps=steps, **extra,
    )


def _planar_spread(dyn: Dynamics, x: Array, sigma: Array) -> dict[str, Array]:
    """The task-space fields of an :class:`ErrorPrediction` of a planar chain from its states x (K, 2n)
    and covariances sigma (K, 2n, 2n), in one compiled loop
    (:func:`~dynshape.analysis._planar_errors.task_spread`; an arm with in-plane gravity takes u_max
    from ``dyn``)."""
    chain = dyn.planar
    K = x.shape[0]
    position, task, direction = np.empty((K, 2)), np.empty((K, 2, 2)), np.empty((K, 2))
    angle, along, across = np.empty(K), np.empty(K), np.empty(K)
    with_u = not chain.has_gravity
    umax = np.empty((K, 2)) if with_u else np.ascontiguousarray(dyn.u_max(x[:, :dyn.n])[0], dtype=float)
    task_spread(chain.table, chain.tip, x, np.ascontiguousarray(sigma), with_u, position, task, direction,
                umax, angle, along, across)
    return {"position": position, "task_covariance": task, "noise_direction": direction, "u_max": umax,
            "angle_to_u_max": angle, "std_along": along, "std_across": across}


def _as_model_error(model_error: object) -> ModelUncertainty | None:
    """``model_error`` checked; ``None`` for none or one whose spreads are all zero."""
    spread = as_model_error(model_error)
    return None if spread is None or spread.is_zero else spread
