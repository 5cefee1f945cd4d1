"""Joints beyond the reference arm's: locked, mimic, continuous, damped, limited; ambiguous frames.

Real arms of ``example-robot-data`` (Panda, Kinova j2s6s200, xArm7, Z1, UR5), Pinocchio against
MuJoCo, and the compiled engine's limit flag against MuJoCo's own limits.
"""

from __future__ import annotations

import re

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import dynshape as ds
from arms import (
    KINOVA_URDF,
    PANDA_FINGERS,
    PANDA_URDF,
    UR5_URDF,
    XARM7_URDF,
    Z1_URDF,
    example_robot_data_urdf,
    kinova,
    panda,
    reference,
    ur5,
    xarm7,
)
from dynshape.motion import sample_motion
from dynshape.simulation.mujoco_engine import MujocoEngine
from dynshape.simulation.numba_engine import NumbaEngine
from dynshape.simulation.plant import TASK_SITE, _urdf_without_geometry, build_model
from dynshape.trajectory import QuinticTrajectory
from dynshape.urdf import CONTINUOUS_RANGE, effective_urdf

ARMS = {"panda": panda, "kinova": kinova, "xarm7": xarm7}


def _inside(arm: ds.Arm, rng: np.random.Generator, margin: float = 0.05) -> np.ndarray:
    """A random configuration inside the limits (continuous joints over +-2 turns)."""
    lo = np.where(np.isinf(arm.lower_limits), -4 * np.pi, arm.lower_limits + margin)
    hi = np.where(np.isinf(arm.upper_limits), 4 * np.pi, arm.upper_limits - margin)
    return rng.uniform(lo, hi)


# -- locked joints -------------------------------------------------------------------------------
def test_panda_with_its_fingers_locked_is_a_7_joint_serial_arm():
    arm = panda()
    assert arm.n == 7 and arm.m == 3 and arm.tip_frame == "panda_hand_tcp"
    assert arm.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
    assert dict(arm.locked) == {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}  # the mimic follows
    assert arm.joint_dynamics == "ignore" and "lock=" in repr(arm) and "joint_dynamics='ignore'" in repr(arm)
    both = ds.Arm(example_robot_data_urdf(PANDA_URDF), "panda_hand_tcp", lock={**PANDA_FINGERS,
                  "panda_finger_joint2": 0.02}, joint_dynamics="ignore")
    assert both.urdf_text == arm.urdf_text
    with pytest.raises(TypeError):
        arm.locked["panda_joint1"] = 0.0  # type: ignore[index]


def test_a_lock_is_the_full_model_with_the_joint_held():
    """Kinova: lock a bounded and a continuous joint; tip pose, M, g equal the full model's, held."""
    path = example_robot_data_urdf(KINOVA_URDF)
    full = kinova()
    held = {"j2s6s200_joint_3": 1.2, "j2s6s200_joint_6": -7.5}
    arm = ds.Arm(path, "j2s6s200_end_effector", lock=held)
    assert arm.n == 4 and dict(arm.locked) == held
    free = [i for i, name in enumerate(full.joint_names) if name not in held]
    rng = np.random.default_rng(3)
    for _ in range(10):
        q = _inside(arm, rng)
        q_full = np.empty(full.n)
        q_full[free] = q
        for name, value in held.items():
            q_full[full.joint_names.index(name)] = value
        np.testing.assert_allclose(arm.position_3d(q), full.position_3d(q_full), rtol=0, atol=1e-14)
        np.testing.assert_allclose(arm.rotation(q), full.rotation(q_full), rtol=0, atol=1e-14)
        np.testing.assert_allclose(arm.mass_matrix(q), full.mass_matrix(q_full)[np.ix_(free, free)],
                                   rtol=0, atol=1e-13)
        np.testing.assert_allclose(arm.gravity_torque(q), full.gravity_torque(q_full)[free],
                                   rtol=0, atol=1e-12)


