"""Metrics of one trial, aggregates of a method, Wilson intervals and the exact McNemar test.

Everything here follows docs/protocol.md ("Metrics of one trial", "Aggregates of a method") and works on
plain numbers: a trial log (the arrays the engine saves) and records (dicts, one line of trials.jsonl).
Values a JSON file cannot hold (NaN, infinity) come out as None.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Sequence
from fractions import Fraction

import numpy as np

from ovruf.errors import quote
from ovruf.navigation.registry import METHODS
from ovruf.protocol import GOAL_TOLERANCE, OPPONENT_RADIUS, ROBOT_RADIUS
from ovruf.trial import kernels
from ovruf.trial import outcomes as outcome_registry
from ovruf.trial.outcomes import OUTCOMES
from ovruf.util import jit

N_CASES = 5  # the summary's case columns case1..case5: the shares of each method's own cases 1..5

# The summary.csv columns the issue asks for, in order; extras follow them.
SUMMARY_COLUMNS = (
    "method", "trials", "success_rate", "success_ci_low", "success_ci_high", "collision_rate",
    "wall_rate", "timeout_rate", "mean_time_to_goal", "mean_path_length", "mean_path_ratio",
    "case1", "case2", "case3", "case4", "case5",
)
EXTRA_COLUMNS = (
    "std_time_to_goal", "std_path_length", "std_path_ratio", "diverged_rate",
    "collision_ci_low", "collision_ci_high", "wall_ci_low", "wall_ci_high",
    "timeout_ci_low", "timeout_ci_high", "successes",
    "mean_min_clearance", "mean_danger_share", "mean_turning_effort", "mean_energy",
    "case_names",
)
ALL_COLUMNS = SUMMARY_COLUMNS + EXTRA_COLUMNS


def outcome_columns(name: str) -> tuple[str, ...]:
    """A registered outcome's columns (beyond the built-in ones): its rate and Wilson interval."""
    return (f"{name}_rate", f"{name}_ci_low", f"{name}_ci_high")


def all_columns() -> tuple[str, ...]:
    """ALL_COLUMNS, then the columns of every outcome registered beyond the built-in ones, in the
    registry's order (read now: a plugin's outcome registered after import is there)."""
    extra = [c for o in outcome_registry.registered() if o.name not in outcome_registry.BUILT_IN
             for c in outcome_columns(o.name)]
    return ALL_COLUMNS + tuple(extra)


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
    if outcome not in OUTCOMES:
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
    only_a = int(np.sum(a & ~b))
    only_b = int(np.sum(~a & b))
    n = only_a + only_b
    if n == 0:
        return 1.0
    # Exact rational arithmetic: no underflow for large n, and ties come out exactly 1.
    tail = Fraction(sum(math.comb(n, i) for i in range(min(only_a, only_b) + 1)), 2**n)
    return float(min(Fraction(1), 2 * tail))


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


def _mean_std(values: list[float]) -> tuple[float | None, float | None]:
    if not values:
        return None, None
    arr = np.asarray(values, dtype=float)
    std = float(np.std(arr, ddof=1)) if arr.size > 1 else None
    return float(np.mean(arr)), std


def _group(records: Iterable[dict]) -> dict[str, list[dict]]:
    groups: dict[str, list[dict]] = {}
    for rec in records:
        groups.setdefault(str(rec["method"]), []).append(rec)
    return groups


