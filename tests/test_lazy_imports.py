"""What importing costs: ``import dynshape``, ``dynshape --version`` and ``--help`` load none of MuJoCo,
numba or Pinocchio (each run in a fresh interpreter, which then lists ``sys.modules``), and the lazy
names still resolve to the objects of their homes."""

from __future__ import annotations

import importlib
import json
import subprocess
import sys
from pathlib import Path

import pytest

import dynshape

SRC = str(Path(__file__).resolve().parents[1] / "src")
HEAVY = ("mujoco", "numba", "pinocchio")

_PROBE = """
import contextlib, io, json, sys
{code}
print(json.dumps(sorted(m for m in sys.modules if m.split(".")[0] in {heavy!r})))
"""


def _loaded(code: str) -> list[str]:
    """The heavy top-level modules (and their submodules) loaded after running ``code`` in a fresh
    interpreter."""
    probe = _PROBE.format(code=code, heavy=set(HEAVY) | {"dask", "scipy", "matplotlib"})
    proc = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=False,
                          env={"PYTHONPATH": SRC, "PATH": "/usr/bin:/bin"})
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _cli(*argv: str) -> str:
    """``dynshape ARGV`` run in-process by the probe (its output swallowed, its exit caught)."""
    return ("from dynshape.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):\n"
            f"    main({list(argv)!r})")


def test_the_probe_sees_a_heavy_import():
    assert "numba" in _loaded("import numba")


@pytest.mark.parametrize("code", ["import dynshape", "import dynshape.experiments",
                                  "from dynshape import paper, errors, __version__"])
def test_importing_the_package_loads_no_heavy_library(code):
    assert _loaded(code) == []


@pytest.mark.parametrize("argv", [("--version",), ("--help",), ("no-such-command",)])
def test_version_and_help_load_no_heavy_library(argv):
    assert _loaded(_cli(*argv)) == []


@pytest.mark.parametrize("command", ["info", "singular", "plan", "predict", "animate", "reproduce", "study",
                                     "map", "bench"])
def test_a_commands_help_loads_no_heavy_library(command):
    assert [m for m in _loaded(_cli(command, "--help")) if m.split(".")[0] in HEAVY] == []


def test_version_and_help_print_what_they_should(capsys):
    from dynshape.cli import main
    from dynshape.cli.commands import COMMANDS

    for argv in (["--version"], ["--help"]):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"dynshape {dynshape.__version__}\n")
    assert all(name in out and command.summary[:30] in out.replace("\n", " ").replace("  ", " ")
               for name, command in COMMANDS.items())


def test_every_public_name_resolves_to_its_home():
    for name in dynshape.__all__:
        value = getattr(dynshape, name)
        home = importlib.import_module(dynshape._HOME_OF[name])
        assert value is getattr(home, name), name
    assert set(dynshape.__all__) <= set(dir(dynshape))
    assert set(dynshape._HOME_OF) == set(dynshape.__all__)
    from dynshape import Arm, plan_hit  # the from-import form, too

    assert Arm is dynshape.model.Arm and plan_hit is dynshape.planning.plan_hit
    with pytest.raises(AttributeError, match="no attribute 'nonsense'"):
        dynshape.nonsense  # noqa: B018


def test_experiments_names_and_modules_are_attributes():
    import dynshape.experiments as ex

    for name in ex.__all__:
        assert getattr(ex, name) is getattr(importlib.import_module(ex._HOME_OF[name]), name)
    assert set(ex.__all__) <= set(dir(ex))
    # the README's spelling, from `import dynshape as ds`: the maps module is reached as an attribute
    code = ("import dynshape as ds\n"
            "f = ds.experiments.maps.hittability_map\n"
            "assert f.__module__ == 'dynshape.experiments.maps', f")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False,
                          env={"PYTHONPATH": SRC, "PATH": "/usr/bin:/bin"})
    assert proc.returncode == 0, proc.stderr
    with pytest.raises(AttributeError):
        ex.no_such_module  # noqa: B018
