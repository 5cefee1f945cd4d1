"""Hittability maps on a real Dask LocalCluster (2 worker processes), a real Zarr store, the real planners."""

from __future__ import annotations

import json

import numpy as np
import pytest

xr = pytest.importorskip("xarray")
distributed = pytest.importorskip("distributed")

import dynshape as ds  # noqa: E402
from dynshape.cli import main  # noqa: E402
from dynshape.errors import InvalidInputError  # noqa: E402
from dynshape.experiments.maps import cell_seed, hittability_map, wilson_interval  # noqa: E402

XS, YS = [0.0, 0.3, 0.5], [0.05, 0.3]  # 4 feasible targets at 90°, 2 not (torque limit, no u_max match)
NOISE = ds.GaussianWhiteNoise(np.full(3, 16.0))
SMALL = dict(planners=("paper",), noise=NOISE, trials=200, seed=7)


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=":0")
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


@pytest.fixture(scope="module")
def arm():
    return ds.reference_arm()


@pytest.fixture(scope="module")
def reference(arm, client):
    """The small map, uninterrupted, on 2 workers."""
    return hittability_map(arm, (XS, YS), [90.0], [1.5], client=client, **SMALL)


def _same(a, b) -> None:
    assert set(a.data_vars) == set(b.data_vars)
    for name in a.data_vars:
        np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)
    assert a["done"].dims == b["done"].dims
    for dim in a["done"].dims:
        np.testing.assert_array_equal(a[dim].values, b[dim].values)


def test_small_map_contents(reference):
    m = reference
    assert dict(m.sizes) == {"x": 3, "y": 2, "direction": 1, "speed": 1}
    assert m["done"].values.all()
    feas = m["paper_feasible"].values
    assert 0 < feas.sum() < feas.size  # some cells are infeasible, and marked
    reasons = m["paper_reason"].values
    assert all(r == "" for r in reasons[feas])
    assert all(r.startswith("InfeasibleError") for r in reasons[~feas])
    sim, lo, hi = (m[f"paper_simulated{s}"].values[feas] for s in ("", "_lo", "_hi"))
    assert np.all((lo <= sim) & (sim <= hi)) and np.all((0 <= lo) & (hi <= 1))
    assert np.all(np.isnan(m["paper_predicted"].values[~feas]))
    assert np.all(m["paper_swing_duration"].values[feas] > 0)
    assert json.loads(m.attrs["noise"])["kind"] == "gaussian-white"
    assert m.attrs["seed"] == 7 and m.attrs["trials"] == 200 and m.attrs["dynshape_version"] == ds.__version__


def test_one_and_two_workers_identical(arm, reference):
    one = hittability_map(arm, (XS, YS), [90.0], [1.5], workers=1, **SMALL)  # its own 1-process cluster
    _same(one, reference)


def test_interrupted_and_resumed_equals_uninterrupted(arm, client, reference, tmp_path):
    store = tmp_path / "map.zarr"
    calls: list[int] = []

    class Stop(Exception):
        pass

    def stop_after_two_targets(done: int, total: int) -> None:
        calls.append(done)
        if done >= 2:
            raise Stop

    with pytest.raises(Stop):
        hittability_map(arm, (XS, YS), [90.0], [1.5], client=client, store=store,
                        on_block=stop_after_two_targets, **SMALL)
    partial = xr.open_zarr(store)
    assert 2 <= int(partial["done"].sum()) < 6
    seen: list[int] = []
    resumed = hittability_map(arm, (XS, YS), [90.0], [1.5], client=client, store=store,
                              on_block=lambda done, total: seen.append(done), **SMALL)
    assert seen[0] >= 2 and seen[-1] == 6 and len(seen) == 1 + 6 - seen[0]  # only the rest was computed
    _same(resumed, reference)
    opened = xr.open_zarr(store)
    _same(opened.load(), reference)
    # a finished store is not recomputed, and another configuration is refused
    again: list[int] = []
    hittability_map(arm, (XS, YS), [90.0], [1.5], client=client, store=store,
                    on_block=lambda done, total: again.append(done), **SMALL)
    assert again == [6]
    with pytest.raises(InvalidInputError, match="another map"):
        hittability_map(arm, (XS, YS), [90.0], [1.5], client=client, store=store,
                        **(SMALL | {"seed": 8}))


