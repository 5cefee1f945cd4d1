"""The MuJoCo plant as a rollout engine: batched open-loop trials through ``mujoco.rollout``.

Each call builds the control array (B, S, nu) from the nominal hold torque (repeated over the plant
steps of each control period) plus the noise, and rolls the batch out in chunks on a thread pool.
Joint states come from MuJoCo's state output; the task point and the applied joint torques from the
plant's sensors (:mod:`dynshape.simulation.plant`), which MuJoCo evaluates at the start of each step. One
extra step is rolled out so that the sensors also report the last sample.

Joint limits: MuJoCo's URDF import makes each bounded joint a limited one (a soft constraint that acts
once the joint is past its limit); :attr:`~dynshape.simulation.base.Rollout.limit_crossed` flags the
trials with a joint past a limit after any plant step, read from the recorded states (the criterion of
the compiled engine, which has no limits).

Braking: trials are grouped by the control sample at which they start braking; each group continues
from its recorded full physics state in a copy of the model whose brake dampers carry ``C_b`` and
whose timestep is the plant step divided into :meth:`~dynshape.simulation.base.Brake.substeps`.

A feedback controller (``TrialStart.feedback``): a stepped loop, one ``mujoco.rollout`` of the chunk's
trials per control period, the command of the next period computed in NumPy from the states it returns
(:class:`~dynshape.simulation.feedback.FeedbackLoop`, the law of :mod:`dynshape.control.controller`);
braking continues from the recorded states as in open loop (the damper alone, no feedback).

A plant per trial (a model-error ensemble, ``TrialStart.plant``; docs/design.md §8): each trial rolls
out in its own copy of the model (``mujoco.rollout`` takes one model per trial), in which each arm
joint's body carries the trial's composite body (mass, centre of mass, and the inertia about it by its
principal axes, as Pinocchio merges the links welded to the joint; those welded bodies then carry
none) and each joint its armature; :func:`mujoco.mj_setConst` then recomputes the model's derived
constants.
"""

from __future__ import annotations

import contextlib
import copy
from collections.abc import Callable

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout
from numpy.typing import NDArray

from dynshape.cpus import available_threads
from dynshape.errors import InvalidInputError, SimulationError
from dynshape.model import Arm, PlantParameters
from dynshape.motion import SampledMotion
from dynshape.simulation.base import ProgressCallback, Rollout, RolloutEngine, TrialStart
from dynshape.simulation.brake import Brake
from dynshape.simulation.feedback import Feedback, FeedbackLoop
from dynshape.simulation.plant import (
    TASK_SENSOR,
    brake_name,
    build_model,
    build_spec,
    coulomb_friction,
    motor_name,
    register_coulomb,
    torque_sensor_name,
)
from dynshape.validation import as_count

__all__ = ["MujocoEngine"]

Array = NDArray[np.float64]
_FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS
SceneBuilder = Callable[[mujoco.MjSpec], mujoco.MjSpec]
#: A scene's keyframe of the initial state every trial starts from (the arm's joints then set per
#: trial), e.g. a moving ball's velocity (:func:`~dynshape.experiments.scene.add_bat_and_ball`).
SCENE_START = "scene_start"


