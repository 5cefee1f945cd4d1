"""A compiled batched simulator behind the :class:`~dynshape.simulation.base.RolloutEngine` interface.

:class:`NumbaEngine` (registered as ``"numba"``) integrates the arm's serial chain for a whole batch
of trials in compiled code (:mod:`dynshape.simulation._rollout`), with the semantics of
:class:`~dynshape.simulation.mujoco_engine.MujocoEngine`:

- RK4 at the plant step, the command (nominal hold torque plus noise) held over each step, as
  MuJoCo's RK4 does it; joint states and the task point recorded at every control sample, the
  applied torque at the start of every plant step;
- from each trial's brake start the nominal torque is replaced by the saturated damper
  ``-clip(C_b qd, -tau_max, tau_max)``, re-evaluated at every RK4 stage, each plant step split into
  :meth:`~dynshape.simulation.brake.Brake.substeps` equal substeps with the noise held over them.

Forward dynamics are read from the Pinocchio model (joint placements, axes, inertias, gravity):
a closed-form path for planar chains of three joints (every joint revolute about its own z axis,
placements rotating about z only — the reference arm; the whole RK4 step unrolled,
:mod:`dynshape.simulation._planar3_rk4`) and a general path for every other serial chain of revolute
and prismatic joints. Unlike the MuJoCo plant it has no joint-limit constraints and no contacts: a
trial that reaches a joint limit goes on through it (MuJoCo would stop it there). Such trials are
flagged, :attr:`~dynshape.simulation.base.Rollout.limit_crossed` (a compare per joint after every
plant step, inside the kernel), so that the two engines never disagree silently.

:meth:`~dynshape.simulation.base.RolloutEngine.rollout_sampled` gives exactly the trials of
``noise.sample_trials_parts`` followed by :meth:`~dynshape.simulation.base.RolloutEngine.rollout`,
without building the (B, S, n) noise array (this engine's ``_rollout_sampled`` hook): where the model's
per-step stream is one scaled standard normal per step and joint
(:meth:`~dynshape.noise.NoiseModel.step_std`: :class:`~dynshape.noise.GaussianWhiteNoise` and
:class:`~dynshape.noise.SignalDependentNoise` at a step >= their period, the latter with a table of
standard deviations per control sample), with or without a :class:`~dynshape.noise.GainError`, the
kernel itself draws each trial's stream (NumPy's PCG64 seeded by ``trial_seed(seed, i)`` and its
ziggurat, reproduced bit for bit in :mod:`dynshape.simulation._rng`, so a trial costs no Python
generator); other noise models are sampled per trial by the model, chunk by chunk.

A feedback controller (``TrialStart.feedback``): the kernel runs the law at each control sample, lane by
lane (:mod:`dynshape.simulation._feedback_lanes`: the measurement with each trial's own noise stream
``measurement_seed(seed, i)`` drawn in the kernel as NumPy draws it, the delay's ring of measurements,
the gains, the rate limit) and feeds the command through the noise row of the plant steps, whose
arithmetic is unchanged; open loop passes ``None`` and compiles to the open-loop kernel.

A plant per trial (a model-error ensemble, ``TrialStart.plant``; docs/design.md §8): each chunk's
trials get their own tables, a trial axis on the planar table (the dynamics' entries; the kinematics
are the arm's) or on the chain's bodies and joint dynamics, which the kernel copies into its lanes
once per block and its steps read lane by lane; a zero spread gives the arm's numbers bit for bit.

Compilation is cached on disk (``cache=True``); the first call in a fresh environment compiles
the kernel of the engine's path only (about 10 s for the reference arm), once per path: every
array goes to the kernel writable and C-contiguous, so that no call makes numba compile it again
for another array type. :mod:`dynshape.ahead.build` can build it in another process meanwhile.
"""

from __future__ import annotations

import itertools
import os
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dynshape import ahead
from dynshape.control.controller import MEASUREMENT_STREAM
from dynshape.dynamics.chain import JOINT_DYNAMICS_ROWS, chain_parameters
from dynshape.dynamics.chain_lanes import LANE_ROWS
from dynshape.dynamics.lane_math import LANES
from dynshape.errors import InvalidInputError
from dynshape.model import Arm, PlantParameters
from dynshape.motion import SampledMotion
from dynshape.noise import NoiseModel, noise_parts, trial_seed
from dynshape.simulation._outputs import check_diverged
from dynshape.simulation._rng import seed_words
from dynshape.simulation.base import ProgressCallback, Rollout, RolloutEngine, TrialStart
from dynshape.simulation.feedback import Feedback
from dynshape.validation import as_count

