"""The compiled path of the ring methods (RUF, FRUF, OV-RUF): ovruf.navigation.kernels behind the
numpy functions' interface, for the Navigator and the task's navigation part.

RingKernel(methods) holds the methods' parameters as tables; step(method, H, T, O, Vo, theta, v_max)
answers every row with its own method (method (m,): an index into methods) in two kernel calls and
one numpy arctan2 between them (gamma; numpy's, whose bits the kernels cannot repeat).
"""

from __future__ import annotations

import numpy as np

from ovruf.navigation import kernels
from ovruf.navigation.fruf import _HIGH, _LOW, _MID, W_UNIVERSE, _term_table
from ovruf.navigation.params import OVRUFParams
from ovruf.util import jit

KINDS = {"ruf": kernels.RUF, "fruf": kernels.FRUF, "ovruf": kernels.OVRUF}
_FUZZY_TABLES = np.ascontiguousarray(np.stack((_LOW, _MID, _HIGH, W_UNIVERSE)))


def supports(method) -> bool:
    """Whether the compiled path answers this Method exactly as its numpy function does: a built-in
    ring method with its own parameter type (and the compiled path on)."""
    info = getattr(method, "info", None)
    return (jit.ENABLED and info is not None and info.built_in and method.name in KINDS
            and isinstance(method.params, OVRUFParams))


def _fuzzy_row(r: float, R: float) -> np.ndarray:
    """FRUF's term table as (4, 6): a, b - a, d, d - c of fruf._term_table, whose shoulder rows the
    kernel knows (0 and 3 on the left, 2 and 5 on the right)."""
    a, ba, dd, dc, lo, hi = _term_table(float(r), float(R))
    if [i for i, _ in lo] != [0, 3] or [i for i, _ in hi] != [2, 5] or [e for _, e in lo] != [0.0, 0.0] \
            or hi[0][1] != np.inf or hi[1][1] != np.pi:
        raise AssertionError("fruf's term table changed shape: update ovruf.navigation.kernels._fuzzy_gain")
    return np.stack((a[:, 0], ba[:, 0], dd[:, 0], dc[:, 0]))


class RingKernel:
    """The compiled RUF / FRUF / OV-RUF for a list of Methods (each supports())."""

    def __init__(self, methods):
        self.kinds = np.array([KINDS[m.name] for m in methods], dtype=np.int64)
        self.P = np.zeros((len(methods), kernels.N_RING_PARAMS))
        self.FZ = np.zeros((len(methods), 4, 6))
        for j, m in enumerate(methods):
            p = m.params
            self.P[j] = (p.r, p.R, p.gamma_threshold, *p.weights, p.interference_min_speed)
            if m.name == "fruf":
                self.FZ[j] = _fuzzy_row(p.r, p.R)
        self.needs_gamma = bool((self.kinds != kernels.RUF).any())
        self._zeros = np.zeros(0)

    def step(self, method, H, T, O, Vo, theta, v_max):
        """(F, v_des, case, obstacle) of answer_nearest + speed_law; O, Vo (m, K, 2) with K >= 1."""
        index, gy, gx = kernels.ring_nearest(H, T, O)
        gamma = np.arctan2(gy, gx) if self.needs_gamma else gy
        return kernels.ring_finish(method, self.kinds, self.P, self.FZ, _FUZZY_TABLES, H, T, O, Vo, theta,
                                   index, gamma, float(v_max))
