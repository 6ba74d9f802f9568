"""A sweep's summary: one row per configuration, best first, and each against the best by an exact
McNemar test (ovruf.report.sweep writes them as summary.csv, summary.md and the heatmap)."""

from __future__ import annotations

import math

from ovruf.study.aggregates import TEAM_COLUMNS, aggregate, paired_tests
from ovruf.study.stats import holm
from ovruf.study.sweep import Sweep
from ovruf.trial import outcomes as outcome_registry

# Summary columns after the label and the swept parameters; rates are over all trials of a
# configuration, means over its successful trials (aggregates.aggregate).
SUMMARY_COLUMNS = (
    "trials", "successes", "success_rate", "success_ci_low", "success_ci_high", "mean_time_to_goal",
    "collision_rate", "wall_rate", "timeout_rate", "diverged_rate", "mean_path_length",
    "mean_path_ratio", "mean_min_clearance",
)


def summary_columns() -> tuple[str, ...]:
    """SUMMARY_COLUMNS, then the rate of each outcome registered beyond the built-in ones."""
    return SUMMARY_COLUMNS + tuple(f"{o.name}_rate" for o in outcome_registry.registered()
                                   if o.name not in outcome_registry.BUILT_IN)


def summarize(sweep: Sweep, records) -> list[dict]:
    """One row per configuration that has records, best first.

    Best: the higher success rate, then the higher Wilson lower bound (more trials), then the shorter
    mean time to goal, then the file's order. A team's sweep (team > 1) ranks by team success first
    (every robot of a trial arriving: what its paired tests compare), then as above, and its rows
    carry the team's columns (aggregates.TEAM_COLUMNS).
    """
    order = {c.label: i for i, c in enumerate(sweep.configurations)}
    configs = {c.label: c for c in sweep.configurations}
    # by configuration and seed: the sums, and so the last bits of the means, never depend on the
    # order the trials arrived in (Ray chunks, --resume)
    mine = sorted((r for r in records if r.get("method") in configs),
                  key=lambda r: (order[r["method"]], int(r["seed"])))
    rows = []
    for agg in aggregate(mine):
        config = configs[agg["method"]]
        row = {"method": agg["method"]}
        row.update({key: config.values[key] for key in sweep.keys})
        row.update({c: agg[c] for c in summary_columns()})
        row.update({c: agg[c] for c in TEAM_COLUMNS if c in agg})
        rows.append(row)

    def best(row):
        time = row["mean_time_to_goal"]
        team = (-row["team_success_rate"], -row["team_success_ci_low"]) if "team_success_rate" in row else ()
        return (*team, -row["success_rate"], -row["success_ci_low"], math.inf if time is None else time,
                order[row["method"]])

    rows.sort(key=best)
    for rank, row in enumerate(rows, 1):
        row["rank"] = rank
    return rows


def paired_against_best(rows: list[dict], records) -> dict[str, dict]:
    """Exact McNemar test of each configuration against the best one, on their shared seeds, with its
    Holm-adjusted p ("p_holm") over all of them: the best was picked from many, and some of the others
    would look worse than it by chance alone."""
    if len(rows) < 2:
        return {}
    best = rows[0]["method"]
    labels = {row["method"] for row in rows}
    chosen = [r for r in records if r.get("method") in labels]
    out = {}
    for test in paired_tests(chosen):
        if best in (test["a"], test["b"]):
            other = test["b"] if test["a"] == best else test["a"]
            out[other] = dict(test)
    for test, adjusted in zip(out.values(), holm([t["p"] for t in out.values()]), strict=True):
        test["p_holm"] = adjusted
    return out
