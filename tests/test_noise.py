"""Noise models: variance and period on any step grid, per-trial seeds, validation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import dynshape as ds
from dynshape.noise import GaussianWhiteNoise, trial_generator, trial_seed


def _rng(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(seed)


def test_period_averaged_variance_when_the_step_is_coarser():
    noise = GaussianWhiteNoise([4.0, 1.0, 0.0], period=1e-4)
    w = noise.sample(_rng(), 200_000, 1e-3)
    np.testing.assert_allclose(w[:, :2].var(axis=0), [0.4, 0.1], rtol=0.02)
    assert np.all(w[:, 2] == 0.0)
    lag1 = np.corrcoef(w[:-1, 0], w[1:, 0])[0, 1]
    assert abs(lag1) < 0.01
    np.testing.assert_allclose(noise.intensity, [4e-4, 1e-4, 0.0])


def test_samples_are_held_when_the_step_is_finer():
    noise = GaussianWhiteNoise([4.0, 4.0], period=1e-4)
    w = noise.sample(_rng(), 40_000, 2.5e-5)  # 4 steps per sample
    blocks = w.reshape(-1, 4, 2)
    assert np.all(blocks == blocks[:, :1])
    np.testing.assert_allclose(blocks[:, 0].var(axis=0), [4.0, 4.0], rtol=0.03)


def test_non_integer_ratio_keeps_the_intensity():
    noise = GaussianWhiteNoise([4.0], period=1e-4)
    step = 0.4e-4  # 2.5 steps per sample: each step averages the held signal exactly
    w = noise.sample(_rng(), 250_000, step)
    # integral over windows of 5 steps = 2 whole samples: variance sigma^2 * (2 * period)^2 / 2 ...
    window = w.reshape(-1, 5).sum(axis=1) * step
    np.testing.assert_allclose(window.var(), 4.0 * 2 * (1e-4) ** 2, rtol=0.03)


@settings(max_examples=40, deadline=None)
@given(
    variance=st.lists(st.floats(0.0, 50.0), min_size=1, max_size=4),
    period=st.floats(1e-5, 1e-2),
    step=st.floats(1e-5, 1e-2),
    steps=st.integers(0, 50),
)
def test_any_grid_gives_finite_noise_of_the_right_shape(variance, period, step, steps):
    noise = GaussianWhiteNoise(variance, period=period)
    w = noise.sample(_rng(1), steps, step)
    assert w.shape == (steps, len(variance)) and np.all(np.isfinite(w))
    assert np.all(w[:, np.asarray(variance) == 0.0] == 0.0)


def test_trial_seeds_are_the_spawned_children():
    children = np.random.SeedSequence(12).spawn(5)
    for i, child in enumerate(children):
        assert trial_seed(12, i).generate_state(4).tolist() == child.generate_state(4).tolist()
    a = trial_generator(12, 3).standard_normal(5)
    b = np.random.default_rng(children[3]).standard_normal(5)
    np.testing.assert_array_equal(a, b)


def test_one_trial_alone_equals_that_trial_in_a_batch():
    noise = GaussianWhiteNoise.isotropic(4.0, 3)
    batch = noise.sample_trials(7, 30, 1e-3, trials=6)
    alone = noise.sample_trials(7, 30, 1e-3, trials=1, first_trial=4)
    np.testing.assert_array_equal(alone[0], batch[4])
    np.testing.assert_array_equal(noise.sample_trials(7, 30, 1e-3, trials=6), batch)
    assert not np.array_equal(noise.sample_trials(8, 30, 1e-3, trials=6), batch)


def test_global_random_state_is_untouched():
    before = np.random.get_state()[1].copy()  # noqa: NPY002 - the legacy state is the subject
    GaussianWhiteNoise([1.0]).sample_trials(0, 10, 1e-3, trials=3)
    np.testing.assert_array_equal(np.random.get_state()[1], before)  # noqa: NPY002


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"variance": [4.0, -1.0]}, "variance.*>= 0"),
        ({"variance": []}, "variance"),
        ({"variance": [4.0, np.nan]}, "finite"),
        ({"variance": [4.0], "period": 0.0}, "period.*> 0"),
        ({"variance": [4.0], "period": -1e-4}, "period.*> 0"),
    ],
)
def test_bad_noise_parameters(kwargs, match):
    with pytest.raises(ds.InvalidInputError, match=match):
        GaussianWhiteNoise(**kwargs)


def test_bad_sampling_arguments():
    noise = GaussianWhiteNoise([1.0])
    with pytest.raises(ds.InvalidInputError, match="rng"):
        noise.sample(np.random.RandomState(0), 3, 1e-3)  # type: ignore[arg-type]
    with pytest.raises(ds.InvalidInputError, match="step"):
        noise.sample(_rng(), 3, -1e-3)
    with pytest.raises(ds.InvalidInputError, match="trials"):
        noise.sample_trials(0, 3, 1e-3, trials=0)
    with pytest.raises(ds.InvalidInputError, match="seed"):
        noise.sample_trials(-1, 3, 1e-3, trials=1)


def test_noise_model_is_frozen_and_described():
    noise = GaussianWhiteNoise([4.0, 4.0, 4.0])
    with pytest.raises(AttributeError):
        noise.period = 1.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        noise.variance[0] = 1.0
    assert noise.describe() == {
        "kind": "gaussian-white",
        "variance_N2m2": [4.0, 4.0, 4.0],
        "period_s": 1e-4,
        "intensity_N2m2s": pytest.approx([4e-4] * 3),
    }


@pytest.mark.parametrize("seed", [0, 12, 2**32 + 5, 2**70 + 3])
def test_compiled_streams_are_numpys_per_trial_streams(seed):
    """The kernels' PCG64 + ziggurat (dynshape.simulation._rng) give trial_generator's numbers bit for bit."""
    from dynshape.simulation._rng import fill_normal, seed_words

    scale = np.array([1.0, 0.5, 2.0])
    for first in (0, 7, 2**32 + 1):
        out = np.empty((3, 500, 3))
        fill_normal(seed_words(seed), first, scale, out)
        ref = np.stack([trial_generator(seed, first + b).standard_normal((500, 3)) * scale for b in range(3)])
        np.testing.assert_array_equal(out, ref)


def test_compiled_stream_covers_the_ziggurat_tail_and_wedges():
    from dynshape.simulation._rng import fill_normal, seed_words

    out = np.empty((1, 400_000, 1))
    fill_normal(seed_words(3), 9, np.ones(1), out)
    ref = trial_generator(3, 9).standard_normal((400_000, 1))
    np.testing.assert_array_equal(out[0], ref)
    assert np.abs(ref).max() > 3.6567  # beyond the ziggurat's base strip r: the tail branch ran


@pytest.mark.parametrize("seed", [0, 5, 2**40 + 17])
def test_lane_draws_are_numpys_per_trial_streams(seed):
    """fill_lanes, as the rollout kernel calls it (n draws of every lane per step, a partial block),
    continues each lane's own stream: 61 lanes of trial_generator, the rejected draws (NaN-marked,
    finished lane by lane) and the tail included."""
    from dynshape.simulation._rng import fill_lanes, seed_lane, seed_words

    lanes, nl, steps, n = 64, 61, 300, 3
    words = seed_words(seed)
    st, one, pool = np.zeros((4, lanes), np.uint64), np.empty(4, np.uint64), np.empty(4, np.uint64)
    ent = np.empty(words.size + 6, np.uint64)
    for ln in range(nl):
        seed_lane(words, 100 + ln, one, pool, ent)
        st[:, ln] = one
    scale, out = np.array([1.0, 0.5, 2.0]), np.empty((steps, n, lanes))
    for s in range(steps):
        fill_lanes(st, scale, out[s], nl)
    ref = np.stack([trial_generator(seed, 100 + ln).standard_normal((steps, n)) * scale for ln in range(nl)])
    np.testing.assert_array_equal(out[:, :, :nl].transpose(2, 0, 1), ref)
    assert (np.abs(ref) > 3.6567).any()  # the tail (the out-of-line path) ran
    assert not st[:, nl:].any()  # lanes beyond nl untouched
