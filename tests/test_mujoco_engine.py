"""Monte Carlo through the MuJoCo plant: tracking, replayable seeds, applied noise, braking."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import dynshape as ds
from arms import QF_DEG, reference
from dynshape.motion import sample_motion
from dynshape.noise import GaussianWhiteNoise
from dynshape.planning.comparison import fig3_trajectory
from dynshape.simulation import Brake, make_engine, monte_carlo
from dynshape.simulation.mujoco_engine import MujocoEngine

NOISE = GaussianWhiteNoise([4.0, 4.0, 4.0])


@functools.cache
def fig3():
    return sample_motion(reference(), fig3_trajectory())


@functools.cache
def engine(timestep=1e-3, threads=2):
    return MujocoEngine(reference(), timestep=timestep, threads=threads)


def test_noise_free_replay_tracks_the_fig3_motion():
    arm, nom = reference(), fig3()
    coarse = monte_carlo(arm, nom, None, trials=1, engine=engine())
    fine = monte_carlo(arm, nom, None, trials=1, engine=engine(5e-4))
    assert np.linalg.norm(coarse.errors(), axis=-1).max() < 1e-4
    assert np.linalg.norm(fine.errors(), axis=-1).max() < 1e-4
    assert np.abs(coarse.position - fine.position).max() < 1e-6
    np.testing.assert_allclose(coarse.q[0, -1], np.deg2rad(QF_DEG), atol=1e-4)
    # recorded positions are the forward kinematics of the recorded joint states
    np.testing.assert_allclose(coarse.position[0], arm.position_batch(coarse.q[0]), atol=1e-12)
    euler = monte_carlo(arm, nom, None, trials=1, engine=MujocoEngine(arm, integrator="euler"))
    assert np.linalg.norm(euler.errors(), axis=-1).max() < 5e-3


def test_same_seed_same_ensemble_and_one_trial_replays_alone():
    arm, nom = reference(), fig3()
    a = monte_carlo(arm, nom, NOISE, trials=12, seed=3, engine=engine())
    b = monte_carlo(arm, nom, NOISE, trials=12, seed=3, engine=engine(threads=1))
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.position, b.position)
    one = monte_carlo(arm, nom, NOISE, trials=1, seed=3, first_trial=7, engine=engine())
    np.testing.assert_array_equal(one.q[0], a.q[7])
    np.testing.assert_array_equal(one.position[0], a.position[7])
    assert one.trial_ids.tolist() == [7]
    assert one.trial_seed(0).spawn_key == a.trial_seed(7).spawn_key == (7,)
    other = monte_carlo(arm, nom, NOISE, trials=12, seed=4, engine=engine())
    assert not np.allclose(other.position[:, -1], a.position[:, -1])


def _applied_noise(ens):
    p = round(ens.nominal.control_period / ens.timestep)
    return ens.torque - np.repeat(ens.nominal.tau_hold[:-1], p, axis=0)[None]


def test_applied_noise_has_the_period_averaged_variance():
    ens = monte_carlo(reference(), fig3(), NOISE, trials=200, seed=1, engine=engine())
    w = _applied_noise(ens)  # read back from the plant's torque sensors
    np.testing.assert_allclose(w.reshape(-1, 3).var(axis=0), 4.0 * 1e-4 / 1e-3, rtol=0.03)
    np.testing.assert_allclose(w.mean(axis=(0, 1)), 0.0, atol=0.01)
    lag1 = np.mean(w[:, 1:] * w[:, :-1]) / np.mean(w * w)
    assert abs(lag1) < 0.01


def test_applied_noise_is_held_over_its_sample_period():
    noise = GaussianWhiteNoise([4.0, 1.0, 9.0], period=1e-4)
    ens = monte_carlo(reference(), fig3(), noise, trials=4, engine=engine(5e-5))
    w = _applied_noise(ens).reshape(4, -1, 2, 3)  # two 50 us plant steps per sample
    np.testing.assert_allclose(w[:, :, 0], w[:, :, 1], atol=1e-9)
    np.testing.assert_allclose(w[:, :, 0].reshape(-1, 3).var(axis=0), [4.0, 1.0, 9.0], rtol=0.05)
    assert abs(np.corrcoef(w[:, :-1, 1, 0].ravel(), w[:, 1:, 0, 0].ravel())[0, 1]) < 0.03


def test_ensemble_statistics_match_numpy():
    arm, nom = reference(), fig3()
    ens = monte_carlo(arm, nom, NOISE, trials=30, engine=engine())
    k = ens.sample_index(0.18)
    assert k == 180 and ens.t[k] == pytest.approx(0.18)
    err = ens.position[:, k] - ens.nominal_position[k]
    np.testing.assert_allclose(ens.errors_at(0.18), err)
    np.testing.assert_allclose(ens.covariance(0.18), np.cov(err.T))
    np.testing.assert_allclose(ens.mean(0.18), ens.position[:, k].mean(axis=0))
    axis = ens.principal_axis(0.18)
    d = np.array([1.0, 2.0])
    along, across = ens.components(0.18, d)
    np.testing.assert_allclose(along[:, None] * d / np.linalg.norm(d) + across, err, atol=1e-15)
    np.testing.assert_allclose(across @ d, 0.0, atol=1e-15)
    var = ens.std_along(0.18, axis) ** 2 + ens.std_across(0.18, axis) ** 2
    assert var == pytest.approx(np.trace(np.cov(err.T)))
    assert ens.std_along(0.18, axis) == pytest.approx(np.sqrt(np.linalg.eigvalsh(np.cov(err.T))[-1]))
    assert ens.axis_angle(0.18, -axis) == pytest.approx(0.0, abs=1e-7)
    with pytest.raises(ds.InvalidInputError, match="not a recorded sample"):
        ens.sample_index(0.1805)
    with pytest.raises(ValueError):
        ens.q[0, 0, 0] = 1.0


def _braked_reference(arm, brake, q0, qd0, noise, dt, t_span):
    """Braking integrated independently: Pinocchio ABA in scipy's stiff Radau solver."""

    def rhs(t, x):
        k = min(int((t - t_span[0]) / dt), len(noise) - 1)
        qd = x[arm.n :]
        tau = -np.clip(brake.damping * qd, -brake.torque_limits, brake.torque_limits) + noise[k]
        return np.r_[qd, arm.forward_dynamics(x[: arm.n], qd, tau)]

    x = np.r_[q0, qd0]
    out = [x]
    for k in range(len(noise)):  # restart at each held-noise step: the torque jumps there
        sol = solve_ivp(rhs, (t_span[0] + k * dt, t_span[0] + (k + 1) * dt), x, method="Radau",
                        rtol=1e-10, atol=1e-12)
        x = sol.y[:, -1]
        out.append(x)
    return np.array(out)


