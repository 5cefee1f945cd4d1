"""The noise flags of the commands (--noise-model, --noise-k, --gain-error) and the per-motor default
of `study` and `map` for a URDF arm (docs/guide/noise.md)."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

import arms
import dynshape as ds
from dynshape.cli import main
from dynshape.cli.options import add_noise_args, noise_from_args
from dynshape.errors import InvalidInputError
from dynshape.model import reference_urdf_path
from dynshape.noise import GainError, GaussianWhiteNoise, NoiseSum, SignalDependentNoise


def _parse(*argv: str) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    add_noise_args(p, default="default 16")
    return p.parse_args(list(argv))


def test_the_flags_make_each_model():
    arm = arms.reference()
    white = noise_from_args(_parse(), 3, default=(16.0,), arm=arm)
    assert isinstance(white, GaussianWhiteNoise) and np.all(white.variance == 16.0)
    sd = noise_from_args(_parse("--noise-model", "signal-dependent", "--noise-k", "1.23",
                                "--noise-period", "1e-3"), 3, default=(16.0,), arm=arm)
    assert isinstance(sd, SignalDependentNoise) and np.all(sd.floor_variance == 0.0) and sd.period == 1e-3
    assert np.all(sd.k == 1.23)
    floor = noise_from_args(_parse("--noise-model", "signal-dependent", "--noise-k", "0.1", "0.2", "0.3",
                                   "--noise-variance", "4"), 3, default=(16.0,), arm=arm)
    np.testing.assert_array_equal(floor.k, [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(floor.floor_variance, [4.0, 4.0, 4.0])
    motor = noise_from_args(_parse("--noise-model", "per-motor"), 3, default=(16.0,), arm=arm)
    np.testing.assert_allclose(motor.variance, (arm.torque_limits * 4 / 60) ** 2)
    both = noise_from_args(_parse("--noise-model", "signal-dependent", "--noise-k", "0.5", "--gain-error",
                                  "0.05"), 3, default=(16.0,), arm=arm)
    assert isinstance(both, NoiseSum) and np.all(both.gain_spread == 0.05)
    alone = noise_from_args(_parse("--gain-error", "0.1"), 3, arm=arm)  # animate: no default noise
    assert isinstance(alone, GainError)
    assert noise_from_args(_parse(), 3, arm=arm) is None
    with pytest.raises(InvalidInputError, match="needs --noise-variance here"):
        noise_from_args(_parse("--noise-model", "additive"), 3, arm=arm)
    # the study's and map's default for a URDF arm; a variance given keeps the additive noise
    assert noise_from_args(_parse(), 3, default=(16.0,), arm=arm, per_motor_default=True).per_motor_relative
    given = noise_from_args(_parse("--noise-variance", "16"), 3, default=(16.0,), arm=arm,
                            per_motor_default=True)
    assert given.per_motor_relative is None and np.all(given.variance == 16.0)


@pytest.mark.parametrize(("argv", "words"), [
    (["--noise-k", "0.5"], "--noise-k is the signal-dependent coefficient: it needs --noise-model signal"),
    (["--noise-model", "signal-dependent"], "needs --noise-k"),
    (["--noise-model", "per-motor", "--noise-variance", "4"], "--noise-variance does not go with"),
    (["--noise-model", "signal-dependent", "--noise-k", "1", "2"], "--noise-k needs 1 value"),
    (["--noise-model", "signal-dependent", "--noise-k", "-1"], "--noise-k"),
    (["--gain-error", "3"], "--gain-error"),
    (["--noise-model", "additive", "--noise-variance", "-1"], "--noise-variance"),
])
def test_contradictory_or_bad_flags_are_one_clear_error(argv, words):
    with pytest.raises(InvalidInputError, match=words):
        noise_from_args(_parse(*argv), 3, default=(16.0,), arm=arms.reference())


def test_per_motor_refuses_an_arm_without_effort_limits():
    with pytest.raises(InvalidInputError, match="finite effort limit"):
        GaussianWhiteNoise.per_motor(np.array([170.0, np.inf, 6.3]))


@pytest.fixture(scope="module")
def plan_path(tmp_path_factory):
    plan = ds.plan_hit(arms.reference(), arms.TARGET, arms.HIT_VELOCITY)
    return plan.save(tmp_path_factory.mktemp("noise-cli") / "shaped.npz"), plan


def test_predict_and_simulate_take_the_new_models(plan_path, capsys):
    path, plan = plan_path
    arm = arms.reference()
    flags = ["--noise-model", "signal-dependent", "--noise-k", "0.5", "--gain-error", "0.02"]
    assert main(["predict", str(path), *flags, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["noise"]["kind"] == "sum"
    noise = NoiseSum(SignalDependentNoise([0.0] * 3, [0.5] * 3), GainError.isotropic(0.02, 3))
    same = ds.predict_hit(arm, plan, plan.bat(arm), noise)
    assert out["hit_probability"] == pytest.approx(same.hit_probability, abs=1e-12)
    assert main(["simulate", str(path), *flags, "--trials", "16", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "torque noise: torque gain error s = 0.02" in text and "signal-dependent" in text
    assert main(["plan", "--target", "0.1", "0.45", "--velocity", "2", "0", "--noise-k", "1",
                 "--out", str(path.parent / "x.npz")]) == 2
    assert "go with --objective robust" in capsys.readouterr().err


def test_a_study_of_a_urdf_arm_defaults_to_per_motor_noise_and_says_so(tmp_path, capsys):
    arm = arms.reference()
    out = tmp_path / "study"
    argv = ["study", "--urdf", str(reference_urdf_path()), "--tip", "tip", "--task-axes", "xy", "--gravity",
            "0", "0", "0", "--target", *map(str, arms.TARGET), "--velocity", *map(str, arms.HIT_VELOCITY),
            "--trials", "8", "--check-trials", "2", "--no-robust", "--quiet", "--json", "--out", str(out)]
    assert main(argv) == 0
    capsys.readouterr()
    summary = json.loads((out / "summary.json").read_text())
    noise = summary["noise"]
    assert noise["model"]["per_motor_relative"] == pytest.approx(4 / 60)
    np.testing.assert_allclose(noise["variance_n2m2"], (arm.torque_limits * 4 / 60) ** 2)
    assert "per-motor" in (out / "report.md").read_text()
