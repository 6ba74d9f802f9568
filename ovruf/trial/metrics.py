"""The metrics of one trial, from its log (the arrays the engine saves).

docs/protocol.md, "Metrics of one trial". Values a JSON file cannot hold (NaN, infinity) come out as
None. The aggregates over many trials and their statistics are ovruf.study's (aggregates, stats).
"""

from __future__ import annotations

import json
import math

import numpy as np

from ovruf.errors import quote
from ovruf.protocol import GOAL_TOLERANCE, OPPONENT_RADIUS, ROBOT_RADIUS
from ovruf.trial import kernels
from ovruf.trial.outcomes import OUTCOMES, known
from ovruf.util import jit

N_CASES = 5  # the summary's case columns case1..case5: the shares of each method's own cases 1..5


def _finite_or_none(x: float) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def _radii(log: dict) -> float:
    """Robot plus opponent radius: from the log's meta when it says (a custom robot has its own)."""
    robot, opponent = ROBOT_RADIUS, OPPONENT_RADIUS
    meta = log.get("meta")
    if meta is not None:
        try:
            info = json.loads(str(meta[()] if isinstance(meta, np.ndarray) else meta))
            robot = float(info.get("robot_radius", robot))
            opponent = float(info.get("opponent_radius", opponent))
        except (ValueError, TypeError, AttributeError):
            pass  # a log without usable meta keeps the protocol's radii
    return robot + opponent


def _norm2(x: np.ndarray) -> np.ndarray:
    """np.linalg.norm(x, axis=-1) for real (..., 2) x, to the bit: its sqrt(add.reduce(x * x, -1)),
    where a reduction of two values is their sum, without the reduction's strided inner loop (a
    fifth of a trial's end)."""
    s = x * x
    return np.sqrt(s[..., 0] + s[..., 1])


def trial_metrics(log: dict, outcome: str, time_to_goal: float | None, dt_control: float = 0.01,
                  r: float = 0.25, n_cases: int | None = N_CASES, radii: float | None = None) -> dict:
    """The per-trial metrics of docs/protocol.md from a trial log (see docs/internals.md for its arrays).

    - path_length: sum of |dH| over the logged control steps;
    - path_ratio: path_length / (|T - S| - 0.1), the straight line to the goal circle;
    - min_clearance: min over steps and opponents of centre distance minus both radii (None if K = 0;
      the radii are the meta's robot_radius and opponent_radius when the log has them, else 0.1 each;
      radii, when given, is their sum, the meta then unread);
    - danger_share: share of steps whose nearest opponent centre is within r;
    - case_shares: share of steps in each case 1..n_cases (the method's highest case number; None
      for a method without cases, n_cases None: its log's cases are all 0);
    - turning_effort: mean |omega|; energy: sum of the log's power (the wheels' mean |tau * omega| over
      each control step) times dt_control.
    """
    if not known(outcome):
        raise ValueError(f"outcome: must be one of {', '.join(OUTCOMES)}, got {quote(outcome)}")
    pose = np.asarray(log["robot_pose"], dtype=float)
    n = pose.shape[0]
    if n == 0:
        raise ValueError("robot_pose: the log has no steps")
    straight = float(np.linalg.norm(np.subtract(log["target"], log["start"]))) - GOAL_TOLERANCE
    radii = _radii(log) if radii is None else float(radii)
    opp = np.asarray(log["opp_pos"], dtype=float).reshape(n, -1, 2)
    omega = np.asarray(log["omega"], dtype=float).reshape(-1)
    power = np.asarray(log["power"], dtype=float).reshape(-1)
    if jit.ENABLED and opp.shape[1] and omega.shape == power.shape == (n,) and pose.ndim == 2:
        # the reductions in one compiled call (ovruf.trial.kernels.trial_sums), numpy's bits
        path_length, nearest_min, danger, abs_omega, energy_sum = kernels.trial_sums(
            np.ascontiguousarray(pose), np.ascontiguousarray(opp), np.ascontiguousarray(omega),
            np.ascontiguousarray(power), float(r))
        min_clearance = nearest_min - radii
        danger_share = danger / n
        turning_effort = abs_omega / n
    else:
        h = pose[:, :2]
        path_length = float(np.sum(_norm2(np.diff(h, axis=0))))
        if opp.shape[1]:
            d = _norm2(opp - h[:, None, :])  # (N, K) centre distances
            nearest = d.min(axis=1)
            min_clearance = float(nearest.min()) - radii
            danger_share = float(np.mean(nearest <= r))
        else:
            min_clearance, danger_share = float("nan"), 0.0
        turning_effort = float(np.mean(np.abs(omega))) if omega.size else 0.0
        energy_sum = np.sum(power)
    path_ratio = path_length / straight if straight > 0 else float("nan")

    case = np.asarray(log["case"]).astype(np.int64).reshape(-1)
    if case.size != n:
        raise ValueError(f"case: {case.size} steps, but robot_pose has {n}")
    if n_cases is None:
        if np.any(case != 0):
            raise ValueError(f"case: a method without cases logs 0, got {sorted(set(case.tolist()))}")
        case_shares = None
    else:
        # a method with cases labels every step with one of them (Navigator checks a user's)
        if np.any((case < 1) | (case > n_cases)):
            raise ValueError(f"case: values must be 1..{n_cases}, got {sorted(set(case.tolist()))}")
        case_shares = (np.bincount(case, minlength=n_cases + 1)[1:] / n).tolist()

    return {
        "outcome": outcome,
        "time_to_goal": float(time_to_goal) if outcome == "success" and time_to_goal is not None else None,
        "path_length": path_length,
        "path_ratio": _finite_or_none(path_ratio),
        "min_clearance": _finite_or_none(min_clearance),
        "danger_share": danger_share,
        "case_shares": case_shares,
        "turning_effort": float(turning_effort),
        "energy": float(energy_sum * dt_control),
        "steps": int(n),
    }
