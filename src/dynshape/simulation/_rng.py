"""NumPy's per-trial normal streams, reproduced bit for bit in compiled code.

Trial ``i`` of seed ``s`` draws from ``np.random.default_rng(np.random.SeedSequence(s,
spawn_key=(i,)))`` (:mod:`dynshape.noise`): a PCG64 generator seeded through NumPy's SeedSequence,
whose ``standard_normal`` is NumPy's ziggurat. Building that generator in Python costs ~10 us per
trial, as much as simulating ~100 steps. Here the same three pieces run inside the kernels:

- :func:`seed_lane`: SeedSequence's entropy mixing and ``generate_state(4, uint64)``, then PCG64's
  ``srandom`` (NumPy ``bit_generator.pyx``, ``pcg64.h``), into a (4,) uint64 state
  (state high, state low, increment high, increment low);
- :func:`next_uint64`: the 128-bit LCG step and the XSL-RR output of PCG64;
- :func:`standard_normal`: NumPy's ``random_standard_normal`` (ziggurat, 256 boxes, the same tables,
  taken from numba's copy of NumPy's).

So the compiled path and ``Generator.standard_normal`` give identical numbers (the tests compare them
on millions of draws, tail and wedge cases included); nothing about the noise changes but its cost
(about 3.5 ns a draw, issue 27): the 128-bit product is one i128 ``mul``, the ziggurat's common path
has no unpredictable branch (its sign is a product with +-1.0), and the rare ~1.2 % of draws go out
of line to :func:`_rejected`. :func:`fill_lanes` draws lane by lane (see there why not vectorised).
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic
from numba.np.random._constants import fi_double, ki_double, wi_double, ziggurat_nor_inv_r, ziggurat_nor_r

import dynshape.numba_cache  # noqa: F401  (before the decorators: the kernels' cache key)

__all__ = ["fill_lanes", "fill_normal", "next_uint64", "seed_entropy", "seed_lane", "seed_stream",
           "seed_words", "standard_normal"]

_U = np.uint64
_M32 = _U(0xFFFFFFFF)
_INIT_A, _MULT_A = _U(0x43B0D7E5), _U(0x931E8875)
_INIT_B, _MULT_B = _U(0x8B51F9DD), _U(0x58F38DED)
_MIX_L, _MIX_R = _U(0xCA01F9DD), _U(0x4973F715)
_POOL = 4
_PCG_HI, _PCG_LO = _U(2549297995355413924), _U(4865540595714422341)
_KI = np.asarray(ki_double, dtype=np.uint64)
_WI = np.asarray(wi_double, dtype=np.float64)
_FI = np.asarray(fi_double, dtype=np.float64)
_NOR_R = float(ziggurat_nor_r)
_NOR_INV_R = float(ziggurat_nor_inv_r)


def seed_words(seed: int) -> np.ndarray:
    """The 32-bit words of a non-negative integer, least significant first ([0] for 0), as SeedSequence
    reads its entropy; (w,) uint64."""
    words = []
    value = int(seed)
    while value:
        words.append(value & 0xFFFFFFFF)
        value >>= 32
    return np.array(words or [0], dtype=np.uint64)


@njit(cache=True, nogil=True, fastmath=False, forceinline=True)
def _hashmix(value, hc):
    value ^= hc[0]
    hc[0] = (hc[0] * _MULT_A) & _M32
    value = (value * hc[0]) & _M32
    return value ^ (value >> _U(16))


@njit(cache=True, nogil=True, fastmath=False, forceinline=True)
def _mix(x, y):
    r = (_MIX_L * x - _MIX_R * y) & _M32
    return r ^ (r >> _U(16))


@intrinsic
def _mulhi(typingctx, a, b):
    """The high 64 bits of the 128-bit product of two uint64: one ``mul`` instruction (LLVM's i128)."""
    if a != types.uint64 or b != types.uint64:
        return None

    def codegen(context, builder, signature, args):
        wide = ir.IntType(128)
        prod = builder.mul(builder.zext(args[0], wide), builder.zext(args[1], wide))
        return builder.trunc(builder.lshr(prod, ir.Constant(wide, 64)), ir.IntType(64))

    return types.uint64(types.uint64, types.uint64), codegen


@njit(cache=True, nogil=True, fastmath=False, forceinline=True)
def _rotr(hi, lo):
    """PCG64's XSL-RR output of the state (hi, lo)."""
    x = hi ^ lo
    rot = hi >> _U(58)
    return (x >> rot) | (x << ((_U(64) - rot) & _U(63)))


@njit(cache=True, nogil=True, fastmath=False, forceinline=True)
def _advance(hi, lo, ihi, ilo, top):
    """state (hi, lo) <- state * MULT + inc (mod 2^128), inc = (ihi, ilo), top = the high 64 bits of
    lo * MULT's low word (:func:`_mulhi` of lo, _PCG_LO); the new (hi, lo)."""
    nhi = top + lo * _PCG_HI + hi * _PCG_LO
    nlo = lo * _PCG_LO
    lo2 = nlo + ilo
    return nhi + ihi + (_U(1) if lo2 < nlo else _U(0)), lo2


@njit(cache=True, nogil=True, fastmath=False, forceinline=True)
def _next(hi, lo, ihi, ilo):
    """PCG64's step and XSL-RR output on a state held in registers: (hi, lo, the 64-bit output)."""
    hi, lo = _advance(hi, lo, ihi, ilo, _mulhi(lo, _PCG_LO))
    return hi, lo, _rotr(hi, lo)


@njit(cache=True, nogil=True, fastmath=False, forceinline=True)
def _step(st):
    """state <- state * MULT + inc (mod 2^128) on st = (state hi, state lo, inc hi, inc lo)."""
    st[0], st[1] = _advance(st[0], st[1], st[2], st[3], _mulhi(st[1], _PCG_LO))


_NO_STREAM = np.zeros(0, dtype=np.uint64)


@njit(cache=True, nogil=True)
def seed_stream(words, trial, stream, st, pool, ent):
    """PCG64 state into st (4,) uint64 of ``default_rng(SeedSequence(seed, spawn_key=(trial, *stream)))``:
    ``words`` = :func:`seed_words` (seed), ``stream`` the 32-bit words of the spawn key's further entries
    (empty: the key ``(trial,)``); scratch ``pool`` (4,) and ``ent`` (>= max(len, 4) + 2 + len(stream),)
    uint64. SeedSequence's run entropy, padded to the pool size when there is a spawn key, then the
    key's words."""
    m = 0
    for w in range(words.size):
        ent[m] = words[w]
        m += 1
    while m < _POOL:
        ent[m] = _U(0)
        m += 1
    t = _U(trial)
    ent[m] = t & _M32
    m += 1
    if t >> _U(32):
        ent[m] = t >> _U(32)
        m += 1
    for w in range(stream.size):
        ent[m] = stream[w]
        m += 1
    seed_entropy(ent, m, st, pool)


@njit(cache=True, nogil=True)
def seed_lane(words, trial, st, pool, ent):
    """PCG64 state of ``default_rng(SeedSequence(seed, spawn_key=(trial,)))`` into st (4,) uint64
    (:func:`seed_stream` of no further key words)."""
    seed_stream(words, trial, _NO_STREAM, st, pool, ent)


@njit(cache=True, nogil=True)
def seed_entropy(ent, m, st, pool):
    """PCG64 state into st (4,) uint64 of a SeedSequence whose assembled entropy is ent[:m] (32-bit
    words, the run entropy padded to the pool size before a spawn key); overwrites ent[:4] with the
    generated state words. Scratch ``pool`` (4,) uint64."""
    hc = np.empty(1, dtype=np.uint64)
    hc[0] = _INIT_A
    for i in range(_POOL):
        pool[i] = _hashmix(ent[i], hc)
    for src in range(_POOL):
        for dst in range(_POOL):
            if src != dst:
                pool[dst] = _mix(pool[dst], _hashmix(pool[src], hc))
    for src in range(_POOL, m):
        for dst in range(_POOL):
            pool[dst] = _mix(pool[dst], _hashmix(ent[src], hc))
    # generate_state(4, uint64): eight 32-bit words, paired little-endian
    h = _INIT_B
    for k in range(4):
        pair = _U(0)
        for half in range(2):
            val = pool[(2 * k + half) % _POOL] ^ h
            h = (h * _MULT_B) & _M32
            val = (val * h) & _M32
            val ^= val >> _U(16)
            pair |= val << _U(32 * half)
        ent[k] = pair
    # pcg64 srandom: state 0, inc = (initseq << 1) | 1, step, state += initstate, step
    st[0] = _U(0)
    st[1] = _U(0)
    st[2] = (ent[2] << _U(1)) | (ent[3] >> _U(63))
    st[3] = (ent[3] << _U(1)) | _U(1)
    _step(st)
    lo = st[1] + ent[1]
    st[0] = st[0] + ent[0] + (_U(1) if lo < st[1] else _U(0))
    st[1] = lo
    _step(st)


@njit(cache=True, nogil=True, fastmath=False, forceinline=True)
def next_uint64(st):
    """PCG64's next 64-bit output (XSL-RR of the stepped state)."""
    st[0], st[1], r = _next(st[0], st[1], st[2], st[3])
    return r


@njit(cache=True, nogil=True, fastmath=False, forceinline=True)
def _double(hi, lo, ihi, ilo):
    hi, lo, r = _next(hi, lo, ihi, ilo)
    return hi, lo, float(r >> _U(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True, nogil=True)
def _rejected(hi, lo, ihi, ilo, r):
    """The ziggurat's rare path (about 1.2 % of draws): the wedges, the tail and the redraws after a
    rejection, from the first 64-bit word r; (hi, lo, the normal). Out of line so that the common path
    stays short."""
    while True:
        idx = int(r & _U(0xFF))
        r >>= _U(8)
        rabs = (r >> _U(1)) & _U(0x000FFFFFFFFFFFFF)
        x = float(rabs) * _WI[idx]
        if r & _U(1):
            x = -x
        if rabs < _KI[idx]:
            return hi, lo, x
        if idx == 0:
            while True:
                hi, lo, u = _double(hi, lo, ihi, ilo)
                xx = -_NOR_INV_R * np.log1p(-u)
                hi, lo, u = _double(hi, lo, ihi, ilo)
                yy = -np.log1p(-u)
                if yy + yy > xx * xx:
                    return hi, lo, (-(_NOR_R + xx) if (rabs >> _U(8)) & _U(1) else _NOR_R + xx)
        else:
            hi, lo, u = _double(hi, lo, ihi, ilo)
            if (_FI[idx - 1] - _FI[idx]) * u + _FI[idx] < np.exp(-0.5 * x * x):
                return hi, lo, x
        hi, lo, r = _next(hi, lo, ihi, ilo)


@njit(cache=True, nogil=True, fastmath=False, forceinline=True)
def _common(r):
    """The ziggurat's common path on the 64-bit output r: (accepted, the draw if accepted; taken
    ~98.8 % of the time). No data-dependent branch: the sign is a product with +-1.0 (exact), and
    rabs < 2^52 converts to float as a signed integer."""
    idx = r & _U(0xFF)
    rabs = (r >> _U(9)) & _U(0x000FFFFFFFFFFFFF)
    sign = 1.0 - 2.0 * float(np.int64((r >> _U(8)) & _U(1)))
    return rabs < _KI[idx], float(np.int64(rabs)) * _WI[idx] * sign


@njit(cache=True, nogil=True, fastmath=False, forceinline=True)
def _normal(hi, lo, ihi, ilo):
    """NumPy's ``random_standard_normal`` (ziggurat) on a PCG64 state in registers: (hi, lo, draw)."""
    hi, lo, r = _next(hi, lo, ihi, ilo)
    ok, x = _common(r)
    if ok:
        return hi, lo, x
    return _rejected(hi, lo, ihi, ilo, r)


@njit(cache=True, nogil=True, fastmath=False, forceinline=True)
def standard_normal(st):
    """One draw of NumPy's ``random_standard_normal`` (ziggurat) from the PCG64 state st."""
    st[0], st[1], x = _normal(st[0], st[1], st[2], st[3])
    return x


@njit(cache=True, nogil=True)
def fill_normal(words, first, scale, out):
    """out[b, s, j] = scale[j] * standard normal of trial ``first + b``, drawn in (s, j) order.

    Equal to ``trial_generator(seed, first + b).standard_normal(out[b].shape) * scale``.
    """
    st = np.empty(4, dtype=np.uint64)
    pool = np.empty(_POOL, dtype=np.uint64)
    ent = np.empty(words.size + _POOL + 2, dtype=np.uint64)
    for b in range(out.shape[0]):
        seed_lane(words, first + b, st, pool, ent)
        for s in range(out.shape[1]):
            for j in range(out.shape[2]):
                out[b, s, j] = standard_normal(st) * scale[j]


@njit(cache=True, nogil=True)
def fill_lanes(st, scale, out, nl):
    """out[j, ln] = scale[j] * the next standard normal of lane ln's state st[:, ln] (4, L), j in order.

    Lane by lane, each lane's state in registers for its draws, the 128-bit product one ``mul``
    (:func:`_next`), the ziggurat's rare path taken in line. It replaced (issue 27) a loop over the lanes
    per draw that LLVM vectorised (the product from 32-bit halves, the tables gathered, the rejected
    lanes found again in a second pass): on this 2-core AMD EPYC (Zen 5, AVX-512) the vectorised
    loop took 12.4-13.8 ns per three draws against 10.3-11.8 here (``benchmarks/mc_reference.py``'s
    ``noise``), its gathers and 64-bit multiplies costing more than the scalar ``mul`` and loads.
    Compiled without fast-math, so the product is rounded as NumPy rounds it (a caller's FMA
    contraction cannot fuse it into a following addition).
    """
    n = out.shape[0]
    for ln in range(nl):
        hi, lo, ihi, ilo = st[0, ln], st[1, ln], st[2, ln], st[3, ln]
        for j in range(n):
            hi, lo, r = _next(hi, lo, ihi, ilo)
            ok, x = _common(r)
            if not ok:
                hi, lo, x = _rejected(hi, lo, ihi, ilo, r)
            out[j, ln] = x * scale[j]
        st[0, ln] = hi
        st[1, ln] = lo
