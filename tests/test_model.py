"""The model layer against the paper's numbers, finite differences and MuJoCo."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import dynshape as ds
from arms import ALL_ARMS, QF_DEG, TARGET, reference, reference_vertical, ur5
from dynshape.simulation.plant import TASK_SITE, build_model

STATE = arrays(np.float64, 6 * 3, elements=st.floats(-1.0, 1.0))
ARM_NAMES = list(ALL_ARMS)


def _state(arm: ds.Arm, raw: np.ndarray):
    """Map a raw vector in [-1, 1] to a state (q, qd, qdd) of ``arm`` inside its limits."""
    n = arm.n
    raw = np.resize(raw, 3 * n)
    lo, hi = np.maximum(arm.lower_limits, -np.pi), np.minimum(arm.upper_limits, np.pi)
    q = lo + (raw[:n] + 1) / 2 * (hi - lo)
    return q, 3 * raw[n : 2 * n], 20 * raw[2 * n :]


def test_reference_arm_matches_the_paper():
    arm = reference()
    assert arm.n == 3 and arm.m == 2 and not arm.has_gravity
    np.testing.assert_allclose(arm.mass_matrix_diagonal_maxima(), [1.880, 0.200, 0.024], atol=5e-4)
    assert np.linalg.norm(arm.position(np.deg2rad(QF_DEG)) - TARGET) < 1e-4
    np.testing.assert_allclose(arm.torque_limits, [170, 60, 6.3])
    np.testing.assert_allclose(np.rad2deg(arm.upper_limits), [180, 160, 160])


@pytest.mark.parametrize("name", ARM_NAMES)
@settings(max_examples=25, deadline=None)
@given(raw=STATE)
def test_mass_matrix_is_symmetric_positive_definite(name, raw):
    arm = ALL_ARMS[name]()
    q, _, _ = _state(arm, raw)
    mm = arm.mass_matrix(q)
    np.testing.assert_array_equal(mm, mm.T)
    assert np.linalg.eigvalsh(mm).min() > 0


@pytest.mark.parametrize("name", ARM_NAMES)
@settings(max_examples=25, deadline=None)
@given(raw=STATE)
def test_forward_dynamics_inverts_inverse_dynamics(name, raw):
    arm = ALL_ARMS[name]()
    q, qd, qdd = _state(arm, raw)
    tau = arm.inverse_dynamics(q, qd, qdd)
    np.testing.assert_allclose(arm.forward_dynamics(q, qd, tau), qdd, atol=1e-8 * (1 + np.abs(qdd).max()))
    # and the pieces add up: tau = M qdd + h + g
    np.testing.assert_allclose(
        arm.mass_matrix(q) @ qdd + arm.coriolis(q, qd) + arm.gravity_torque(q), tau, atol=1e-9
    )


def _central_difference(f, x: np.ndarray, h: float = 1e-6) -> np.ndarray:
    cols = []
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = h
        cols.append((f(x + e) - f(x - e)) / (2 * h))
    return np.column_stack(cols)


@pytest.mark.parametrize("name", ARM_NAMES)
@settings(max_examples=25, deadline=None)
@given(raw=STATE)
def test_jacobian_equals_finite_differences(name, raw):
    arm = ALL_ARMS[name]()
    q, _, _ = _state(arm, raw)
    np.testing.assert_allclose(arm.jacobian(q), _central_difference(arm.position, q), atol=1e-8)


@pytest.mark.parametrize("name", ["reference_vertical", "ur5"])
@settings(max_examples=25, deadline=None)
@given(raw=STATE)
def test_gravity_derivative_equals_finite_differences(name, raw):
    arm = ALL_ARMS[name]()
    assert arm.has_gravity
    q, _, _ = _state(arm, raw)
    fd = _central_difference(arm.gravity_torque, q)
    np.testing.assert_allclose(arm.gravity_derivative(q), fd, atol=1e-6)


@pytest.mark.parametrize("name", ["reference_vertical", "ur5"])
def test_gravity_derivative_is_not_trivially_zero(name):
    arm = ALL_ARMS[name]()
    q = np.linspace(0.3, 0.9, arm.n)
    assert np.abs(arm.gravity_derivative(q)).max() > 0.1


def test_horizontal_arm_has_no_gravity_terms():
    arm = reference()
    q = np.deg2rad(QF_DEG)
    assert np.all(arm.gravity_torque(q) == 0) and np.all(arm.gravity_derivative(q) == 0)


@pytest.mark.parametrize("name", ARM_NAMES)
def test_pinocchio_agrees_with_mujoco(name):
    arm = ALL_ARMS[name]()
    mj = build_model(arm)
    data = mujoco.MjData(mj)
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(20):
        q, qd, _ = _state(arm, rng.uniform(-1, 1, 3 * arm.n))
        data.qpos[:], data.qvel[:] = q, qd
        mujoco.mj_forward(mj, data)
        mm = np.zeros((arm.n, arm.n))
        mujoco.mj_fullM(mj, data, mm)
        bias = arm.coriolis(q, qd) + arm.gravity_torque(q)
        worst = max(
            worst,
            np.abs(mm - arm.mass_matrix(q)).max(),
            np.abs(data.qfrc_bias - bias).max(),
            np.abs(data.site(TASK_SITE).xpos - arm.position_3d(q)).max(),
        )
    assert worst < 1e-10


def test_third_party_urdf_loads_with_a_3d_task():
    arm = ur5()
    assert arm.n == 6 and arm.m == 3 and arm.has_gravity
    assert arm.joint_names[0] == "shoulder_pan_joint"
    assert arm.jacobian(np.zeros(6)).shape == (3, 6)


def test_batches_match_single_calls():
    arm = reference()
    qs = np.random.default_rng(0).uniform(-1, 1, (5, 3))
    np.testing.assert_array_equal(arm.position_batch(qs)[3], arm.position(qs[3]))
    np.testing.assert_array_equal(arm.jacobian_batch(qs)[2], arm.jacobian(qs[2]))


def test_clone_has_its_own_data():
    arm = reference()
    other = arm.clone()
    assert other.model is arm.model and other._data is not arm._data
    q = np.array([0.3, 0.2, 0.1])
    np.testing.assert_array_equal(other.position(q), arm.position(q))


# -- bad input ---------------------------------------------------------------------------------
def test_missing_urdf(tmp_path):
    with pytest.raises(ds.ModelError, match="not found"):
        ds.Arm(tmp_path / "nope.urdf", "tip")


def test_malformed_urdf(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'><joint></robot")
    with pytest.raises(ds.ModelError, match="malformed URDF") as info:
        ds.Arm(bad, "tip")
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize(("parent", "child", "match"), [
    ("base", "link2", r"link 'link2' is the child of 2 joints \('joint2', 'extra'\)"),  # a closed chain
    ("tip", "base", r"the joints form a loop \(.*base -> tip.*\)"),  # no root link
])
def test_a_urdf_that_is_no_tree_is_refused_before_any_parser_sees_it(parent, child, match):
    """A link with two parent joints, or a loop of joints, is one clear line (issue 26: a kinematic
    cycle crashed the parser), from the check of the joints' tree, not from the parser."""
    text = ds.reference_urdf_path().read_text().replace("</robot>", f"""
  <joint name="extra" type="revolute">
    <parent link="{parent}"/>
    <child link="{child}"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/>
  </joint>
</robot>""")
    with pytest.raises(ds.ModelError, match=match) as info:
        ds.Arm.from_text(text, "tip")
    assert "parser" not in str(info.value) and "\n" not in str(info.value)