def aggregate(records: Iterable[dict]) -> list[dict]:
    """One row per method (in the order methods first appear): the summary.csv columns, then extras.

    Rates are shares of all trials of the method; means and standard deviations of time, path length
    and path ratio are over its successful trials (None when there are none); case shares are pooled
    over every control step of every trial (Table 2's "share of the run"), weighting each trial by its
    `steps` when the records carry it; None for a method without cases (case_shares None), and
    for a case number beyond the method's. Outcomes registered beyond the built-in ones add their
    rate and interval (all_columns()).
    """
    rows = []
    columns = all_columns()
    names = tuple(OUTCOMES)
    extra = [o for o in names if o not in outcome_registry.BUILT_IN]
    for method, recs in _group(records).items():
        n = len(recs)
        counts = {o: sum(r["outcome"] == o for r in recs) for o in names}
        wins = [r for r in recs if r["outcome"] == "success"]
        row: dict = {"method": method, "trials": n}
        row["success_rate"] = counts["success"] / n
        row["success_ci_low"], row["success_ci_high"] = wilson(counts["success"], n)
        for o in ("collision", "wall", "timeout"):
            row[f"{o}_rate"] = counts[o] / n
        means = {}
        for key in ("time_to_goal", "path_length", "path_ratio"):
            means[key] = _mean_std([r[key] for r in wins if r.get(key) is not None])
            row[f"mean_{key}"] = means[key][0]
        # pooled over the trials that report cases (a record without case_shares has none to pool)
        pooled = _pooled_cases([r for r in recs if isinstance(r.get("case_shares"), list)
                                and r["case_shares"]])
        for i in range(N_CASES):
            row[f"case{i + 1}"] = pooled[i]
        for key in ("time_to_goal", "path_length", "path_ratio"):
            row[f"std_{key}"] = means[key][1]
        row["diverged_rate"] = counts["diverged"] / n
        for o in ("collision", "wall", "timeout"):
            row[f"{o}_ci_low"], row[f"{o}_ci_high"] = wilson(counts[o], n)
        row["successes"] = counts["success"]
        for key in ("min_clearance", "danger_share", "turning_effort", "energy"):
            row[f"mean_{key}"] = _mean_std([r[key] for r in recs if r.get(key) is not None])[0]
        row["case_names"] = case_names(recs)
        for o in extra:
            row[f"{o}_rate"] = counts[o] / n
            row[f"{o}_ci_low"], row[f"{o}_ci_high"] = wilson(counts[o], n)
        rows.append({c: row[c] for c in columns})
    return rows


def case_names(recs: list[dict]) -> str | None:
    """What case1..case5 mean for the method of `recs`: its own cases, "1 stop; 2 free", from the
    registry entry its records name; None (an empty cell) for a method without cases, and when they
    name no method this process knows (records written elsewhere, a plugin not loaded)."""

    names = {r.get("name") for r in recs}
    info = METHODS.get(names.pop()) if len(names) == 1 else None
    return "; ".join(f"{c} {name}" for c, name in info.cases) if info is not None and info.cases else None


def parse_case_names(text: str | None) -> tuple[tuple[int, str], ...] | None:
    """case_names' text back into ((number, name), ...); None stays None (a case name has no ';')."""
    if text is None:
        return None
    out = []
    for item in filter(None, (part.strip() for part in str(text).split(";"))):
        number, _, name = item.partition(" ")
        out.append((int(number), name))
    return tuple(out)


def _pooled_cases(recs: list[dict]) -> list[float | None]:
    """Cases 1..N_CASES pooled over the steps of recs (their case_shares, lists of any length, cases
    1 to its length); None for a case beyond all of them, and all None without records."""
    if not recs:
        return [None] * N_CASES
    weights = np.array([float(r.get("steps") or 1) for r in recs])
    width = max(len(r["case_shares"]) for r in recs)
    shares = np.zeros((len(recs), max(width, N_CASES)))
    for i, r in enumerate(recs):
        shares[i, :len(r["case_shares"])] = r["case_shares"]
    pooled = (weights @ shares) / weights.sum()
    return [float(pooled[i]) if i < width else None for i in range(N_CASES)]


def paired_tests(records: Iterable[dict]) -> list[dict]:
    """The exact McNemar test of success for every pair of methods, on the seeds both ran.

    Each row: a, b, pairs (shared seeds), a_only, b_only (seeds only one of them succeeded on), p.
    """
    groups = _group(records)
    by_seed = {m: {int(r["seed"]): r["outcome"] == "success" for r in recs} for m, recs in groups.items()}
    names = list(groups)
    out = []
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            seeds = sorted(set(by_seed[a]) & set(by_seed[b]))
            sa = np.array([by_seed[a][s] for s in seeds], dtype=bool)
            sb = np.array([by_seed[b][s] for s in seeds], dtype=bool)
            out.append({"a": a, "b": b, "pairs": len(seeds), "a_only": int(np.sum(sa & ~sb)),
                        "b_only": int(np.sum(~sa & sb)), "p": mcnemar_exact(sa, sb)})
    return out
