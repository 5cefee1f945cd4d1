"""numba's kernel cache keyed on every kernel source (dynshape.numba_cache): a cached caller follows a
change of its callee's file alone (and, as the control, numba's own key leaves it stale), a warm run
still loads from the cache, ``NUMBA_CACHE_DIR`` still redirects the files, the stamp moves with the
kernel files and nothing else, and every kernel module registers the key before its decorators."""

from __future__ import annotations

import ast
import importlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import dynshape
from dynshape import numba_cache

SRC = str(Path(__file__).resolve().parents[1] / "src")
ROOT = Path(dynshape.__file__).parent

CALLER = """
from numba import njit

from {pkg} import keyed  # noqa: F401
from {pkg}.callee import value


@njit(cache=True)
def total(x):
    return value(x) + 1.0
"""
CALLEE = """
from numba import njit

from {pkg} import keyed  # noqa: F401


@njit(cache=True)
def value(x):
    return {factor} * x
"""
KEYED = ("from pathlib import Path\n\nfrom dynshape.numba_cache import register\n\n"
         "register(Path(__file__).parent, '1.0')\n")


def _package(tmp: Path, name: str, *, key: bool) -> Path:
    pkg = tmp / name
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "keyed.py").write_text(KEYED if key else "")
    (pkg / "caller.py").write_text(CALLER.format(pkg=name))
    (pkg / "callee.py").write_text(CALLEE.format(pkg=name, factor=2.0))
    return pkg


def _run(tmp: Path, name: str, **env: str) -> tuple[float, str]:
    """``caller.total(1.0)`` of package ``name`` in a fresh interpreter, and numba's cache log."""
    code = f"from {name}.caller import total\nprint(total(1.0))"
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=False, cwd=tmp,
        env={"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "PYTHONPATH": f"{SRC}{os.pathsep}{tmp}",
             "PYTHONDONTWRITEBYTECODE": "1", "NUMBA_DEBUG_CACHE": "1", **env})
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    return float(lines[-1]), "\n".join(lines[:-1])


def test_a_cached_caller_follows_its_callee_only_under_the_package_key(tmp_path):
    for name, key in (("plain", False), ("keyed", True)):
        pkg = _package(tmp_path, name, key=key)
        first, log = _run(tmp_path, name)
        assert first == 3.0 and "data saved" in log
        (pkg / "callee.py").write_text(CALLEE.format(pkg=name, factor=5.0))  # the callee's file alone
        after, _ = _run(tmp_path, name)
        if key:
            assert after == 6.0  # recompiled against the new callee
        else:
            assert after == 3.0  # the control: numba's own key keeps the old callee's machine code
    warm, log = _run(tmp_path, "keyed")  # nothing changed since: both kernels come from the cache
    assert warm == 6.0
    assert "data saved" not in log and "total" in log and "data loaded" in log
    assert list((tmp_path / "keyed" / "__pycache__").glob("caller.total-*.nbi"))  # beside the source


def test_numba_cache_dir_still_holds_the_files(tmp_path):
    _package(tmp_path, "keyed", key=True)
    folder = tmp_path / "numba-cache"
    assert _run(tmp_path, "keyed", NUMBA_CACHE_DIR=str(folder))[0] == 3.0
    assert list(folder.rglob("caller.total-*.nbi")) and list(folder.rglob("callee.value-*.nbi"))
    assert not (tmp_path / "keyed" / "__pycache__").exists()