def test_unknown_frame_lists_frames():
    with pytest.raises(ds.UnknownFrameError, match=r"frames are: .*link3.*tip") as info:
        ds.Arm(ds.reference_urdf_path(), "bat")
    assert isinstance(info.value, KeyError) and isinstance(info.value, ds.ModelError)


@pytest.mark.parametrize(
    ("q", "match"),
    [
        ([0.1, 0.2], r"needs 3 values, one per joint \(joint1, joint2, joint3\)"),
        ([[0.1, 0.2, 0.3]], r"shape \(3\)"),
        ([0.1, np.nan, 0.2], "finite"),
        ([0.1, np.inf, 0.2], "finite"),
        (["a", "b", "c"], "numeric"),
    ],
)
def test_bad_configuration(q, match):
    with pytest.raises(ds.InvalidInputError, match=match):
        reference().position(q)


def test_bad_task_axes():
    with pytest.raises(ds.InvalidInputError, match="task_axes"):
        ds.Arm(ds.reference_urdf_path(), "tip", task_axes=(0, 0))


def test_vertical_variant_only_changes_gravity():
    q = np.array([0.4, -0.3, 0.2])
    np.testing.assert_array_equal(reference().mass_matrix(q), reference_vertical().mass_matrix(q))
    assert reference_vertical().gravity_torque(q)[0] != 0


@pytest.mark.parametrize("name", sorted(ALL_ARMS))
def test_spec_builds_the_same_arm_again(name):
    arm = ALL_ARMS[name]()
    again = arm.spec.build()
    rng = np.random.default_rng(3)
    lo, hi = np.maximum(arm.lower_limits, -3.0), np.minimum(arm.upper_limits, 3.0)
    q, qd = rng.uniform(lo, hi), rng.normal(size=arm.n)
    assert again.urdf_text == arm.urdf_text
    assert (again.tip_frame, again.task_axes) == (arm.tip_frame, arm.task_axes)
    assert again.continuous == arm.continuous
    assert dict(again.locked) == dict(arm.locked) and np.array_equal(again.gravity, arm.gravity)
    assert np.array_equal(again.inverse_dynamics(q, qd, qd), arm.inverse_dynamics(q, qd, qd))
    assert np.array_equal(again.position(q), arm.position(q))


def test_from_text_names_its_source_in_errors():
    text = ds.reference_urdf_path().read_text()
    with pytest.raises(ds.UnknownFrameError, match=r"from plan\.npz"):
        ds.Arm.from_text(text, "no_such_frame", name="reference_arm.urdf (from plan.npz)")
    with pytest.raises(ds.ModelError, match="malformed URDF 'broken'"):
        ds.Arm.from_text(text[: len(text) // 2], "tip", name="broken")
