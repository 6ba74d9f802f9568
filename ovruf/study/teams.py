"""A team's trial as one record, for the paired comparisons of seeds (ovruf.paper's claims and its
perception section), which pair one trial of a method with one of another on each seed.

A team's run holds a record per robot (docs/protocol.md, "Teams"). Taking any one of them for the
trial would judge the team on one robot; `by_trial` gives each trial one record instead:

- outcome: `success` when every robot succeeded (the trial's team_success); else `collision` when
  any robot met an opponent; else the first other ending in robot order (collision_team, wall,
  timeout, diverged or a plugin's);
- path_length and time_to_goal: the mean over the robots (None unless every robot has one);
- steps: the robots' steps summed, and case_shares their step-weighted mean, so that a share pooled
  over trials weighs every robot's control step once.

A one-robot record is its own trial, unchanged.
"""

from __future__ import annotations

from collections.abc import Iterable

MEANS = ("path_length", "time_to_goal")


def by_trial(records: Iterable[dict]) -> list[dict]:
    """One record per trial, in the order of each trial's first record (see the module's docstring)."""
    groups: dict[tuple, list[dict]] = {}
    for r in records:
        key = (r["method"], r["seed"]) if int(r.get("team", 1) or 1) > 1 else (id(r),)
        groups.setdefault(key, []).append(r)
    return [recs[0] if len(recs) == 1 and int(recs[0].get("team", 1) or 1) == 1 else team_record(recs)
            for recs in groups.values()]


def team_record(recs: list[dict]) -> dict:
    """The record standing for one team trial's robot records (robot order)."""
    recs = sorted(recs, key=lambda r: r.get("robot_index", 0))
    outcomes = [r["outcome"] for r in recs]
    if all(o == "success" for o in outcomes):
        outcome = "success"
    elif "collision" in outcomes:
        outcome = "collision"
    else:
        outcome = next(o for o in outcomes if o != "success")
    out = {**recs[0], "outcome": outcome, "robots": len(recs)}
    out.pop("robot_index", None)
    for key in MEANS:
        values = [r.get(key) for r in recs]
        out[key] = None if any(v is None for v in values) else sum(values) / len(values)
    steps = [int(r.get("steps") or 0) for r in recs]
    out["steps"] = sum(steps)
    shares = [r.get("case_shares") for r in recs]
    if all(shares) and len({len(s) for s in shares}) == 1 and out["steps"]:
        out["case_shares"] = [sum(s[c] * n for s, n in zip(shares, steps, strict=True)) / out["steps"]
                              for c in range(len(shares[0]))]
    return out


__all__ = ["by_trial", "team_record"]
