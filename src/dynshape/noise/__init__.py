"""Torque-noise models: the disturbance added to the nominal torque in each noisy trial.

The paper's noise (docs/design.md §4) is :class:`GaussianWhiteNoise`: independent per joint,
a per-sample variance sigma^2 [N^2 m^2] drawn every sample period ``period`` (Delta_n) and held
(zero-order hold). What drives the end-point error is the intensity sigma^2 Delta_n [N^2 m^2 s].

A simulator asks for the noise on its own step grid (step Delta):

- Delta >= Delta_n: the period-averaged form, one independent draw per step with variance
  sigma^2 Delta_n / Delta. This is exactly the average of the Delta / Delta_n held samples inside
  the step when that ratio is an integer; otherwise it keeps the intensity and drops the small
  correlation between neighbouring steps.
- Delta < Delta_n: each sample is held over the steps it covers. When Delta_n / Delta is an
  integer the samples are repeated exactly; otherwise each step gets the exact average of the
  held signal over it.

Randomness is explicit and replayable: trial ``i`` of seed ``s`` draws from its own generator
``np.random.default_rng(np.random.SeedSequence(s, spawn_key=(i,)))``, which is the ``i``-th child
of ``np.random.SeedSequence(s).spawn(...)``. So one trial can be regenerated alone and equals that
trial in any batch. The global ``np.random`` state is never touched. The compiled simulator draws
these same streams inside its kernels (:mod:`dynshape.simulation._rng` reproduces PCG64, SeedSequence
and the ziggurat bit for bit), so both engines see identical noise.

The models (docs/design.md §8; docs/guide/noise.md)
---------------------------------------------------
- :class:`GaussianWhiteNoise`: the paper's additive noise, sigma_i fixed per joint;
  :meth:`GaussianWhiteNoise.per_motor` scales sigma_i with each motor's effort limit.
- :class:`SignalDependentNoise`: sigma_i(t)^2 = sigma_0i^2 + k_i^2 tau_i(t)^2 on the *held nominal*
  torque tau (the plan's command, not the noisy or braking torque), drawn like the white noise: a
  unit stream times the time-varying sigma.
- :class:`GainError`: tau_applied = (1 + delta_i) tau_nominal, delta_i ~ N(0, s_i^2) drawn once per
  trial, on the nominal command only (never on the braking damper, which replaces the nominal
  command from the brake trigger on).
- :class:`NoiseSum`: at most one gain error and one per-step model together.

What one trial draws, in order, from its generator: first the gain error delta (n standard normals
times s), if the model has one; then the per-step stream. A model without a gain error draws only its
stream, so the white noise's streams are the ones it always drew.

Extension contract
------------------
A noise model is a frozen dataclass deriving from :class:`NoiseModel`. It provides the property
``n`` (number of joints), implements ``_sample(rng, n_steps, step)`` returning an (n_steps, n)
float64 array in [N m] (inputs already validated) -- or, for a model that depends on the held
nominal torque, sets ``uses_torque`` and implements ``_sample_torque(rng, n_steps, step, torque)`` --
and ``describe()`` returning a JSON-ready dict. A per-trial gain error is the property
``gain_spread``. The public :meth:`NoiseModel.sample` validates the inputs and the output.
"""


from __future__ import annotations

from dynshape.noise.base import (
    DEFAULT_NOISE_PERIOD,
    MAX_GAIN_SPREAD,
    MAX_NOISE_K,
    MAX_NOISE_PERIOD,
    MAX_NOISE_VARIANCE,
    PER_MOTOR_RELATIVE,
    NoiseModel,
    TrialNoise,
    as_noise,
    trial_generator,
    trial_seed,
)
from dynshape.noise.gain import GainError, NoiseSum, noise_parts
from dynshape.noise.signal import SignalDependentNoise
from dynshape.noise.white import GaussianWhiteNoise

__all__ = [
    "DEFAULT_NOISE_PERIOD",
    "MAX_GAIN_SPREAD",
    "MAX_NOISE_K",
    "MAX_NOISE_PERIOD",
    "MAX_NOISE_VARIANCE",
    "PER_MOTOR_RELATIVE",
    "GainError",
    "GaussianWhiteNoise",
    "NoiseModel",
    "NoiseSum",
    "SignalDependentNoise",
    "TrialNoise",
    "as_noise",
    "noise_parts",
    "trial_generator",
    "trial_seed",
]