def test_braking_matches_an_independent_stiff_integration():
    arm, nom = reference(), fig3()
    brake = Brake.for_arm(arm)
    assert brake.substeps(1e-3) >= 17  # lambda_max ~ 1.7e4 1/s
    times = np.array([0.15, 0.2, np.inf])
    free = monte_carlo(arm, nom, NOISE, trials=3, seed=2, engine=engine())
    braked = monte_carlo(arm, nom, NOISE, trials=3, seed=2, engine=engine(), brake=brake,
                         brake_times=times)
    np.testing.assert_array_equal(braked.q[:, :151], free.q[:, :151])  # nothing changes before
    np.testing.assert_array_equal(braked.q[2], free.q[2])  # never triggered
    np.testing.assert_array_equal(braked.brake_times, times)
    w = _applied_noise(free)
    kb, stop = 150, 170
    ref = _braked_reference(arm, brake, free.q[0, kb], free.qd[0, kb], w[0, kb:stop], 1e-3, (0.15, 0.17))
    np.testing.assert_allclose(braked.q[0, kb : stop + 1], ref[:, :3], atol=1e-7)
    np.testing.assert_allclose(braked.qd[0, kb : stop + 1], ref[:, 3:], atol=1e-4)
    # the damper saturates at the limits when the trigger fires, then holds the arm nearly still
    sat = braked.torque[0, kb] - w[0, kb]
    np.testing.assert_allclose(np.abs(sat), arm.torque_limits, rtol=1e-12)
    tip_speed = np.linalg.norm(np.diff(braked.position[:2, -20:], axis=1), axis=-1) / 1e-3
    assert tip_speed.max() < 0.01
    finer = monte_carlo(arm, nom, NOISE, trials=3, seed=2, engine=engine(), brake_times=times,
                        brake=Brake(brake.damping, brake.torque_limits, brake.max_timestep / 2))
    assert np.abs(finer.q - braked.q).max() < 1e-7


def test_engine_defaults_are_the_documented_ones():
    from dynshape.cpus import available_threads
    from dynshape.simulation.engines import DEFAULT_ENGINE

    plant = make_engine("mujoco", reference())
    assert plant.name == "mujoco" and plant.timestep == 1e-3
    assert plant.threads == available_threads()  # the plant uses every core this process may run on
    fast = make_engine(DEFAULT_ENGINE, reference())
    assert fast.name == "numba" and fast.threads == 1  # the compiled engine: one thread


