"""The controller's flags at the command line: one Controller from them, every contradiction one line.

The flags are parsed by the commands' own parsers (:func:`dynshape.cli.build_parser`) and read by
:func:`~dynshape.cli.control_options.controller_from_args`, whose value is compared with the
Controller built by hand; the errors go through ``main`` (exit 2, one line on stderr). The runs that
reach the engines or the prediction with a feedback controller are skipped until those take
``controller=`` (the ``engines`` and ``predict`` parts of issue 24).
"""

from __future__ import annotations

import inspect
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import arms
import dynshape as ds
from dynshape import paper
from dynshape.analysis import predict_hit
from dynshape.cli import build_parser, main
from dynshape.cli.control_options import controller_from_args, controller_payload
from dynshape.control import MAX_DELAY, Controller, stiff_gains
from dynshape.simulation.monte_carlo import monte_carlo

MC_TAKES_IT = "controller" in inspect.signature(monte_carlo).parameters
PREDICT_TAKES_IT = "controller" in inspect.signature(predict_hit).parameters
GRID = ["--x", "0.1", "0.1", "1", "--y", "0.45", "0.45", "1", "--directions-deg", "0", "--speed", "2"]
PLAN = ["--target", "0.1", "0.45", "--velocity", "2", "0"]


def _parsed(command: str, *flags: str, arm=None):
    """``controller_from_args`` of ``flags`` parsed by ``command``'s parser, on ``arm`` (the reference)."""
    head = {"plan": [*PLAN, "--out", "x.npz"], "predict": ["p.npz"], "simulate": ["p.npz"],
            "animate": ["p.npz", "--out", "x.gif"], "study": PLAN, "map": [*GRID, "--out", "m.zarr"]}[command]
    args = build_parser([command]).parse_args([command, *head, *flags])
    return controller_from_args(args, arm or arms.reference())


def _fails(capsys, argv: list[str], message: str) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err
    return err


# -- one Controller from the flags ---------------------------------------------------------------------
@pytest.mark.parametrize("command", ["plan", "predict", "simulate", "study", "map", "animate"])
def test_every_command_builds_the_same_controller(command):
    got = _parsed(command, "--controller", "pd", "--kp", "1000", "300", "30", "--kd", "50", "15", "1.5",
                  "--gain-scale", "0.1", "--control-delay", "2", "--measurement-noise", "1e-4", "1e-3",
                  "--encoder-resolution", "1e-5", "--torque-rate-limit", "1000")
    want = Controller.pd((1000, 300, 30), (50, 15, 1.5), gain_scale=0.1, delay=2,
                         measurement_std=[[1e-4] * 3, [1e-3] * 3], resolution=1e-5, torque_rate=1000.0)
    for name in ("kind", "gain_scale", "delay"):
        assert getattr(got, name) == getattr(want, name)
    for name in ("kp", "kd", "measurement_std", "resolution", "torque_rate"):
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name))
    assert got.describe() == want.describe()
    assert _parsed(command) is None  # no flag: open loop, the library called as before
    assert _parsed(command, "--controller", "open-loop") is None


def test_one_gain_covers_every_joint_and_stiff_gains_are_the_arms():
    got = _parsed("simulate", "--controller", "computed-torque", "--kp", "400", "--kd", "40")
    np.testing.assert_array_equal(got.kp, [400.0] * 3)
    np.testing.assert_array_equal(got.kd, [40.0] * 3)
    assert got.kind == "computed-torque" and got.gain_scale == 1.0 and got.delay == 0
    assert not got.has_measurement_noise and not got.has_rate_limit
    ur5 = arms.ur5()
    stiff = _parsed("simulate", "--controller", "pd", "--stiff-gains", "--gain-scale", "0.01", arm=ur5)
    np.testing.assert_array_equal(stiff.kp, stiff_gains(ur5)[0])
    np.testing.assert_array_equal(stiff.kd, stiff_gains(ur5)[1])
    assert stiff.gain_scale == 0.01 and stiff.n == 6


@settings(max_examples=40, deadline=None)
@given(kp=st.one_of(st.lists(st.floats(0, 1e9), min_size=1, max_size=1),
                    st.lists(st.floats(0, 1e9), min_size=3, max_size=3)),
       kd=st.lists(st.floats(0, 1e9), min_size=3, max_size=3), scale=st.floats(0, 1e6),
       delay=st.integers(0, MAX_DELAY))
