"""The controller value (dynshape.control.Controller): its checks, its gain tables, the stated stiff gains.

The computed-torque table is checked against Pinocchio's own crba on a model built here from the URDF
(not through the Arm), the UR5's stiff gains against the effort limits read from its URDF's XML.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import arms
import dynshape as ds
from dynshape.control import (
    MAX_DELAY,
    MEASUREMENT_STREAM,
    Controller,
    as_controller,
    measurement_seed,
    stiff_gains,
)
from dynshape.noise.base import trial_generator

KP, KD = (1000.0, 300.0, 30.0), (50.0, 15.0, 1.5)


def _crba(urdf, q) -> np.ndarray:
    """M(q) from a Pinocchio model of ``urdf`` built here (upper triangle mirrored)."""
    model = pin.buildModelFromUrdf(str(urdf))
    m = pin.crba(model, model.createData(), np.asarray(q, dtype=float))
    return np.triu(m) + np.triu(m, 1).T


# -- validation ------------------------------------------------------------------------------------
@pytest.mark.parametrize(("kwargs", "message"), [
    ({"kind": "p-only"}, r"unknown controller 'p-only'; choose one of open-loop, pd, computed-torque"),
    ({"kind": "open-loop", "kp": [1.0], "kd": [1.0]}, r"open-loop controller takes no gains"),
    ({"kind": "open-loop", "delay": 2}, r"needs a feedback controller"),
    ({"kind": "open-loop", "torque_rate": [1000.0]}, r"needs a feedback controller"),
    ({"kind": "pd", "kp": [1.0, 2.0], "kd": [1.0]}, r"`kp` has 2 entries and `kd` 1"),
    ({"kind": "pd", "kp": [], "kd": []}, r"`kp` must have one entry per joint, got none"),
    ({"kind": "pd", "kp": [-1.0], "kd": [1.0]}, r"`kp` must be in \[0, 1e\+09\]"),
    ({"kind": "pd", "kp": [1.0], "kd": [np.nan]}, r"`kd`"),
    ({"kind": "pd", "kp": [1.0], "kd": [1.0], "delay": MAX_DELAY + 1}, r"delay"),
    ({"kind": "pd", "kp": [1.0], "kd": [1.0], "gain_scale": -0.5}, r"gain_scale"),
    ({"kind": "pd", "kp": [1.0], "kd": [1.0], "gain_scale": 1e7}, r"`gain_scale` must be at most 1e\+06"),
    ({"kind": "pd", "kp": [1.0], "kd": [1.0], "measurement_std": [0.1, np.nan]}, r"`measurement_std`"),
    ({"kind": "pd", "kp": [1.0], "kd": [1.0], "measurement_std": [-1.0, 0.0]}, r"`measurement_std`"),
    ({"kind": "pd", "kp": [1.0], "kd": [1.0], "resolution": 2.0}, r"`resolution` must be in \[0, 1\] rad"),
    ({"kind": "pd", "kp": [1.0, 1.0], "kd": [1.0, 1.0], "torque_rate": [1.0, 2.0, 3.0]},
     r"`torque_rate` must be one value or one per joint \(2\)"),
    ({"kind": "pd", "kp": [1.0], "kd": [1.0], "torque_rate": -5.0}, r"`torque_rate` must be in"),
])
def test_a_bad_controller_is_one_line_naming_the_value(kwargs, message):
    with pytest.raises(ds.InvalidInputError, match=message) as info:
        Controller(**kwargs)
    assert "\n" not in str(info.value)


def test_the_value_is_frozen_and_its_arrays_read_only():
    c = Controller.pd(KP, KD)
    with pytest.raises(AttributeError):
        c.kind = "open-loop"  # type: ignore[misc]
    with pytest.raises(ValueError):
        c.kp[0] = 1.0
    assert c.measurement_std.shape == (2, 3) and not c.has_measurement_noise and not c.has_rate_limit
    assert np.all(np.isposinf(c.torque_rate)) and np.all(c.resolution == 0)


def test_open_loop_is_the_default_and_fits_any_arm():
    c = Controller()
    assert c.is_open_loop and c.n is None and as_controller(None).is_open_loop
    assert c.gain_table(arms.ur5(), np.zeros((4, 6))).shape == (0, 6, 12)
    assert c.describe() == "open loop"
    with pytest.raises(ds.InvalidInputError, match=r"must be a dynshape\.Controller or None, got dict"):
        as_controller({"kind": "pd"})


def test_a_controller_for_other_joints_is_refused():
    with pytest.raises(ds.InvalidInputError, match="gains are for 3 joints, the arm has 6"):
        as_controller(Controller.pd(KP, KD), arms.ur5())
    with pytest.raises(ds.InvalidInputError, match="gains are for 3 joints, the arm has 6"):
        Controller.pd(KP, KD).gain_table(arms.ur5(), np.zeros((2, 6)))


# -- gain tables -----------------------------------------------------------------------------------
def test_pd_gain_table_is_one_row_of_the_scaled_diagonals():
    arm = arms.reference()
    c = Controller.pd(KP, KD, gain_scale=0.1)
    k = c.gain_table(arm, np.zeros((50, 3)))
    assert k.shape == (1, 3, 6)
    np.testing.assert_array_equal(k[0][:, :3], np.diag(0.1 * np.array(KP)))
    np.testing.assert_array_equal(k[0][:, 3:], np.diag(0.1 * np.array(KD)))


@pytest.mark.parametrize("arm_name", ["reference", "ur5"])
def test_computed_torque_table_is_the_inertia_times_the_gains(arm_name):
    arm = getattr(arms, arm_name)()
    rng = np.random.default_rng(3)
    lo, hi = arm.lower_limits, arm.upper_limits
    q = rng.uniform(np.maximum(lo, -3.0), np.minimum(hi, 3.0), size=(5, arm.n))
    kp, kd = rng.uniform(1, 100, arm.n), rng.uniform(0.1, 10, arm.n)
    c = Controller("computed-torque", kp, kd, gain_scale=0.5)
    table = c.gain_table(arm, q)
    assert table.shape == (5, arm.n, 2 * arm.n)
    for row, qk in zip(table, q):
        m = _crba(arm.urdf_path, qk)
        np.testing.assert_allclose(row[:, : arm.n], 0.5 * m @ np.diag(kp), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(row[:, arm.n:], 0.5 * m @ np.diag(kd), rtol=1e-12, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(kp=st.lists(st.floats(0, 1e4), min_size=3, max_size=3),
       kd=st.lists(st.floats(0, 1e3), min_size=3, max_size=3),
       s=st.floats(0, 10), t=st.floats(0, 10))
def test_the_gain_scale_multiplies_the_table(kp, kd, s, t):
    arm = arms.reference()
    base = Controller.pd(kp, kd, gain_scale=1.0).gain_table(arm, np.zeros((1, 3)))
    scaled = Controller.pd(kp, kd, gain_scale=s).with_gain_scale(t).gain_table(arm, np.zeros((1, 3)))
    np.testing.assert_allclose(scaled, t * base, rtol=1e-15, atol=0)
    # the measurement path and the limits stay as they were
    c = Controller.pd(kp, kd, delay=3, torque_rate=500.0, gain_scale=s).with_gain_scale(t)
    assert c.delay == 3 and np.all(c.torque_rate == 500.0) and c.gain_scale == t


@settings(max_examples=30, deadline=None)
@given(rate=st.floats(1e-3, 1e6), period=st.floats(1e-5, 1e-1))
def test_rate_step_is_rate_times_period(rate, period):
    c = Controller.pd(KP, KD, torque_rate=rate)
    np.testing.assert_allclose(c.rate_step(period), np.full(3, rate * period), rtol=1e-15)


def test_one_measurement_pair_or_one_resolution_covers_every_joint():
    c = Controller.pd(KP, KD, measurement_std=(1e-4, 1e-2), resolution=1e-5)
    np.testing.assert_array_equal(c.measurement_std, [[1e-4] * 3, [1e-2] * 3])
    np.testing.assert_array_equal(c.resolution, [1e-5] * 3)
    assert c.has_measurement_noise


# -- stiff gains -----------------------------------------------------------------------------------
def test_the_reference_arms_stiff_set_is_the_issues():
    kp, kd = stiff_gains(arms.reference())
    np.testing.assert_array_equal(kp, KP)
    np.testing.assert_array_equal(kd, KD)


def test_another_arms_stiff_set_is_five_effort_limits_per_radian():
    arm = arms.ur5()
    root = ET.parse(arm.urdf_path).getroot()
    effort = {j.get("name"): float(j.find("limit").get("effort")) for j in root.iter("joint")
              if j.find("limit") is not None}
    kp, kd = stiff_gains(arm)
    np.testing.assert_allclose(kp, [5.0 * effort[name] for name in arm.joint_names], rtol=1e-15)
    np.testing.assert_allclose(kd, kp / 20.0, rtol=1e-15)
    Controller.pd(kp, kd).check_arm(arm)  # a controller for this arm


def test_a_copy_of_the_reference_urdf_is_the_reference_arm(tmp_path):
    """A plan file's arm is rebuilt from the URDF text it records, wherever the package now is."""
    copy = tmp_path / "copied.urdf"
    copy.write_text(Path(arms.reference().urdf_path).read_text())
    np.testing.assert_array_equal(stiff_gains(ds.Arm(copy, "tip", task_axes=(0, 1)))[0], KP)


