"""``HittingPlan.load`` and ``load_plan_arm`` on damaged and hostile files (issues 13, 21): every
failure a clear error."""

from __future__ import annotations

import tracemalloc
import zipfile
from pathlib import Path

import numpy as np
import pytest

import arms
from dynshape.errors import DynshapeError, InvalidInputError
from dynshape.planning import HittingPlan, load_plan_arm, plan_hit


@pytest.fixture(scope="module")
def saved(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("plan") / "shaped.npz"
    plan_hit(arms.reference(), arms.TARGET, arms.HIT_VELOCITY).save(path)
    return path


def _arrays(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def _mutated(saved: Path, tmp_path: Path, **changes) -> Path:
    a = _arrays(saved)
    for key, value in changes.items():
        if value is None:
            del a[key]
        else:
            a[key] = value
    out = tmp_path / "mutated.npz"
    np.savez(out, **a)
    return out


def test_round_trip_still_works(saved):
    plan = HittingPlan.load(saved)
    assert plan.details is not None and plan.t.shape[0] > 2


def test_empty_file(tmp_path):
    (tmp_path / "e.npz").write_bytes(b"")
    with pytest.raises(InvalidInputError, match="is empty"):
        HittingPlan.load(tmp_path / "e.npz")


def test_npy_file(tmp_path):
    np.save(tmp_path / "a.npy", np.zeros(3))
    with pytest.raises(InvalidInputError, match=r"single \.npy array"):
        HittingPlan.load(tmp_path / "a.npy")


@pytest.mark.parametrize("keep", [0.1, 0.5, 0.9, 0.999])
def test_truncated_file(saved, tmp_path, keep):
    data = saved.read_bytes()
    (tmp_path / "t.npz").write_bytes(data[: int(len(data) * keep)])
    with pytest.raises(InvalidInputError, match=r"not a plan NPZ|damaged or truncated"):
        HittingPlan.load(tmp_path / "t.npz")


def test_a_zip_that_is_not_an_npz(tmp_path):
    with zipfile.ZipFile(tmp_path / "z.npz", "w") as zf:
        zf.writestr("joint_names.npy", b"garbage")
    with pytest.raises(InvalidInputError, match="cannot read `joint_names`"):
        HittingPlan.load(tmp_path / "z.npz")


@pytest.mark.parametrize("key", ["t", "q", "tau_hold", "joint_names", "control_period", "target", "p",
                                 "via_q"])
def test_missing_key(saved, tmp_path, key):
    with pytest.raises(InvalidInputError, match=f"lacks `{key}`"):
        HittingPlan.load(_mutated(saved, tmp_path, **{key: None}))


@pytest.mark.parametrize(("key", "value"), [
    ("q", np.zeros((3, 3))), ("tau", np.zeros((5,))), ("target", np.zeros((2, 2))),
    ("peak_torque_ratio", np.zeros(7)), ("control_period", np.zeros(2)),
])
def test_wrong_shape(saved, tmp_path, key, value):
    with pytest.raises(InvalidInputError, match=f"`{key}` must have shape"):
        HittingPlan.load(_mutated(saved, tmp_path, **{key: value}))


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_values(saved, tmp_path, bad):
    q = _arrays(saved)["q"].copy()
    q[3, 1] = bad
    with pytest.raises(InvalidInputError, match="`q` holds NaN or inf"):
        HittingPlan.load(_mutated(saved, tmp_path, q=q))


def test_non_monotonic_time(saved, tmp_path):
    t = _arrays(saved)["t"].copy()
    t[[4, 5]] = t[[5, 4]]
    with pytest.raises(InvalidInputError, match="strictly increasing"):
        HittingPlan.load(_mutated(saved, tmp_path, t=t))


@pytest.mark.parametrize("period", [0.0, -1e-3])
def test_non_positive_control_period(saved, tmp_path, period):
    with pytest.raises(InvalidInputError, match="`control_period` must be > 0"):
        HittingPlan.load(_mutated(saved, tmp_path, control_period=np.array(period)))


def test_a_pickled_entry_is_refused(saved, tmp_path):
    with pytest.raises(InvalidInputError):
        HittingPlan.load(_mutated(saved, tmp_path, name=np.array([{"x": 1}], dtype=object)))


def test_an_extra_array_is_never_read(saved, tmp_path):
    """A small file padded with a big (compressible) extra array: load must not read it."""
    a = _arrays(saved)
    out = tmp_path / "padded.npz"
    np.savez_compressed(out, **a, padding=np.zeros(50_000_000))  # 400 MB unpacked, ~0.4 MB on disk
    assert out.stat().st_size < 5_000_000
    tracemalloc.start()
    try:
        HittingPlan.load(out)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 100_000_000


# -- the arm record (issue 21): a damaged record is a clear error, never a traceback -------------
@pytest.mark.parametrize("key", ["arm_given_urdf_text", "arm_name", "arm_tip_frame", "arm_task_axes",
                                 "arm_gravity", "arm_lock_names", "arm_lock_values", "arm_joint_dynamics"])
def test_a_record_missing_a_key(saved, tmp_path, key):
    with pytest.raises(InvalidInputError, match=f"lacks `{key}`"):
        HittingPlan.load(_mutated(saved, tmp_path, **{key: None}))


@pytest.mark.parametrize(("key", "value", "match"), [
    ("arm_urdf_text", np.arange(3.0), "`arm_urdf_text` must be a string"),
    ("arm_urdf_text", np.array("  "), "`arm_urdf_text` is empty"),
    ("arm_tip_frame", np.array(["a", "b"]), "`arm_tip_frame` must be a string"),
    ("arm_task_axes", np.array([0, 5]), "`arm_task_axes` must be 2 distinct axes"),
    ("arm_task_axes", np.array([1, 1]), "`arm_task_axes` must be 2 distinct axes"),
    ("arm_task_axes", np.array([0, 1, 2]), r"`arm_task_axes` must have shape \(2\)"),
    ("arm_gravity", np.zeros(2), r"`arm_gravity` must have shape \(3\)"),
    ("arm_gravity", np.array([0.0, np.nan, 0.0]), "`arm_gravity` holds NaN"),
    ("arm_gravity", np.array(["a", "b", "c"]), "`arm_gravity` must be numeric"),
    ("arm_lock_values", np.zeros(1), r"`arm_lock_values` must have shape \(0\)"),
    ("arm_joint_dynamics", np.array("maybe"), "`arm_joint_dynamics` must be one of model, refuse, ignore"),
    ("arm_name", np.array([{"x": 1}], dtype=object), "cannot read `arm_name`"),
])
def test_a_damaged_record(saved, tmp_path, key, value, match):
    with pytest.raises(InvalidInputError, match=match):
        HittingPlan.load(_mutated(saved, tmp_path, **{key: value}))
    with pytest.raises(InvalidInputError, match=match):
        load_plan_arm(_mutated(saved, tmp_path, **{key: value}))


@pytest.mark.parametrize("text", ["<robot", "not xml at all", "<robot name='r'></robot>"])
def test_a_record_whose_description_does_not_build(saved, tmp_path, text):
    """The plan still loads (its arm is only a record); building the arm is a clear error."""
    path = _mutated(saved, tmp_path, arm_given_urdf_text=np.array(text))
    assert HittingPlan.load(path).arm is not None
    with pytest.raises(DynshapeError, match="URDF"):
        load_plan_arm(path)


def test_a_recorded_tip_the_description_lacks(saved, tmp_path):
    with pytest.raises(DynshapeError, match="nowhere"):
        load_plan_arm(_mutated(saved, tmp_path, arm_tip_frame=np.array("nowhere")))