def test_robust_cell(arm, client):
    m = hittability_map(arm, ([0.3], [0.3]), [180.0], [1.5], client=client, noise=NOISE, trials=200, seed=1,
                        planners=("paper", "robust"))
    assert bool(m["paper_feasible"].item()) and bool(m["robust_feasible"].item())
    # the robust planner's swing is shorter and hits at least as often (0.88 vs 1.0 here)
    assert m["robust_swing_duration"].item() < m["paper_swing_duration"].item()
    assert m["robust_simulated"].item() >= m["paper_simulated"].item()


def test_cli_map_on_a_scheduler_with_plot(client, reference, tmp_path, capsys):
    out, png = tmp_path / "cli.zarr", tmp_path / "map.png"
    code = main(["map", "--x", "0", "0.5", "3", "--y", "0.05", "0.3", "2", "--directions-deg", "90",
                 "--speed", "1.5", "--planners", "paper", "--trials", "200", "--seed", "7",
                 "--scheduler", client.scheduler.address, "--out", str(out), "--plot", str(png), "--json"])
    assert code == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["cells"] == 6 and payload["paper"]["feasible_cells"] == 4
    # 0, 0.25, 0.5 is not XS: the x = 0.25 column differs, the others match the API's map
    cli = xr.open_zarr(out).load()
    np.testing.assert_array_equal(cli["paper_simulated"].values[[0, 2]],
                                  reference["paper_simulated"].values[[0, 2]])
    assert png.stat().st_size > 10_000


def test_cli_map_refuses_bad_input(tmp_path, capsys):
    assert main(["map", "--x", "0", "1", "2.5", "--y", "0", "1", "2", "--directions-deg", "0", "--speed", "1",
                 "--out", str(tmp_path / "m.zarr")]) == 2
    assert "COUNT" in capsys.readouterr().err
    assert main(["map", "--x", "0", "1", "2", "--y", "0", "1", "2", "--directions-deg", "0", "--speed", "1",
                 "--planners", "paper,fast", "--out", str(tmp_path / "m.zarr")]) == 2
    assert "--planners" in capsys.readouterr().err


def test_seeds_and_interval():
    assert cell_seed(0, 3) == cell_seed(0, 3) != cell_seed(0, 4)
    assert cell_seed(1, 3) != cell_seed(0, 3)
    lo, hi = wilson_interval(180, 200)
    assert lo < 0.9 < hi and 0.85 < lo and hi < 0.94
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(10, 10)[1] == 1.0


def test_cli_killed_halfway_and_resumed_equals_uninterrupted(arm, client, tmp_path):
    """SIGKILL `dynshape map` once some targets are stored; the rerun finishes the rest, same numbers."""
    import os
    import signal
    import subprocess
    import sys
    import time
    import warnings
    from pathlib import Path

    out = tmp_path / "killed.zarr"
    argv = [sys.executable, "-m", "dynshape.cli", "map", "--x", "0", "0.5", "3", "--y", "0.05", "0.3", "2",
            "--directions-deg", "0", "90", "180", "270", "--speed", "1.5", "--planners", "paper",
            "--trials", "1000", "--seed", "5", "--workers", "2", "--out", str(out)]
    env = os.environ | {"PYTHONPATH": str(Path(ds.__file__).parents[1])}
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 240  # a cold compile cache takes most of a minute
        done = 0
        while time.monotonic() < deadline and proc.poll() is None:
            if (out / ".zmetadata").exists():  # the template's consolidated metadata is written last
                try:
                    with warnings.catch_warnings():  # read while the writer is at work: metadata may lag
                        warnings.simplefilter("ignore")
                        done = int(xr.open_zarr(out)["done"].sum())
                except (KeyError, ValueError, OSError):  # a file caught half-written: look again
                    done = 0
                if done > 0:
                    break
            time.sleep(0.05)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    assert 0 < done < 24, done
    resumed = subprocess.run(argv, env=env, capture_output=True, text=True, check=False)
    assert resumed.returncode == 0, resumed.stderr
    reference = hittability_map(arm, ([0.0, 0.25, 0.5], [0.05, 0.3]), [0.0, 90.0, 180.0, 270.0], [1.5],
                                client=client, planners=("paper",), noise=NOISE, trials=1000, seed=5)
    _same(xr.open_zarr(out).load(), reference)


# -- a spatial arm: the UR5, dims (x, y, z, direction, speed) -----------------------------------------
# (with motors 3x as fast as its URDF's: the paper's plan at (0.2, 0.4, 0.4) runs wrist_1 at 2.37x the
# real velocity limits, so on the real UR5 every cell here is infeasible)
# At 45° (velocity (1, 1, 0)/√2 · 1.5 m/s): for the paper's planner (0.2, 0.4, 0.4) is feasible;
# (0.2, 0.4, 0.2) and (0.4, 0.4, 0.2) have no u_max along it (phase 1), (0.4, 0.4, 0.4) is beyond the
# torque limits. The task planner ('robust') plans all four.
XS3, YS3, ZS3 = [0.2, 0.4], [0.4], [0.2, 0.4]
SMALL3 = dict(planners=("paper", "robust"), trials=200, seed=11, robust_budget=8)