__all__ = ["NumbaEngine"]

Array = NDArray[np.float64]


_NO_WORDS = np.zeros(0, dtype=np.uint64)
_NO_SPREAD = np.zeros(0)
_MEASUREMENT_WORDS = seed_words(MEASUREMENT_STREAM)


_POOLS: dict[int, tuple[int, ThreadPoolExecutor]] = {}  # workers -> (the process id, its pool)
_POOLS_LOCK = threading.Lock()


def _pool(workers: int) -> ThreadPoolExecutor:
    """The process's pool of ``workers`` threads, made once (no thread start per call), worker i pinned
    to CPU ``-(i + 1)`` of the process's affinity set when it has more CPUs than workers (the first
    left to the calling thread, which takes chunks too), so that the chunks in flight do not share a
    core or migrate; a forked child makes its own."""
    with _POOLS_LOCK:
        pid, pool = _POOLS.get(workers, (None, None))
        if pool is None or pid != os.getpid():
            cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
            slots = itertools.count()

            def pin() -> None:
                if len(cpus) > workers:
                    os.sched_setaffinity(0, {cpus[-(next(slots) % workers + 1)]})  # 0: this thread

            pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix=f"dynshape-numba{workers}",
                                      initializer=pin)
            _POOLS[workers] = (os.getpid(), pool)
    return pool