def test_the_vertical_reference_arm_is_the_reference_arm():
    np.testing.assert_array_equal(stiff_gains(arms.reference_vertical())[0], KP)


# -- describe, measurement streams ---------------------------------------------------------------------
def test_describe_names_every_part_that_is_set():
    assert Controller.pd(KP, KD).describe() == "PD Kp = (1000, 300, 30), Kd = (50, 15, 1.5)"
    text = Controller("computed-torque", KP, KD, gain_scale=0.01, delay=2, measurement_std=(1e-4, 2e-3),
                      resolution=1e-5, torque_rate=1000.0).describe()
    assert text.startswith("computed torque Kp = (1000, 300, 30), Kd = (50, 15, 1.5), x 0.01, "
                           "delay 2 samples")
    assert "measurement noise sq = (0.0001, 0.0001, 0.0001) rad, sqd = (0.002, 0.002, 0.002) rad/s" in text
    assert "encoder (1e-05, 1e-05, 1e-05) rad" in text
    assert text.endswith("torque rate <= (1000, 1000, 1000) N m/s")


def test_measurement_streams_are_the_trials_own_and_apart_from_the_noise():
    a = np.random.default_rng(measurement_seed(7, 3)).standard_normal(6)
    b = np.random.default_rng(measurement_seed(7, 3)).standard_normal(6)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, np.random.default_rng(measurement_seed(7, 4)).standard_normal(6))
    noise = trial_generator(7, 3).standard_normal(6)
    assert not np.allclose(a, noise)
    assert measurement_seed(7, 3).spawn_key == (3, MEASUREMENT_STREAM)