@pytest.fixture(scope="module")
def ur5():
    import arms

    return arms.ur5_fast()


@pytest.fixture(scope="module")
def reference3(ur5, client):
    return hittability_map(ur5, (XS3, YS3, ZS3), [45.0], [1.5], client=client,
                           noise=ds.GaussianWhiteNoise(np.full(6, 16.0)), **SMALL3)


def test_spatial_map_contents(reference3):
    m = reference3
    assert m["done"].dims == ("x", "y", "z", "direction", "speed")
    assert dict(m.sizes) == {"x": 2, "y": 1, "z": 2, "direction": 1, "speed": 1}
    assert m["done"].values.all() and m.attrs["direction"].startswith("azimuth from +x in the x-y plane")
    assert m["z"].attrs["units"] == "m"
    assert 0 < m["paper_feasible"].values.sum() < m["paper_feasible"].size
    assert m["robust_feasible"].values.all()  # the task planner: the paper's plan a seed, not a gate
    for p in ("paper", "robust"):
        feas = m[f"{p}_feasible"].values
        assert feas[0, 0, 1, 0, 0], p
        sim, lo, hi = (m[f"{p}_simulated{s}"].values[feas] for s in ("", "_lo", "_hi"))
        assert np.all((lo <= sim) & (sim <= hi)) and np.all((0 <= lo) & (hi <= 1)), p
        pred = m[f"{p}_predicted"].values[feas]
        assert np.all((0 <= pred) & (pred <= 1)) and np.all(m[f"{p}_swing_duration"].values[feas] > 0)
        reasons = m[f"{p}_reason"].values
        assert all(r.startswith("InfeasibleError") for r in reasons[~feas])
        assert all(r == "" for r in reasons[feas])
        assert np.all(np.isnan(m[f"{p}_simulated"].values[~feas]))
    assert "torque limits" in m["paper_reason"].values[1, 0, 1, 0, 0]
    assert "phase 1" in m["paper_reason"].values[0, 0, 0, 0, 0]


def test_spatial_map_resumed_on_one_worker_equals_two(ur5, client, reference3, tmp_path):
    """Stopped after one target on 2 workers, finished on a 1-process cluster: the same map."""
    store = tmp_path / "ur5.zarr"
    noise = ds.GaussianWhiteNoise(np.full(6, 16.0))

    class Stop(Exception):
        pass

    def stop(done: int, total: int) -> None:
        if done >= 1:
            raise Stop

    with pytest.raises(Stop):
        hittability_map(ur5, (XS3, YS3, ZS3), [45.0], [1.5], client=client, store=store, on_block=stop,
                        noise=noise, **SMALL3)
    assert 1 <= int(xr.open_zarr(store)["done"].sum()) < 4
    resumed = hittability_map(ur5, (XS3, YS3, ZS3), [45.0], [1.5], workers=1, store=store, noise=noise,
                              **SMALL3)
    _same(resumed, reference3)
    with pytest.raises(InvalidInputError, match="dimensions"):  # a planar map asked of a 3-D store
        from dynshape.experiments.map_store import _check_same

        _check_same(resumed, resumed.isel(z=0).drop_vars("z"), store)


def test_spatial_map_targets_must_match_the_task(ur5):
    with pytest.raises(InvalidInputError, match=r"\(xs, ys, zs\)"):
        hittability_map(ur5, (XS3, YS3), [45.0], [1.5], noise=ds.GaussianWhiteNoise(np.full(6, 16.0)),
                        trials=10, seed=0)
    with pytest.raises(InvalidInputError, match=r"\(xs, ys\)"):
        hittability_map(ds.reference_arm(), (XS, YS, [0.0]), [45.0], [1.5], noise=NOISE, trials=10, seed=0)