def _schedule(batch: int, chunk: int, threads: int) -> list[tuple[int, int]]:
    """Chunk bounds (lo, hi) of ``batch`` trials: ``chunk`` each on one thread; on several, about four
    chunks per thread, each a whole number of lane blocks (``LANES`` trials), at least one per thread
    and at most ``chunk``: the workers take them in turn, so a core slowed by other work hands its
    share to the other. A trial's result does not depend on its chunk or lane."""
    size = chunk
    if threads > 1:
        per = -(-batch // (4 * threads))
        size = min(chunk, -(-per // LANES) * LANES, -(-batch // threads))
    size = max(1, min(size, batch))
    return [(lo, min(batch, lo + size)) for lo in range(0, batch, size)]


@dataclass(frozen=True)
class _Draw:
    """Noise drawn inside the kernel: trial b of the chunk draws from ``trial_generator(seed, first + b)``
    (``words`` = the seed's 32-bit words) the gain error ``spread * standard_normal(n)`` (when
    ``spread`` is not empty), then per plant step ``scale[r] * standard_normal(n)`` (``scale`` (1, n),
    (K - 1, n) per control sample, or (0, n): none)."""

    words: NDArray[np.uint64]
    first: int
    scale: Array
    spread: Array


class NumbaEngine(RolloutEngine):
    """Roll out trials with compiled batched RK4 of the arm's serial chain.

    Parameters
    ----------
    arm
        The robot (a serial chain of revolute or prismatic joints).
    timestep
        Plant step [s] (default 1 ms); it must divide the control period.
    threads
        Threads (default 1); trials are split into chunks (about four per thread, whole lane blocks)
        that the calling thread and ``threads - 1`` pinned workers (a pool made once per process) take
        in turn; the compiled kernel releases the GIL. Results do not depend on it.
    chunk
        Trials per kernel call (progress is reported per chunk; the sampled path holds one chunk's
        noise at a time).
    path
        ``'auto'`` (default: planar for a planar chain of three joints), ``'planar'`` or ``'general'``.
    compiled_chain
        On the general path, run the chain's own compiled RK4 step
        (:mod:`dynshape.dynamics.chain_gen`: about 7 s to compile the UR5's, once per cache folder; all
        revolute chains, trials without a plant of their own). Default False: the lane kernels, compiled
        once for every chain, the same numbers to 1e-12; the chain's own step is about twice as fast
        per trial-step and pays its compile back only over large ensembles (some 10^7 trial-steps of
        the UR5), and each other chain (another arm, its friction or armature) compiles anew.

    Notes
    -----
    Holds no scratch state between calls; one engine may serve several threads. Writes into the
    caller's buffers when given ``out=`` (:meth:`~dynshape.simulation.base.Rollout.empty`), and stores
    no torque with ``record_torque=False``.
    """

    name = "numba"
    per_trial_plants = True
    writes_out = True

    def __init__(
        self,
        arm: Arm,
        *,
        timestep: float = 1e-3,
        threads: int | None = None,
        chunk: int = 256,
        path: str = "auto",
        compiled_chain: bool = False,
    ) -> None:
        super().__init__(arm, timestep=timestep)
        self._threads = 1 if threads is None else as_count("threads", threads)
        self._chunk = as_count("chunk", chunk)
        self.chain = chain_parameters(arm)
        if path not in ("auto", "planar", "general"):
            raise InvalidInputError(f"unknown path '{path}'; choose one of auto, planar, general")
        planar3 = self.chain.planar and arm.n == 3
        if path == "planar" and not planar3:
            raise InvalidInputError(f"path 'planar' needs a planar chain of 3 joints (revolute about z), "
                                    f"this arm's {arm.n} joints are not one; use path 'general' or 'auto'")
        self.path = ("planar" if planar3 else "general") if path == "auto" else path
        c = self.chain
        self._planar_args = (c.planar_table(), np.ascontiguousarray(c.gravity[:2]))
        self._chain_args = c.lanes()
        tip = c.planar_tip() if self.path == "planar" else c.tip
        self._tip = np.ascontiguousarray(tip, dtype=np.float64)
        self._axes = np.asarray(arm.task_axes, dtype=np.int64)
        # the kernel runs without infinities (fastmath): a continuous joint's +-inf is the largest float
        big = np.finfo(np.float64).max
        self._lower = np.ascontiguousarray(np.maximum(arm.lower_limits, -big))
        self._upper = np.ascontiguousarray(np.minimum(arm.upper_limits, big))
        self._use_gen = bool(compiled_chain) and self.path == "general"
        self._gen: tuple | None = None

    def _compiled_chain(self) -> tuple | None:
        """The chain's compiled RK4 step (:func:`dynshape.dynamics.chain_gen.compiled`), made on first
        use, or ``None`` (not asked for, or a chain it does not take)."""
        if self._use_gen and self._gen is None:
            from dynshape.dynamics.chain_gen import compiled

            self._gen = compiled(self._chain_args, self._tip, self.chain.gravity)
            self._use_gen = self._gen is not None
        return self._gen if self._use_gen else None

    @property
    def threads(self) -> int:
        """Worker threads."""
        return self._threads

    def __repr__(self) -> str:
        return f"NumbaEngine(timestep={self.timestep:g}, path='{self.path}', threads={self._threads})"

    # -- the kernel call ----------------------------------------------------------------------
    def _kernel(self, nominal: SampledMotion, noise: Array | _Draw | tuple[Array, Array | None],
                start: TrialStart, out: tuple[Array, ...]) -> None:
        """Run the kernel on one chunk; ``noise`` is (B, S, n) [N m] (the gain errors ``start.gain``), a
        pair (noise, the chunk's gain errors or None), or drawn in the kernel (``_Draw``)."""
        from dynshape.simulation._rollout import rollout_chunk

        ahead.wait_for(ahead.ROLLOUT)  # a process compiling this kernel ahead (dynshape.ahead.build)

        n = self.arm.n
        p = out[3].shape[1] // nominal.n_steps
        gain = start.gain
        if isinstance(noise, tuple):
            noise, gain = noise
        if isinstance(noise, _Draw):
            words, first, scale, spread = noise.words, noise.first, noise.scale, noise.spread
            noise, gain = np.zeros((1, 1, n)), None
        else:
            words, first, scale, spread = _NO_WORDS, 0, np.ones((1, n)), _NO_SPREAD
        gain = np.zeros((0, n)) if gain is None else np.array(gain, dtype=np.float64, order="C")
        brake = start.brake
        if brake is None:
            damping, limits, sub = np.zeros(n), np.full(n, np.inf), 1
        else:
            damping, limits, sub = brake.damping, brake.torque_limits, brake.substeps(self.timestep)
        P, g2 = self._planar_args
        planar = self.path == "planar"
        plants = lanes = None
        if start.plant is not None:  # a plant per trial: its tables, and the block's lane-wise copy
            plants = self._plant_tables(start.plant)
        if plants is not None and not planar and self._is_arms(plants):
            plants = None  # every trial's plant is the arm's (a zero spread): the chain's compiled dynamics
        if plants is not None:
            ahead.wait_for(ahead.PLANTS)  # this path of the kernel, compiled ahead (dynshape.ahead.build)
            lanes = np.empty((plants.shape[1] * plants.shape[2] + 1, LANES) if planar
                             else (n, plants.shape[2], LANES))
        # The kernel compiles only the path whose argument is not None. Every array goes in as a
        # writable C-contiguous float64/int64 copy: a read-only one (a frozen dataclass's field, e.g. the
        # brake's) is another type to numba, and would compile the whole kernel a second time.
        rollout_chunk(
            P if planar else None, g2, None if planar else self._chain_args,
            self.chain.gravity, self._tip, self._axes, np.ascontiguousarray(nominal.tau_hold), noise, p,
            start.q0, start.qd0, np.array(start.brake_start, dtype=np.int64),
            np.array(damping, dtype=np.float64), np.array(limits, dtype=np.float64),
            sub, self.timestep, words, first, np.array(scale, dtype=np.float64, order="C"),
            np.array(spread, dtype=np.float64, order="C"), gain, self._lower, self._upper, *out, plants,
            lanes, None if start.feedback is None else self._feedback_args(start.feedback),
            None if planar or plants is not None else self._compiled_chain(),
        )

    def _feedback_args(self, fb: Feedback) -> tuple[object, ...]:
        """The kernel's ``ctl`` tuple of a chunk's feedback (:func:`._rollout.rollout_chunk`)."""
        c = fb.controller
        n = self.arm.n
        rate = np.array(fb.rate_step, dtype=np.float64)
        limited = bool(np.any(np.isfinite(rate)))
        rate[~np.isfinite(rate)] = np.finfo(np.float64).max  # the kernel runs without infinities
        mode, meas, words = 0, np.zeros((0, 1, 2 * n)), _NO_WORDS
        if fb.noisy and fb.measurement is not None:
            mode, meas = 1, np.array(fb.measurement, dtype=np.float64, order="C")
        elif fb.noisy:
            mode, words = 2, seed_words(fb.seed)
        ints = np.array([c.delay, fb.tracked, fb.first, int(limited), mode], dtype=np.int64)
        std = np.concatenate([c.measurement_std[0], c.measurement_std[1]])
        return (np.array(fb.gains, dtype=np.float64, order="C"),
                np.array(fb.desired, dtype=np.float64, order="C"), std,
                np.array(c.resolution, dtype=np.float64), rate, meas, words, _MEASUREMENT_WORDS.copy(), ints)

    def _is_arms(self, table: Array) -> bool:
        """Whether every trial's general-chain table (B, n, LANE_ROWS) is the arm's own, exactly."""
        c = self.chain
        own = np.concatenate([c.mass[:, None], c.com, c.inertia[:, 0, :], c.inertia[:, 1, 1:],
                              c.inertia[:, 2, 2:], c.drive], axis=1)
        return self._compiled_chain() is not None and bool(np.all(table == own[None]))

    def _plant_tables(self, plant: PlantParameters) -> Array:
        """Each trial's tables for the kernel (B, ...): the planar table (B, PLANAR_ROWS, 3) on the
        planar path (as :meth:`~dynshape.dynamics.chain.ChainParameters.planar_table` computes it), the
        bodies and joint dynamics (B, n, LANE_ROWS) on the general one
        (:data:`~dynshape.dynamics.chain_lanes.LANE_ROWS`)."""
        c = self.chain
        batch, n = plant.mass.shape
        drive = np.repeat(c.drive[None], batch, axis=0)
        drive[:, :, 0], drive[:, :, 2] = plant.armature, plant.friction
        if self.path == "planar":
            P = np.repeat(self._planar_args[0][None], batch, axis=0)
            mass, com, izz = plant.mass, plant.com, plant.inertia[:, :, 2, 2]
            after = np.zeros((batch, n))
            after[:, :-1] = np.cumsum(mass[:, ::-1], axis=1)[:, ::-1][:, 1:]
            P[:, 3:5] = np.swapaxes(com[:, :, :2], 1, 2)
            P[:, 5] = mass
            P[:, 6] = izz + mass * np.sum(com[:, :, :2] ** 2, axis=2)
            P[:, 6] += after * np.sum(P[:, 1:3] ** 2, axis=1)
            P[:, 7] = after
            P[:, 10] = izz
            P[:, JOINT_DYNAMICS_ROWS:JOINT_DYNAMICS_ROWS + 4] = np.swapaxes(drive, 1, 2)
            return np.ascontiguousarray(P)
        inertia = plant.inertia
        table = np.concatenate([plant.mass[:, :, None], plant.com, inertia[:, :, 0, :], inertia[:, :, 1, 1:],
                                inertia[:, :, 2, 2:], drive], axis=2)
        assert table.shape[2] == LANE_ROWS
        return np.ascontiguousarray(table)

    def _run_chunks(self, nominal: SampledMotion, start: TrialStart, steps: int,
                    noise_of: Callable[[int, int], Array | _Draw | tuple[Array, Array | None]],
                    on_progress: ProgressCallback | None, res: Rollout) -> Rollout:
        """Run the kernel over chunks of trials (on the thread pool) into the buffers ``res``."""
        batch, n = start.trials, self.arm.n
        codes = res.limit_crossed.view(np.uint8)  # the kernel's flags: bit 1 crossed, bit 2 not finite
        tau = np.empty((0, steps, n)) if res.torque is None else res.torque  # (0, S, n): not recorded
        out = (res.q, res.qd, res.position, tau, codes)

        def work(lo: int, hi: int) -> None:
            rows = tau if res.torque is None else tau[lo:hi]
            part = (*(a[lo:hi] for a in out[:3]), rows, codes[lo:hi])
            self._kernel(nominal, noise_of(lo, hi), start.rows(lo, hi), part)

        bounds = _schedule(batch, self._chunk, self._threads)
        jobs, lock, stop = iter(bounds), threading.Lock(), threading.Event()

        def take() -> tuple[int, int] | None:
            with lock:
                return None if stop.is_set() else next(jobs, None)

        def drain() -> int:
            done = 0
            while (job := take()) is not None:
                work(*job)
                done += job[1] - job[0]
            return done

        # the calling thread takes chunks too (it is running; a worker has to be woken up first)
        helpers = [_pool(self._threads - 1).submit(drain) for _ in range(min(self._threads, len(bounds)) - 1)]
        try:
            while (job := take()) is not None:
                work(*job)
                if on_progress is not None:
                    on_progress(job[1] - job[0])
        except BaseException:
            stop.set()
            raise
        finally:
            counts = [fut.result() for fut in helpers]  # a worker's error is raised here
        if on_progress is not None and counts:
            on_progress(sum(counts))
        diverged = codes > 1
        np.bitwise_and(codes, 1, out=codes)  # a valid bool again: crossed or not
        check_diverged(self.name, diverged)
        return res

    def _rollout(
        self, nominal: SampledMotion, noise: Array, start: TrialStart, on_progress: ProgressCallback | None,
        out: Rollout,
    ) -> Rollout:
        noise = np.ascontiguousarray(noise)
        return self._run_chunks(nominal, start, noise.shape[1], lambda lo, hi: noise[lo:hi], on_progress, out)

    def _rollout_sampled(
        self, nominal: SampledMotion, noise: NoiseModel, seed: int, first: int, start: TrialStart,
        on_progress: ProgressCallback | None, out: Rollout,
    ) -> Rollout:
        """Draw the noise chunk by chunk: in the kernel where the model's per-step stream is one scaled
        standard normal per step (white or signal-dependent noise at a step >= its period; a gain error
        alone or with them), else by the model, trial by trial."""
        steps = self.plant_steps(nominal)
        dt = self.timestep
        stream, spread = noise_parts(noise)
        hold = np.asarray(nominal.tau_hold[:-1], dtype=np.float64)  # the held torque per control period
        scale = np.zeros((0, self.arm.n)) if stream is None else stream.step_std(hold, dt)
        if scale is not None:
            # bit-identical to noise.sample_parts (simulation._rng): the same draws, the same products
            words = seed_words(trial_seed(seed, 0).entropy)
            spread = _NO_SPREAD if spread is None else spread
            return self._run_chunks(nominal, start, steps,
                                    lambda lo, hi: _Draw(words, first + lo, scale, spread), on_progress, out)
        torque = self.held_torque(nominal) if noise.uses_torque else None

        def drawn(lo: int, hi: int) -> tuple[Array, Array | None]:
            return noise.sample_trials_parts(seed, steps, dt, trials=hi - lo, first_trial=first + lo,
                                             torque=torque)

        return self._run_chunks(nominal, start, steps, drawn, on_progress, out)
