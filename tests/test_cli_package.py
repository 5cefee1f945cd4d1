"""The CLI package: a module per command behind the table, the planners' names, the paper's defaults,
and the report folder a command may replace."""

from __future__ import annotations

import argparse
import ast
import importlib
import json
from pathlib import Path

import pytest

from dynshape import paper
from dynshape.cli import build_parser, main
from dynshape.cli.commands import COMMANDS
from dynshape.errors import OutputError

CLI = Path(importlib.import_module("dynshape.cli").__file__).parent
#: The modules of the package that are not commands.
SHARED = {"__init__", "__main__", "commands", "control_options", "guard", "options", "output", "task_options"}


def test_every_command_is_a_module_of_the_table_and_no_module_is_long():
    modules = {p.stem for p in CLI.glob("*.py")}
    assert {c.module.rsplit(".", 1)[1] for c in COMMANDS.values()} == modules - SHARED
    for name, command in COMMANDS.items():
        module = importlib.import_module(command.module)
        assert callable(module.add_arguments) and callable(module.run), name
    for path in CLI.glob("*.py"):
        assert len(path.read_text().splitlines()) <= 400, path.name


def test_the_parser_builds_only_the_command_asked_for():
    full, one = build_parser(), build_parser(["info"])
    assert full.parse_args(["info", "--json"]).json
    assert one.parse_args(["info", "--json"]).json
    with pytest.raises(SystemExit):
        one.parse_args(["plan", "--target", "0", "0"])  # its options were not added


def test_the_robust_planner_is_picked_as_robust_or_by_its_other_name(capsys):
    from dynshape.cli.plan import OBJECTIVES
    from dynshape.planning.plan import OBJECTIVES as LIBRARY

    parse = build_parser(["plan"]).parse_args
    base = ["plan", "--target", "0.1", "0.45", "--velocity", "2", "0", "--out", "p.npz"]
    assert parse(base).objective == "paper"
    for word in ("robust", "hit-probability"):
        assert OBJECTIVES[parse([*base, "--objective", word]).objective] == "robust"
    assert set(OBJECTIVES.values()) <= set(LIBRARY)
    with pytest.raises(SystemExit):
        parse([*base, "--objective", "shaped"])
    with pytest.raises(SystemExit):
        parse(["plan", "--help"])
    helptext = " ".join(capsys.readouterr().out.split())
    assert "paper|robust" in helptext and "'hit-probability' is another name for robust" in helptext


def test_a_robust_plan_from_the_command_line(tmp_path, capsys):
    out = tmp_path / "r.npz"
    argv = ["plan", "--target", "0.1", "0.45", "--velocity", "2", "0", "--objective", "robust",
            "--noise-variance", "16", "--noise-period", "1e-3", "--budget", "40", "--out", str(out)]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert text.startswith("objective robust: predicted P(hit)") and "checks: all passed" in text
    assert main([*argv[:7], "--noise-variance", "16", "--out", str(out)]) == 2  # noise without robust
    assert "go with --objective robust" in capsys.readouterr().err


def _literals(path: Path) -> set[tuple[type, float]]:
    """The numbers written in ``path``'s code, with their type (a count 16 is not a variance 16.0)."""
    return {(type(node.value), node.value) for node in ast.walk(ast.parse(path.read_text()))
            if isinstance(node, ast.Constant) and type(node.value) in (int, float)}


def test_the_papers_constants_are_read_from_paper_not_restated():
    constants = {(type(v), v) for v in (*paper.NOISE_VARIANCE, paper.NOISE_PERIOD, paper.BAT_WIDTH,
                                        paper.BALL_DIAMETER, paper.TARGET[1], paper.RESULTS["trials"])}
    assert _literals(CLI.parent / "paper.py") >= constants  # the scan sees them where they live
    for path in [*CLI.glob("*.py"), CLI.parent / "bench.py"]:
        assert _literals(path).isdisjoint(constants), path.name


