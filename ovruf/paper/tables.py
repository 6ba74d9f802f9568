"""The paper's Table 1 and Table 2 beside ours: the comparison that opens `ovruf reproduce`'s summary.md.

The paper's figures are here as the paper prints them; paper.claims puts its claims to tests, and
report.summary writes the general tables that follow the comparison.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ovruf.protocol import GOAL_TOLERANCE, V_MAX
from ovruf.report.behaviors import opponents_line
from ovruf.report.summary import write_report
from ovruf.util.markdown import DASH, interval, number, p_value, percent

# The paper's Table 1 (success, path length m, time s, collision) and Table 2 (OV-RUF's case shares),
# as the paper prints them.
PAPER_TABLE1 = {
    "ruf": (0.74, 6.82, 8.45, 0.26),
    "fruf": (0.82, 6.15, 7.92, 0.18),
    "ovruf": (0.94, 5.43, 6.87, 0.06),
}
PAPER_NAMES = {"ruf": "conventional RUF", "fruf": "FRUF", "ovruf": "OV-RUF"}
PAPER_CASES = (0.42, 0.28, 0.08, 0.05, 0.17)
# the methods `ovruf reproduce` runs: the paper's three and the three peers
REPRODUCE_METHODS = ("ruf", "fruf", "ovruf", "apf", "uvf", "orca")


def _by_method(rows: Sequence[dict]) -> dict[str, dict]:
    return {r["method"]: r for r in rows}


def reproduce_markdown(rows: Sequence[dict], tests: Sequence[dict], records: Sequence[dict],
                       tuned: str | None = None) -> str:
    """Our Table 1 and Table 2 beside the paper's, and a note on where and why they differ.

    The note is written from the measured numbers: every claim in it is a comparison made here.
    tuned: the label of OV-RUF with tuned weights, if it ran: Table 2 gets its column.
    """
    ours = _by_method(rows)
    lines = ["# Reproduction of the paper's Table 1 and Table 2", ""]
    n_trials = sorted({r["trials"] for r in rows})
    motions = sorted({str(r["opponent_motion"]) for r in records if r.get("opponent_motion")})
    moving = "" if not motions else (" Opponent motion: " + ", ".join(motions) + (
        " (headings at random, aimed at nothing)." if motions == ["random"] else
        " (headings aimed at the robot's start-target line)." if motions == ["aimed"] else "."))
    lines += [f"The trial protocol of ovruf's docs/protocol.md, {', '.join(map(str, n_trials))} seeded "
              "trials per method, the same seeds (and so the same opponents on the same paths) for every "
              f"method.{moving} {opponents_line(records)}", "",
              "## Table 1", "",
              "| method | success (ours) | success (paper) | path length m (ours) | (paper) "
              "| time s (ours) | (paper) | collision (ours) | (paper) |",
              "|---|---|---|---|---|---|---|---|---|"]
    for name in list(PAPER_TABLE1) + [m for m in ours if m not in PAPER_TABLE1]:
        r = ours.get(name)
        paper = PAPER_TABLE1.get(name)
        ps = (DASH,) * 4 if paper is None else (
            percent(paper[0]), f"{paper[1]:.2f}", f"{paper[2]:.2f}", percent(paper[3]))
        if r is None:
            lines.append(f"| {name} | not run | {ps[0]} | – | {ps[1]} | – | {ps[2]} | – | {ps[3]} |")
            continue
        lines.append(
            f"| {name} | {percent(r['success_rate'])} {interval(r['success_ci_low'], r['success_ci_high'])} "
            f"| {ps[0]} | {number(r['mean_path_length'])} | {ps[1]} | {number(r['mean_time_to_goal'])} "
            f"| {ps[2]} | {percent(r['collision_rate'])} "
            f"{interval(r['collision_ci_low'], r['collision_ci_high'])} | {ps[3]} |")
    tuned_row = ours.get(tuned) if tuned else None
    lines += ["", "## Table 2: OV-RUF's case shares", "",
              "| case | ours | paper |" + (" ours, tuned weights |" if tuned_row else ""),
              "|---|---|---|" + ("---|" if tuned_row else "")]
    ov = ours.get("ovruf")
    for i in range(5):
        mine = percent(ov[f"case{i + 1}"], 1) if ov else "not run"
        extra = f" {percent(tuned_row[f'case{i + 1}'], 1)} |" if tuned_row else ""
        lines.append(f"| {i + 1} | {mine} | {percent(PAPER_CASES[i])} |{extra}")
    lines += ["", "## Where and why they differ", ""]
    lines += [f"- {s}" for s in _notes(ours, tests, records)]
    return "\n".join(lines) + "\n"


def _notes(ours: dict[str, dict], tests: Sequence[dict], records: Sequence[dict]) -> list[str]:
    notes = []
    # 1. Speed: the paper's rows against its own top speed, and ours.
    implied = {m: v[1] / v[2] for m, v in PAPER_TABLE1.items()}
    fast = [m for m, s in implied.items() if s > V_MAX]
    if fast:
        listed = ", ".join(f"{PAPER_NAMES[m]} {implied[m]:.2f}" for m in fast)
        measured = [(m, ours[m]["mean_path_length"] / ours[m]["mean_time_to_goal"])
                    for m in PAPER_TABLE1 if m in ours and ours[m]["mean_time_to_goal"]]
        text = (f"The paper's path lengths and times imply mean speeds (m/s) of {listed}, above its stated "
                f"top speed of {V_MAX} m/s, so its times cannot be matched by a robot that keeps to "
                "that limit.")
        if measured:
            text += " Ours, path over time on successful trials: " + ", ".join(
                f"{m} {s:.2f}" for m, s in measured) + " m/s."
        notes.append(text)
    # 2. Success rates: is the paper's figure inside our interval?
    for m, (p_succ, *_rest) in PAPER_TABLE1.items():
        r = ours.get(m)
        if r is None:
            continue
        inside = r["success_ci_low"] <= p_succ <= r["success_ci_high"]
        diff = 100 * (r["success_rate"] - p_succ)
        where = "inside" if inside else "outside"
        notes.append(f"{m}: success {100 * r['success_rate']:.0f} % against the paper's {100 * p_succ:.0f} % "
                     f"({diff:+.0f} points); the paper's figure is {where} our 95 % interval "
                     f"{interval(r['success_ci_low'], r['success_ci_high'])}.")
    # 3. Ranking and significance.
    ran = [m for m in PAPER_TABLE1 if m in ours]
    if len(ran) >= 2:
        ranked = sorted(ran, key=lambda m: -ours[m]["success_rate"])
        paper_rank = sorted(ran, key=lambda m: -PAPER_TABLE1[m][0])
        same = "the same as" if ranked == paper_rank else "not the same as"
        text = (f"By success our order is {' > '.join(ranked)}, {same} the paper's "
                f"({' > '.join(paper_rank)}).")
        pvals = [t for t in tests if {t["a"], t["b"]} <= set(ran) and "ovruf" in (t["a"], t["b"])]
        if pvals:
            text += " Paired exact McNemar tests against ovruf: " + "; ".join(
                f"{t['b'] if t['a'] == 'ovruf' else t['a']} p = {p_value(t['p'])}"
                f" ({'significant' if t['p'] < 0.05 else 'not significant'} at 5 %)" for t in pvals) + "."
        notes.append(text)
    # 4. The paper's failures are all collisions; are ours?
    if all(abs(v[0] + v[3] - 1.0) < 1e-9 for v in PAPER_TABLE1.values()):
        other = {m: ours[m]["timeout_rate"] + ours[m]["wall_rate"] + ours[m]["diverged_rate"] for m in ran}
        if any(v > 0 for v in other.values()):
            notes.append("In the paper success and collision add up to 100 % for every method, so it counts "
                         "no timeouts or wall hits. Here " + ", ".join(
                             f"{m} {100 * v:.0f} %" for m, v in other.items()) + " of trials ended "
                         "otherwise: a timeout, a wall contact or a diverged simulation.")
    # 4b. How close each method passes: the most direct paths and the smallest clearances.
    if len(ran) >= 2 and all(ours[m]["mean_path_ratio"] is not None for m in ran):
        direct = min(ran, key=lambda m: ours[m]["mean_path_ratio"])
        clear = [m for m in ran if ours[m]["mean_min_clearance"] is not None]
        count = {2: "two", 3: "three"}.get(len(ran), str(len(ran)))  # the paper's methods that ran
        text = (f"{direct} takes the most direct paths of the {count} (path ratio "
                + ", ".join(f"{m} {ours[m]['mean_path_ratio']:.3f}" for m in ran) + ")")
        if clear:
            tight = min(clear, key=lambda m: ours[m]["mean_min_clearance"])
            text += (f"; {tight} passes closest to the opponents (mean minimum clearance "
                     + ", ".join(f"{m} {ours[m]['mean_min_clearance']:.3f}" for m in clear) + " m)")
        worst = max(ran, key=lambda m: ours[m]["collision_rate"])
        text += f"; {worst} collides most ({100 * ours[worst]['collision_rate']:.0f} %)."
        notes.append(text)
    # 5. Path length depends on the course; compare it as a ratio.
    # path_ratio = path_length / (|T - S| - GOAL_TOLERANCE): give back |T - S|
    straight = [r["path_length"] / r["path_ratio"] + GOAL_TOLERANCE for r in records
                if r.get("path_ratio") and r.get("path_length")]
    if straight:
        ratios = ", ".join(f"{m} {number(ours[m]['mean_path_ratio'], 3)}" for m in ran)
        notes.append(f"The paper does not give its start-to-target distances; ours are "
                     f"{min(straight):.2f} to {max(straight):.2f} m (mean {np.mean(straight):.2f} m), so "
                     f"path lengths compare better as the ratio to the straight line: {ratios}.")
    # 6. Table 2's basis.
    if "ovruf" in ours:
        diffs = [abs(ours["ovruf"][f"case{i + 1}"] - PAPER_CASES[i]) for i in range(5)]
        i = int(np.argmax(diffs))
        notes.append(f"The paper's case shares come from one 'typical' 20 s run; ours are pooled over every "
                     f"control step of every ovruf trial until it ended. The largest gap is case {i + 1} "
                     f"({100 * ours['ovruf'][f'case{i + 1}']:.1f} % against {100 * PAPER_CASES[i]:.0f} %).")
    # 7. ORCA outside its assumption.
    if "orca" in ours:
        o = ours["orca"]
        notes.append(f"ORCA assumes reciprocity: every agent takes half of each avoidance. The scripted "
                     f"opponents keep to their paths and take none, so these trials test ORCA outside its "
                     f"assumption (collision {100 * o['collision_rate']:.0f} %, success "
                     f"{100 * o['success_rate']:.0f} %).")
    # 8. How much the sample can tell.
    n = min(r["trials"] for r in ours.values())
    half = 1.96 * math.sqrt(0.25 / n) if n else float("nan")
    notes.append(f"With {n} trials per method a 95 % interval on a success rate is up to ±{100 * half:.0f} "
                 "points wide; run more trials (--trials) to narrow it.")
    return notes


def reproduce_report(records: Sequence[dict], out_dir: str | Path, order: Sequence[str] | None = None,
                     appendix: str = "", tuned: str | None = None, plots: bool = True,
                     plot_seeds: Sequence[int] | None = None) -> tuple[dict[str, Path], list[dict]]:
    """report.summary.write_report with the paper comparison first (Table 2 with a column for the
    label `tuned`, if given), then `appendix` (Markdown: the claims), then the general tables;
    plot_seeds: the seeds of trajectories.png (None: the first three)."""

    def head(rows, tests, recs) -> str:
        return reproduce_markdown(rows, tests, recs, tuned) + appendix

    return write_report(records, out_dir, order=order, head=head, plots=plots, plot_seeds=plot_seeds)
