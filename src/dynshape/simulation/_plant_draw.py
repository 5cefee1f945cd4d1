"""Each trial's model-error draws, in compiled code, bit for bit NumPy's (docs/design.md §8).

Trial ``i`` of seed ``s`` draws its plant from ``np.random.default_rng(model_error_seed(s, i))``
(:func:`dynshape.model.model_error.model_error_seed`: the SeedSequence child ``(i,
MODEL_ERROR_STREAM)`` of ``s``), ``7 n`` uniform numbers ``Generator.random``. Building that generator
in Python costs about 50 us a trial, several times what simulating a short swing of the reference
arm costs; here SeedSequence's entropy mixing, PCG64's seeding and its doubles
(``(next_uint64 >> 11) * 2^-53``) run compiled, with the pieces of :mod:`dynshape.simulation._rng`
(which reproduces the noise's streams the same way), for a few hundred nanoseconds a trial.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

import dynshape.numba_cache  # noqa: F401  (before the decorators: the kernels' cache key)
from dynshape.model import Arm, ModelUncertainty, PlantParameters
from dynshape.model.model_error import MODEL_ERROR_STREAM
from dynshape.simulation._rng import _POOL, seed_stream, seed_words
from dynshape.simulation._rng import next_uint64 as _next_uint64
from dynshape.validation import as_count

__all__ = ["draw_plants", "trial_uniforms"]

_U = np.uint64


def _words(value: int) -> list[int]:
    return [int(w) for w in seed_words(value)]


@njit(cache=True, nogil=True)
def _fill(words, stream, first, out):
    """out[b] = default_rng(SeedSequence(seed, spawn_key=(first + b, stream))).random(width) with
    ``words`` the seed's and ``stream`` the stream's 32-bit words."""
    count, width = out.shape
    ent = np.zeros(max(words.size, _POOL) + 2 + stream.size, dtype=np.uint64)
    st = np.empty(4, dtype=np.uint64)
    pool = np.empty(_POOL, dtype=np.uint64)
    for b in range(count):
        seed_stream(words, first + b, stream, st, pool, ent)
        for j in range(width):
            out[b, j] = float(_next_uint64(st) >> _U(11)) * (1.0 / 9007199254740992.0)


def trial_uniforms(seed: int, first: int, count: int, width: int) -> NDArray[np.float64]:
    """(count, width): row b is ``np.random.default_rng(model_error_seed(seed, first + b)).random(width)``."""
    out = np.empty((int(count), int(width)))
    words = np.array(_words(seed), dtype=np.uint64)
    stream = np.array(_words(MODEL_ERROR_STREAM), dtype=np.uint64)
    _fill(words, stream, np.int64(first), out)
    return out


def draw_plants(model_error: ModelUncertainty, arm: Arm, seed: int, *, trials: int, first_trial: int = 0
                ) -> PlantParameters:
    """``model_error.draw_trials(arm, seed, trials=..., first_trial=...)``, its draws compiled."""
    count = as_count("trials", trials, minimum=1)
    first = as_count("first_trial", first_trial, minimum=0)
    as_count("seed", seed, minimum=0)
    u = trial_uniforms(seed, first, count, 7 * arm.n).reshape(count, 7, arm.n)
    return model_error.from_uniforms(arm, u)