def test_the_locked_panda_is_mujocos_full_panda_with_the_fingers_held():
    """The unlocked Panda does not build (it branches): compare with MuJoCo's import of the file."""
    arm = panda()
    path = example_robot_data_urdf(PANDA_URDF)
    spec = mujoco.MjSpec.from_string(_urdf_without_geometry(path.read_text(), path))
    spec.option.gravity = arm.gravity
    mj = spec.compile()
    data = mujoco.MjData(mj)
    fingers = [mj.joint(name).qposadr[0] for name in ("panda_finger_joint1", "panda_finger_joint2")]
    arm_cols = [mj.joint(name).dofadr[0] for name in arm.joint_names]
    rng = np.random.default_rng(5)
    worst = 0.0
    for _ in range(10):
        q = _inside(arm, rng)
        data.qpos[arm_cols], data.qpos[fingers], data.qvel[:] = q, 0.02, 0.0
        mujoco.mj_forward(mj, data)
        mm = np.zeros((mj.nv, mj.nv))
        mujoco.mj_fullM(mj, data, mm)
        worst = max(worst, np.abs(data.body("panda_hand_tcp").xpos - arm.position_3d(q)).max(),
                    np.abs(mm[np.ix_(arm_cols, arm_cols)] - arm.mass_matrix(q)).max(),
                    np.abs(data.qfrc_bias[arm_cols] - arm.gravity_torque(q)).max())
    assert worst < 1e-10


def test_a_continuous_lock_may_take_any_angle():
    arm = ds.Arm(example_robot_data_urdf(KINOVA_URDF), "j2s6s200_end_effector",
                 lock={"j2s6s200_joint_1": 2 * np.pi + 0.3})
    same = ds.Arm(example_robot_data_urdf(KINOVA_URDF), "j2s6s200_end_effector",
                  lock={"j2s6s200_joint_1": 0.3})
    q = np.linspace(1.0, 2.0, arm.n)
    np.testing.assert_allclose(arm.position_3d(q), same.position_3d(q), atol=1e-14)


# -- continuous joints ---------------------------------------------------------------------------
def test_kinova_continuous_joints_are_unbounded_in_every_engine():
    arm = kinova()
    assert arm.n == 6 and arm.model.nq == arm.model.nv == 6
    assert arm.continuous == (True, False, False, True, False, True)
    cont = np.array(arm.continuous)
    assert np.all(np.isinf(arm.lower_limits[cont])) and np.all(np.isinf(arm.upper_limits[cont]))
    assert np.all(np.isfinite(arm.lower_limits[~cont])) and np.all(np.isfinite(arm.upper_limits[~cont]))
    q = np.array([20.0, 3.0, 3.0, -20.0, 3.0, 100.0])
    assert arm.within_limits(q) and not arm.within_limits(q + np.array([0, 10, 0, 0, 0, 0]))
    assert f"{CONTINUOUS_RANGE!r}" in arm.urdf_text and "continuous" not in arm.urdf_text
    mj = build_model(arm)
    limited = [bool(mj.jnt_limited[mj.joint(name).id]) for name in arm.joint_names]
    assert limited == [not c for c in arm.continuous]
    np.testing.assert_allclose(mj.jnt_range[~cont], np.c_[arm.lower_limits, arm.upper_limits][~cont])


@pytest.mark.parametrize("name", list(ARMS))
def test_pinocchio_and_mujoco_agree_on_forward_dynamics(name):
    arm = ARMS[name]()
    mj = build_model(arm)
    assert mj.nu == arm.n
    data = mujoco.MjData(mj)
    rng = np.random.default_rng(11)
    worst = 0.0
    for _ in range(20):
        q, qd = _inside(arm, rng), rng.uniform(-2, 2, arm.n)
        tau = rng.uniform(-1, 1, arm.n) * arm.torque_limits
        data.qpos[:], data.qvel[:], data.ctrl[:] = q, qd, tau
        mujoco.mj_forward(mj, data)
        assert data.nefc == 0  # no limit constraint active inside the limits
        qdd = arm.forward_dynamics(q, qd, tau)
        worst = max(worst, np.linalg.norm(data.qacc - qdd) / np.linalg.norm(qdd),
                    np.abs(data.site(TASK_SITE).xpos - arm.position_3d(q)).max())
    assert worst < 1e-9


