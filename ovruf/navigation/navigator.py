"""Navigator: one method for a batch of n lock-stepped trials, with the speed law; NavOutput."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ovruf.errors import UserError, quote
from ovruf.navigation.fast import RingKernel, supports
from ovruf.navigation.obs import Obs, State
from ovruf.navigation.registry import Method, parse_method
from ovruf.navigation.speed import V_MAX, speed_law
from ovruf.util.plugins import located


@dataclass(frozen=True)
class NavOutput:
    """One step's answer for n trials.

    F (n, 2) unit heading (zero only on the target); v_des (n,) desired forward speed (m/s);
    case (n,) int8: the method's case of each row (1..5 for OV-RUF), 0 for a method without cases;
    obstacle (n,) index of the obstacle answered to, -1 when none (the case is 5, or the method
    does not say).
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
    """A method driving n trials at once: the method's object from its factory(params, n), stepped
    over any subset of the n trials by ids (stateless methods answer each row from that row alone;
    ORCA keeps one pyrvo simulator per trial). reset(ids) starts those trials again.

    v_max (m/s) is the speed law's top speed (ORCA's preferred speed too).
    """

    def __init__(self, method: Method | str, n: int, v_max: float = V_MAX):
        self.method = method if isinstance(method, Method) else parse_method(method)
        if int(n) != n or n < 1:
            raise ValueError(f"n: expected a positive number of trials, got {quote(n)}")
        self.n = int(n)
        self.v_max = float(v_max)
        self.info = self.method.info
        self._trusted = self.info.built_in
        self._impl = self._call("factory", self.info.factory, self.method.params, self.n)
        if not callable(getattr(self._impl, "step", None)):
            raise UserError(f"method {self.info.name}: factory(params, n) returned {self._impl!r}, which "
                            "has no step(obs); a stateless function takes (obs, params)")
        self._reset = getattr(self._impl, "reset", None)
        self._allowed = np.array(list(self.info.case_names), dtype=np.int64)
        # the built-in field functions are called as they are (the factory's object is the same
        # function behind an Obs); a clock is built for the methods that may read it
        self._field = self.info.field if self._trusted else None
        self.needs_clock = not self._trusted
        # RUF, FRUF and OV-RUF on the compiled path (ovruf.navigation.kernels), the same bits as the field
        # functions; None with OVRUF_NUMBA=0 or another method
        self.kernel = RingKernel([self.method]) if supports(self.method) else None
        self._rows0 = np.zeros(0, dtype=np.int64)

    def reset(self, ids=None) -> None:
        """Trials `ids` (all if None) start again (ORCA: new agents)."""
        if self._reset is None:
            return
        ids = np.arange(self.n) if ids is None else np.asarray(ids, dtype=np.int64).reshape(-1)
        self._call("reset", self._reset, ids)

    def step(self, H, theta, Vr, T, O, Vo, dt, ids=None, check: bool = True, omega=None,
             t=None, teammate=None) -> NavOutput:
        """H, Vr, T (m, 2); theta (m,); O, Vo (m, K, 2); dt control period (s); omega (m,) yaw rate
        and t (m,) the trials' times (zeros if None); teammate (m, K) bool, which obstacles are
        teammates (a team's trial; None: none is), shown to a method as obs.teammate.

        ids: which of the n trials the m rows are (distinct indices; None: all n, in order). A
        batch whose trials come and go steps the ones running without a Navigator per subset.
        check=False skips the shape and index checks, for a caller whose arrays are float64 of
        those shapes and whose ids are valid by construction (the engine: a dozen checks a step are
        a tenth of RUF's cost). Unchecked, a negative id would silently pick another trial's state.
        """
        if check:
            H, theta, Vr, T, O, Vo, ids = self._checked(H, theta, Vr, T, O, Vo, ids)
        if self.kernel is not None and O.shape[1] > 0:
            m = len(H)
            if len(self._rows0) != m:
                self._rows0 = np.zeros(m, dtype=np.int64)  # every row is method 0
            return NavOutput(*self.kernel.step(self._rows0, H, T, O, Vo, theta, self.v_max))
        if self._field is not None:
            # a built-in field function: straight to it, without an Obs (a few us a call)
            HTn = np.hypot(T[:, 0] - H[:, 0], T[:, 1] - H[:, 1])
            F, case, obstacle = self._field(H, T, O, Vo, Vr, self.method.params)
            return NavOutput(F, speed_law(F, theta, HTn, self.v_max), case, obstacle)
        m = len(H)
        if omega is None:
            omega = np.zeros(m)
        if t is None:
            t = np.zeros(m)
        obs = Obs(State(H, theta, omega, Vr, T, O, Vo, ids, dt, t=t, teammate=teammate), self.v_max)
        if self._trusted:
            F, v_des, case, obstacle = self._impl.step(obs)
        else:
            F, v_des, case, obstacle = self._user_output(self._call("step", self._impl.step, obs), m)
        if v_des is None:
            v_des = speed_law(F, theta, obs.HT_norm, self.v_max)
        return NavOutput(F, v_des, case, obstacle)

    def _call(self, what, fn, *args):
        """A user's code, its failures a UserError naming the method, its file and line."""
        if self._trusted:
            return fn(*args)
        try:
            return fn(*args)
        except UserError:
            raise
        except Exception as exc:
            raise UserError(f"method {self.info.name}: {what}: {located(exc)}") from exc

    def _user_output(self, out, m):
        """(F, v_des, case, obstacle) from what a user's step returned, checked against m rows."""
        name = self.info.name
        if isinstance(out, NavOutput):
            out = (out.F, out.v_des, out.case, out.obstacle)
        elif not isinstance(out, tuple):
            out = (out,)
        if not 1 <= len(out) <= 4:
            raise UserError(f"method {name}: step returned {len(out)} values; expected F, or "
                            "(F, v_des) or (F, v_des, case)")
        F, v_des, case, obstacle = (*out, None, None, None)[:4]
        F = np.asarray(F, dtype=np.float64)
        if F.shape != (m, 2):
            raise UserError(f"method {name}: step returned F of shape {F.shape} for {m} rows; "
                            f"expected ({m}, 2)")
        if v_des is not None:
            v_des = np.asarray(v_des, dtype=np.float64)
            if v_des.shape != (m,):
                raise UserError(f"method {name}: step returned v_des of shape {v_des.shape} for {m} "
                                f"rows; expected ({m},) or None (the speed law)")
        if case is None:
            if self.info.cases:
                raise UserError(f"method {name}: step returned no cases, but the method was registered "
                                f"with cases {self._allowed.tolist()}: return (F, v_des, case)")
            case = np.zeros(m, dtype=np.int8)
        else:
            if not self.info.cases:
                raise UserError(f"method {name}: step returned cases, but the method was registered "
                                "without them: register_method(..., cases={1: 'name', ...})")
            case = np.asarray(case)
            if case.shape != (m,) or case.dtype.kind not in "iu" or not np.isin(case, self._allowed).all():
                raise UserError(f"method {name}: step returned cases {np.unique(case).tolist()} of shape "
                                f"{case.shape}; expected ({m},) integers among its cases "
                                f"{self._allowed.tolist()}")
            case = case.astype(np.int8)
        if obstacle is None:
            obstacle = np.full(m, -1, dtype=np.int64)
        else:
            obstacle = np.asarray(obstacle)
            if obstacle.shape != (m,) or obstacle.dtype.kind not in "iu":
                raise UserError(f"method {name}: step returned obstacle of shape {obstacle.shape}; "
                                f"expected ({m},) integer indices (-1: none)")
        return F, v_des, case, obstacle

    def _checked(self, H, theta, Vr, T, O, Vo, ids):
        """step()'s inputs as float64 arrays of the shapes it needs; ValueError naming the first that
        is not."""
        if ids is None:
            n = self.n
        else:
            ids = np.asarray(ids)
            if ids.ndim != 1 or ids.dtype.kind not in "iu" or (len(ids) and not (
                    0 <= ids.min() and ids.max() < self.n)):
                raise ValueError(f"ids: expected a 1-D array of trial indices in [0, {self.n}), got "
                                 f"{quote(ids)}")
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
