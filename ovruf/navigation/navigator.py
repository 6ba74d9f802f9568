"""Navigator: one method for a batch of n lock-stepped trials, with the speed law; NavOutput."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .orca import OrcaAgent
from .registry import Method, parse_method
from .speed import V_MAX, speed_law
from .terms import EPS, unit_xy


@dataclass(frozen=True)
class NavOutput:
    """One step's answer for n trials.

    F (n, 2) unit heading (zero only on the target); v_des (n,) desired forward speed (m/s);
    case (n,) int8 1..5; obstacle (n,) index of the obstacle answered to, -1 when the case is 5.
    """

    F: np.ndarray
    v_des: np.ndarray
    case: np.ndarray
    obstacle: np.ndarray


def _check(name, a, shape):
    a = np.asarray(a, dtype=np.float64)
    if a.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {a.shape}")
    return a


class Navigator:
    """A method driving n trials at once. Stateless methods are vectorised over the batch; ORCA keeps one
    pyrvo simulator per trial (reset(ids) gives those trials fresh agents).

    v_max (m/s) is the speed law's top speed (ORCA's preferred speed too).
    """

    def __init__(self, method: Method | str, n: int, v_max: float = V_MAX):
        self.method = method if isinstance(method, Method) else parse_method(method)
        if int(n) != n or n < 1:
            raise ValueError(f"n: expected a positive number of trials, got {n!r}")
        self.n = int(n)
        self.v_max = float(v_max)
        self._field = self.method.info.field
        self._agents = None if self._field else [OrcaAgent(self.method.params) for _ in range(self.n)]

    def reset(self, ids=None) -> None:
        """Trials `ids` (all if None) start again: ORCA builds new agents for them."""
        if self._agents is None:
            return
        for i in range(self.n) if ids is None else np.asarray(ids, dtype=np.int64).reshape(-1):
            self._agents[int(i)].reset()

    def step(self, H, theta, Vr, T, O, Vo, dt, ids=None, check: bool = True) -> NavOutput:
        """H, Vr, T (m, 2); theta (m,); O, Vo (m, K, 2); dt control period (s).

        ids: which of the n trials the m rows are (distinct indices; None: all n, in order). A
        batch whose trials come and go steps the ones running without a Navigator per subset:
        ORCA's agents are the trials', the other methods answer each row from that row alone.
        check=False skips the shape and index checks, for a caller whose arrays are float64 of
        those shapes and whose ids are valid by construction (the engine: a dozen checks a step are
        a tenth of RUF's cost). Unchecked, a negative id would silently pick another trial's ORCA agent.
        """
        if check:
            H, theta, Vr, T, O, Vo, ids = self._checked(H, theta, Vr, T, O, Vo, ids)
        HTn = np.hypot(T[:, 0] - H[:, 0], T[:, 1] - H[:, 1])
        if self._field is not None:
            F, case, obstacle = self._field(H, T, O, Vo, Vr, self.method.params)
            return NavOutput(F, speed_law(F, theta, HTn, self.v_max), case, obstacle)
        agents = self._agents if ids is None else [self._agents[i] for i in np.asarray(ids).tolist()]
        return self._orca(agents, H, theta, Vr, T, O, Vo, float(dt), HTn)

    def _checked(self, H, theta, Vr, T, O, Vo, ids):
        """step()'s inputs as float64 arrays of the shapes it needs; ValueError naming the first that
        is not."""
        if ids is None:
            n = self.n
        else:
            ids = np.asarray(ids)
            if ids.ndim != 1 or ids.dtype.kind not in "iu" or (len(ids) and not (
                    0 <= ids.min() and ids.max() < self.n)):
                raise ValueError(f"ids: expected a 1-D array of trial indices in [0, {self.n}), got {ids!r}")
            n = len(ids)
        H = _check("H", H, (n, 2))
        T = _check("T", T, (n, 2))
        Vr = _check("Vr", Vr, (n, 2))
        theta = _check("theta", theta, (n,))
        O = np.asarray(O, dtype=np.float64)
        if O.ndim != 3 or O.shape[0] != n or O.shape[2] != 2:
            raise ValueError(f"O: expected shape ({n}, K, 2), got {O.shape}")
        Vo = _check("Vo", Vo, O.shape)
        return H, theta, Vr, T, O, Vo, ids

    def _orca(self, agents, H, theta, Vr, T, O, Vo, dt, HTn) -> NavOutput:
        p = self.method.params
        Ax, Ay, _ = unit_xy(T[:, 0] - H[:, 0], T[:, 1] - H[:, 1])
        A = np.stack((Ax, Ay), axis=-1)
        # Preferred velocity: the speed law's v_des for F = A, along A.
        pref = speed_law(A, theta, HTn, self.v_max)[:, None] * A
        n = len(agents)
        V = np.empty((n, 2))
        for i, agent in enumerate(agents):  # pyrvo is one C++ object per trial
            V[i] = agent.velocity(H[i], Vr[i], pref[i], O[i], Vo[i], dt)
        Ux, Uy, speed = unit_xy(V[:, 0], V[:, 1])
        stopped = speed <= EPS  # ORCA answers "stand still": keep facing the target
        F = np.stack((np.where(stopped, Ax, Ux), np.where(stopped, Ay, Uy)), axis=-1)
        K = O.shape[1]
        at_target = HTn <= EPS
        if K == 0:
            case = np.full(n, 5, dtype=np.int8)
            obstacle = np.full(n, -1, dtype=np.int64)
        else:
            d = np.hypot(O[..., 0] - H[:, None, 0], O[..., 1] - H[:, None, 1])
            case = np.where((d <= p.R).any(axis=1) & ~at_target, 1, 5).astype(np.int8)
            # the nearest obstacle, as nearest_obstacle picks it: argmin of these d, ties to the lowest
            obstacle = np.where(case == 5, -1, d.argmin(axis=1))
        return NavOutput(F, speed, case, obstacle)