# -- mimic joints ----------------------------------------------------------------------------------
def test_a_mimic_joint_whose_leader_moves_is_refused():
    path = example_robot_data_urdf(PANDA_URDF)
    with pytest.raises(ds.ModelError, match=r"mimic joints are not supported"
                       r".*--lock panda_finger_joint1=VALUE.*\[0, 0.04\] m"):
        ds.Arm(path, "panda_hand_tcp", joint_dynamics="ignore")
    with pytest.raises(ds.ModelError, match="'panda_finger_joint2' mimics joint 'panda_finger_joint1'"):
        ds.Arm(path, "panda_hand_tcp", lock={"panda_finger_joint2": 0.02}, joint_dynamics="ignore")
    with pytest.raises(ds.InvalidInputError, match=r"disagrees with its mimic.*= 0.02"):
        ds.Arm(path, "panda_hand_tcp", lock={"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.03},
               joint_dynamics="ignore")


def test_a_mimic_with_multiplier_and_offset_follows_its_leader(tmp_path):
    text = example_robot_data_urdf(PANDA_URDF).read_text().replace(
        '<mimic joint="panda_finger_joint1"/>',
        '<mimic joint="panda_finger_joint1" multiplier="0.5" offset="0.01"/>')
    path = tmp_path / "panda.urdf"
    path.write_text(text)
    arm = ds.Arm(path, "panda_hand_tcp", lock={"panda_finger_joint1": 0.04}, joint_dynamics="ignore")
    assert dict(arm.locked) == pytest.approx({"panda_finger_joint1": 0.04, "panda_finger_joint2": 0.03})


# -- joint damping and friction ------------------------------------------------------------------
def test_joint_damping_and_friction_are_modelled_by_default_and_refused_on_request():
    arm = ds.Arm(example_robot_data_urdf(XARM7_URDF), "link_eef")
    assert arm.joint_dynamics == "model" and "<dynamics" not in arm.urdf_text  # MuJoCo must not read them
    np.testing.assert_array_equal(arm.joint_damping, [10, 10, 5, 5, 5, 2, 2])
    np.testing.assert_array_equal(arm.joint_friction, np.ones(7))
    np.testing.assert_array_equal(arm.joint_armature, np.zeros(7))
    assert not arm.ignored_joint_dynamics and repr(arm).endswith("gravity=[0.0, 0.0, -9.81])")
    with pytest.raises(ds.ModelError, match=r"joint1, joint2 \(damping 10, friction 1\); joint3, joint4, "
                       r"joint5 \(damping 5, friction 1\); joint6, joint7 \(damping 2, friction 1\)"
                       r".*joint_dynamics='model'.*joint_dynamics='ignore'"):
        ds.Arm(example_robot_data_urdf(XARM7_URDF), "link_eef", joint_dynamics="refuse")
    ds.Arm(example_robot_data_urdf(UR5_URDF), "tool0", joint_dynamics="refuse")  # zeros: nothing to refuse


def test_ignored_joint_dynamics_are_ignored_by_every_engine():
    arm = xarm7()
    assert arm.joint_dynamics == "ignore" and "<dynamics" not in arm.urdf_text
    assert dict(arm.ignored_joint_dynamics)["joint1"] == (10.0, 1.0) and len(arm.ignored_joint_dynamics) == 7
    assert not np.any(arm.model.damping) and not np.any(arm.model.friction)
    mj = build_model(arm)
    assert not np.any(mj.dof_damping) and not np.any(mj.dof_frictionloss) and not np.any(mj.dof_armature)
    for make in (panda, kinova):
        mj = build_model(make())
        assert not np.any(mj.dof_damping) and not np.any(mj.dof_frictionloss) and not np.any(mj.dof_armature)


# -- ambiguous and misplaced frames ----------------------------------------------------------------
def test_an_ambiguous_frame_lists_its_matches():
    path = example_robot_data_urdf(Z1_URDF)
    with pytest.raises(ds.ModelError) as info:
        ds.Arm(path, "gripperStator", joint_dynamics="ignore")
    said = str(info.value)
    assert "2 frames are called 'gripperStator'" in said
    assert "FIXED_JOINT frame on joint 'joint6'" in said and "BODY frame on joint 'joint6'" in said
    assert "link06" in said  # an unambiguous frame on the same joint


def test_joints_after_the_task_frame_or_off_the_chain_are_named_with_the_lock_to_give(tmp_path):
    path = example_robot_data_urdf(Z1_URDF)
    with pytest.raises(ds.ModelError, match=r"not at the end of the chain.*--lock jointGripper=VALUE"):
        ds.Arm(path, "link06", joint_dynamics="ignore")
    arm = ds.Arm(path, "link06", joint_dynamics="ignore", lock={"jointGripper": 0.0})
    assert arm.n == 6
    branch = ('<joint name="side" type="revolute"><parent link="link1"/><child link="side_link"/>'
              '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="5" velocity="1"/></joint>'
              '<link name="side_link"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" '
              'iyy="0.1" iyz="0" izz="0.1"/></inertial></link></robot>')
    text = ds.reference_urdf_path().read_text().replace("</robot>", branch)
    (tmp_path / "b.urdf").write_text(text)
    with pytest.raises(ds.ModelError, match=r"not a serial chain.*--lock side=VALUE"):
        ds.Arm(tmp_path / "b.urdf", "tip", task_axes=(0, 1))
    assert ds.Arm(tmp_path / "b.urdf", "tip", task_axes=(0, 1), lock={"side": 0.5}).n == 3


# -- every problem at once -------------------------------------------------------------------------
def _fixes(message: str) -> dict:
    """The ``Arm`` arguments that the flags a problem report names give: each ``--lock JOINT=VALUE`` at
    the middle of the range the line gives for it, ``--joint-dynamics ignore``."""
    out: dict = {}
    for line in message.splitlines():
        names = re.findall(r"--lock (\S+)=VALUE", line)
        ranges = {name or names[0]: (float(lo) + float(hi)) / 2
                  for name, lo, hi in re.findall(r"(?:VALUE|(\S+)) in \[([^,\]]+), ([^\]]+)\]", line)}
        out.setdefault("lock", {}).update({n: ranges[n] for n in names})
        if "--joint-dynamics ignore (API: joint_dynamics='ignore')" in line:
            out["joint_dynamics"] = "ignore"
    return out


def test_the_panda_reports_its_three_problems_at_once_and_their_flags_fix_them():
    path = example_robot_data_urdf(PANDA_URDF)
    with pytest.raises(ds.ModelError) as info:
        ds.Arm(path, "panda_hand_tcp", joint_dynamics="refuse")
    said = str(info.value)
    lines = said.splitlines()
    assert not isinstance(info.value, ds.UnknownFrameError)
    assert lines[0] == (f"URDF '{path}' has 3 problems: mimic joint 'panda_finger_joint2'; damping or "
                        "friction on 9 joints; joints off the chain to 'panda_hand_tcp': "
                        "panda_finger_joint1, panda_finger_joint2")
    assert len(lines) == 4 and all(line.startswith("  - ") for line in lines[1:])
    mimic, damping, chain = lines[1:]
    assert "joint 'panda_finger_joint2' mimics joint 'panda_finger_joint1'" in mimic
    lock = "--lock panda_finger_joint1=VALUE (API: lock={'panda_finger_joint1': VALUE}), VALUE in [0, 0.04] m"
    assert lock in mimic and lock in chain
    arm_joints = ", ".join(f"panda_joint{i}" for i in range(1, 8))
    assert (f"on {arm_joints} (damping 0.003, friction 0); panda_finger_joint1, panda_finger_joint2 "
            "(damping 0.3, friction 0):" in damping)
    assert "--joint-dynamics ignore (API: joint_dynamics='ignore')" in damping
    assert "joint 'panda_finger_joint2' hangs from 'panda_joint7'" in chain
    assert "(panda_finger_joint2 follows panda_finger_joint1)" in chain
    fixes = _fixes(said)
    assert fixes == {"lock": PANDA_FINGERS, "joint_dynamics": "ignore"}
    assert ds.Arm(path, "panda_hand_tcp", **fixes).urdf_text == panda().urdf_text


def test_the_z1_and_the_xarm7_report_every_problem_and_one_problem_is_one_line():
    path = example_robot_data_urdf(Z1_URDF)
    with pytest.raises(ds.ModelError) as info:
        ds.Arm(path, "link06", joint_dynamics="refuse")
    said = str(info.value)
    assert said.splitlines()[0].endswith("has 2 problems: damping or friction on 7 joints; joints after the "
                                         "task frame 'link06': jointGripper")
    assert "--lock jointGripper=VALUE (API: lock={'jointGripper': VALUE}), VALUE in [-1.5707, 0] rad" in said
    assert ds.Arm(path, "link06", **_fixes(said)).n == 6
    with pytest.raises(ds.ModelError) as info:
        ds.Arm(example_robot_data_urdf(XARM7_URDF), "link_eef", joint_dynamics="refuse")
    assert "\n" not in str(info.value) and "problems" not in str(info.value)


_GRIPPER = ''.join(
    f'<joint name="finger{i}" type="prismatic"><parent link="link3"/><child link="finger{i}_link"/>'
    f'<axis xyz="1 0 0"/><limit lower="0" upper="0.04" effort="5" velocity="1"/>{mimic}</joint>'
    f'<link name="finger{i}_link"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" '
    'iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>'
    for i, mimic in ((1, ""), (2, '<mimic joint="finger1"/>'),
                     (3, '<mimic joint="finger2" multiplier="0.5"/>')))


def _damaged_reference() -> str:
    """The reference arm with two file errors, joint damping, and a three-finger gripper on link 3
    (finger 2 mimics finger 1, finger 3 finger 2)."""
    text = ds.reference_urdf_path().read_text()
    text = re.sub(r'(<link name="link2">.*?<mass value=)"[^"]*"', r'\1"-2"', text, count=1, flags=re.S)
    text = re.sub(r'(<joint name="joint3".*?<axis xyz=)"[^"]*"', r'\1"0 0 0"', text, count=1, flags=re.S)
    text = text.replace('<child link="link1"/>', '<child link="link1"/><dynamics damping="0.5"/>', 1)
    return text.replace("</robot>", _GRIPPER + "</robot>")


def test_a_urdf_with_many_problems_reports_them_all_with_their_fixes(tmp_path):
    path = tmp_path / "damaged.urdf"
    path.write_text(_damaged_reference())
    with pytest.raises(ds.ModelError) as info:
        ds.Arm(path, "tip", task_axes=(0, 1), joint_dynamics="refuse")
    lines = str(info.value).splitlines()
    assert lines[0] == (f"URDF '{path}' has 6 problems: link 'link2' mass; joint 'joint3' axis; mimic "
                        "joint 'finger2'; mimic joint 'finger3'; damping or friction on 1 joint; joints off "
                        "the chain to 'tip': finger1, finger2, finger3")
    assert len(lines) == 7
    mass, axis, mimic2, mimic3, damping, chain = lines[1:]
    assert "link 'link2' has mass '-2'" in mass and "<inertial>" in mass
    assert "joint 'joint3' has axis '0 0 0'" in axis and "<axis xyz=...>" in axis
    for line in (mimic2, mimic3, chain):  # finger 3 follows finger 2, which follows finger 1: lock finger 1
        assert "--lock finger1=VALUE (API: lock={'finger1': VALUE}), VALUE in [0, 0.04] m" in line
        assert "--lock finger2" not in line and "--lock finger3" not in line
    assert "on joint1 (damping 0.5, friction 0):" in damping and "--joint-dynamics ignore" in damping
    # the flags leave exactly the file's own errors
    with pytest.raises(ds.ModelError) as info:
        ds.Arm(path, "tip", task_axes=(0, 1), **_fixes("\n".join(lines)))
    assert str(info.value).splitlines()[0].endswith("has 2 problems: link 'link2' mass; joint 'joint3' axis")
    # with an unknown task frame too: the frame's line, and the chain's without a frame to measure it by
    with pytest.raises(ds.ModelError) as info:
        ds.Arm(path, "bat", task_axes=(0, 1), joint_dynamics="refuse")
    said = str(info.value)
    assert not isinstance(info.value, ds.UnknownFrameError) and "has 7 problems" in said.splitlines()[0]
    assert re.search(r"^  - unknown task frame 'bat': .*--tip FRAME \(API: tip_frame='FRAME'\); the frames "
                     r"are: .*link3.*tip", said, flags=re.M)
    assert re.search(r"^  - not a serial chain: joint 'finger2' hangs from 'joint3'.*--lock JOINT=VALUE",
                     said, flags=re.M)


def test_what_the_parser_refuses_joins_the_file_problems_and_leaves_stderr_clean(capfd):
    text = ds.reference_urdf_path().read_text().replace('effort="170"', 'effort="0"')
    broken = text.replace('<child link="link2"/>', '<child link="nolink"/>')
    with pytest.raises(ds.ModelError) as info:
        ds.Arm.from_text(broken, "tip", name="x.urdf", task_axes=(0, 1))
    lines = str(info.value).splitlines()
    assert lines[0] == "URDF 'x.urdf' has 2 problems: joint 'joint1' effort; the parser's complaint"
    assert "joint 'joint1' has effort '0'" in lines[1]
    assert "the URDF parser refuses the file" in lines[2] and "nolink" in lines[2]
    assert capfd.readouterr().err == ""


def test_effective_urdf_reports_every_problem_of_the_file_at_once():
    text = ds.reference_urdf_path().read_text()
    text = text.replace('effort="170"', 'effort="0"').replace('effort="60"', 'effort="-1"')
    text = re.sub(r'(<joint name="joint3".*?)lower="[^"]*" upper="[^"]*"', r'\1lower="1" upper="-1"', text,
                  count=1, flags=re.S)
    with pytest.raises(ds.ModelError) as info:
        effective_urdf("three.urdf", text=text)
    lines = str(info.value).splitlines()
    assert lines[0] == ("URDF 'three.urdf' has 3 problems: joint 'joint1' effort; joint 'joint2' effort; "
                        "joint 'joint3' limits")
    assert "joint 'joint1' has effort '0'" in lines[1] and "joint 'joint2' has effort '-1'" in lines[2]
    assert "lower='1', upper='-1'" in lines[3] and "lower < upper" in lines[3]


# -- hostile locks ----------------------------------------------------------------------------------
@pytest.mark.parametrize(("lock", "error", "match"), [
    ({"panda_joint8": 0.0}, ds.InvalidInputError,
     r"joint 'panda_joint8' of type 'fixed'.*movable: panda_joint1"),
    ({"elbow": 0.0}, ds.InvalidInputError, r"unknown joint 'elbow'; the movable joints are: panda_joint1"),
    ({"panda_finger_joint1": 0.05}, ds.InvalidInputError,
     r"'panda_finger_joint1' must be .* in \[0, 0.04\] m"),
    ({"panda_joint4": 0.0}, ds.InvalidInputError, r"'panda_joint4' must be .* in \[-3.0718, -0.0698\] rad"),
    ({"panda_finger_joint1": float("nan")}, ds.InvalidInputError, "finite number"),
    ({"panda_finger_joint1": float("inf")}, ds.InvalidInputError, "finite number"),
    ({"panda_finger_joint1": "half"}, ds.InvalidInputError, "must be a number"),
    ({3: 0.0}, ds.InvalidInputError, "unknown joint 3"),
    ([("panda_finger_joint1", 0.02)], ds.InvalidInputError, "`lock` must map joint names"),
])
def test_bad_locks_name_the_joint_and_the_range(lock, error, match):
    with pytest.raises(error, match=match):
        ds.Arm(example_robot_data_urdf(PANDA_URDF), "panda_hand_tcp", lock=lock, joint_dynamics="ignore")


def test_bad_joint_dynamics_and_continuous_joints_without_limits(tmp_path):
    with pytest.raises(ds.InvalidInputError, match="`joint_dynamics` must be one of model, refuse, ignore"):
        ds.Arm(ds.reference_urdf_path(), "tip", joint_dynamics="simulate")
    text = re.sub(r'type="revolute">(.*?)<limit [^>]*/>', r'type="continuous">\1',
                  ds.reference_urdf_path().read_text(), count=1, flags=re.S)
    (tmp_path / "c.urdf").write_text(text)
    with pytest.raises(ds.ModelError, match="continuous joint 'joint1' has no <limit effort"):
        ds.Arm(tmp_path / "c.urdf", "tip", task_axes=(0, 1))
    negative = example_robot_data_urdf(XARM7_URDF).read_text().replace('damping="10"', 'damping="-1"', 1)
    (tmp_path / "x.urdf").write_text(negative)
    with pytest.raises(ds.ModelError, match="numbers >= 0"):
        ds.Arm(tmp_path / "x.urdf", "link_eef", joint_dynamics="ignore")


def test_the_effective_urdf_of_a_plain_arm_builds_the_same_model():
    path = ds.reference_urdf_path()
    eff = effective_urdf(path)
    assert eff.locked == {} and eff.continuous == () and eff.ignored == {}
    mine, theirs = pin.buildModelFromXML(eff.text), pin.buildModelFromUrdf(str(path))
    q = np.array([0.3, -0.2, 1.1])
    assert np.array_equal(pin.crba(mine, mine.createData(), q), pin.crba(theirs, theirs.createData(), q))
    assert list(mine.names) == list(theirs.names)


# -- the joint-limit flag ----------------------------------------------------------------------------
def _at_rest(arm: ds.Arm, q0: np.ndarray, duration: float = 0.3):
    return sample_motion(arm, QuinticTrajectory.from_boundary(q0, q0, duration))


def _pushes(arm: ds.Arm, nominal, joint: int, torques: list[float], steps_per_period: int = 1) -> np.ndarray:
    """Noise (B, S, n): a constant torque [N m] on ``joint`` per trial."""
    w = np.zeros((len(torques), nominal.n_steps * steps_per_period, arm.n))
    w[:, :, joint] = np.asarray(torques)[:, None]
    return w


@pytest.mark.parametrize("name", ["reference", "ur5"])
def test_a_limit_crossing_is_flagged_for_exactly_the_trials_mujoco_stops(name):
    """Drive a joint into its limit with constant torques: both engines flag the same trials."""
    if name == "reference":
        arm, joint = reference(), 2
        q0 = np.deg2rad([60.0, 60.0, 140.0])  # joint 3 at 140 deg, its limit at 160 deg
        torques = [0.0, 1.0, -1.0, 3.0, 6.0, -6.0]
    else:
        arm, joint = ur5(), 5
        q0 = np.array([0.2, -1.2, 1.0, -1.0, 0.5, np.pi - 0.4])  # the wrist 0.4 rad below its limit (pi)
        torques = [0.0, 0.5, -0.5, 2.0, 5.0]
    nominal = _at_rest(arm, q0)
    noise = _pushes(arm, nominal, joint, torques)
    fast = NumbaEngine(arm).rollout(nominal, noise)
    plant = MujocoEngine(arm, threads=1).rollout(nominal, noise)
    upper, lower = arm.upper_limits[joint], arm.lower_limits[joint]
    beyond = (fast.q[:, :, joint] > upper) | (fast.q[:, :, joint] < lower)
    assert fast.limit_crossed.dtype == np.bool_ and fast.limit_crossed.shape == (len(torques),)
    np.testing.assert_array_equal(fast.limit_crossed, plant.limit_crossed)
    np.testing.assert_array_equal(fast.limit_crossed, beyond.any(axis=1))
    assert 0 < fast.limit_crossed.sum() < len(torques)
    # MuJoCo held the flagged trials near the limit; the compiled engine went on through it
    hit = np.flatnonzero(fast.limit_crossed)
    assert np.all(np.abs(plant.q[hit, -1, joint] - np.clip(plant.q[hit, -1, joint], lower, upper)) < 0.05)
    assert np.all(np.abs(fast.q[hit, -1, joint] - np.clip(fast.q[hit, -1, joint], lower, upper)) > 0.05)
    # the trials that stayed inside agree between the engines
    free = np.flatnonzero(~fast.limit_crossed)
    np.testing.assert_allclose(fast.q[free], plant.q[free], rtol=0, atol=1e-8)


def test_the_limit_flag_counts_braked_steps_and_reaches_the_ensemble():
    arm = reference()
    q0 = np.deg2rad([60.0, 60.0, 140.0])
    nominal = _at_rest(arm, q0)
    noise = _pushes(arm, nominal, 2, [6.0, 6.0, 0.5])
    brake = ds.Brake.for_arm(arm)
    # trial 0 brakes at once (the damper holds the joint off its limit), trial 1 late, trial 2 never crosses
    times = np.array([0.0, 0.25, 0.1])
    fast = NumbaEngine(arm).rollout(nominal, noise, brake=brake, brake_times=times)
    plant = MujocoEngine(arm, threads=1).rollout(nominal, noise, brake=brake, brake_times=times)
    np.testing.assert_array_equal(fast.limit_crossed, plant.limit_crossed)
    np.testing.assert_array_equal(fast.limit_crossed, [False, True, False])
    ens = ds.monte_carlo(arm, nominal, None, trials=2, engine="numba")
    assert ens.limit_crossed is not None and not ens.limit_crossed.any()


def test_a_continuous_joint_never_crosses_a_limit():
    arm = kinova()
    q0 = np.array([10.0, 3.0, 3.0, -10.0, 3.0, 10.0])  # the continuous joints beyond +-1.5 turns
    nominal = _at_rest(arm, q0, duration=0.3)
    noise = _pushes(arm, nominal, 5, [0.0, 0.02, -0.02])  # turns the light last joint further
    fast = NumbaEngine(arm).rollout(nominal, noise)
    plant = MujocoEngine(arm, threads=1).rollout(nominal, noise)
    assert fast.q[1, -1, 5] > 11.0 and fast.q[2, -1, 5] < 9.0
    assert not fast.limit_crossed.any() and not plant.limit_crossed.any()
    np.testing.assert_allclose(fast.q, plant.q, rtol=0, atol=1e-8)