def test_cli_spatial_map_with_plot(client, reference3, tmp_path, capsys):
    import arms

    out, png = tmp_path / "ur5.zarr", tmp_path / "ur5.png"
    urdf = str(arms.ur5_fast().urdf_path)
    code = main(["map", "--urdf", urdf, "--tip", "tool0", "--x", "0.2", "0.4", "2", "--y", "0.4", "0.4", "1",
                 "--z", "0.2", "0.4", "2", "--directions-deg", "45", "--speed", "1.5", "--trials", "200",
                 "--seed", "11", "--robust-budget", "8", "--scheduler", client.scheduler.address,
                 "--noise-variance", "16",  # the API's noise (a URDF arm's map defaults to per-motor noise)
                 "--out", str(out), "--plot", str(png), "--json"])
    assert code == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["cells"] == 4
    assert payload["paper"]["feasible_cells"] == int(reference3["paper_feasible"].sum())
    _same(xr.open_zarr(out).load(), reference3)  # the CLI's grid is the API's
    assert png.stat().st_size > 10_000


def test_cli_z_refused_for_a_planar_arm_and_required_for_a_spatial_one(tmp_path, capsys):
    import arms

    base = ["map", "--x", "0", "1", "2", "--y", "0", "1", "2", "--directions-deg", "0", "--speed", "1",
            "--out", str(tmp_path / "m.zarr")]
    assert main([*base, "--z", "0", "1", "2"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--z applies to an arm with 3 task axes" in err and len(err.splitlines()) == 1
    urdf = str(arms.example_robot_data_urdf(arms.UR5_URDF))
    assert main([*base, "--urdf", urdf, "--tip", "tool0"]) == 2
    err = capsys.readouterr().err.strip()
    assert "needs --z Z0 Z1 NZ" in err and len(err.splitlines()) == 1
    assert main([*base, "--urdf", urdf, "--tip", "tool0", "--z", "0", "1", "0.5"]) == 2
    assert "--z needs START STOP COUNT" in capsys.readouterr().err
    assert main([*base, "--robust-budget", "5"]) == 2  # refused up front, not stored as every cell's reason
    assert "robust_budget" in capsys.readouterr().err
    assert not (tmp_path / "m.zarr").exists()


def test_a_long_reason_survives_the_store_whole_and_the_task_goes_to_every_cell(arm, client, tmp_path):
    """3 m/s at (0.1, 0.45) is beyond what the paper's planner reaches within the reference arm's torque
    limits: its reason (over 200 characters) is stored whole. The robust row is planned without the
    paper's plan and keeps the task's hit time; the task's constraints are the map's ``task``."""
    from dynshape.task import HitTask

    store = tmp_path / "long.zarr"
    task = HitTask(target=np.zeros(2), velocity=np.array([1.0, 0.0]), hit_time=0.3)
    m = hittability_map(arm, ([0.1], [0.45]), [0.0], [3.0], client=client, noise=NOISE, trials=8, seed=0,
                        planners=("paper", "robust"), store=store, task=task, robust_budget=8)
    with pytest.raises(ds.InfeasibleError) as exc:
        ds.plan_hit(arm, [0.1, 0.45], [3.0, 0.0])
    want = f"InfeasibleError: {exc.value}"
    assert len(want) > 200
    stored = xr.open_zarr(store).load()
    for ds_ in (m, stored):
        assert ds_["paper_reason"].values.item() == want
        assert not ds_["paper_feasible"].item() and np.isnan(ds_["paper_simulated"].item())
        assert ds_["robust_feasible"].item() and ds_["robust_reason"].values.item() == ""
        assert ds_["robust_swing_duration"].item() == pytest.approx(0.3, abs=1e-9)
        assert 0.0 <= ds_["robust_success"].item() <= ds_["robust_simulated"].item()
    assert json.loads(stored.attrs["task"])["hit_time_s"] == 0.3


def test_cli_map_of_a_urdf_arm_stores_per_motor_noise(client, tmp_path, capsys):
    """Without noise flags a URDF arm's map takes per-motor noise, sigma_i = (4/60) tau_max,i, and the
    store records that noise's description (what a resume is checked against)."""
    import arms

    arm = arms.ur5_fast()
    out = tmp_path / "motor.zarr"
    code = main(["map", "--urdf", str(arm.urdf_path), "--tip", "tool0", "--x", "0.3", "0.3", "1",
                 "--y", "0.4", "0.4", "1", "--z", "0.3", "0.3", "1", "--directions-deg", "45",
                 "--speed", "1.5", "--trials", "20", "--planners", "paper",
                 "--scheduler", client.scheduler.address, "--out", str(out), "--quiet", "--json"])
    assert code == 0
    capsys.readouterr()
    stored = json.loads(xr.open_zarr(out).attrs["noise"])
    assert stored == ds.GaussianWhiteNoise.per_motor(arm).describe()
    assert stored["per_motor_relative"] == pytest.approx(4 / 60)
