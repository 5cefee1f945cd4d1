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


def test_the_gain_search_brackets_the_target_on_the_prediction() -> None:
    """The lowest gain scale found reaches the target, and a scale rtol below it does not (both by the
    prediction itself); open loop is refused; a target feedback cannot reach is said so."""
    import dynshape as ds
    from dynshape import paper
    from dynshape.control import Controller, stiff_gains
    from dynshape.planning.gain_search import lowest_gain_scale

    arm = ds.reference_arm()
    plan = ds.plan_hit(arm, paper.TARGET, paper.HIT_VELOCITY)
    bat = plan.bat(arm)
    noise = ds.GaussianWhiteNoise.isotropic(16.0, 3, period=1e-3)
    stiff = Controller.pd(*stiff_gains(arm))
    found = lowest_gain_scale(arm, plan, bat, noise, stiff, target=0.99, rtol=0.05)
    assert found.scale is not None and 1e-3 < found.scale < 1.0
    at = ds.predict_hit(arm, plan, bat, noise, controller=stiff.with_gain_scale(found.scale))
    below = ds.predict_hit(arm, plan, bat, noise, controller=stiff.with_gain_scale(found.scale / 1.06))
    assert at.success_probability >= 0.99 > below.success_probability
    assert found.success == pytest.approx(at.success_probability, abs=1e-12)
    with pytest.raises(ds.InvalidInputError):
        lowest_gain_scale(arm, plan, bat, noise, Controller.open_loop())
    weak = lowest_gain_scale(arm, plan, bat, noise, stiff, target=0.99, bracket=(1e-5, 1e-3))
    assert weak.scale is None and weak.success < 0.99
