"""Reports of a run: summary.csv, summary.md and PNG plots (the paper comparison of `ovruf reproduce`
goes before them: ovruf.paper.tables).

Inputs are the records of trials.jsonl (and, for trajectories, the trial logs they point to). Nothing
here runs physics. Plots use matplotlib's Agg backend, so no display is needed.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from ovruf.protocol import FIELD
from ovruf.report.behaviors import opponents_line
from ovruf.report.labels import run_caption
from ovruf.report.perception import perception_markdown
from ovruf.report.plotfit import fit, wrap_ticks
from ovruf.scenes.draw import scene_caption
from ovruf.study.aggregates import TEAM_COLUMNS, aggregate, all_columns, paired_tests, parse_case_names
from ovruf.trial import outcomes as outcome_registry
from ovruf.trial.logfiles import log_file
from ovruf.trial.metrics import N_CASES
from ovruf.util.atomic import atomic_path, write_text
from ovruf.util.markdown import DASH, cell, interval, number, p_value, percent

# Markdown that goes before the general tables: head(rows, tests, records)
Head = Callable[[list[dict], list[dict], Sequence[dict]], str]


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
        if any("team_success_rate" in row for row in rows):  # a team's run
            columns += TEAM_COLUMNS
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
    seeded = set()  # under a perception each seed draws what the method sees: its trials are no copies
    for r in records:
        scenes.setdefault(r["method"], set()).add(r.get("scenario"))
        # a team's trial is one trial, whatever its records (one per robot)
        counts[r["method"]] = counts.get(r["method"], 0) + (r.get("robot_index", 0) == 0)
        if r.get("perception") not in (None, "none"):
            seeded.add(r["method"])
    # records without a scene name (written by hand, or by other tools) are taken as seeded
    return {m: str(name) for m, s in scenes.items() if len(s) == 1 and m not in seeded for name in s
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
    lines += _team_table(rows)
    lines += ["", "## Case shares", "",
              "Share of control steps in each of the method's own cases (`ovruf methods` lists them), "
              "pooled over all trials; one table for the methods that share their cases."]
    lines += _case_tables(rows)
    lines += ["", "## Paired comparison of success (exact McNemar test)", ""]
    if tests:
        teams = any("team_success_rate" in r for r in rows)
        lines += ["On the seeds both methods ran: how often only one of them succeeded "
                  + ("(a team succeeds when every robot reaches its target)" if teams else "")
                  + ", and the two-sided exact p-value of the difference.", "",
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


def _team_table(rows: Sequence[dict]) -> list[str]:
    """A team's run: per method, robot success (over robots), team success (over trials: every robot
    reached its target) and collision_team (over robots), with Wilson 95 % intervals; nothing for a
    one-robot run."""
    rows = [r for r in rows if "team_success_rate" in r]
    if not rows:
        return []

    def ci(r, key):  # a fixed scene's rows have no intervals (write_report clears them)
        low, high = r[f"{key}_ci_low"], r[f"{key}_ci_high"]
        return "" if low is None or high is None else interval(low, high)

    lines = ["", "## Teams", "",
             "One record per robot. Robot success and collision_team (a contact between two robots of "
             "the team) are over robots; team success over trials, a trial succeeding when every robot "
             "reached its target; crossings: pairs of the trial's robots whose straight start-to-target "
             "paths cross, per trial.", "",
             "| method | team | robots | robot success | trials | team success | collision_team "
             "| crossings |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| {cell(r['method'])} | {r['team']} | {r['trials']} "
            f"| {percent(r['success_rate'])} {ci(r, 'success')} "
            f"| {r['team_trials']} "
            f"| {percent(r['team_success_rate'])} {ci(r, 'team_success')} "
            f"| {percent(r['collision_team_rate'])} {ci(r, 'collision_team')} "
            f"| {r['mean_team_crossings']:.2f} |")
    return lines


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
# Plots


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")  # files only; never needs a display
    import matplotlib.pyplot as plt

    return plt


OTHER_RGB = (0.6, 0.6, 0.6)  # an outcome the registry does not hold
_LABEL_SHARE = 0.08  # a segment this tall or taller is labelled with its percentage


def _outcome_shares(rows: Sequence[dict]) -> list[tuple[str, tuple, np.ndarray]]:
    """The stacked segments: (outcome, RGB, share per row) for success, collision, wall and timeout,
    then diverged and each registered outcome where some row has any, then "other" for outcomes this
    process does not know (records of a plugin not loaded), in the registry's order."""
    shares = []
    for outcome in outcome_registry.registered():
        share = np.array([r.get(f"{outcome.name}_rate") or 0.0 for r in rows], dtype=float)
        if outcome.name in ("success", "collision", "wall", "timeout") or share.any():
            shares.append((outcome.name, outcome.colour, share))
    rest = 1.0 - np.sum([s for _, _, s in shares], axis=0)
    if np.any(rest > 1e-9):
        shares.append(("other", OTHER_RGB, np.maximum(rest, 0.0)))
    return shares


