"""Reproduce's "real disturbances" section on a reduced scale: its readings, its cells, its report."""

from __future__ import annotations

import numpy as np
import pytest

from dynshape.experiments.disturbance_section import (
    DISTURBANCE_PLANS,
    HARD_K,
    disturbance_readings,
    disturbances,
    matched_k,
)
from dynshape.model import reference_arm
from dynshape.planning import plan_hit
from dynshape.planning.comparison import comparison_plan
from dynshape.planning.settings import DEFAULT_SETTINGS
from dynshape.report.disturbance_tables import disturbance_figure, disturbance_lines

ARM = reference_arm()


@pytest.fixture(scope="module")
def shaped():
    return plan_hit(ARM, (0.1, 0.45), (2.0, 0.0))


@pytest.fixture(scope="module")
def section(shaped):
    return disturbances(ARM, shaped, comparison_plan(ARM, "hit-config-only", shaped), trials=40, seed=3,
                        budget=12, settings=DEFAULT_SETTINGS, workers=1)


def test_the_matched_k_gives_the_paper_plan_the_default_readings_mean_variance(shaped):
    k = matched_k(shaped)
    tau = shaped.nominal.tau_hold[: shaped.hit_index]
    assert k**2 * np.mean(tau**2) == pytest.approx(16.0, rel=1e-12)
    readings = {r.label: r for r in disturbance_readings(ARM, shaped)}
    assert readings["per-motor"].noise.variance == pytest.approx((4 / 60 * ARM.torque_limits) ** 2)
    assert np.allclose(readings["signal-dependent, k = 1.23"].noise.k, HARD_K)
    assert readings["model error ±10 %"].model_error is not None
    assert set(DISTURBANCE_PLANS.values()) <= set(readings)


def test_every_plan_is_judged_under_every_reading_on_the_same_draws(section):
    names = ("shaped", "hit-config-only", *DISTURBANCE_PLANS)
    assert len(section.cells) == len(names) * len(section.readings)
    for reading in section.readings:
        for name in names:
            cell = section.cell(name, reading.label)
            if cell.reason:
                assert name in DISTURBANCE_PLANS
                continue
            assert cell.simulated["trials"] == 40
            assert 0.0 <= cell.simulated["success"] <= cell.simulated["contact"] <= 1.0
            assert 0.0 <= cell.predicted["p_success"] <= cell.predicted["p_contact"] <= 1.0
    # the paper's plan hits under its own noise as the study says (48/50 at the default reading)
    assert section.cell("shaped", "additive").simulated["contact"] >= 0.85


def test_the_task_plans_search_the_window_and_the_report_shows_it(section):
    for name, curve in section.curves.items():
        assert curve.shape[1] == 2 and np.all((curve[:, 0] >= 0.1 - 1e-9) & (curve[:, 0] <= 0.7 + 1e-9))
        assert 0.1 - 1e-9 <= section.plans[name].swing_duration <= 0.7 + 1e-9
    text = "\n".join(disturbance_lines(section))
    assert "## Real disturbances" in text and "per-motor" in text and "model error" in text
    assert text.count("| paper plan (shaped) |") == 1
    fig = disturbance_figure(section)
    assert fig.axes and fig.axes[0].get_xlabel() == "swing duration [ms]"
    summary = section.summary()
    assert len(summary["cells"]) == len(section.cells) and summary["window_s"] == [0.1, 0.7]
