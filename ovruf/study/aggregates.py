"""Aggregates of a method over its records: the summary.csv columns, and the paired tests of success.

docs/protocol.md, "Aggregates of a method". Records are dicts, one line of trials.jsonl each; a value
that is undefined (a mean over no successes) is None.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from ovruf.navigation.registry import METHODS
from ovruf.study.stats import mcnemar_exact, wilson
from ovruf.trial import outcomes as outcome_registry
from ovruf.trial.metrics import N_CASES
from ovruf.trial.outcomes import OUTCOMES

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
# A team's run (records with team > 1, one per robot): the rates above are over robots; these are
# over its trials (a seed's team), and collision_team over robots. Only where a team ran, so that a
# one-robot summary keeps its columns.
TEAM_COLUMNS = (
    "team", "team_trials", "team_successes", "team_success_rate", "team_success_ci_low",
    "team_success_ci_high", "collision_team_rate", "collision_team_ci_low", "collision_team_ci_high",
    "mean_team_crossings",
)


def outcome_columns(name: str) -> tuple[str, ...]:
    """A registered outcome's columns (beyond the built-in ones): its rate and Wilson interval."""
    return (f"{name}_rate", f"{name}_ci_low", f"{name}_ci_high")


def all_columns() -> tuple[str, ...]:
    """ALL_COLUMNS, then the columns of every outcome registered beyond the built-in ones, in the
    registry's order (read now: a plugin's outcome registered after import is there)."""
    extra = [c for o in outcome_registry.registered() if o.name not in outcome_registry.BUILT_IN
             for c in outcome_columns(o.name)]
    return ALL_COLUMNS + tuple(extra)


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
        out = {c: row[c] for c in columns}
        if any(int(r.get("team", 1)) > 1 for r in recs):
            out.update(_team_row(recs))
        rows.append(out)
    return rows


def _team_row(recs: list[dict]) -> dict:
    """TEAM_COLUMNS of one method's records: a trial is a seed's team (its robots share team_success
    and team_crossings), so rates over trials count each seed once."""
    trials = {}
    for r in recs:
        trials.setdefault(int(r["seed"]), r)
    n, robots = len(trials), len(recs)
    won = sum(bool(r.get("team_success")) for r in trials.values())
    hit = sum(r["outcome"] == "collision_team" for r in recs)
    row = {"team": max(int(r.get("team", 1)) for r in recs), "team_trials": n, "team_successes": won,
           "team_success_rate": won / n, "collision_team_rate": hit / robots}
    row["team_success_ci_low"], row["team_success_ci_high"] = wilson(won, n)
    row["collision_team_ci_low"], row["collision_team_ci_high"] = wilson(hit, robots)
    row["mean_team_crossings"] = float(np.mean([r.get("team_crossings", 0) for r in trials.values()]))
    return row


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
    """The exact McNemar test of success for every pair of methods, on the seeds both ran (a team's
    records: of team success, every robot of the seed's trial arriving).

    Each row: a, b, pairs (shared seeds), a_only, b_only (seeds only one of them succeeded on), p.
    """
    groups = _group(records)
    # a team's records (one per robot, each with the trial's team_success): the team's success
    by_seed = {m: {int(r["seed"]): r["team_success"] if "team_success" in r else r["outcome"] == "success"
                   for r in recs} for m, recs in groups.items()}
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
