"""Held-out evaluation of a sweep: the best configurations again, on seeds the search never saw.

A search that picks the best of many configurations on its own seeds overrates it: some of its lead
is luck on those seeds. The [holdout] table of a sweep file names other seeds and other methods; once
every training trial has run, the best `top` configurations run on the held-out seeds beside those
methods (and, for OV-RUF, beside the chosen configuration blind to interference, the velocity
ablation), into DIR/holdout.jsonl. Their summary is the held-out section of DIR/summary.md, and the
whole study, chosen configuration first, is DIR/tuned_<method>.json (ovruf.study.tuned reads it).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import mujoco

from ovruf import __version__
from ovruf.errors import UserError
from ovruf.study.aggregates import aggregate, paired_tests
from ovruf.study.stats import holm
from ovruf.study.sweep import Sweep, ablation
from ovruf.study.tuned import FORMAT
from ovruf.util.atomic import write_text
from ovruf.util.jsonutil import jsonable
from ovruf.util.markdown import cell, number, p_value, percent

CHOSEN, ABLATION, COMPARED = "chosen", "ablation", "compared"


@dataclass(frozen=True)
class HoldoutPlan:
    """What runs on the held-out seeds: the chosen configurations (best first), the first one's
    ablation (None unless the method is OV-RUF) and the compared methods."""

    chosen: tuple  # ovruf.study.sweep.Configuration
    ablation: object  # ovruf.navigation.Method | None
    compare: tuple  # ovruf.navigation.Method

    @property
    def methods(self) -> list:
        return ([c.method for c in self.chosen] + ([self.ablation] if self.ablation is not None else [])
                + list(self.compare))

    @property
    def roles(self) -> dict[str, str]:
        roles = {c.label: CHOSEN for c in self.chosen}
        if self.ablation is not None:
            roles[self.ablation.label] = ABLATION
        roles.update({m.label: COMPARED for m in self.compare})
        return roles


def training_complete(sweep: Sweep, records) -> bool:
    """Has every (configuration, seed) of the search a record? Only then is the best one known."""
    done = {(r["method"], int(r["seed"])) for r in records}
    return all((c.label, seed) in done for c in sweep.configurations for seed in sweep.seeds)


def plan_holdout(sweep: Sweep, rows) -> HoldoutPlan:
    """rows: sweep.summarize's of the complete search, best first."""
    configs = {c.label: c for c in sweep.configurations}
    chosen = tuple(configs[row["method"]] for row in rows[: sweep.holdout.top])
    blind = ablation(sweep, chosen[0])
    if blind is not None and blind.label in {m.label for m in sweep.holdout.compare}:
        raise UserError(f"{sweep.path}: holdout.compare: {blind.label!r} is the chosen configuration's "
                        "ablation, which runs anyway; leave it out")
    return HoldoutPlan(chosen, blind, sweep.holdout.compare)


def annotate(plan: HoldoutPlan, motion):
    """A held-out record: its role, its configuration's swept values (chosen ones) and the motion."""
    roles = plan.roles
    values = {c.label: jsonable(c.values) for c in plan.chosen}

    def add(record: dict) -> dict:
        label = record["method"]
        extra = {"holdout": roles[label], "opponent_motion": motion}
        if label in values:
            extra["sweep"] = values[label]
        return {**record, **extra}

    return add


def summarize_holdout(sweep: Sweep, plan: HoldoutPlan, records) -> dict:
    """Rows (plan order) and exact McNemar tests of the held-out records, with Holm's adjustment over
    all the tests: each chosen configuration against each compared method, and the first one against
    its ablation. `complete`: every held-out trial has its record."""
    order = {m.label: i for i, m in enumerate(plan.methods)}
    roles = plan.roles
    # by label and seed, so that the means' last bits never depend on the order records arrived in
    mine = sorted((r for r in records if r.get("method") in order),
                  key=lambda r: (order[r["method"]], int(r["seed"])))
    rows = aggregate(mine)
    for row in rows:
        row["role"] = roles[row["method"]]
    by_label: dict[str, list] = {}
    for r in mine:
        by_label.setdefault(r["method"], []).append(r)
    pairs = [(c.label, m.label) for c in plan.chosen for m in plan.compare]
    if plan.ablation is not None:
        pairs.append((plan.chosen[0].label, plan.ablation.label))
    tests = []
    for a, b in pairs:
        if a in by_label and b in by_label:
            tests.extend(paired_tests(by_label[a] + by_label[b]))  # one pair, a first
    for test, adjusted in zip(tests, holm([t["p"] for t in tests]), strict=True):
        test["p_holm"] = adjusted
    seeds = sweep.holdout.seeds
    done = {(r["method"], int(r["seed"])) for r in mine}
    complete = all((label, seed) in done for label in order for seed in seeds)
    return {"seeds": {"start": seeds.start, "count": len(seeds)}, "rows": rows, "tests": tests,
            "complete": complete}


# ------------------------------------------------------------------------------------------ Markdown