def plot_success(rows: Sequence[dict], path: Path, records: Sequence[dict] = ()) -> None:
    """How every method's trials ended, one stacked bar per method (success at the bottom, then
    collision, wall, timeout, and diverged or other outcomes where any), with the success share's
    Wilson 95 % interval as an error bar; the title names the scenes and seeds of `records`."""
    plt = _pyplot()
    n = len(rows)
    x = np.arange(n)
    # long labels get wider slots, so that they wrap on fewer lines
    slot = 1.1 if max((len(r["method"]) for r in rows), default=0) <= 16 else 1.4
    fig, ax = plt.subplots(figsize=(max(4.5, slot * n + 1.5), 4.2), dpi=120, layout="constrained")
    bottom = np.zeros(n)
    for outcome, rgb, share in _outcome_shares(rows):
        # diverged is white in the videos: an edge and a hatch keep its segment visible
        ax.bar(x, 100 * share, bottom=100 * bottom, width=0.7, color=rgb, edgecolor="0.2", linewidth=0.6,
               hatch="//" if rgb == (1.0, 1.0, 1.0) else None, label=outcome)
        for xi, b, h in zip(x, bottom, share, strict=True):
            if h >= _LABEL_SHARE:
                dark = 0.299 * rgb[0] + 0.587 * rgb[1] + 0.114 * rgb[2] < 0.5  # luma: white text on it
                # over the interval's line, on a chip of the segment's colour
                ax.text(xi, 100 * (b + h / 2), f"{100 * h:.0f} %", ha="center", va="center", fontsize=8,
                        color="white" if dark else "black", zorder=4,
                        bbox=dict(boxstyle="round,pad=0.2", fc=rgb, ec="none"))
        bottom = bottom + share
    rate = np.array([r["success_rate"] for r in rows]) * 100
    # a method that ran one fixed scene has no interval (fixed_scenes): no error bar
    shown = [i for i, r in enumerate(rows) if r["success_ci_low"] is not None]
    if shown:
        low = np.array([rows[i]["success_ci_low"] for i in shown]) * 100
        high = np.array([rows[i]["success_ci_high"] for i in shown]) * 100
        mid = rate[shown]
        ax.errorbar(x[shown], mid, yerr=[np.maximum(mid - low, 0), np.maximum(high - mid, 0)], fmt="none",
                    ecolor="black", elinewidth=1.2, capsize=5, label="success's Wilson 95 % interval")
    ax.set_xticks(x, [r["method"] for r in rows])
    ax.set_xlim(-0.6, n - 0.4)
    ax.set_ylim(0, 104)  # room above 100 % for an interval's cap
    ax.set_ylabel("share of the trials (%)")
    ax.grid(axis="y", alpha=0.3)
    ax.set_axisbelow(True)
    caption = run_caption(records) if records else ""
    title = ax.set_title("How the trials ended" + (f": {caption}" if caption else ""), fontsize=10)
    handles, labels = ax.get_legend_handles_labels()
    fig.draw_without_rendering()
    # each label as wide as its bar's slot, so that none runs into its neighbour's
    wrap_ticks(ax, ax.get_window_extent().width / n - 8, fig.canvas.get_renderer())
    fit(fig, titles=[title], legends=[
        lambda ncols: fig.legend(handles, labels, loc="outside lower center", ncols=ncols, fontsize=8,
                                 frameon=False)])
    _save(fig, path)


