"""The shaped plan end to end: what the issue asks to be shown, the NPZ/CSV files and the CLI."""

from __future__ import annotations

import json
import time

import mujoco
import numpy as np
import pytest

import arms
import dynshape as ds
from dynshape.cli import main
from dynshape.planning import HittingPlan, comparison_plan, plan_hit
from dynshape.simulation.plant import TASK_SITE, build_model

U_T = arms.HIT_VELOCITY / np.linalg.norm(arms.HIT_VELOCITY)
PLAN_ARGS = ["plan", "--target", "0.1", "0.45", "--velocity", "2", "0"]


@pytest.fixture(scope="module")
def shaped() -> HittingPlan:
    start = time.perf_counter()
    plan = plan_hit(arms.reference(), arms.TARGET, arms.HIT_VELOCITY)
    print(f"\nplan_hit on the reference arm: {time.perf_counter() - start:.3f} s "
          f"({ {k: round(v, 3) for k, v in plan.details.seconds.items()} })")
    return plan


def test_hitting_configuration_points_u_max_along_the_hit(shaped):
    arm = arms.reference()
    q_h = shaped.q[shaped.hit_index]
    dev = ds.axis_angle(ds.singular_directions(arm, q_h).u_max, U_T)
    assert np.rad2deg(dev) < 1e-3
    chosen = shaped.details.phase1.families[shaped.details.chosen]
    np.testing.assert_allclose(q_h, chosen.q, atol=1e-12)


def test_hits_the_target_at_the_asked_velocity_within_the_torque_limits(shaped):
    arm = arms.reference()
    h = shaped.hit_index
    assert shaped.t_hit == pytest.approx(shaped.t[h]) and shaped.t_hit == pytest.approx(0.39)
    assert np.linalg.norm(arm.position(shaped.q[h]) - arms.TARGET) < 1e-4
    v = arm.jacobian(shaped.q[h]) @ shaped.qd[h]
    assert np.linalg.norm(v - arms.HIT_VELOCITY) < 5e-3 * np.linalg.norm(arms.HIT_VELOCITY)
    np.testing.assert_allclose(shaped.achieved_velocity, v, atol=1e-12)
    # every control period of the swing: samples before the hit and the held torques
    limit = arm.torque_limits * (1 + 1e-12)
    assert np.all(np.abs(shaped.tau[:h]) <= limit)
    assert np.all(np.abs(shaped.tau_hold[:h]) <= limit)
    assert np.all(np.abs(shaped.tau) <= limit)  # braking saturates at the limits
    assert shaped.peak_torque_ratio.max() > 0.95  # the shortest duration uses the torque


def test_u_max_follows_the_swing_and_far_better_than_the_baseline(shaped):
    arm = arms.reference()
    base = comparison_plan(arm, "baseline", shaped)

    def angles(plan):
        h = plan.hit_index
        q, qd = plan.q[: h + 1], plan.qd[: h + 1]
        vel = np.einsum("kmn,kn->km", arm.jacobian_batch(q), qd)
        moving = np.linalg.norm(vel, axis=1) > 0.05
        u = ds.singular_directions_along(arm, q[moving]).u_max
        return np.rad2deg(ds.axis_angle(u, vel[moving]))

    a, b = angles(shaped), angles(base)
    print(f"\nu_max vs tangent along the swing: shaped mean {a.mean():.2f} deg, max "
          f"{a.max():.2f} deg, at hit {a[-1]:.1e} deg; baseline mean {b.mean():.2f} deg, "
          f"max {b.max():.2f} deg, at hit {b[-1]:.2f} deg")
    assert a.mean() < 5.0
    assert a[-1] < 0.01
    assert b.mean() > 5 * a.mean()
    stats = shaped.alignment_stats
    assert np.rad2deg(stats["mean"]) == pytest.approx(a.mean(), abs=1e-6)
    assert np.rad2deg(stats["max"]) == pytest.approx(a.max(), abs=1e-6)


def test_verify_passes_and_catches_a_tampered_plan(shaped):
    from dataclasses import replace

    arm = arms.reference()
    check = shaped.verify(arm)
    assert check.ok, str(check)
    assert {"hit_position", "hit_velocity", "torque_limits", "inverse_dynamics",
            "hit_configuration", "alignment_mean", "alignment_hit"} <= {c.name for c in check.checks}
    bad = replace(shaped, nominal=replace(shaped.nominal, tau=shaped.tau * 1.01))
    assert bad.verify(arm).failed == ("inverse_dynamics",)
    moved = replace(shaped, target=np.add(shaped.target, [2e-4, 0.0]))
    assert "hit_position" in moved.verify(arm).failed
    assert not shaped.verify(arm, alignment_mean=np.deg2rad(1.0)).ok
    with pytest.raises(ds.InvalidInputError, match="unknown tolerance"):
        shaped.verify(arm, speed=1.0)


