"""The six built-in methods, registered through register_method as a user's method would be.

The five stateless ones (OV-RUF, RUF, FRUF, APF, UVF) are pure field functions answered over the
whole batch in one call, with the speed law; ORCA keeps one pyrvo simulator per trial.
"""

from __future__ import annotations

import numpy as np

from ovruf.navigation.apf import APFParams, apf_with_nearest
from ovruf.navigation.fruf import fruf
from ovruf.navigation.nearest import answer_nearest
from ovruf.navigation.orca import OrcaAgent, OrcaParams
from ovruf.navigation.ovruf import ov_ruf
from ovruf.navigation.palette import builtin_case_colours
from ovruf.navigation.params import OVRUFParams
from ovruf.navigation.registry import METHODS, register_method
from ovruf.navigation.ruf import ruf
from ovruf.navigation.speed import speed_law
from ovruf.navigation.terms import EPS, unit_xy
from ovruf.navigation.uvf import UVFParams, uvf

# OV-RUF's own cases (docs/methods.md, paper eq. 5); the others label a step inside R case 1
OVRUF_CASES = {1: "reactive", 2: "reactive, interfering", 3: "danger", 4: "danger, interfering",
               5: "free"}
INSIDE_R_CASES = {1: "inside R", 5: "free"}


def _coloured(cases: dict[int, str]) -> dict[int, tuple]:
    """{number: (name, colour)}: the built-ins name their colours as a user's method may."""
    colours = builtin_case_colours(cases)
    return {c: (name, colours[c]) for c, name in cases.items()}


def _ovruf(H, T, O, Vo, Vr, params):
    return answer_nearest(ov_ruf, H, T, O, Vo, params)


def _ruf(H, T, O, Vo, Vr, params):
    return answer_nearest(ruf, H, T, O, Vo, params)


def _fruf(H, T, O, Vo, Vr, params):
    return answer_nearest(fruf, H, T, O, Vo, params)


def _uvf(H, T, O, Vo, Vr, params):
    return answer_nearest(uvf, H, T, O, Vo, params, Vr=Vr)


def _apf(H, T, O, Vo, Vr, params):
    F, case, index = apf_with_nearest(H, T, O, Vo, params)
    return F, case, np.where(case == 5, -1, index)


class Field:
    """A stateless field function over the batch: F and the case from (H, T, O, Vo, Vr); the speed
    law gives v_des (step returns None for it)."""

    def __init__(self, field, params):
        self.field, self.params = field, params

    def reset(self, ids) -> None:
        pass

    def step(self, obs):
        F, case, obstacle = self.field(obs.H, obs.T, obs.O, obs.Vo, obs.Vr, self.params)
        return F, None, case, obstacle


def _field_factory(field):
    def factory(params, n):
        return Field(field, params)

    factory.__doc__ = f"{field.__name__} over the batch"
    return factory


class Orca:
    """ORCA for n trials: one OrcaAgent (pyrvo simulator) per trial, stepped row by row."""

    def __init__(self, params: OrcaParams, n: int):
        self.params = params
        self.agents = [OrcaAgent(params) for _ in range(n)]

    def reset(self, ids) -> None:
        for i in np.asarray(ids, dtype=np.int64).reshape(-1).tolist():
            self.agents[i].reset()

    def step(self, obs):
        p = self.params
        H, T, O, Vo, Vr = obs.H, obs.T, obs.O, obs.Vo, obs.Vr
        HTn = obs.HT_norm
        Ax, Ay, _ = unit_xy(T[:, 0] - H[:, 0], T[:, 1] - H[:, 1])
        A = np.stack((Ax, Ay), axis=-1)
        # Preferred velocity: the speed law's v_des for F = A, along A.
        pref = speed_law(A, obs.theta, HTn, obs.v_max)[:, None] * A
        agents = self.agents if obs.ids is None else [self.agents[i] for i in np.asarray(obs.ids).tolist()]
        n = len(agents)
        dt = float(obs.dt)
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
        return F, speed, case, obstacle


for _name, _field, _params, _keys, _cases, _summary in (
    ("ovruf", _ovruf, OVRUFParams, None, OVRUF_CASES,
     "OV-RUF: ring field informed by the obstacle's velocity (the paper's method)"),
    ("ruf", _ruf, OVRUFParams, ("r", "R"), INSIDE_R_CASES, "conventional ring univector field (baseline)"),
    ("fruf", _fruf, OVRUFParams, ("r", "R"), INSIDE_R_CASES, "ring field with a fuzzy gain (baseline)"),
    ("apf", _apf, APFParams, None, INSIDE_R_CASES, "artificial potential field (Khatib)"),
    ("uvf", _uvf, UVFParams, None, INSIDE_R_CASES, "univector field with a moving virtual obstacle"),
):
    register_method(_name, _field_factory(_field), summary=_summary, params=_params, cases=_coloured(_cases),
                    keys=_keys, rings=True, field=_field, kind="factory")
register_method("orca", Orca, summary="ORCA through pyrvo (assumes reciprocal avoidance)", params=OrcaParams,
                cases=_coloured(INSIDE_R_CASES), rings=False)
METHODS.seal()  # the six above are the built-ins: trusted, and never replaced
