"""One chain's RK4 step compiled for it: the Monte Carlo's general-chain step (issue 27).

:func:`compiled` writes the straight-line forward dynamics of :mod:`dynshape.dynamics.chain_trace`,
wrapped in the four RK4 stages, into a module of its own and compiles it as a C callback
(``numba.cfunc``) that the rollout kernel calls through a function pointer, so that the rollout kernel
itself compiles once for every chain (its argument type is the callback's signature) and stays in
numba's cache: ``step(W, nl, h)`` takes lanes [0, nl) of the flat scratch W
(:func:`~dynshape.dynamics.chain_lanes.chain_scratch`) one RK4 step of h [s] on, from the state and the
held torque in columns 71-73 of rows 1..n, with the brake's damper (C_b and limit in lanes 0, 1 of column
81, the braking flag in row 1's column 80) re-evaluated at every stage, as
:func:`~dynshape.simulation._chain_rk4.rk4_chain` does it on the lane kernels (to rounding); the step's
end into columns 78-79, the task point of its start into row 1's columns 65-67.

The stage loop is outside the loop over the lanes and the body is emitted once, so the code (and the
compile) is about that of one forward dynamics, while the stages' inputs, slopes and weighed sums stay
in that loop (the lanes vectorise: AVX-512, 8 lanes at once where present); the forward dynamics solves
M = U^T D U without square roots. Measured on the UR5 against the first version (four calls of a
generated forward dynamics, the stage loops in the rollout kernel): 210-250 -> 175-180 ns per lane-step
(process CPU, alternated, loaded 2-core machine).

The module's name is a digest of its text and of :func:`dynshape.numba_cache.package_stamp` (every
kernel source of the package, whose helpers it inlines), so that another chain, another model or an
upgrade never meets a stale file; it lives in ``$NUMBA_CACHE_DIR/dynshape-chains`` when that is set,
else in ``__pycache__/chains`` beside this file, else in the user's cache folder, with numba's cache of
it beside it. A chain compiles once per cache folder: 7-13 s for the UR5 (about 1900 lines; 0.6 s to load).

Only all-revolute chains without a per-trial plant (:func:`~dynshape.dynamics.chain_trace.turned_chain`);
the others keep :mod:`dynshape.dynamics.chain_lanes`.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import os
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np
from numba import types
from numba.core.errors import NumbaExperimentalFeatureWarning
from numba.extending import intrinsic

import dynshape.numba_cache  # before the decorators: the kernels' cache key
from dynshape.dynamics.chain_lanes import NC, PITCH
from dynshape.dynamics.chain_trace import fd_lines, turned_chain

__all__ = ["STEP_SIGNATURE", "address", "compiled", "source"]

_F8P = types.CPointer(types.float64)
#: The callback's signature: step(W, nl, h).
STEP_SIGNATURE = types.void(_F8P, types.int64, types.float64)
# columns of joint i's row (i + 1) of the scratch: the state at the step's start and the held torque (filled
# by the caller), the previous stage's slopes, their weighed sums, the state at the step's end; of row 1
# only: the braking flag, the task point (x, y, z); lanes 0 and 1 of column _DL: the damper's C_b and limit
_X, _V, _U, _PQ, _PV, _AQ, _AV, _XN, _VN = 71, 72, 73, 74, 75, 76, 77, 78, 79
_BRK, _DL, _TIP = 80, 81, 65
# numba calls its first-class function types (the callbacks' arguments to the rollout kernel) experimental;
# the feature is what this module is for, and the tests check it against the lane kernels
warnings.filterwarnings("ignore", message=".*First-class function type feature is experimental",
                        category=NumbaExperimentalFeatureWarning)


@intrinsic
def address(typingctx, arr):
    """The data pointer of a contiguous array (what the callbacks take)."""
    sig = types.CPointer(arr.dtype)(arr)

    def codegen(context, builder, signature, args):
        return context.make_array(arr)(context, builder, args[0]).data

    return sig, codegen


def _at(i: int, col: int) -> int:
    """Offset of joint i's column ``col`` in the flat scratch (lane 0)."""
    return ((i + 1) * NC + col) * PITCH