def test_the_stamp_moves_with_any_kernel_file_and_nothing_else(tmp_path):
    copy = tmp_path / "dynshape"
    shutil.copytree(ROOT, copy, ignore=shutil.ignore_patterns("__pycache__"))
    stamp = numba_cache.package_stamp(copy, "0")
    assert stamp == numba_cache.package_stamp(ROOT, "0")  # the folder's place is not in it
    assert numba_cache.package_stamp(copy, "1") != stamp  # the version is
    kernels = {p.relative_to(copy).as_posix() for p in numba_cache.kernel_files(copy)}
    assert {"simulation/_rollout.py", "simulation/_feedback_lanes.py", "simulation/_rng.py",
            "simulation/_slots.py", "dynamics/lane_math.py"} <= kernels
    for rel in ("cli/__init__.py", "planning/plan.py", "simulation/monte_carlo.py"):  # no kernel
        assert rel not in kernels
        path = copy / rel
        path.write_text(path.read_text() + "\n# an edit\n")
        assert numba_cache.package_stamp(copy, "0") == stamp, rel
    for rel in sorted(kernels):
        path = copy / rel
        text = path.read_bytes()
        path.write_bytes(text.replace(b"\n", b" \n", 1))  # one byte more in one kernel file
        assert numba_cache.package_stamp(copy, "0") != stamp, rel
        path.write_bytes(text)
    assert numba_cache.package_stamp(copy, "0") == stamp
    (copy / "analysis" / "_new_kernel.py").write_text("from numba import njit\n")  # a new kernel module
    assert numba_cache.package_stamp(copy, "0") != stamp


def _kernel_modules() -> dict[str, Path]:
    out = {}
    for path in numba_cache.kernel_files(ROOT):
        parts = path.relative_to(ROOT.parent).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    del out["dynshape.numba_cache"]
    return out


def test_every_kernel_module_registers_the_key_before_its_decorators():
    """Over the source, so that a new kernel module cannot forget it: a module-level
    ``import dynshape.numba_cache`` above the first statement that is not an import."""
    modules = _kernel_modules()
    assert len(modules) >= 19
    missing = []
    for name, path in modules.items():
        body = ast.parse(path.read_text(encoding="utf-8")).body
        first = next((n.lineno for n in body if not isinstance(n, ast.Import | ast.ImportFrom | ast.Expr)),
                     sys.maxsize)
        line = next((n.lineno for n in body if isinstance(n, ast.Import)
                     and any(a.name == "dynshape.numba_cache" for a in n.names)), None)
        if line is None or line > first:
            missing.append(name)
    assert missing == []


def test_every_cached_kernel_is_stamped_with_the_package():
    from numba.core.dispatcher import Dispatcher

    stamp = numba_cache.package_stamp(ROOT, dynshape.__version__)
    seen = 0
    for name in _kernel_modules():
        module = importlib.import_module(name)
        for obj in vars(module).values():
            if not (isinstance(obj, Dispatcher) and obj.py_func.__module__ == name):
                continue
            cache = obj._cache
            if type(cache).__name__ == "NullCache":
                continue
            locator = cache._impl.locator
            assert isinstance(locator, numba_cache.LOCATORS), (name, obj.py_func.__name__)
            assert locator.get_source_stamp() == stamp
            if not os.environ.get("NUMBA_CACHE_DIR"):
                assert Path(cache.cache_path) == Path(module.__file__).parent / "__pycache__"
            seen += 1
    assert seen > 50


@pytest.mark.parametrize("outside", [os.__file__, pytest.__file__])
def test_a_file_outside_the_package_keeps_numbas_locators(outside):
    for locator in numba_cache.LOCATORS:
        assert locator.from_function(test_a_file_outside_the_package_keeps_numbas_locators, outside) is None


def _names_read(code) -> set[str]:
    out = set(code.co_names)
    for const in code.co_consts:
        if hasattr(const, "co_names"):
            out |= _names_read(const)
    return out