def holdout_markdown(sweep: Sweep, plan: HoldoutPlan, summary: dict) -> str:
    h = sweep.holdout
    train = f"{sweep.seed_start}..{sweep.seed_start + sweep.seed_count - 1}"
    held = f"{h.seed_start}..{h.seed_start + h.seed_count - 1}"
    chosen = ", ".join(f"`{cell(c.label)}`" for c in plan.chosen)
    lines = [
        "", "## Held-out seeds", "",
        f"The best {len(plan.chosen)} of the search on seeds {train} ({chosen}), run again on seeds "
        f"{held}, which the search never ran, beside "
        + (", ".join(f"`{cell(m.label)}`" for m in plan.compare) or "no other method")
        + (f", and the first one blind to interference (`{cell(plan.ablation.label)}`: "
           "interference_min_speed = inf, so that cases 2 and 4 never fire)" if plan.ablation else "")
        + ". Rates with Wilson 95 % intervals; time and path are means over successful trials. The tests "
        "are exact McNemar tests of success on the shared seeds, with Holm's adjustment over all the "
        "tests of the table.", "",
    ]
    team = sweep.team > 1
    if team:  # the tests pair team success (aggregates.paired_tests), shown beside the robots'
        lines[-2:-1] = [lines[-2].replace("exact McNemar tests of success", "exact McNemar tests of team "
                                          "success (every robot of a seed's trial arriving)")]
    head = ["method", "role", "trials", "success", "95 % CI",
            *(("team success", "95 % CI (team)") if team else ()), "collision", "time (s)", "path (m)"]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in summary["rows"]:
        teams = (f"| {percent(r['team_success_rate'], 1)} | {percent(r['team_success_ci_low'], 1)} to "
                 f"{percent(r['team_success_ci_high'], 1)} ") if team else ""
        lines.append(f"| `{cell(r['method'])}` | {r['role']} | {r['trials']} "
                     f"| {percent(r['success_rate'], 1)} "
                     f"| {percent(r['success_ci_low'], 1)} to {percent(r['success_ci_high'], 1)} {teams}"
                     f"| {percent(r['collision_rate'], 1)} | {number(r['mean_time_to_goal'])} "
                     f"| {number(r['mean_path_length'])} |")
    if summary["tests"]:
        lines += ["", "| A | B | shared seeds | only A succeeded | only B succeeded | p | Holm |",
                  "|---|---|---|---|---|---|---|"]
        for t in summary["tests"]:
            lines.append(f"| `{cell(t['a'])}` | `{cell(t['b'])}` | {t['pairs']} | {t['a_only']} "
                         f"| {t['b_only']} | {p_value(t['p'])} | {p_value(t['p_holm'])} |")
    if plan.ablation is not None:
        rate = "team_success_rate" if team else "success_rate"
        rates = {r["method"]: r[rate] for r in summary["rows"]}
        test = next((t for t in summary["tests"] if t["b"] == plan.ablation.label), None)
        if test is not None:
            lines += ["", f"Velocity ablation: `{cell(plan.chosen[0].label)}` succeeds on "
                      f"{percent(rates[test['a']], 1)} of the held-out seeds, blind to interference on "
                      f"{percent(rates[test['b']], 1)} ({test['a_only']} seeds only with, "
                      f"{test['b_only']} only without; p = {p_value(test['p'])})."]
    if not summary["complete"]:
        lines += ["", "Not every held-out trial has run yet: `--resume` completes them."]
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------- the study's result


_TRAINING_FIELDS = ("trials", "successes", "success_rate", "success_ci_low", "success_ci_high",
                    "mean_time_to_goal", "collision_rate")
_HOLDOUT_FIELDS = _TRAINING_FIELDS + ("mean_path_length", "mean_path_ratio", "case1", "case2", "case3",
                                      "case4", "case5")


def tuned_result(sweep: Sweep, rows, tests, plan: HoldoutPlan, summary: dict, robot,
                 commit: str | None) -> dict:
    """The study as one JSON document: the chosen configuration, how it was chosen, how it did on the
    held-out seeds, and what computed it. Nothing in it depends on the machine or the time, so the same
    study at the same code writes the same bytes."""
    best = plan.chosen[0]
    study = dict(sweep.document)
    if sweep.scenario is None:
        study["opponent_motion"] = sweep.opponent_motion  # a --opponent-motion flag's, too
    training = []
    for row in rows:
        test = tests.get(row["method"])
        training.append({"rank": row["rank"], "label": row["method"],
                         "values": {k: row[k] for k in sweep.keys},
                         **{k: row[k] for k in _TRAINING_FIELDS},
                         "p_vs_best": None if test is None else test["p"],
                         "p_vs_best_holm": None if test is None else test["p_holm"]})
    return jsonable({
        "format": FORMAT,
        "method": sweep.method,
        "label": best.label,
        "params": best.method.params_dict(),
        "values": best.values,
        "robot": robot or "default",
        "study": study,
        "training": {"seeds": {"start": sweep.seed_start, "count": sweep.seed_count}, "mode": sweep.mode,
                     "configurations": len(sweep.configurations), "rows": training},
        "holdout": {"seeds": summary["seeds"],
                    "ablation": None if plan.ablation is None else plan.ablation.label,
                    "rows": [{"label": r["method"], "role": r["role"], **{k: r[k] for k in _HOLDOUT_FIELDS}}
                             for r in summary["rows"]],
                    "tests": [{k: t[k] for k in ("a", "b", "pairs", "a_only", "b_only", "p", "p_holm")}
                              for t in summary["tests"]]},
        "provenance": {"ovruf_version": __version__, "mujoco_version": mujoco.__version__,
                       "git_commit": commit},
    })


def tuned_name(sweep: Sweep) -> str:
    return f"tuned_{sweep.method}.json"


def write_tuned(result: dict, path: str | Path) -> None:
    write_text(Path(path), json.dumps(result, indent=1, allow_nan=False) + "\n", "study result")