class MujocoEngine(RolloutEngine):
    """Roll out trials in the MuJoCo plant built from the arm's URDF.

    Parameters
    ----------
    arm
        The robot.
    timestep
        Plant step [s] (default 1 ms); it must divide the control period.
    integrator
        ``'rk4'`` (default) or ``'euler'`` (see :data:`dynshape.simulation.plant.INTEGRATORS`).
    threads
        Worker threads (default: all available cores).
    scene
        Optional function that adds bodies (a bat, a ball) to the plant's ``MjSpec`` and returns it;
        a keyframe named :data:`SCENE_START` it adds is every trial's initial state (the arm's
        joints set per trial).
    chunk
        Trials per ``mujoco.rollout`` call (progress is reported per chunk).

    Notes
    -----
    The engine holds one ``MjData`` per thread as scratch space; it is not thread-safe (use one
    engine per calling thread).
    """

    name = "mujoco"
    per_trial_plants = True

    def __init__(
        self,
        arm: Arm,
        *,
        timestep: float = 1e-3,
        integrator: str = "rk4",
        threads: int | None = None,
        scene: SceneBuilder | None = None,
        chunk: int = 250,
    ) -> None:
        super().__init__(arm, timestep=timestep)
        self._threads = available_threads() if threads is None else as_count("threads", threads)
        self._chunk = as_count("chunk", chunk)
        self.integrator = integrator
        spec = build_spec(arm, brake_damping=np.zeros(arm.n))
        if scene is not None:
            spec = scene(spec)
            if not isinstance(spec, mujoco.MjSpec):
                raise InvalidInputError("`scene` must return the MjSpec it was given")
        self.model = build_model(arm, timestep=self.timestep, integrator=integrator, spec=spec)
        self._coulomb = register_coulomb(self.model, arm)  # the smooth Coulomb friction (plant module)
        mj = self.model
        self._motors = np.array([mj.actuator(motor_name(j)).id for j in arm.joint_names])
        self._brakes = np.array([mj.actuator(brake_name(j)).id for j in arm.joint_names])
        adr = mj.sensor(TASK_SENSOR).adr[0]
        self._pos_cols = adr + np.asarray(arm.task_axes)
        self._tau_cols = np.array([mj.sensor(torque_sensor_name(j)).adr[0] for j in arm.joint_names])
        data = mujoco.MjData(mj)
        start = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_KEY, SCENE_START)
        if start >= 0:  # a scene's own initial state (a moving ball's velocity)
            mujoco.mj_resetDataKeyframe(mj, data, start)
        self._state0 = np.empty(mujoco.mj_stateSize(mj, _FULL))
        mujoco.mj_getState(mj, data, self._state0, _FULL)
        self._qpos_cols = 1 + np.arange(arm.n)  # state = (time, qpos, qvel, ...)
        self._qvel_cols = 1 + mj.nq + np.arange(arm.n)
        # What a scene adds after the arm (a free ball): its qpos, then its qvel.
        self._scene_cols = np.r_[1 + np.arange(arm.n, mj.nq), 1 + mj.nq + np.arange(arm.n, mj.nv)]
        self._datas = [mujoco.MjData(mj) for _ in range(self._threads)]
        self._brake_models: dict[tuple[object, ...], mujoco.MjModel] = {}
        self._lower, self._upper = arm.lower_limits, arm.upper_limits
        # the bodies that make each joint's composite body (the joint's own, then those welded to it)
        arm_bodies = [int(mj.jnt_bodyid[mj.joint(j).id]) for j in arm.joint_names]
        self._welded = [[b] + [c for c in range(mj.nbody) if c != b and mj.body_weldid[c] == b]
                        for b in arm_bodies]
        self._dofs = np.array([int(mj.jnt_dofadr[mj.joint(j).id]) for j in arm.joint_names])

    @property
    def threads(self) -> int:
        """Worker threads."""
        return self._threads

    def __repr__(self) -> str:
        return (
            f"MujocoEngine(timestep={self.timestep:g}, integrator='{self.integrator}', "
            f"threads={self._threads})"
        )

    def _brake_model(self, brake: Brake, substeps: int) -> mujoco.MjModel:
        key = (brake.damping.tobytes(), brake.torque_limits.tobytes(), substeps)
        if key not in self._brake_models:
            self._brake_models[key] = self._braked(self.model, brake, substeps)
        return self._brake_models[key]

    def _braked(self, model: mujoco.MjModel, brake: Brake, substeps: int,
                friction: Array | None = None) -> mujoco.MjModel:
        """A copy of ``model`` whose brake dampers carry ``brake`` at the plant step / ``substeps``
        (``friction``: its Coulomb levels when they are not the arm's, a trial's own plant)."""
        mj = copy.copy(model)
        mj.opt.timestep = self.timestep / substeps
        for i, act in enumerate(self._brakes):
            mj.actuator_gainprm[act, 2] = -brake.damping[i]
            limit = brake.torque_limits[i]
            mj.actuator_forcelimited[act] = int(np.isfinite(limit))
            if np.isfinite(limit):
                mj.actuator_forcerange[act] = (-limit, limit)
        register_coulomb(mj, self.arm, friction)
        return mj

    def trial_model(self, plant: PlantParameters) -> mujoco.MjModel:
        """A copy of the plant's model carrying ``plant`` (one plant's parameters; module docs)."""
        mj = copy.copy(self.model)
        for j, bodies in enumerate(self._welded):
            b = bodies[0]
            for c in bodies[1:]:
                mj.body_mass[c] = 0.0
                mj.body_inertia[c] = 0.0
                mj.body_ipos[c] = 0.0
            mj.body_mass[b] = plant.mass[j]
            mj.body_ipos[b] = plant.com[j]
            moments, axes = np.linalg.eigh(0.5 * (plant.inertia[j] + plant.inertia[j].T))
            if np.linalg.det(axes) < 0:
                axes[:, 0] = -axes[:, 0]
            quat = np.empty(4)
            mujoco.mju_mat2Quat(quat, np.ascontiguousarray(axes).ravel())
            mj.body_inertia[b] = moments
            mj.body_iquat[b] = quat
        mj.dof_armature[self._dofs] = plant.armature
        mujoco.mj_setConst(mj, mujoco.MjData(mj))
        register_coulomb(mj, self.arm, plant.friction)
        return mj

    def _models(self, start: TrialStart, lo: int, hi: int) -> mujoco.MjModel | list[mujoco.MjModel]:
        """The model of trials lo ... hi - 1: the plant's, or one per trial under a model error."""
        if start.plant is None:
            return self.model
        return [self.trial_model(start.plant.trial(b)) for b in range(lo, hi)]

    def _run(self, pool: mj_rollout.Rollout, model: mujoco.MjModel | list[mujoco.MjModel], init: Array,
             ctrl: Array, coulomb: bool | None = None) -> tuple[Array, Array]:
        """Roll out; ``coulomb``: whether the models have Coulomb friction (default: the arm's)."""
        rub = self._coulomb if coulomb is None else coulomb
        with coulomb_friction() if rub else contextlib.nullcontext():
            state, sensors = pool.rollout(model, self._datas, init, ctrl)
        dt = (model[0] if isinstance(model, list) else model).opt.timestep
        steps = ctrl.shape[1]
        expect = init[:, :1] + dt * np.arange(1, steps + 1)[None, :]
        bad = ~np.all(np.isfinite(state), axis=(1, 2)) | np.any(
            np.abs(state[:, :, 0] - expect) > 1e-6, axis=1
        )
        if bad.any():  # MuJoCo resets a diverging simulation to its initial state
            raise SimulationError(
                f"the MuJoCo plant diverged on {int(bad.sum())} trial(s) "
                f"(integrator '{self.integrator}', step {dt:g} s)"
            )
        return state, sensors

    def _beyond(self, state: Array) -> NDArray[np.bool_]:
        """(c, s): whether any arm joint is outside its limits in each of the states (c, s, nstate)."""
        q = state[:, :, self._qpos_cols]
        return np.any((q < self._lower) | (q > self._upper), axis=2)

    def _rollout(
        self, nominal: SampledMotion, noise: Array, start: TrialStart, on_progress: ProgressCallback | None
    ) -> Rollout:
        batch, steps, n = noise.shape
        q0, qd0, brake, brake_start = start.q0, start.qd0, start.brake, start.brake_start
        k = nominal.t.shape[0]
        p = steps // nominal.n_steps
        nu = self.model.nu
        q = np.empty((batch, k, n))
        qd = np.empty((batch, k, n))
        pos = np.empty((batch, k, len(self._pos_cols)))
        torque = np.empty((batch, steps, n))
        scene = np.empty((batch, k, len(self._scene_cols))) if len(self._scene_cols) else None
        crossed = np.zeros(batch, dtype=bool)
        hold = np.repeat(nominal.tau_hold[:-1], p, axis=0)  # (S, n)
        nthread = self._threads if self._threads > 1 else 0
        with mj_rollout.Rollout(nthread=nthread) as pool:
            for lo in range(0, batch, self._chunk):
                hi = min(batch, lo + self._chunk)
                init = np.tile(self._state0, (hi - lo, 1))
                init[:, 0] = nominal.t[0]
                init[:, self._qpos_cols] = q0[lo:hi]
                init[:, self._qvel_cols] = qd0[lo:hi]
                ctrl = np.zeros((hi - lo, steps + 1, nu))
                ctrl[:, :steps, self._motors] = hold[None] + noise[lo:hi]
                if start.gain is not None:  # the gain error: on the nominal command, not on the damper
                    ctrl[:, :steps, self._motors] += start.gain[lo:hi, None, :] * hold[None]
                ctrl[:, steps, self._motors] = nominal.tau_hold[-1]
                models = self._models(start, lo, hi)
                rub = None if start.plant is None else bool(np.any(start.plant.friction[lo:hi]))
                if start.feedback is None:
                    state, sens = self._run(pool, models, init, ctrl, rub)
                else:
                    gain = None if start.gain is None else start.gain[lo:hi]
                    state, sens = self._stepped(pool, models, init, ctrl, rub, nominal,
                                                start.feedback.rows(lo, hi), gain)
                q[lo:hi, 0], qd[lo:hi, 0] = q0[lo:hi], qd0[lo:hi]
                q[lo:hi, 1:] = state[:, p - 1 : steps : p][:, :, self._qpos_cols]
                qd[lo:hi, 1:] = state[:, p - 1 : steps : p][:, :, self._qvel_cols]
                pos[lo:hi] = sens[:, 0 : steps + 1 : p][:, :, self._pos_cols]
                torque[lo:hi] = sens[:, :steps][:, :, self._tau_cols]
                # state row s is the state after plant step s + 1; a braking trial's rows count up to
                # its brake start (the braked continuation counts its own, in _brake_chunk)
                until = np.minimum(brake_start[lo:hi], nominal.n_steps) * p
                crossed[lo:hi] = np.any(self._beyond(state[:, :steps]) & (np.arange(steps) < until[:, None]),
                                        axis=1)
                if scene is not None:
                    scene[lo:hi, 0] = init[:, self._scene_cols]
                    scene[lo:hi, 1:] = state[:, p - 1 : steps : p][:, :, self._scene_cols]
                if brake is not None:
                    self._brake_chunk(
                        pool, nominal, noise, brake, brake_start, lo, hi, init, state,
                        (q, qd, pos, torque, scene, crossed), models, start.plant,
                    )
                if on_progress is not None:
                    on_progress(hi - lo)
        return Rollout(q=q, qd=qd, position=pos, torque=torque, scene_state=scene, limit_crossed=crossed)

    def _stepped(self, pool: mj_rollout.Rollout, models: mujoco.MjModel | list[mujoco.MjModel], init: Array,
                 ctrl: Array, rub: bool | None, nominal: SampledMotion, feedback: Feedback,
                 gain: Array | None) -> tuple[Array, Array]:
        """:meth:`_run` under feedback: one ``mujoco.rollout`` of all the chunk's trials per control period,
        the command c_k computed in NumPy from the states it returns (:class:`FeedbackLoop`, the law of
        :mod:`dynshape.control.controller`). ``ctrl`` (B, S + 1, nu) holds the open-loop controls
        (nominal plus noise plus the gain error); each period's motors get ``(1 + delta) (c_k -
        tau_hold[k])`` more."""
        batch, total, _ = ctrl.shape
        last = nominal.n_steps
        p = (total - 1) // last
        hold = nominal.tau_hold
        loop = FeedbackLoop(feedback, hold, batch)
        scale = 1.0 if gain is None else 1.0 + gain
        state = np.empty((batch, total, init.shape[1]))
        sens: Array | None = None
        cur = init
        for k in range(last):
            c = loop.command(k, cur[:, self._qpos_cols], cur[:, self._qvel_cols])
            a, b = k * p, (k + 1) * p + (1 if k == last - 1 else 0)
            ctrl[:, a:b, self._motors] += (scale * (c - hold[k]))[:, None, :]
            st, se = self._run(pool, models, cur, np.ascontiguousarray(ctrl[:, a:b]), rub)
            if sens is None:
                sens = np.empty((batch, total, se.shape[2]))
            state[:, a:b], sens[:, a:b] = st, se
            cur = np.ascontiguousarray(st[:, p - 1])
        assert sens is not None
        return state, sens

    def _brake_chunk(
        self,
        pool: mj_rollout.Rollout,
        nominal: SampledMotion,
        noise: Array,
        brake: Brake,
        brake_start: NDArray[np.int64],
        lo: int,
        hi: int,
        init: Array,
        state: Array,
        out: tuple[Array, Array, Array, Array, Array | None, NDArray[np.bool_]],
        models: mujoco.MjModel | list[mujoco.MjModel],
        plant: PlantParameters | None,
    ) -> None:
        """Overwrite the samples from each trial's brake start with a braked continuation (``models``:
        the chunk's, one or one per trial, of the trials' ``plant``)."""
        q, qd, pos, torque, scene, crossed = out
        last = nominal.n_steps
        steps = noise.shape[1]
        p = steps // last
        sub = brake.substeps(self.timestep)
        model = self._brake_model(brake, sub)
        starts = brake_start[lo:hi]
        for kb in np.unique(starts[starts < last]):
            rows = np.flatnonzero(starts == kb)
            trials = lo + rows
            begin = init[rows] if kb == 0 else state[rows, kb * p - 1]
            plant_steps = (last - kb) * p
            fine = plant_steps * sub
            ctrl = np.zeros((len(rows), fine + 1, model.nu))
            ctrl[:, :fine, self._motors] = np.repeat(noise[trials, kb * p :], sub, axis=1)
            ctrl[:, fine, self._motors] = ctrl[:, fine - 1, self._motors]
            ctrl[:, :, self._brakes] = 1.0
            rub = None
            braked: mujoco.MjModel | list[mujoco.MjModel] = model
            if isinstance(models, list):  # each trial's own plant, braked
                frictions = [plant.friction[lo + r] for r in rows]
                braked = [self._braked(models[r], brake, sub, f) for r, f in zip(rows, frictions)]
                rub = bool(np.any(frictions))
            st, sens = self._run(pool, braked, np.ascontiguousarray(begin), ctrl, rub)
            per_sample = p * sub
            at = slice(per_sample - 1, fine, per_sample)
            q[trials, kb + 1 :] = st[:, at][:, :, self._qpos_cols]
            qd[trials, kb + 1 :] = st[:, at][:, :, self._qvel_cols]
            pos[trials, kb:] = sens[:, 0 : fine + 1 : per_sample][:, :, self._pos_cols]
            torque[trials, kb * p :] = sens[:, 0:fine:sub][:, :, self._tau_cols]
            crossed[trials] |= np.any(self._beyond(st[:, sub - 1 : fine : sub]), axis=1)
            if scene is not None:
                scene[trials, kb + 1 :] = st[:, at][:, :, self._scene_cols]
