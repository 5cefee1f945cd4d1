"""The study's values and its robust-plan jobs: the readings of the paper's noise, the config's checks,
the job keys (the whole run is tests/test_reproduce.py)."""

from __future__ import annotations

import numpy as np
import pytest

import dynshape as ds
from dynshape.experiments.robust_jobs import job_key
from dynshape.experiments.study import stage_count
from dynshape.experiments.study_values import (
    ATTRIBUTION_1MS,
    CONFIGURED,
    TRAJECTORY_NAMES,
    StudyConfig,
    attribution_noises,
    noise_readings,
    same_noise,
)


def test_the_other_readings_of_the_papers_noise():
    """docs/design.md §4: '(16, 16)' as printed (16, 16, 0) at 0.1 ms, and 16 on every joint held 1 ms."""
    three = noise_readings(3)
    assert list(three) == ["sigma2_16_16_0_at_0.1ms", ATTRIBUTION_1MS]
    np.testing.assert_array_equal(three["sigma2_16_16_0_at_0.1ms"].variance, [16.0, 16.0, 0.0])
    assert three["sigma2_16_16_0_at_0.1ms"].period == 1e-4
    np.testing.assert_array_equal(three[ATTRIBUTION_1MS].variance, [16.0] * 3)
    assert three[ATTRIBUTION_1MS].period == 1e-3
    six = noise_readings(6)  # the printed pair names a three-joint arm only
    assert list(six) == [ATTRIBUTION_1MS]
    np.testing.assert_array_equal(six[ATTRIBUTION_1MS].variance, [16.0] * 6)


def test_the_attribution_judges_the_configured_noise_and_the_1ms_reading():
    configured = StudyConfig().noise(3)
    noises = attribution_noises(3, configured)
    assert list(noises) == [CONFIGURED, ATTRIBUTION_1MS]
    assert noises[CONFIGURED] is configured
    assert same_noise(noises[ATTRIBUTION_1MS], noise_readings(3)[ATTRIBUTION_1MS])
    assert not same_noise(noises[CONFIGURED], noises[ATTRIBUTION_1MS])


def test_the_default_config_is_the_papers():
    cfg = StudyConfig()
    assert cfg.mc.trials == 50 and cfg.section2_trials == (50, 2000)
    noise = cfg.noise(3)
    np.testing.assert_array_equal(noise.variance, [16.0] * 3)
    assert noise.period == 1e-4
    assert (cfg.target, cfg.velocity) == ((0.1, 0.45), (2.0, 0.0))
    # the attribution, the held task, the disturbances, the closed loop
    assert stage_count(cfg) == 7 + len(TRAJECTORY_NAMES) + 4
    assert stage_count(StudyConfig(attribution=False)) == stage_count(cfg) - 1
    assert stage_count(StudyConfig(task_section=False)) == stage_count(cfg) - 1
    assert stage_count(StudyConfig(disturbance_section=False)) == stage_count(cfg) - 1
    assert stage_count(StudyConfig(gain_section=False)) == stage_count(cfg) - 1


def test_bad_config_is_refused_naming_the_value():
    with pytest.raises(ds.InvalidInputError, match="noise_variance"):
        StudyConfig(noise_variance=(-1.0,))
    with pytest.raises(ds.InvalidInputError, match="brake trigger 'later'"):
        StudyConfig(brake_trigger="later")
    with pytest.raises(ds.InvalidInputError, match="section2_trials"):
        StudyConfig(section2_trials=(1,))
    with pytest.raises(ds.InvalidInputError, match="robust_budget"):
        StudyConfig(robust_budget=2)


def test_job_keys_tell_the_robust_plans_apart():
    noise = ds.GaussianWhiteNoise([16.0] * 3)
    key = job_key(noise, 40, ("path", "timing"), "robust")
    assert key == job_key(ds.GaussianWhiteNoise(np.full(3, 16.0)), 40, ("path", "timing"), "robust")
    assert key != job_key(ds.GaussianWhiteNoise([16.0] * 3, period=1e-3), 40, ("path", "timing"), "robust")
    assert key != job_key(noise, 60, ("path", "timing"), "robust")
    assert key != job_key(noise, 40, ("path",), "robust")
    assert key != job_key(noise, 40, ("path", "timing"), "attribution-path + timing")