def test_a_failed_check_names_its_value_its_limit_and_its_unit(shaped):
    from dataclasses import replace

    arm = arms.reference()
    assert shaped.verify(arm).failures() == []
    strict = shaped.verify(arm, alignment_mean=np.deg2rad(1.0))
    mean = strict["alignment_mean"].value
    assert strict.failures() == [f"alignment_mean {mean:.3g}° > 1° allowed"]
    moved = replace(shaped, target=np.add(shaped.target, [3e-4, 0.0])).verify(arm)
    assert f"hit_position {moved['hit_position'].value:.3g} m > 0.0001 m allowed" in moved.failures()
    fast = replace(shaped, hit_velocity=1.1 * shaped.hit_velocity).verify(arm)
    assert "hit_velocity 0.0909 > 0.005 allowed (relative error)" in fast.failures()
    weak = replace(shaped, nominal=replace(shaped.nominal, tau=shaped.tau * 1.01)).verify(arm)
    assert weak.failures()[0].startswith("inverse_dynamics ") and weak.failures()[0].endswith(
        " N m > 1e-08 N m allowed")
    for c in strict.checks:  # every check, failed or passed, reads the same way
        assert c.verdict.startswith(c.name + " ") and " allowed" in c.verdict


def test_npz_has_the_design_keys_and_consistent_torques(shaped, tmp_path):
    arm = arms.reference()
    path = shaped.save(tmp_path / "plan.npz")
    assert [p.name for p in tmp_path.iterdir()] == ["plan.npz"]  # no temporary file left
    with np.load(path, allow_pickle=False) as z:
        for key in ("t", "q", "qd", "qdd", "tau", "tau_hold", "t_hit", "control_period",
                    "target", "hit_velocity", "joint_names"):
            assert key in z.files
        t, q, qd, qdd, tau, hold = (z[k] for k in ("t", "q", "qd", "qdd", "tau", "tau_hold"))
        assert list(z["joint_names"]) == list(arm.joint_names)
        dt, t_hit = float(z["control_period"]), float(z["t_hit"])
    assert dt == 1e-3 and np.allclose(np.diff(t), dt) and t[0] == 0.0
    assert t[-1] > t_hit  # through the end of braking
    assert np.linalg.norm(arm.jacobian(q[-1]) @ qd[-1]) < 1e-3
    # tau is inverse dynamics of the file's own q, qd, qdd (public Arm, not the planner)
    ref = np.array([arm.inverse_dynamics(a, b, c) for a, b, c in zip(q, qd, qdd)])
    np.testing.assert_allclose(tau, ref, atol=1e-9)
    # held torque of the swing is the period average: close to the trapezoid of the samples
    h = round(t_hit / dt)
    trap = 0.5 * (tau[: h - 1] + tau[1:h])
    assert np.max(np.abs(hold[: h - 1] - trap)) < 0.02 * arm.torque_limits.max()


def test_noise_free_replay_through_mujoco_hits_the_target(shaped, tmp_path):
    arm = arms.reference()
    plan = HittingPlan.load(shaped.save(tmp_path / "plan.npz"))
    model = build_model(arm, timestep=plan.control_period, integrator="rk4")
    data = mujoco.MjData(model)
    data.qpos[:] = plan.q[0]
    data.qvel[:] = 0.0
    for k in range(plan.hit_index):
        data.ctrl[:] = plan.tau_hold[k]
        mujoco.mj_step(model, data)
    mujoco.mj_forward(model, data)
    site = model.site(TASK_SITE).id
    pos = data.site_xpos[site][list(arm.task_axes)]
    jacp = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jacp, None, site)
    vel = (jacp @ data.qvel)[list(arm.task_axes)]
    assert data.time == pytest.approx(plan.t_hit)
    assert np.linalg.norm(pos - arms.TARGET) < 1e-4
    assert np.linalg.norm(vel - arms.HIT_VELOCITY) < 5e-3 * 2.0
    # and the braking replayed open loop brings the arm nearly to rest
    for k in range(plan.hit_index, plan.t.size - 1):
        data.ctrl[:] = plan.tau_hold[k]
        mujoco.mj_step(model, data)
    assert np.max(np.abs(data.qvel)) < 0.05


def test_load_round_trips_everything(shaped, tmp_path):
    back = HittingPlan.load(shaped.save(tmp_path / "plan.npz"))
    for name in ("t", "q", "qd", "qdd", "tau", "tau_hold", "p", "u_max", "target",
                 "hit_velocity", "achieved_velocity", "peak_torque_ratio"):
        np.testing.assert_array_equal(getattr(back, name), getattr(shaped, name))
    np.testing.assert_array_equal(back.alignment, shaped.alignment)
    assert (back.name, back.joint_names, back.t_hit) == (shaped.name, shaped.joint_names, shaped.t_hit)
    d, e = back.details, shaped.details
    assert d.chosen == e.chosen and d.reference.stop_reason == e.reference.stop_reason
    np.testing.assert_array_equal(d.phase1.history.parameter, e.phase1.history.parameter)
    np.testing.assert_array_equal(d.swing.via_q, e.swing.via_q)
    np.testing.assert_allclose(d.swing.trajectory.evaluate(0.2).q, e.swing.trajectory.evaluate(0.2).q)
    assert back.verify(arms.reference()).ok