def test_any_valid_gains_parse_to_the_controller_of_those_gains(kp, kd, scale, delay):
    got = _parsed("simulate", "--controller", "pd", "--kp", *map(repr, kp), "--kd", *map(repr, kd),
                  "--gain-scale", repr(scale), "--control-delay", str(delay))
    np.testing.assert_array_equal(got.kp, np.broadcast_to(kp, (3,)))
    np.testing.assert_array_equal(got.kd, kd)
    assert got.gain_scale == scale and got.delay == delay


@settings(max_examples=30, deadline=None)
@given(bad=st.one_of(st.floats(-1e6, -1e-6).map(lambda x: f"{x:.6f}"), st.sampled_from(["nan", "inf"])),
       flag=st.sampled_from(["--kp", "--kd", "--encoder-resolution", "--torque-rate-limit"]))
def test_any_negative_or_non_finite_value_is_refused_naming_its_flag(bad, flag):
    flags = {"--kp": ["1"], "--kd": ["1"]}
    flags[flag] = [bad]  # argparse reads "-1.5" as a value, "-1e-5" as an option: plain decimals here
    argv = ["--controller", "pd", *[x for f, v in flags.items() for x in (f, *v)]]
    with pytest.raises(ds.InvalidInputError, match=f"^{flag} must be finite numbers"):
        _parsed("simulate", *argv)


def test_the_json_key_states_the_controller():
    c = Controller.pd((1000, 300, 30), (50, 15, 1.5), torque_rate=[1000, np.inf, 500])
    key = controller_payload(c)["controller"]
    assert key["kind"] == "pd" and key["kp"] == [1000, 300, 30] and key["label"] == c.describe()
    assert key["torque_rate_limit_nm_s"] == [1000.0, None, 500.0]
    json.dumps(key, allow_nan=False)  # plain JSON
    assert controller_payload(None) == {}


# -- every contradiction one line, exit 2 --------------------------------------------------------------
@pytest.mark.parametrize(("flags", "message"), [
    (["--kp", "100"], "--kp needs a feedback controller, --controller pd or computed-torque"),
    (["--controller", "open-loop", "--gain-scale", "0.5"], "--gain-scale needs a feedback controller"),
    (["--control-delay", "3"], "--control-delay needs a feedback controller"),
    (["--controller", "pd"], "--controller pd needs --kp and --kd"),
    (["--controller", "pd", "--kp", "100"], "--controller pd needs --kd"),
    (["--controller", "pd", "--kp", "1", "2", "--kd", "1"],
     "--kp needs 1 value (for every joint) or 3, one per joint, got 2"),
    (["--controller", "pd", "--kp", "-1", "--kd", "1"], "--kp must be finite numbers >= 0"),
    (["--controller", "pd", "--kp", "1", "--kd", "nan"], "--kd must be finite numbers >= 0"),
    (["--controller", "pd", "--kp", "1e12", "--kd", "1"], "--kp must be in [0, 1e+09]"),
    (["--controller", "pd", "--stiff-gains", "--kp", "1", "--kd", "1"], "give the gains once"),
    (["--controller", "pd", "--stiff-gains", "--control-delay", str(MAX_DELAY + 1)],
     f"--control-delay must be a whole number of control periods in [0, {MAX_DELAY}], got {MAX_DELAY + 1}"),
    (["--controller", "pd", "--stiff-gains", "--control-delay", "-1"], "--control-delay must be"),
    (["--controller", "pd", "--stiff-gains", "--measurement-noise", "-1", "0"],
     "--measurement-noise must be finite numbers >= 0"),
    (["--controller", "pd", "--stiff-gains", "--encoder-resolution", "2"],
     "--encoder-resolution must be finite numbers >= 0 and at most 1 in rad"),
    (["--controller", "pd", "--stiff-gains", "--torque-rate-limit", "0"],
     "--torque-rate-limit must be finite numbers > 0 in N m/s"),
    (["--controller", "pd", "--stiff-gains", "--torque-rate-limit", "inf"], "--torque-rate-limit must be"),
    (["--controller", "pd", "--stiff-gains", "--gain-scale", "nan"], "--gain-scale must be finite"),
    (["--controller", "pd", "--stiff-gains", "--gain-scale", "1e7"], "--gain-scale must be at most 1e+06"),
])
def test_a_contradiction_is_one_line_and_exit_2(capsys, tmp_path, flags, message):
    _fails(capsys, ["map", *GRID, "--out", str(tmp_path / "m.zarr"), *flags], message)