def _resolve_log(record: dict, out_dir: Path) -> Path | None:
    path = log_file(record, out_dir)
    return path if path is not None and path.exists() else None


# The robot's last position, by outcome. No shape is used twice on the plot: "*" is the target,
# "^" the start, a hollow "o" an opponent.
_MARKERS = {"success": "o", "collision": "X", "collision_team": "v", "wall": "s", "timeout": "D",
            "diverged": "P"}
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


# A key's corner of the field, by its name in matplotlib, and the box it covers: x and y as shares of
# the field from its corner (its width, and its height per entry)
_CORNERS = {"upper left": (0, 1), "lower left": (0, 0), "upper right": (1, 1), "lower right": (1, 0)}
_KEY_WIDTH, _KEY_ROW = 0.45, 0.065


def _quiet_corner(points: np.ndarray, rows: int) -> str:
    """The corner whose key box would cover the fewest of `points` (N, 2): the old fixed lower right
    sat where the paths end (the targets are at x = 2); matplotlib's loc="best" tests every line's
    vertices and cost half as much again as the whole figure."""
    (x0, x1), (y0, y1) = FIELD
    u = (points[:, 0] - x0) / (x1 - x0)
    v = (points[:, 1] - y0) / (y1 - y0)
    height = _KEY_ROW * rows + 0.04

    def covered(corner):
        cx, cy = _CORNERS[corner]
        inside_x = u >= 1 - _KEY_WIDTH if cx else u <= _KEY_WIDTH
        inside_y = v >= 1 - height if cy else v <= height
        return int(np.sum(inside_x & inside_y))

    return min(_CORNERS, key=covered)  # ties: the first, upper left


def plot_trajectories(records: Sequence[dict], out_dir: Path, path: Path, per_method: int = 3,
                      seeds: Sequence[int] | None = None) -> int:
    """Robot paths (and the opponents' paths) of `seeds` (None: the first `per_method` seeds every
    method ran), one panel per method, a colour per seed; each path's key names its scene and seed,
    the title the scenes, seeds and opponents of them all.

    A team's trial draws every robot's path in its seed's colour, its key saying how many arrived.
    Returns how many trajectories were drawn, a robot each (logs that cannot be found are skipped,
    and seeds a method did not run).
    """
    plt = _pyplot()
    methods: dict[str, dict[int, list]] = {}  # a team's trial: every robot's record, in one colour
    for r in records:
        methods.setdefault(r["method"], {}).setdefault(int(r["seed"]), []).append(r)
    if not methods:
        return 0
    if seeds is None:
        shared = set.intersection(*(set(v) for v in methods.values()))
        seeds = sorted(shared)[:per_method] or sorted(next(iter(methods.values())))[:per_method]
    seeds = [int(s) for s in seeds]
    ncols = min(3, len(methods))
    nrows = math.ceil(len(methods) / ncols)
    # 0.9 in below the panels for the key, so that it does not shrink them
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.2 * ncols, 3.6 * nrows + 0.9), dpi=110, squeeze=False,
                             layout="constrained")
    (x0, x1), (y0, y1) = FIELD
    drawn = 0
    ended: set[str] = set()
    for ax, (method, by_seed) in zip(axes.flat, methods.items(), strict=False):
        ends, rows = [], 0  # the points drawn and the key's entries, for the key's corner
        ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, color="black", lw=1))
        for j, seed in enumerate(seeds):
            found = [(rec, _resolve_log(rec, out_dir)) for rec in by_seed.get(seed, [])]
            logs = []
            for rec, f in found:
                if f is not None:
                    with np.load(f) as log:
                        logs.append((rec, log["robot_pose"], log["opp_pos"], log["start"], log["target"]))
            if not logs:
                continue
            colour = f"C{j % 10}"
            opp = max((x[2] for x in logs), key=len)  # the opponents over the longest robot's rows
            for k in range(opp.shape[1]):
                ax.plot(opp[:, k, 0], opp[:, k, 1], color=colour, lw=0.7, ls="--", alpha=0.45)
                ax.plot(*opp[-1, k], "o", color=colour, mfc="none", ms=5, alpha=0.6)
            # the scene and the seed, whatever the scene: a fixed one's seed is said too
            rec = logs[0][0]
            scene = scene_caption(rec.get("scenario"), seed, seeded=True)
            if len(logs) == 1:
                label = f"{scene}: {rec['outcome']}"
            else:  # a team: how many of its robots arrived
                label = f"{scene}: {sum(x[0]['outcome'] == 'success' for x in logs)}/{len(logs)} arrived"
            for i, (rec, pose, _, start, target) in enumerate(logs):
                ax.plot(pose[:, 0], pose[:, 1], color=colour, lw=1.6, label=label if i == 0 else "_nolegend_")
                ax.plot(*start, "^", color=colour, ms=6)
                ax.plot(*target, "*", color=colour, ms=10)
                ax.plot(pose[-1, 0], pose[-1, 1], _MARKERS.get(rec["outcome"], _OTHER), color=colour, ms=7,
                        markeredgecolor="black")
                ended.add(rec["outcome"] if rec["outcome"] in _MARKERS else "other")
                ends += [pose[:, :2], start[None], target[None]]
                drawn += 1
            # the opponents' paths too, every fifth row (the dashes' density)
            ends.append(opp[::5].reshape(-1, 2))
            rows += 1
        ax.set_xlim(x0 - 0.1, x1 + 0.1)
        ax.set_ylim(y0 - 0.1, y1 + 0.1)
        ax.set_aspect("equal")
        ax.set_title(method)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        if ax.lines:
            ax.legend(fontsize=7, loc=_quiet_corner(np.concatenate(ends), rows))
    for ax in list(axes.flat)[len(methods):]:
        ax.axis("off")
    title = fig.suptitle(f"Trajectories, {run_caption(records, seeds)}")
    key = _trajectory_key([o for o in (*_MARKERS, "other") if o in ended])
    fit(fig, titles=[title, *(ax.title for ax in axes.flat[:len(methods)])], legends=[
        lambda ncols: fig.legend(handles=key, loc="outside lower center", ncols=ncols, fontsize=8,
                                 frameon=False)])
    _save(fig, path)
    return drawn


