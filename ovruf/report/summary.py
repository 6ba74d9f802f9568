"""Reports of a run: summary.csv, summary.md, PNG plots, and the paper comparison of `ovruf reproduce`.

Inputs are the records of trials.jsonl (and, for trajectories, the trial logs they point to). Nothing
here runs physics. Plots use matplotlib's Agg backend, so no display is needed.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ovruf.protocol import FIELD, GOAL_TOLERANCE, V_MAX
from ovruf.report.behaviors import behaviors_of, opponents_line
from ovruf.report.plotfit import fit
from ovruf.study.aggregates import aggregate, all_columns, paired_tests, parse_case_names
from ovruf.trial import outcomes as outcome_registry
from ovruf.trial.metrics import N_CASES
from ovruf.util.atomic import atomic_path, write_text
from ovruf.util.files import log_file
from ovruf.util.markdown import DASH, cell, interval, number, p_value, percent

# The paper's Table 1 (success, path length m, time s, collision) and Table 2 (OV-RUF's case shares),
# as the paper prints them.
PAPER_TABLE1 = {
    "ruf": (0.74, 6.82, 8.45, 0.26),
    "fruf": (0.82, 6.15, 7.92, 0.18),
    "ovruf": (0.94, 5.43, 6.87, 0.06),
}
PAPER_NAMES = {"ruf": "conventional RUF", "fruf": "FRUF", "ovruf": "OV-RUF"}
PAPER_CASES = (0.42, 0.28, 0.08, 0.05, 0.17)
REPRODUCE_METHODS = ("ruf", "fruf", "ovruf", "apf", "uvf", "orca")


def _pm(mean: float | None, std: float | None, digits: int = 2) -> str:
    if mean is None:
        return DASH
    return f"{mean:.{digits}f}" + ("" if std is None else f" ± {std:.{digits}f}")


def _save(fig, path: Path) -> None:
    try:
        with atomic_path(path, "plot") as tmp:
            fig.savefig(tmp)
    finally:
        _pyplot().close(fig)


def write_csv(rows: Sequence[dict], path: Path) -> None:
    """One row per method; empty cells where a value is undefined (no successes, say)."""
    with atomic_path(path, "summary") as tmp, open(tmp, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        columns = all_columns()  # with the registered outcomes' columns
        w.writerow(columns)
        for row in rows:
            w.writerow(["" if row.get(c) is None else row[c] for c in columns])


def fixed_scenes(records: Sequence[dict]) -> dict[str, str]:
    """Methods whose trials all ran one fixed scene: label -> the scene's name.

    The physics is deterministic, so such trials are copies of one trial: a rate over them is that
    trial's outcome, and neither an interval nor a paired test means anything. Protocol scenes are
    named per seed ("protocol:7"): several of them never share a name, and one is a sample of the
    protocol, whose interval does mean something.
    """
    scenes: dict[str, set] = {}
    counts: dict[str, int] = {}
    for r in records:
        scenes.setdefault(r["method"], set()).add(r.get("scenario"))
        counts[r["method"]] = counts.get(r["method"], 0) + 1
    # records without a scene name (written by hand, or by other tools) are taken as seeded
    return {m: str(name) for m, s in scenes.items() if len(s) == 1 for name in s
            if name is not None and (counts[m] > 1 or not str(name).startswith("protocol:"))}


def summary_markdown(rows: Sequence[dict], tests: Sequence[dict], title: str = "Trials") -> str:
    """rows: aggregates.aggregate's; a row with `repeats_of` (a fixed scene's name) has no intervals."""
    lines = [f"# {title}", ""]
    repeats = {r["method"]: r["repeats_of"] for r in rows if r.get("repeats_of")}
    # outcomes registered beyond the built-in ones (a plugin's) get a column each, after diverged
    extra = [o.name for o in outcome_registry.registered() if o.name not in outcome_registry.BUILT_IN]
    if repeats:
        lines += [f"{', '.join(repeats)}: every trial ran the fixed scene "
                  f"{', '.join(sorted(set(repeats.values())))}. The physics is deterministic, so more "
                  "trials of it would repeat the first: no interval or paired test is given for them.",
                  ""]
    lines += [
        "Rates are over all trials of a method, with Wilson 95 % intervals in brackets; time, path "
        "length and path ratio are mean ± standard deviation over its successful trials.", "",
        "| method | trials | success | collision | wall | timeout | diverged | "
        + "".join(f"{o} | " for o in extra)
        + "time to goal (s) | path length (m) | path ratio |",
        "|---|---|---|---|---|---|---|" + "---|" * len(extra) + "---|---|---|",
    ]
    for r in rows:
        rep = r.get("repeats_of")
        others = "".join(f"| {percent(r[f'{o}_rate'])} " for o in extra)
        lines.append(
            f"| {cell(r['method'])} | {r['trials']}{' identical' if rep and r['trials'] > 1 else ''} "
            f"| {percent(r['success_rate'])} "
            f"{'' if rep else interval(r['success_ci_low'], r['success_ci_high'])} "
            f"| {percent(r['collision_rate'])} "
            f"{'' if rep else interval(r['collision_ci_low'], r['collision_ci_high'])} "
            f"| {percent(r['wall_rate'])} "
            f"| {percent(r['timeout_rate'])} | {percent(r['diverged_rate'])} {others}"
            f"| {_pm(r['mean_time_to_goal'], r['std_time_to_goal'])} "
            f"| {_pm(r['mean_path_length'], r['std_path_length'])} "
            f"| {_pm(r['mean_path_ratio'], r['std_path_ratio'], 3)} |")
    lines += ["", "## Case shares", "",
              "Share of control steps in each of the method's own cases (`ovruf methods` lists them), "
              "pooled over all trials; one table for the methods that share their cases."]
    lines += _case_tables(rows)
    lines += ["", "## Paired comparison of success (exact McNemar test)", ""]
    if tests:
        lines += ["On the seeds both methods ran: how often only one of them succeeded, and the two-sided "
                  "exact p-value of the difference.", "",
                  "| A | B | shared seeds | only A succeeded | only B succeeded | p |",
                  "|---|---|---|---|---|---|"]
        for t in tests:
            lines.append(f"| {cell(t['a'])} | {cell(t['b'])} | {t['pairs']} | {t['a_only']} | {t['b_only']} "
                         f"| {p_value(t['p'])} |")
    elif len(rows) > 1 and repeats:
        lines.append("A fixed scene gives each method one trial, repeated: there is nothing to test.")
    else:
        lines.append("Only one method ran: nothing to compare.")
    return "\n".join(lines) + "\n"


def _case_tables(rows: Sequence[dict]) -> list[str]:
    """The case shares, a table per set of cases, each column headed by a case's own number and name
    (cases 1..N_CASES, the summary's columns); rows whose method is not known get "case 1".."case 5",
    and rows without case shares none."""
    groups: dict = {}
    for r in rows:
        cases = parse_case_names(r.get("case_names"))
        if cases is None and all(r.get(f"case{i}") is None for i in range(1, N_CASES + 1)):
            cases = ()  # a method without cases
        groups.setdefault(cases, []).append(r)
    lines = []
    for cases, members in groups.items():
        shown = [(i, f"case {i}") for i in range(1, N_CASES + 1)] if cases is None else \
            [(c, f"{c} {name}") for c, name in cases if c <= N_CASES]
        lines += ["", "| method | " + "".join(f"{cell(h)} | " for _, h in shown)
                  + "min clearance (m) | time in danger |", "|---|" + "---|" * (len(shown) + 2)]
        for r in members:
            shares = "".join(f"{percent(r[f'case{c}'], 1)} | " for c, _ in shown)
            lines.append(f"| {cell(r['method'])} | {shares}{number(r['mean_min_clearance'], 3)} "
                         f"| {percent(r['mean_danger_share'], 1)} |")
        beyond = [f"{c} {name}" for c, name in cases or () if c > N_CASES]
        if cases == ():
            lines += ["", f"{', '.join(cell(r['method']) for r in members)}: no cases."]
        elif beyond:
            lines += ["", f"Cases above {N_CASES} ({'; '.join(beyond)}): their shares are in each "
                      "record's case_shares (trials.jsonl)."]
    return lines


# ---------------------------------------------------------------------------------------------------
# The paper comparison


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


# ---------------------------------------------------------------------------------------------------
# Plots


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")  # files only; never needs a display
    import matplotlib.pyplot as plt

    return plt


def plot_success(rows: Sequence[dict], path: Path) -> None:
    """Success rate per method with its Wilson 95 % interval as error bars."""
    plt = _pyplot()
    names = [r["method"] for r in rows]
    rate = np.array([r["success_rate"] for r in rows]) * 100
    # a method that ran one fixed scene has no interval (fixed_scenes): no error bar
    lo = np.maximum(rate - np.array([r["success_ci_low"] if r["success_ci_low"] is not None
                                     else r["success_rate"] for r in rows]) * 100, 0.0)
    hi = np.maximum(np.array([r["success_ci_high"] if r["success_ci_high"] is not None
                              else r["success_rate"] for r in rows]) * 100 - rate, 0.0)
    fig, ax = plt.subplots(figsize=(max(4.0, 1.1 * len(rows) + 2), 3.6), dpi=120, layout="constrained")
    x = np.arange(len(rows))
    ax.bar(x, rate, color="tab:blue", alpha=0.8)
    ax.errorbar(x, rate, yerr=[lo, hi], fmt="none", ecolor="black", capsize=4)
    ax.set_xticks(x, names, rotation=20 if len(rows) > 4 else 0, ha="right" if len(rows) > 4 else "center")
    ax.set_ylim(0, 105)
    ax.set_ylabel("success (%)")
    title = ax.set_title("Success rate, Wilson 95 % intervals")
    ax.grid(axis="y", alpha=0.3)
    fit(fig, titles=[title])
    _save(fig, path)


def _resolve_log(record: dict, out_dir: Path) -> Path | None:
    path = log_file(record, out_dir)
    return path if path is not None and path.exists() else None


# The robot's last position, by outcome. No shape is used twice on the plot: "*" is the target,
# "^" the start, a hollow "o" an opponent.
_MARKERS = {"success": "o", "collision": "X", "wall": "s", "timeout": "D", "diverged": "P"}
_OTHER = "h"  # an outcome this table does not know


def _trajectory_key(outcomes: Sequence[str]) -> list:
    """The key's entries: the line styles, then every marker on the plot with what it marks (the
    outcome markers for `outcomes` only, "other" for any outcome _MARKERS lacks). Grey, since each
    seed has its own colour."""
    from matplotlib.lines import Line2D

    grey = "0.25"
    handles = [
        Line2D([], [], color=grey, lw=1.6, label="robot path (a colour per seed)"),
        Line2D([], [], color=grey, lw=0.7, ls="--", label="opponent path (as logged)"),
        Line2D([], [], color=grey, ls="none", marker="o", mfc="none", ms=5,
               label="opponent when the trial ended"),
        Line2D([], [], color=grey, ls="none", marker="^", ms=6, label="robot start"),
        Line2D([], [], color=grey, ls="none", marker="*", ms=10, label="target"),
    ]
    for outcome in outcomes:
        handles.append(Line2D([], [], color=grey, ls="none", marker=_MARKERS.get(outcome, _OTHER), ms=7,
                              mec="black", label=f"robot's end: {outcome}"))
    return handles


def plot_trajectories(records: Sequence[dict], out_dir: Path, path: Path, per_method: int = 3) -> int:
    """Robot paths (and the opponents' paths) of a few seeds shared by every method, one panel each.

    Returns how many trajectories were drawn (logs that cannot be found are skipped).
    """
    plt = _pyplot()
    methods: dict[str, dict[int, dict]] = {}
    for r in records:
        methods.setdefault(r["method"], {})[int(r["seed"])] = r
    if not methods:
        return 0
    shared = set.intersection(*(set(v) for v in methods.values()))
    seeds = sorted(shared)[:per_method] or sorted(next(iter(methods.values())))[:per_method]
    ncols = min(3, len(methods))
    nrows = math.ceil(len(methods) / ncols)
    # 0.9 in below the panels for the key, so that it does not shrink them
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.2 * ncols, 3.6 * nrows + 0.9), dpi=110, squeeze=False,
                             layout="constrained")
    (x0, x1), (y0, y1) = FIELD
    drawn = 0
    ended: set[str] = set()
    for ax, (method, by_seed) in zip(axes.flat, methods.items(), strict=False):
        ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, color="black", lw=1))
        for j, seed in enumerate(seeds):
            rec = by_seed.get(seed)
            f = _resolve_log(rec, out_dir) if rec else None
            if f is None:
                continue
            with np.load(f) as log:
                pose = log["robot_pose"]
                opp = log["opp_pos"]
                start, target = log["start"], log["target"]
            colour = f"C{j % 10}"
            for k in range(opp.shape[1]):
                ax.plot(opp[:, k, 0], opp[:, k, 1], color=colour, lw=0.7, ls="--", alpha=0.45)
                ax.plot(*opp[-1, k], "o", color=colour, mfc="none", ms=5, alpha=0.6)
            ax.plot(pose[:, 0], pose[:, 1], color=colour, lw=1.6, label=f"seed {seed}: {rec['outcome']}")
            ax.plot(*start, "^", color=colour, ms=6)
            ax.plot(*target, "*", color=colour, ms=10)
            ax.plot(pose[-1, 0], pose[-1, 1], _MARKERS.get(rec["outcome"], _OTHER), color=colour, ms=7,
                    markeredgecolor="black")
            ended.add(rec["outcome"] if rec["outcome"] in _MARKERS else "other")
            drawn += 1
        ax.set_xlim(x0 - 0.1, x1 + 0.1)
        ax.set_ylim(y0 - 0.1, y1 + 0.1)
        ax.set_aspect("equal")
        ax.set_title(method)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        if ax.lines:
            ax.legend(fontsize=7, loc="lower right")
    for ax in list(axes.flat)[len(methods):]:
        ax.axis("off")
    behaviors = behaviors_of(records)
    title = fig.suptitle(f"Trajectories of seed{'s' if len(seeds) > 1 else ''} {', '.join(map(str, seeds))}, "
                         f"{' and '.join(behaviors)} opponents")
    key = _trajectory_key([o for o in (*_MARKERS, "other") if o in ended])
    fit(fig, titles=[title, *(ax.title for ax in axes.flat[:len(methods)])], legends=[
        lambda ncols: fig.legend(handles=key, loc="outside lower center", ncols=ncols, fontsize=8,
                                 frameon=False)])
    _save(fig, path)
    return drawn


def write_report(records: Sequence[dict], out_dir: str | Path, reproduce: bool = False,
                 title: str = "Trials", order: Sequence[str] | None = None, appendix: str = "",
                 tuned: str | None = None, plots: bool = True) -> tuple[dict[str, Path], list[dict]]:
    """Write summary.csv, summary.md, success.png and trajectories.png into out_dir (the two plots
    only with `plots`).

    With reproduce=True, summary.md starts with the paper comparison (Table 2 with a column for the
    label `tuned`, if given), then `appendix` (Markdown: the claims). Methods come in `order` (labels;
    others after them, as they first appear), else as they first appear. Returns the written paths
    and the rows of summary.csv (aggregates.aggregate's), so that a caller need not count again.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if order:
        rank = {label: i for i, label in enumerate(order)}
        records = sorted(records, key=lambda r: rank.get(r["method"], len(rank)))  # stable
    rows = aggregate(records)
    repeats = fixed_scenes(records)
    for row in rows:
        if row["method"] in repeats:
            row["repeats_of"] = repeats[row["method"]]
            for key in [k for k in row if k.endswith(("_ci_low", "_ci_high"))]:
                row[key] = None
    tests = [t for t in paired_tests(records) if t["a"] not in repeats and t["b"] not in repeats]
    paths = {"csv": out / "summary.csv", "md": out / "summary.md",
             "success": out / "success.png", "trajectories": out / "trajectories.png"}
    write_csv(rows, paths["csv"])
    text = summary_markdown(rows, tests, title="All results" if reproduce else title)
    if not reproduce and records:  # reproduce_markdown says it in its own first paragraph
        text = text.replace("\n\n", f"\n\n{opponents_line(records)}\n\n", 1)
    if reproduce:
        # The general tables follow the comparison, one heading level down.
        text = (reproduce_markdown(rows, tests, records, tuned) + appendix + "\n#"
                + text.replace("\n## ", "\n### "))
    if plots:
        text += ("\n## Plots\n\n![success rates](success.png)\n\n![trajectories](trajectories.png)\n")
    write_text(paths["md"], text, "summary")
    if rows and plots:
        plot_success(rows, paths["success"])
        plot_trajectories(records, out, paths["trajectories"])
    return paths, rows