@pytest.mark.parametrize("command", ["plan", "study", "map"])
def test_each_command_refuses_gains_without_a_controller(capsys, tmp_path, command):
    head = {"plan": [*PLAN, "--out", str(tmp_path / "p.npz")], "study": [*PLAN, "--out", str(tmp_path / "s")],
            "map": [*GRID, "--out", str(tmp_path / "m.zarr")]}[command]
    _fails(capsys, [command, *head, "--kd", "1"], "--kd needs a feedback controller")
    _fails(capsys, [command, *head, "--controller", "pd", "--kp", "1", "--kd", "1", "1"],
           "--kd needs 1 value")
    assert not any(tmp_path.iterdir())  # nothing written


def test_plan_takes_a_controller_for_the_robust_planner_or_the_export(capsys, tmp_path):
    out = ["--out", str(tmp_path / "p.npz")]
    _fails(capsys, ["plan", *PLAN, *out, "--controller", "pd", "--stiff-gains"],
           "--controller pd goes with --objective robust (the planner that plans for it) or --ros-target")
    _fails(capsys, ["plan", *PLAN, *out, "--ros-target", "franka-fci"],
           "--ros-target declares the controller")
    _fails(capsys, ["plan", *PLAN, *out, "--torque-rate-limit", "1000"],
           "--torque-rate-limit needs a feedback")
    assert not any(tmp_path.iterdir())


# -- commands with a plan file ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def plan_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("closed-loop-cli") / "plan.npz"
    assert main(["plan", *PLAN, "--out", str(path)]) == 0
    return path


def test_plan_file_commands_refuse_before_any_work(capsys, plan_file, tmp_path):
    _fails(capsys, ["simulate", str(plan_file), "--kp", "1"], "--kp needs a feedback controller")
    _fails(capsys, ["predict", str(plan_file), "--controller", "computed-torque", "--kp", "1",
                    "--kd", "1", "2"], "--kd needs 1 value (for every joint) or 3")
    _fails(capsys, ["animate", str(plan_file), "--out", str(tmp_path / "a.gif"), "--controller", "pd",
                    "--stiff-gains"], "--controller pd needs a noise")
    assert not any(tmp_path.iterdir())


def test_open_loop_output_has_no_controller_key(capsys, plan_file):
    assert main(["simulate", str(plan_file), "--trials", "20", "--json", "--quiet"]) == 0
    assert "controller" not in json.loads(capsys.readouterr().out)


@pytest.mark.skipif(not MC_TAKES_IT, reason="monte_carlo(controller=) is the engines part of issue 24")
def test_simulate_runs_the_librarys_closed_loop_and_says_so(capsys, plan_file):
    from dynshape.experiments.experiment import MonteCarloSettings, coasting_outcome
    from dynshape.noise import GaussianWhiteNoise
    from dynshape.planning import HittingPlan

    flags = ["--controller", "pd", "--stiff-gains", "--gain-scale", "0.01"]
    run = ["simulate", str(plan_file), "--trials", "40", "--seed", "2", "--quiet", *flags]
    assert main([*run, "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    arm, plan = arms.reference(), HittingPlan.load(plan_file)
    c = Controller.pd(*stiff_gains(arm), gain_scale=0.01)
    assert got["controller"]["label"] == c.describe()
    noise = GaussianWhiteNoise(np.full(3, paper.NOISE_VARIANCE[0]), period=paper.NOISE_PERIOD)
    _, outcome = coasting_outcome(arm, plan, plan.bat(arm), noise,
                                  mc=MonteCarloSettings(trials=40, seed=2, controller=c))
    assert got["contact"]["count"] == outcome.hits
    assert main(run) == 0
    assert f"controller: {c.describe()}" in capsys.readouterr().out.splitlines()


@pytest.mark.skipif(not PREDICT_TAKES_IT, reason="predict_hit(controller=) is the predict part of issue 24")
def test_predict_predicts_for_the_controller_and_says_so(capsys, plan_file):
    from dynshape.noise import GaussianWhiteNoise
    from dynshape.planning import HittingPlan

    flags = ["--controller", "pd", "--kp", "100", "--kd", "5", "--control-delay", "1"]
    assert main(["predict", str(plan_file), "--json", *flags]) == 0
    got = json.loads(capsys.readouterr().out)
    arm, plan = arms.reference(), HittingPlan.load(plan_file)
    c = Controller.pd([100.0] * 3, [5.0] * 3, delay=1)
    noise = GaussianWhiteNoise(np.full(3, paper.NOISE_VARIANCE[0]), period=paper.NOISE_PERIOD)
    pred = predict_hit(arm, plan, plan.bat(arm), noise, controller=c)
    assert got["p_contact"] == pytest.approx(pred.hit_probability, rel=1e-12)
    assert got["controller"]["label"] == c.describe()
