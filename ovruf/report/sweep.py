"""A sweep's report: summary.csv, summary.md and, for a 2-parameter grid, heatmap.png, from the rows of
ovruf.study.sweep_summary."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from ovruf.report.html import write_page
from ovruf.report.labels import run_caption
from ovruf.report.perception import perception_markdown
from ovruf.report.plotfit import fit
from ovruf.study.aggregates import TEAM_COLUMNS
from ovruf.study.sweep import Sweep, label_value
from ovruf.study.sweep_summary import paired_against_best, summarize, summary_columns
from ovruf.util.atomic import atomic_path, write_text
from ovruf.util.markdown import DASH, cell, number, percent


def write_summary(sweep: Sweep, records, out_dir: str | Path, appendix: str = "") -> list[dict]:
    """summary.csv, summary.md (then `appendix`, Markdown: the held-out section), report.html and,
    for a 2-parameter grid, heatmap.png; returns the rows."""
    out_dir = Path(out_dir)
    rows = summarize(sweep, records)
    columns = ["rank", "method", *sweep.keys, *summary_columns()]
    team = sweep.team > 1
    if team:  # a team's sweep: its team columns too, the ranking's first
        columns += list(TEAM_COLUMNS)
    with (atomic_path(out_dir / "summary.csv", "summary") as tmp,
          open(tmp, "w", newline="", encoding="utf-8") as fh):
        writer = csv.DictWriter(fh, fieldnames=columns)
        writer.writeheader()
        for row in rows:
            writer.writerow({c: _csv(row.get(c)) for c in columns})
    tests = paired_against_best(rows, records)
    heatmap = None
    if sweep.mode == "grid" and len(sweep.keys) == 2 and rows:
        heatmap = out_dir / "heatmap.png"
        plot_heatmap(sweep, rows, heatmap, records)
    seen = perception_markdown(records, [r["method"] for r in rows])  # "" under none
    write_text(out_dir / "summary.md", _markdown(sweep, rows, tests, heatmap) + seen + appendix, "summary")
    write_page(out_dir)  # report.html: the same, with the heatmap and run.json's provenance
    return rows


def _csv(x):
    if isinstance(x, list | tuple):
        return label_value(x)
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    return "" if x is None else x


def _markdown(sweep: Sweep, rows, tests, heatmap) -> str:
    where = f"scenario `{sweep.scenario.name}`" if sweep.scenario is not None else (
        f"protocol scenes with {sweep.opponents} opponents ({sweep.opponent_motion} motion)")
    where += f", {sweep.opponent_behavior} opponents"
    if not sweep.perception.exact:  # a sweep without perception keeps the summary it always had
        where += f", the methods seeing through `{sweep.perception.label}`"
    seeds = f"{sweep.seed_start}..{sweep.seed_start + sweep.seed_count - 1}"
    lines = [
        f"# Sweep: `{sweep.method}` ({sweep.mode}, {len(sweep.configurations)} configurations)",
        "",
        f"From `{sweep.path}`: seeds {seeds} ({sweep.seed_count} per configuration, the same for all), "
        f"{where}." + ("" if sweep.team > 1 else " Best first: success rate, then its Wilson 95 % lower "
                       "bound, then mean time to goal."),
        "Times and path lengths are means over successful trials. The p-value is the exact McNemar test "
        "of success against the best configuration, on the shared seeds; in brackets, the seeds only "
        "the best succeeded on / only this one succeeded on. The best was picked from all of them, so "
        "its lead over any one is also tested with Holm's adjustment over all the tests of the column "
        "(Holm).",
        "",
    ]
    team = sweep.team > 1
    if team:  # the team's success ranks first, and is what the p-values pair
        lines[-2:-1] = [
            f"Teams of {sweep.team}: `success` and the outcome rates are over robots, `team success` over "
            "trials (every robot of a seed's trial arriving). Best first: team success rate, then its "
            "Wilson 95 % lower bound, then the robots' success rate and its lower bound, then mean time "
            "to goal. Times and path lengths are means over successful robots. The p-value is the exact "
            "McNemar test of team success against the best configuration, on the shared seeds; in "
            "brackets, the seeds only the best's team succeeded on / only this one's. The best was picked "
            "from all of them, so its lead over any one is also tested with Holm's adjustment over all "
            "the tests of the column (Holm)."]
    head = ["#", "configuration", *sweep.keys, "trials", "success", "95 % CI",
            *(("team success", "95 % CI (team)") if team else ()), "time (s)", "path (m)",
            "collision", "wall", "timeout", "p vs best", "Holm"]
    lines.append("| " + " | ".join(head) + " |")
    lines.append("|" + "|".join("---" for _ in head) + "|")
    for row in rows:
        test = tests.get(row["method"])
        p = adjusted = DASH
        if test is not None:
            mine, best = ((test["a_only"], test["b_only"]) if test["a"] == row["method"]
                          else (test["b_only"], test["a_only"]))
            p = f"{test['p']:.3g} ({best} / {mine})"
            adjusted = f"{test['p_holm']:.3g}"
        cells = [str(row["rank"]), f"`{cell(row['method'])}`", *(label_value(row[k]) for k in sweep.keys),
                 str(row["trials"]), percent(row["success_rate"], 1),
                 f"{percent(row['success_ci_low'], 1)} to {percent(row['success_ci_high'], 1)}",
                 *((percent(row["team_success_rate"], 1), f"{percent(row['team_success_ci_low'], 1)} to "
                    f"{percent(row['team_success_ci_high'], 1)}") if team else ()),
                 number(row["mean_time_to_goal"]), number(row["mean_path_length"]),
                 percent(row["collision_rate"], 1), percent(row["wall_rate"], 1),
                 percent(row["timeout_rate"], 1), p, adjusted]
        lines.append("| " + " | ".join(cells) + " |")
    missing = [c.label for c in sweep.configurations if c.label not in {r["method"] for r in rows}]
    if missing:
        lines += ["", f"Not run yet: {', '.join(f'`{m}`' for m in missing)}."]
    if heatmap is not None:
        what = "team success rate" if sweep.team > 1 else "success rate"
        lines += ["", f"![{what} over {sweep.keys[0]} and {sweep.keys[1]}]({heatmap.name})"]
    return "\n".join(lines) + "\n"


def _axis(key: str) -> str:
    name, _, index = key.partition(".")
    return f"{key} (weight of A in case {index})" if name == "weights" and index else key


def plot_heatmap(sweep: Sweep, rows, out: str | Path, records=()) -> None:
    """Success rate over a 2-parameter grid, one cell per configuration, annotated; cells, their
    labels and the colour bar all in percent; the title names the scenes and seeds of `records`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    kx, ky = sweep.keys
    xs, ys = sweep.grid[kx], sweep.grid[ky]
    # a team's sweep: the team success its ranking goes by
    rated, what = (("team_success_rate", "team success rate") if sweep.team > 1
                   else ("success_rate", "success rate"))
    rate = np.full((len(ys), len(xs)), np.nan)
    for row in rows:
        i = [label_value(v) for v in ys].index(label_value(row[ky]))
        j = [label_value(v) for v in xs].index(label_value(row[kx]))
        rate[i, j] = 100 * row[rated]
    fig, ax = plt.subplots(figsize=(1.2 * len(xs) + 2.5, 0.8 * len(ys) + 2), dpi=120, layout="constrained")
    image = ax.imshow(np.ma.masked_invalid(rate), origin="lower", cmap="viridis", vmin=0, vmax=100,
                      aspect="auto")
    ax.set_xticks(range(len(xs)), [label_value(v) for v in xs])
    ax.set_yticks(range(len(ys)), [label_value(v) for v in ys])
    ax.set_xlabel(_axis(kx))
    ax.set_ylabel(_axis(ky))
    n = max((row["trials"] for row in rows), default=0)
    # every cell ran the same seeds: the caption's are each cell's
    caption = run_caption(records) if records else ""
    if sweep.team > 1:
        n = max((row["team_trials"] for row in rows), default=0)
    title = ax.set_title(f"{sweep.method}: {what} of each cell's {n} trials"
                         + (f", {caption}" if caption else ""), fontsize=10)
    for i in range(len(ys)):
        for j in range(len(xs)):
            if np.isfinite(rate[i, j]):
                ax.text(j, i, f"{rate[i, j]:.0f} %", ha="center", va="center",
                        color="black" if rate[i, j] > 60 else "white", fontsize=9)
    fig.colorbar(image, ax=ax, label=f"{what} (%)")
    # the title and the axis labels wrap to the panel (a swept key can be long), never cut
    fit(fig, titles=[title, ax.xaxis.label])
    try:
        with atomic_path(out, "heatmap") as tmp:
            fig.savefig(tmp)
    finally:
        plt.close(fig)
