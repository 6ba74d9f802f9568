"""The statistics of the reports: Wilson intervals, the exact McNemar and sign tests, Holm's adjustment.

Plain numbers in, plain numbers out (docs/protocol.md, "Aggregates of a method"); exact rational
arithmetic where a tail probability could underflow.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from fractions import Fraction

import numpy as np


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval for k successes in n trials; (0, 1) when n = 0 (nothing is known)."""
    if n < 0 or not 0 <= k <= n:
        raise ValueError(f"k, n: need 0 <= k <= n, got k={k}, n={n}")
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    z2 = z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    # At k = 0 and k = n one end is exactly 0 or 1; rounding must not put it a hair inside.
    low = 0.0 if k == 0 else max(0.0, centre - half)
    high = 1.0 if k == n else min(1.0, centre + half)
    return (low, high)


def mcnemar_exact(a_success: Sequence[bool], b_success: Sequence[bool]) -> float:
    """Exact two-sided McNemar test on paired outcomes: a binomial(n, 1/2) test on the discordant pairs.

    p = min(1, 2 * P[X <= min(b, c)]) with b, c the pairs only A, only B won, n = b + c; 1 if n = 0.
    """
    a = np.asarray(a_success, dtype=bool)
    b = np.asarray(b_success, dtype=bool)
    if a.shape != b.shape:
        raise ValueError(f"a_success, b_success: need the same pairs, got {a.shape} and {b.shape}")
    return sign_test(int(np.sum(a & ~b)), int(np.sum(~a & b)))


def sign_test(b: int, c: int) -> float:
    """Exact two-sided sign test of b pairs against c (ties left out): McNemar's p from the counts.

    p = min(1, 2 * P[X <= min(b, c)]), X ~ Binomial(b + c, 1/2); 1 if b + c = 0.
    """
    if isinstance(b, bool) or isinstance(c, bool) or int(b) != b or int(c) != c or b < 0 or c < 0:
        raise ValueError(f"b, c: need counts >= 0, got b={b!r}, c={c!r}")
    b, c = int(b), int(c)
    n = b + c
    if n == 0:
        return 1.0
    # Exact rational arithmetic: no underflow for large n, and ties come out exactly 1.
    tail = Fraction(sum(math.comb(n, i) for i in range(min(b, c) + 1)), 2**n)
    return float(min(Fraction(1), 2 * tail))


def holm(pvalues: Sequence[float]) -> list[float]:
    """Holm's step-down adjustment of a family of p-values, in the order given.

    The i-th smallest p (i = 1..m) becomes max over j <= i of min(1, (m - j + 1) p_(j)): reject where
    the adjusted p is below alpha and the family's error rate stays at most alpha.
    """
    m = len(pvalues)
    order = sorted(range(m), key=lambda i: (pvalues[i], i))
    out = [1.0] * m
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * float(pvalues[i])))
        out[i] = running
    return out