def write_report(records: Sequence[dict], out_dir: str | Path, title: str = "Trials",
                 order: Sequence[str] | None = None, head: Head | None = None,
                 plots: bool = True, plot_seeds: Sequence[int] | None = None,
                 ) -> tuple[dict[str, Path], list[dict]]:
    """Write summary.csv, summary.md, success.png and trajectories.png into out_dir (the two plots
    only with `plots`; the trajectories of `plot_seeds`, None: the first three every method ran).

    With `head`, summary.md starts with head(rows, tests, records) (Markdown: the paper comparison of
    `ovruf reproduce`, ovruf.paper.tables), and the general tables follow under "All results", one
    heading level down. Methods come in `order` (labels; others after them, as they first appear),
    else as they first appear. Returns the written paths and the rows of summary.csv
    (aggregates.aggregate's), so that a caller need not count again.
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
    text = summary_markdown(rows, tests, title="All results" if head else title)
    # what the methods saw, beside the outcomes it led to (nothing under none: its summary as before)
    seen = perception_markdown(records, [r["method"] for r in rows])
    if seen:
        text = text.replace("\n## Case shares\n", seen + "\n## Case shares\n", 1)
    if head is None and records:  # a head says it in its own first paragraph
        text = text.replace("\n\n", f"\n\n{opponents_line(records)}\n\n", 1)
    if head is not None:
        # The general tables follow the head, one heading level down.
        text = head(rows, tests, records) + "\n#" + text.replace("\n## ", "\n### ")
    if plots:
        text += ("\n## Plots\n\n![how each method's trials ended, with success's Wilson 95 % interval]"
                 "(success.png)\n\n![robot and opponent paths, a colour per seed](trajectories.png)\n")
    write_text(paths["md"], text, "summary")
    if rows and plots:
        plot_success(rows, paths["success"], records)
        plot_trajectories(records, out, paths["trajectories"], seeds=plot_seeds)
    return paths, rows