def source(chain: tuple, tip: np.ndarray, grav: np.ndarray) -> str | None:
    """The module's text for the chain tuple, its task point (joint, x, y, z) and gravity (3,) [m/s^2];
    ``None`` for a chain :func:`~dynshape.dynamics.chain_trace.turned_chain` does not take."""
    turned = turned_chain(chain, tip)
    if turned is None:
        return None
    n = chain[4].size
    size = (n + 2) * NC * PITCH
    lines, outs, touts = fd_lines(chain, turned, grav)
    head = [f"c{i} = W[{_at(i, _DL)}]\nl{i} = W[{_at(i, _DL) + 1}]" for i in range(n)]
    body = [f"b_ = W[{_at(0, _BRK)} + ln]"]
    for i in range(n):  # the stage's inputs from the previous stage's slopes (none in the first)
        body.append(f"x{i} = W[{_at(i, _X)} + ln]\ny{i} = W[{_at(i, _V)} + ln]\n"
                    f"r_ = W[{_at(i, _PQ)} + ln]\npq{i} = r_ if keep else 0.0\n"
                    f"r_ = W[{_at(i, _PV)} + ln]\npv{i} = r_ if keep else 0.0\n"
                    f"r_ = W[{_at(i, _AQ)} + ln]\naq{i} = r_ if keep else 0.0\n"
                    f"r_ = W[{_at(i, _AV)} + ln]\nav{i} = r_ if keep else 0.0\n"
                    f"q{i} = x{i} + a * pq{i}\nv{i} = y{i} + a * pv{i}\n"
                    f"u{i} = W[{_at(i, _U)} + ln] + b_ * min(max(-c{i} * v{i}, -l{i}), l{i})")
    body += lines
    for i in range(n):  # the slopes, their weighed sums and the step's end as it stands after this stage
        body.append(f"d{i} = {outs[i]}\nW[{_at(i, _PQ)} + ln] = v{i}\nW[{_at(i, _PV)} + ln] = d{i}\n"
                    f"sq{i} = aq{i} + v{i} * wt\nsv{i} = av{i} + d{i} * wt\n"
                    f"W[{_at(i, _AQ)} + ln] = sq{i}\nW[{_at(i, _AV)} + ln] = sv{i}\n"
                    f"W[{_at(i, _XN)} + ln] = x{i} + sq{i} * h\nW[{_at(i, _VN)} + ln] = y{i} + sv{i} * h")
    for r in range(3):  # the task point of the step's start (the first stage's q)
        body.append(f"e_ = {touts[r]}\nr_ = W[{_at(0, _TIP + r)} + ln]\n"
                    f"W[{_at(0, _TIP + r)} + ln] = e_ if first else r_")
    head_text = "\n    ".join(x for b in head for x in b.splitlines())
    body_text = "\n            ".join(x for b in body for x in b.splitlines())
    return f'''"""Generated by dynshape.dynamics.chain_gen for one chain ({n} joints); do not edit."""
import numpy as np
from numba import carray, cfunc

from dynshape.dynamics.chain_gen import STEP_SIGNATURE
from dynshape.dynamics.friction import friction_resistance as _res
from dynshape.dynamics.lane_math import FAST
from dynshape.dynamics.lane_math import sincos as _sincos


@cfunc(STEP_SIGNATURE, cache=True, nopython=True, nogil=True, error_model="numpy", fastmath=FAST)
def step(p, nl, h):
    W = carray(p, ({size},))
    {head_text}
    for st in range(4):
        a = 0.0 if st == 0 else (h if st == 3 else 0.5 * h)
        wt = {1.0 / 6.0!r} if st == 0 or st == 3 else {1.0 / 3.0!r}
        keep = st > 0
        first = st == 0
        for ln in range(nl):
            {body_text}
'''


def _folders() -> list[Path]:
    env = os.environ.get("NUMBA_CACHE_DIR")
    if env:
        return [Path(env) / "dynshape-chains"]
    return [Path(__file__).resolve().parent / "__pycache__" / "chains",
            Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "dynshape" / "chains"]


def _write(text: str, name: str) -> Path:
    for folder in _folders():
        path = folder / f"{name}.py"
        try:
            folder.mkdir(parents=True, exist_ok=True)
            if not path.is_file() or path.read_text() != text:
                fd, tmp = tempfile.mkstemp(dir=folder, suffix=".tmp")
                try:
                    with os.fdopen(fd, "w") as fh:
                        fh.write(text)
                    os.replace(tmp, path)  # atomic: another process may be importing it
                except BaseException:
                    Path(tmp).unlink(missing_ok=True)  # a full disk or a signal leaves no half file
                    raise
            return path
        except OSError:
            continue
    raise OSError(f"no writable folder for the compiled chain among {[str(f) for f in _folders()]}")


def compiled(chain: tuple, tip: np.ndarray, grav: np.ndarray) -> tuple | None:
    """(fd, tip) callbacks of the chain (compiled, or loaded from numba's cache), or ``None`` when the
    chain is not all revolute."""
    text = source(chain, tip, grav)
    if text is None:
        return None
    stamp = dynshape.numba_cache.LOCATORS[0].stamp()  # computed once per process
    digest = hashlib.sha256((stamp + text).encode()).hexdigest()[:24]
    try:
        return _load(text, f"dynshape_chain_{digest}")
    except OSError:  # no writable folder: the lane kernels run the chain (the same numbers to 1e-12)
        return None


@functools.lru_cache(maxsize=32)
def _load(text: str, name: str) -> tuple:
    path = _write(text, name)
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # numba's cache imports it by name when it loads the callbacks
    spec.loader.exec_module(module)
    return (module.step,)