def test_bad_inputs_fail_before_simulating():
    arm, nom = reference(), fig3()
    eng = engine()
    w = np.zeros((2, nom.n_steps, arm.n))
    with pytest.raises(ds.InvalidInputError, match="trials"):
        monte_carlo(arm, nom, NOISE, trials=0, engine=eng)
    with pytest.raises(ds.InvalidInputError, match=r"noise.*shape"):
        eng.rollout(nom, w[:, :-1])
    with pytest.raises(ds.InvalidInputError, match="at least one trial"):
        eng.rollout(nom, w[:0])
    with pytest.raises(ds.InvalidInputError, match="noise"):
        monte_carlo(arm, nom, GaussianWhiteNoise([4.0, 4.0]), engine=eng)
    with pytest.raises(ds.InvalidInputError, match="SampledMotion"):
        eng.rollout(nom.tau_hold, w)  # type: ignore[arg-type]
    with pytest.raises(ds.InvalidInputError, match="must divide the control period"):
        monte_carlo(arm, nom, None, trials=1, engine=MujocoEngine(arm, timestep=3e-4, threads=1))
    with pytest.raises(ds.InvalidInputError, match="needs a `brake`"):
        eng.rollout(nom, w, brake_times=[0.1, 0.2])
    with pytest.raises(ds.InvalidInputError, match="brake_times"):
        eng.rollout(nom, w, brake=Brake.for_arm(arm), brake_times=[0.1, np.nan])
    with pytest.raises(ds.InvalidInputError, match="unknown engine"):
        monte_carlo(arm, nom, None, engine="warp")
    with pytest.raises(ds.InvalidInputError, match="q0"):
        eng.rollout(nom, w, q0=np.zeros(2))
    bad = ds.QuinticTrajectory.from_boundary(np.zeros(3), np.array([0.0, 3.0, 0.0]), 0.3)
    with pytest.raises(ds.InvalidInputError, match="leaves the joint limits"):
        sample_motion(arm, bad)


def test_progress_line_is_drawn_only_when_enabled():
    import io
    import re

    from dynshape.progress import Progress

    stream = io.StringIO()
    with Progress(4, label="rollouts", enabled=True, stream=stream, min_interval=0) as bar:
        bar.update(3)
        assert re.search(r"rollouts:  75%\|.*\| 3/4 \[[\d:]+<[\d:?]+", stream.getvalue().split("\r")[-1])
        bar.update(5)  # never past the total
    last = stream.getvalue().split("\r")[-1]
    # tqdm's line: percent, bar, count, [elapsed<left, rate]; tqdm pads with spaces where the line got
    # shorter than the one before it (a rate with fewer digits)
    rate = r"[\d.]+(trials/s|s/trials)"
    assert re.fullmatch(rf"rollouts: 100%\|\S+\| 4/4 \[\d\d:\d\d<\d\d:\d\d, +{rate}\] *\n", last)
    assert bar.done == 4 and not bar.enabled
    stages = io.StringIO()
    with Progress(3, label="study", unit="stage", enabled=True, stream=stages, min_interval=0) as bar:
        bar.advance_to(1, note="section IV")
    assert "1/3" in stages.getvalue() and "section IV" in stages.getvalue()
    for quiet, enabled in ((io.StringIO(), None), (io.StringIO(), False)):  # a StringIO is no terminal
        with Progress(4, stream=quiet, enabled=enabled) as bar:
            bar.update(4)
            bar.advance_to(4, note="x")
        assert quiet.getvalue() == "" and bar.done == 4


def test_progress_line_on_a_terminal_that_reports_no_size():
    """A pseudo-terminal of 0 x 0 (a bare ``openpty``) still gets the bar, 80 columns wide."""
    import os
    import pty
    import select

    from dynshape.progress import Progress

    master, slave = pty.openpty()
    try:
        assert os.get_terminal_size(slave).columns == 0
        with open(slave, "w", closefd=False) as stream:
            with Progress(4, label="rollouts", stream=stream, min_interval=0) as bar:
                assert bar.enabled
                bar.update(4)
            stream.flush()
        chunks = []
        while select.select([master], [], [], 0.5)[0]:  # a pty hands the output over in pieces
            chunks.append(os.read(master, 65536))
        text = b"".join(chunks).decode()
    finally:
        os.close(master)
        os.close(slave)
    line = text.replace("\r\n", "\n").split("\r")[-1].strip("\n")
    assert "rollouts: 100%|" in line and "4/4" in line and len(line) <= 80, repr(text)