def _from_kernel_source(module: str, name: str, kernels: dict[str, Path], seen: set) -> bool:
    """Whether the value that ``module``'s global ``name`` holds is written in a kernel file (so in the
    stamp): bound there by an assignment of such values, or imported from another kernel module that
    binds it so, or from outside dynshape (numpy, math: outside the stamp by design)."""
    if (module, name) in seen or module not in kernels:
        return module in kernels
    seen.add((module, name))
    for node in ast.parse(kernels[module].read_text(encoding="utf-8")).body:
        if isinstance(node, ast.ImportFrom):
            for a in node.names:
                if (a.asname or a.name) == name:
                    source = node.module or ""
                    inside = source.startswith("dynshape")
                    return not inside or _from_kernel_source(source, a.name, kernels, seen)
        targets = (node.targets if isinstance(node, ast.Assign) else [node.target]
                   if isinstance(node, ast.AnnAssign) and node.value is not None else [])
        if any(isinstance(t, ast.Name) and t.id == name for t in targets):
            return all(_from_kernel_source(module, n.id, kernels, seen)
                       for n in ast.walk(node.value) if isinstance(n, ast.Name))
    return True  # a builtin, or a function or class of the module


def test_every_constant_a_kernel_freezes_is_written_in_a_kernel_file():
    """numba reads a kernel's globals as constants at compile time, so a value from a module with no
    kernel would be outside the stamp: none is (the kernels take such values as arguments)."""
    import numpy as np
    from numba.core.dispatcher import Dispatcher

    kernels = _kernel_modules()
    # the check can fail: friction's VELOCITY_SCALE is the model's constant (kernels take it as ``vs``)
    assert not _from_kernel_source("dynshape.dynamics.friction", "VELOCITY_SCALE", kernels, set())
    assert _from_kernel_source("dynshape.simulation._rollout", "LANES", kernels, set())
    frozen, outside = 0, []
    for name in kernels:
        module = importlib.import_module(name)
        for obj in vars(module).values():
            if not (isinstance(obj, Dispatcher) and obj.py_func.__module__ == name):
                continue
            for read in _names_read(obj.py_func.__code__):
                value = obj.py_func.__globals__.get(read)
                if isinstance(value, bool | int | float | complex | tuple | np.ndarray | np.generic):
                    frozen += 1
                    if not _from_kernel_source(name, read, kernels, set()):
                        outside.append(f"{name}.{obj.py_func.__name__}: {read}")
    assert frozen > 20 and outside == []


def _dispatchers():
    from numba.core.dispatcher import Dispatcher

    for name in _kernel_modules():
        module = importlib.import_module(name)
        for obj in vars(module).values():
            if isinstance(obj, Dispatcher) and obj.py_func.__module__ == name:
                yield name, obj


def test_every_helper_inlined_by_llvm_states_its_fastmath():
    """A ``forceinline`` helper is compiled once and linked into every caller; numba gives a flag the
    helper leaves unset the value of the first caller that compiled it (and caches that), so the
    helper's fast-math would depend on which kernel ran first. Each states it."""
    seen, unstated = 0, []
    for name, obj in _dispatchers():
        if obj.targetoptions.get("forceinline"):
            seen += 1
            if "fastmath" not in obj.targetoptions:
                unstated.append(f"{name}.{obj.py_func.__name__}")
    assert seen > 30 and unstated == []


#: Helpers inlined in numba's IR (``inline="always"``: retyped in each caller, with the caller's flags):
#: those that lane kernels with fast-math and kernels without it both reach.
IR_INLINED = {"dynshape.dynamics.lane_math.tanh", "dynshape.dynamics.friction.friction_resistance",
              "dynshape.dynamics.chain_lanes.fd_one"}


def test_the_lane_kernels_inline_in_numbas_ir_only_where_the_flags_differ():
    """IR inlining retypes the helper in every caller: the reference arm's step took 24-30 CPU-s to
    compile cold that way, about 5 with LLVM's inlining (``forceinline=True``, the same machine code).
    In the simulation and dynamics kernels only :data:`IR_INLINED` keep it (fd_one: fast-math in the
    lane kernels, none where the planner inlines it)."""
    found = {f"{name}.{obj.py_func.__name__}" for name, obj in _dispatchers()
             if obj.targetoptions.get("inline") == "always"
             and name.startswith(("dynshape.simulation", "dynshape.dynamics"))}
    assert found == IR_INLINED