def test_csv_has_one_row_per_control_period(shaped, tmp_path):
    path = shaped.save_csv(tmp_path / "plan.csv")
    header = path.read_text().splitlines()[0].split(",")
    assert header[:2] == ["t", "q_joint1"] and header[-1] == "tau_hold_joint3"
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    assert table.shape == (shaped.t.size, 16)
    np.testing.assert_array_equal(table[:, 13:], shaped.tau_hold)


def test_output_errors(shaped, tmp_path):
    with pytest.raises(ds.OutputError, match="folder"):
        shaped.save(tmp_path)
    with pytest.raises(ds.OutputError, match="does not exist"):
        shaped.save(tmp_path / "missing" / "plan.npz")
    (tmp_path / "junk.npz").write_text("not a zip")
    with pytest.raises(ds.InvalidInputError, match="not a plan"):
        HittingPlan.load(tmp_path / "junk.npz")


@pytest.mark.parametrize(
    ("target", "velocity", "kind", "match"),
    [
        ([0.6, 0.3], [2.0, 0.0], ds.InfeasibleError, r"outside the workspace.*0\.600 m"),
        ([0.1, 0.45], [0.0, 0.0], ds.InvalidInputError, "non-zero"),
        ([0.1, 0.45], [np.nan, 0.0], ds.InvalidInputError, "finite"),
        ([0.1, 0.45], [3.0, 0.0], ds.InfeasibleError, r"about 2\.\d\d m/s would fit"),
        ([0.1], [2.0, 0.0], ds.InvalidInputError, "shape"),
    ],
)
def test_bad_requests(target, velocity, kind, match):
    with pytest.raises(kind, match=match):
        plan_hit(arms.reference(), target, velocity)


def test_bad_method_and_iteration_cap():
    from dynshape.planning import PlannerSettings

    with pytest.raises(ds.InvalidInputError, match="choose one of scan, random"):
        plan_hit(arms.reference(), arms.TARGET, arms.HIT_VELOCITY, method="genetic")
    with pytest.raises(ds.InfeasibleError, match="no configuration"):
        plan_hit(arms.reference(), arms.TARGET, arms.HIT_VELOCITY, method="random",
                 settings=PlannerSettings(max_iterations=10))


def test_random_method_plans_the_same_hit(shaped):
    other = plan_hit(arms.reference(), arms.TARGET, arms.HIT_VELOCITY, method="random", seed=3)
    q1, q2 = other.q[other.hit_index], shaped.q[shaped.hit_index]
    assert np.max(np.abs(np.rad2deg(q1 - q2))) < 1e-3
    assert other.t_hit == shaped.t_hit


def test_cli_plan_json(tmp_path, capsys):
    out = tmp_path / "plan.npz"
    assert main([*PLAN_ARGS, "--out", str(out), "--csv", str(tmp_path / "p.csv"), "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert out.is_file() and (tmp_path / "p.csv").is_file()
    assert payload["hitting_configuration_deg"] == pytest.approx([19.04, 93.12, -18.26], abs=0.01)
    assert payload["deviation_deg"] < 1e-3 and payload["duration_s"] == pytest.approx(0.39)
    assert payload["achieved_velocity"] == pytest.approx([2.0, 0.0], abs=1e-9)
    assert set(payload["peak_torque_ratio"]) == {"joint1", "joint2", "joint3"}
    assert payload["alignment_deg"]["mean"] < 5 and payload["verified"]
    assert len(payload["families"]) == 2 and sum(f["chosen"] for f in payload["families"]) == 1


def test_cli_plan_text(tmp_path, capsys):
    assert main([*PLAN_ARGS, "--out", str(tmp_path / "p.npz"), "--k", "-7"]) == 0
    text = capsys.readouterr().out
    assert "hitting configuration (19.038, 93.124, -18.259) deg" in text
    assert "checks: all passed" in text


@pytest.mark.parametrize(
    ("target", "velocity", "extra", "match"),
    [
        (["0.1", "0.45"], ["0", "0"], [], "non-zero"),
        (["2", "0"], ["2", "0"], [], "outside the workspace"),
        (["0.1", "0.45"], ["5", "0"], [], "would fit"),
        (["0.1", "0.45"], ["2", "0"], ["--k", "soft"], "--k must be"),
        (["0.1", "0.45"], ["2", "0"], ["--method", "random", "--seed", "0"], None),
    ],
)
def test_cli_errors_are_one_line_exit_2(tmp_path, capsys, target, velocity, extra, match):
    out = str(tmp_path / "p.npz") if match else "/nonexistent-dir/p.npz"
    args = ["plan", "--target", *target, "--velocity", *velocity, "--out", out, *extra]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("dynshape plan: error:")
    assert (match or "--out") in err
    assert not (tmp_path / "p.npz").exists()
