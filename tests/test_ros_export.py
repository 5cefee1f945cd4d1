"""A plan as a ROS ``trajectory_msgs/JointTrajectory`` message: layout, JSON round trip, bad files."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

import arms
import dynshape as ds
from dynshape.cli import main
from dynshape.planning import HittingPlan, RosJointTrajectory, plan_hit

#: The message definitions (ROS 2 ``trajectory_msgs``, ``std_msgs``, ``builtin_interfaces``) as
#: field -> type, written out here independently of the exporter.
TIME = {"sec": "int32", "nanosec": "uint32"}
HEADER = {"stamp": TIME, "frame_id": "string"}
POINT = {"positions": "float64[]", "velocities": "float64[]", "accelerations": "float64[]",
         "effort": "float64[]", "time_from_start": TIME}
TRAJECTORY = {"header": HEADER, "joint_names": "string[]", "points": [POINT]}


def _conforms(value, schema, where="msg"):
    """Problems of ``value`` against ``schema`` (an empty list when it conforms)."""
    if isinstance(schema, dict):
        if not isinstance(value, dict) or set(value) != set(schema):
            return [f"{where}: fields {sorted(value) if isinstance(value, dict) else value!r} "
                    f"!= {sorted(schema)}"]
        return [p for k in schema for p in _conforms(value[k], schema[k], f"{where}.{k}")]
    if isinstance(schema, list):
        return [p for i, v in enumerate(value) for p in _conforms(v, schema[0], f"{where}[{i}]")]
    checks = {
        "int32": lambda v: type(v) is int and -(2**31) <= v < 2**31,
        "uint32": lambda v: type(v) is int and 0 <= v < 2**32,
        "string": lambda v: type(v) is str,
        "string[]": lambda v: type(v) is list and all(type(x) is str for x in v),
        "float64[]": lambda v: type(v) is list and all(type(x) is float for x in v),
    }
    return [] if checks[schema](value) else [f"{where}: {value!r} is not {schema}"]


@pytest.fixture(scope="module")
def shaped() -> HittingPlan:
    return plan_hit(arms.reference(), arms.TARGET, arms.HIT_VELOCITY)


def test_the_message_has_the_ros_layout_one_point_per_control_period(shaped):
    msg = shaped.to_joint_trajectory()
    assert _conforms(msg, TRAJECTORY) == []
    assert _conforms(json.loads(json.dumps(msg)), TRAJECTORY) == []
    assert msg["joint_names"] == list(shaped.joint_names)
    assert len(msg["points"]) == shaped.t.size
    assert all(len(p[f]) == 3 for p in msg["points"] for f in ("positions", "velocities", "effort"))
    step = msg["points"][1]["time_from_start"]
    assert step == {"sec": 0, "nanosec": round(shaped.control_period * 1e9)}
    last = msg["points"][-1]["time_from_start"]
    assert last["sec"] == int(shaped.t[-1] - shaped.t[0]) and 0 <= last["nanosec"] < 10**9
    # the effort is the held torque, not the torque at the sample
    np.testing.assert_array_equal(msg["points"][5]["effort"], shaped.tau_hold[5])
    assert not np.array_equal(shaped.tau_hold[5], shaped.tau[5])


def test_json_round_trip_is_exact(shaped, tmp_path):
    path = shaped.save_ros_json(tmp_path / "plan.json")
    back = RosJointTrajectory.load(path)
    errors = {name: float(np.max(np.abs(getattr(back, name) - want)))
              for name, want in (("positions", shaped.q), ("velocities", shaped.qd),
                                 ("accelerations", shaped.qdd), ("effort", shaped.tau_hold))}
    print(f"\nJointTrajectory JSON round trip, max |error|: {errors}")
    assert max(errors.values()) <= 1e-12
    want_ns = np.rint((shaped.t - shaped.t[0]) * 1e9).astype(np.int64)
    np.testing.assert_array_equal(back.time_ns, want_ns)
    np.testing.assert_array_equal(np.diff(back.time_ns), round(shaped.control_period * 1e9))
    np.testing.assert_allclose(back.t + shaped.t[0], shaped.t, rtol=0, atol=1e-12)
    assert back.joint_names == shaped.joint_names
    assert back.to_message() == json.loads(path.read_text())


def _broken(msg, edit):
    bad = copy.deepcopy(msg)
    edit(bad)
    return bad


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda m: m.pop("points"), "`points` must be a non-empty list"),
        (lambda m: m.update(joint_names=["a", "a", "b"]), "duplicates"),
        (lambda m: m.update(extra=1), r"unknown field\(s\) extra"),
        (lambda m: m["points"][3].pop("velocities"), r"points\[3\]\.velocities.*missing"),
        (lambda m: m["points"][2]["effort"].pop(), r"points\[2\]\.effort.*has 2 values; it needs 3"),
        (lambda m: m["points"][4]["positions"].__setitem__(0, "x"), "numbers only"),
        (lambda m: m["points"][1].update(time_from_start={"sec": 0}), "integer `sec` and `nanosec`"),
        (lambda m: m["points"][1]["time_from_start"].update(nanosec=10**9), r"\[0, 999999999\]"),
        (lambda m: m["points"][1]["time_from_start"].update(nanosec=0), r"points\[1\].*increase strictly"),
        (lambda m: m["points"][1]["time_from_start"].update(sec=1.5), "must be integers"),
    ],
)
def test_bad_messages_are_refused_naming_the_field(shaped, tmp_path, edit, match):
    msg = _broken(shaped.to_joint_trajectory(), edit)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(msg))
    with pytest.raises(ds.InvalidInputError, match=match):
        RosJointTrajectory.load(path)


def test_bad_files_are_refused(shaped, tmp_path):
    with pytest.raises(ds.InvalidInputError, match="not found"):
        RosJointTrajectory.load(tmp_path / "missing.json")
    (tmp_path / "junk.json").write_text("{not json")
    with pytest.raises(ds.InvalidInputError, match="is not JSON"):
        RosJointTrajectory.load(tmp_path / "junk.json")
    text = json.dumps(shaped.to_joint_trajectory()).replace(
        str(shaped.to_joint_trajectory()["points"][7]["positions"][1]), "NaN", 1)
    (tmp_path / "nan.json").write_text(text)
    with pytest.raises(ds.InvalidInputError, match="non-finite number NaN"):
        RosJointTrajectory.load(tmp_path / "nan.json")
    (tmp_path / "list.json").write_text("[]")
    with pytest.raises(ds.InvalidInputError, match="top level must be an object"):
        RosJointTrajectory.load(tmp_path / "list.json")


def test_cli_plan_writes_the_ros_json(tmp_path, capsys):
    out = tmp_path / "plan.json"
    argv = ["plan", "--target", "0.1", "0.45", "--velocity", "2", "0", "--out", str(tmp_path / "p.npz"),
            "--ros-json", str(out)]
    assert main(argv) == 0
    back = RosJointTrajectory.load(out)
    plan = HittingPlan.load(tmp_path / "p.npz")
    np.testing.assert_array_equal(back.positions, plan.q)
    np.testing.assert_array_equal(back.effort, plan.tau_hold)
    capsys.readouterr()
    argv[-1] = str(tmp_path / "missing" / "x.json")
    assert main(argv) == 2
    assert "--ros-json" in capsys.readouterr().err