def test_the_defaults_and_their_help_are_the_papers(capsys):
    parse = build_parser().parse_args
    plan = parse(["predict", "p.npz"])
    assert plan.noise_variance is None and plan.bat_width is None  # the paper's, filled in by the readers
    from dynshape.cli.options import bat_size, noise_from_args

    noise = noise_from_args(plan, 3, default=(paper.NOISE_VARIANCE[0],))
    assert noise.variance.tolist() == list(paper.NOISE_VARIANCE) and noise.period == paper.NOISE_PERIOD
    size = bat_size(plan)
    assert (size.bat_width, size.ball_diameter) == (paper.BAT_WIDTH, paper.BALL_DIAMETER)
    with pytest.raises(SystemExit):
        parse(["predict", "--help"])
    helptext = " ".join(capsys.readouterr().out.split())
    assert f"default {paper.BAT_WIDTH:g})" in helptext and f"default {paper.NOISE_PERIOD:g})" in helptext


def _report(folder: Path, kind: str) -> Path:
    folder.mkdir()
    (folder / "summary.json").write_text(json.dumps({"results": {}, kind: {}}))
    (folder / "report.md").write_text("# report\n")
    return folder


def test_study_replaces_its_own_report_only(tmp_path, capsys):
    from dynshape.cli.options import report_folder
    from dynshape.report.arm_report import is_arm_report_folder

    def args(out: Path, force: bool = False) -> argparse.Namespace:
        return argparse.Namespace(out=str(out), force=force)

    own = _report(tmp_path / "study", "arm")
    assert report_folder(args(own), is_arm_report_folder) is True
    assert capsys.readouterr().err == f"replacing the earlier report in {own}/\n"
    assert report_folder(args(tmp_path / "new"), is_arm_report_folder) is False  # a new folder
    assert capsys.readouterr().err == ""
    other = _report(tmp_path / "reproduced", "section2")  # `dynshape reproduce`'s, not the study's
    for force in (False, True):  # never replaced, and --force is not offered as the way out
        with pytest.raises(OutputError, match="holds no earlier report of this command"):
            report_folder(args(other, force=force), is_arm_report_folder)
    (tmp_path / "empty").mkdir()
    with pytest.raises(OutputError, match="already exists; use --force"):
        report_folder(args(tmp_path / "empty"), is_arm_report_folder)
    assert report_folder(args(tmp_path / "empty", force=True), is_arm_report_folder) is True
    assert capsys.readouterr().err == ""  # an empty folder held no earlier report


def test_the_replacing_line_names_a_relative_folder_as_the_user_sees_it(tmp_path, monkeypatch, capsys):
    from dynshape.cli.options import report_folder
    from dynshape.report.markdown import is_report_folder

    monkeypatch.chdir(tmp_path)
    _report(tmp_path / "dynshape-report", "section2")
    report_folder(argparse.Namespace(out="dynshape-report", force=False), is_report_folder)
    assert capsys.readouterr().err == "replacing the earlier report in ./dynshape-report/\n"


def test_a_child_forked_before_its_own_signal_handling_ends_quietly_on_sigterm():
    """A child forked while the command's SIGTERM handler is in place (the compile helper, mid
    start-up) ends with 143 and no traceback; only the command itself turns SIGTERM into its
    one-line exit."""
    import subprocess
    import sys
    import textwrap

    code = textwrap.dedent("""
        import os, signal, sys
        from dynshape.cli.guard import run_guarded

        def run():
            pid = os.fork()
            if pid == 0:
                os.kill(os.getpid(), signal.SIGTERM)
                os._exit(0)
            _, status = os.waitpid(pid, 0)
            print(os.waitstatus_to_exitcode(status))
            return 0

        sys.exit(run_guarded("x", run))
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert proc.returncode == 0 and proc.stdout.strip() == "143" and proc.stderr == "", proc.stderr
