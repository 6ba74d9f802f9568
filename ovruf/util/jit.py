"""The numba plumbing of the compiled hot path: the switch, the cache, the jit decorator, numpy's
scalar semantics for kernels, and the warm-up.

The kernels themselves sit beside the numpy functions they repeat (ovruf.navigation.kernels,
ovruf.sim.kernels, ovruf.opponents.kernels, ovruf.trial.kernels, ovruf.trial.teamkernels); the
numpy functions stay the reference and each kernel gives their bits (tests/test_compiled.py).

OVRUF_NUMBA=0 in the environment, or numba missing, turns the compiled path off (ENABLED False):
every caller then runs the numpy functions. Callers read `jit.ENABLED` at call time, so that a test
can turn it off for one comparison.

Compiled code is cached on disk (numba's cache=True). numba caches beside the source by default,
which a wheel's site-packages may not allow: NUMBA_CACHE_DIR is set to the user's cache
($XDG_CACHE_HOME/ovruf/numba, else ~/.cache/ovruf/numba) when it is unset, before numba loads.
numba keys a cached kernel on its own file only: a kernel bakes in the constants it imports from
its numpy twin at compile time, so a changed constant reaches the kernel once the kernel's file
changes too (or the cache is cleared).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np


def _cache_dir() -> str:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return str(Path(base) / "ovruf" / "numba")


# numba reads NUMBA_CACHE_DIR when it is first imported
os.environ.setdefault("NUMBA_CACHE_DIR", _cache_dir())

# OVRUF_NUMBA=0 does not even import numba (a tenth of a second of every command's start)
_OFF = os.environ.get("OVRUF_NUMBA", "1").strip().lower() in ("0", "false", "no", "off")
numba = None
if not _OFF:
    try:
        import numba
    except ImportError:  # the numpy path then serves every call
        numba = None

ENABLED = numba is not None


def jit(fn):
    """numba.njit, cached and releasing the GIL; the plain Python function when numba is off."""
    return numba.njit(cache=True, nogil=True)(fn) if numba is not None else fn


TWO_PI = 2.0 * np.pi
PI = np.pi


# numpy's elementwise semantics, NaN included: np.maximum / np.minimum propagate a NaN in either
# argument and, of two equal values (0.0 and -0.0), give the second; np.sign gives NaN for NaN

@jit
def maximum(a, b):
    if a > b or a != a:
        return a
    return b


@jit
def minimum(a, b):
    if a < b or a != a:
        return a
    return b


@jit
def sign(x):
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    if x == 0.0:
        return 0.0
    return x


@jit
def wrap(a):
    """ovruf.util.angles.wrap: pi - mod(pi - a, 2 pi), with np.mod's float rule (npy_divmod)."""
    x = PI - a
    m = np.fmod(x, TWO_PI)
    if m != 0.0:  # a NaN too, which stays NaN
        if m < 0.0:
            m += TWO_PI
    else:
        m = 0.0
    return PI - m


@jit
def _pairwise_block(a, lo, n):
    """numpy's pairwise sum of a[lo:lo + n] for n <= 128 (its block: 8 accumulators)."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r0 = a[lo]
    r1 = a[lo + 1]
    r2 = a[lo + 2]
    r3 = a[lo + 3]
    r4 = a[lo + 4]
    r5 = a[lo + 5]
    r6 = a[lo + 6]
    r7 = a[lo + 7]
    i = 8
    end = n - (n % 8)
    while i < end:
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@jit
def pairwise_sum(a, n):
    """np.sum of a contiguous a[:n]: numpy's pairwise sum, its halving (to a multiple of 8) above
    128 values done with an explicit stack, not by recursion (numba's cache loads recursive
    functions badly)."""
    if n <= 128:
        return _pairwise_block(a, 0, n)
    tasks = np.empty((3 * 64, 3), dtype=np.int64)  # (combine?, lo, n); depth <= log2(n / 128) + 1
    vals = np.empty(64)
    t = 1
    v = 0
    tasks[0, 0] = 0
    tasks[0, 1] = 0
    tasks[0, 2] = n
    while t > 0:
        t -= 1
        kind = tasks[t, 0]
        lo = tasks[t, 1]
        m = tasks[t, 2]
        if kind == 1:
            vals[v - 2] = vals[v - 2] + vals[v - 1]
            v -= 1
        elif m <= 128:
            vals[v] = _pairwise_block(a, lo, m)
            v += 1
        else:
            m2 = m // 2
            m2 -= m2 % 8
            tasks[t, 0] = 1  # the sum of the two halves, after both
            tasks[t + 1, 0] = 0  # the second half, evaluated after the first
            tasks[t + 1, 1] = lo + m2
            tasks[t + 1, 2] = m - m2
            tasks[t + 2, 0] = 0
            tasks[t + 2, 1] = lo
            tasks[t + 2, 2] = m2
            t += 3
    return 0.0 + vals[0]


# -- the compile cost ------------------------------------------------------------------------------

# each kernel module adds the call that warms its kernels (on a tiny batch); warm_up runs those of
# the modules imported so far, so that this layer names none of the layers above it
_WARM_UPS: list[Callable[[], object]] = []


def warms(fn: Callable[[], object]) -> Callable[[], object]:
    """Register fn, a kernel module's warm-up, for warm_up(); returns it."""
    _WARM_UPS.append(fn)
    return fn


def warm_up() -> float:
    """Call the imported kernel modules' warm-ups (compiling their kernels, or loading them from the
    cache); the seconds it took. 0 when the compiled path is off. Import ovruf.trial.task first for
    every kernel of a trial."""
    if not ENABLED:
        return 0.0
    t0 = time.perf_counter()
    for fn in _WARM_UPS:
        fn()
    return time.perf_counter() - t0

