"""The closed-loop section's derived scales (experiments/gain_section.py): the grid's first scale at the
target and the interpolated scale where shaping's advantage vanishes, against hand-computed values."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from dynshape.experiments.gain_section import GAIN_SCALES, advantage_scale, grid_scale


def test_grid_scale_is_the_first_reaching_the_target() -> None:
    assert grid_scale(GAIN_SCALES, [0.5, 0.8, 0.991, 0.999, 1.0]) == 0.01
    assert grid_scale(GAIN_SCALES, [0.995, 0.8, 0.9, 0.999, 1.0]) == 0.0
    assert grid_scale(GAIN_SCALES, [0.5, 0.6, 0.7, 0.8, 0.9]) is None


def test_advantage_scale_interpolates_in_log_scale() -> None:
    # 10 pp at s = 0.01 and 0 pp at s = 0.1: 2 pp is 80 % of the way, 10^(-2 + 0.8)
    adv = [40.0, 30.0, 10.0, 0.0, 0.0]
    assert advantage_scale(GAIN_SCALES, adv) == pytest.approx(10 ** -1.2, rel=1e-12)
    # already below at the first scale; never below
    assert advantage_scale(GAIN_SCALES, [1.0, 0, 0, 0, 0]) == 0.0
    assert advantage_scale(GAIN_SCALES, [40.0, 30, 20, 10, 5]) is None
    # between 0 and 0.001: the zero counts two decades under 0.001 (1e-5)
    assert advantage_scale(GAIN_SCALES, [4.0, 0.0, 0, 0, 0]) == pytest.approx(10 ** -4.0, rel=1e-12)


@given(st.lists(st.floats(0.0, 100.0), min_size=5, max_size=5))
def test_advantage_scale_lies_in_its_bracket(adv: list[float]) -> None:
    got = advantage_scale(GAIN_SCALES, adv)
    below = [i for i, v in enumerate(adv) if v < 2.0]
    if not below:
        assert got is None
        return
    i = below[0]
    if i == 0:
        assert got == 0.0
    else:
        lo = GAIN_SCALES[i - 1] if GAIN_SCALES[i - 1] > 0 else GAIN_SCALES[i] / 100
        assert lo * (1 - 1e-12) <= got <= GAIN_SCALES[i] * (1 + 1e-12)
        assert np.isfinite(got)
