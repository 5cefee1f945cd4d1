"""``dynshape simulate PLAN.npz``: the Monte Carlo of a plan file is the library's, trial for trial."""

from __future__ import annotations

import json

import numpy as np
import pytest

import arms
from dynshape import paper
from dynshape.cli import main
from dynshape.experiments.experiment import MonteCarloSettings, coasting_outcome
from dynshape.noise import GaussianWhiteNoise
from dynshape.planning import HittingPlan


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory):
    """A plan written by ``dynshape plan`` (the paper's planner on the reference arm)."""
    path = tmp_path_factory.mktemp("simulate") / "plan.npz"
    assert main(["plan", "--target", "0.1", "0.45", "--velocity", "2", "0", "--out", str(path)]) == 0
    return path


def _simulate(capsys, *argv: str) -> dict:
    assert main(["simulate", *argv, "--json", "--quiet"]) == 0
    out, err = capsys.readouterr()
    assert err == ""
    return json.loads(out)


def test_simulate_counts_the_contacts_of_the_librarys_monte_carlo(capsys, plan_file):
    got = _simulate(capsys, str(plan_file), "--trials", "60", "--seed", "3")
    arm, plan = arms.reference(), HittingPlan.load(plan_file)
    noise = GaussianWhiteNoise(np.full(3, paper.NOISE_VARIANCE[0]), period=paper.NOISE_PERIOD)
    _, outcome = coasting_outcome(arm, plan, plan.bat(arm), noise, mc=MonteCarloSettings(trials=60, seed=3))
    assert got["trials"] == 60 and got["contact"]["count"] == outcome.hits
    assert got["contact"]["rate"] == pytest.approx(outcome.hits / 60)
    tol = np.deg2rad(paper.RESULTS["direction_band_deg"])
    within = np.abs(np.nan_to_num(outcome.ball_angle, nan=np.pi)) <= tol
    success = int(np.count_nonzero(outcome.hit & within))
    assert got["success"]["count"] == success <= outcome.hits
    assert 0 < success < 60  # the paper's plan at the paper's reading hits most, not all, within 10°
    angles = np.rad2deg(outcome.ball_angle[outcome.hit])
    assert got["ball_direction_deg"]["mean"] == pytest.approx(angles.mean())
    assert got["ball_direction_deg"]["within_tolerance"] == pytest.approx(success / outcome.hits)
    assert got["direction_tolerance_deg"] == paper.RESULTS["direction_band_deg"]
    assert got["engine"] == "numba" and got["seed"] == 3 and got["noise"] == noise.describe()
    assert got["task"] == plan.task.summary()  # the plan written by `plan` carries its task
    assert set(got["lateral_offset_mm"]) >= {"mean", "std"}
    strict = _simulate(capsys, str(plan_file), "--trials", "60", "--seed", "3",
                       "--direction-tolerance-deg", "2")
    assert strict["contact"] == got["contact"]  # the same trials, judged by a stricter criterion
    assert strict["success"]["count"] < success


def test_simulate_on_mujoco_is_the_librarys_mujoco_monte_carlo(capsys, plan_file):
    got = _simulate(capsys, str(plan_file), "--trials", "8", "--seed", "1", "--engine", "mujoco",
                    "--noise-period", "1e-3")
    arm, plan = arms.reference(), HittingPlan.load(plan_file)
    noise = GaussianWhiteNoise(np.full(3, paper.NOISE_VARIANCE[0]), period=1e-3)
    _, outcome = coasting_outcome(arm, plan, plan.bat(arm), noise,
                                  mc=MonteCarloSettings(trials=8, seed=1, engine="mujoco"))
    assert got["engine"] == "mujoco" and got["contact"]["count"] == outcome.hits


def test_simulate_prints_its_counts_and_refuses_bad_counts_in_one_line(capsys, plan_file):
    assert main(["simulate", str(plan_file), "--trials", "20", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "20 trials on numba" in out and "contact " in out and "/20 (" in out and "success " in out
    for bad in (["--trials", "0"], ["--trials", "2000000"], ["--noise-variance", "1", "2"],
                ["--engine", "numba", "--threads", "0"]):
        assert main(["simulate", str(plan_file), *bad]) == 2
        out, err = capsys.readouterr()
        assert out == "" and err.count("\n") == 1 and err.startswith("dynshape simulate: error:"), err
