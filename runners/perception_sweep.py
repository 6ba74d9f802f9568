"""Where each method breaks: its success over a grid of camera delay x position noise.

    python runners/perception_sweep.py [--seeds 100] [--methods ovruf_tuned,ovruf_blind,uvf,orca]
        [--delays 0,0.02,0.045,0.1] [--noises 0,0.0013,0.005] [--isolate] [--out DIR] [--resume]
        [--csv FILE] [--figure FILE] [--threads N] [--logs] [--no-progress]

Every cell of the grid is the `realistic` perception with its delay (s) and position noise (m) set:
`realistic:delay=D,position_noise=S`. Its other parameters stay realistic's (60 Hz, 0.01 rad of
heading noise, 2 % missed detections, 3 % lost commands, the Kalman estimator), so that the cell at
45 ms and 1.3 mm is the `realistic` preset itself, the one `ovruf reproduce` judges the paper under,
and the grid answers "a camera like realistic's, but later or noisier". --isolate sets the heading
noise, the misses and the command losses to 0 instead, so that only the 60 Hz frames, the estimator,
the delay and the noise remain.

Every method runs on the same protocol seeds in every cell (paired), through the engine: each cell is
a run directory DIR/<cell>/ of its own, as `ovruf trials --perception ...` writes it (trials.jsonl
appended as each trial ends, so a crash keeps them; --resume runs only the missing trials). Then:

- the CSV (one row per method and cell): success rate and its 95 % Wilson interval, collision rate,
  n, and the exact McNemar p of the cell against the method's own cell at no delay and no noise (the
  same seeds);
- the figure: one heatmap panel per method, success rate in every cell.

A cell "breaks" a method when its success rate falls below the lower end of the Wilson interval of
the method's cell at no delay and no noise (the `breaks` column).
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import textwrap
import time
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from ovruf.engine.plan import DEFAULT_TRIALS, plan  # noqa: E402
from ovruf.engine.session import execute  # noqa: E402
from ovruf.errors import UserError  # noqa: E402
from ovruf.navigation import Method, parse_method  # noqa: E402
from ovruf.paper.reproduce import tuned_methods  # noqa: E402
from ovruf.report.summary import write_report  # noqa: E402
from ovruf.study.stats import mcnemar_exact, wilson  # noqa: E402
from ovruf.study.tuned import load_tuned  # noqa: E402

DELAYS = (0.0, 0.020, 0.045, 0.100)  # s
NOISES = (0.0, 0.0013, 0.005)  # m
METHODS = ("ovruf_tuned", "ovruf_blind", "uvf", "orca")
TITLES = {"ovruf_tuned": "OV-RUF tuned", "ovruf_blind": "OV-RUF tuned, blind to interference",
          "uvf": "UVF", "orca": "ORCA"}
ISOLATED = "heading_noise=0,missing=0,command_loss=0"
COLUMNS = ("method", "delay_s", "position_noise_m", "perception", "n", "successes", "success_rate",
           "wilson_low", "wilson_high", "collisions", "collision_rate", "mcnemar_p", "breaks")
HERE = Path(__file__).resolve().parent.parent
FIGURE = HERE / "docs" / "figures" / "perception_sweep.png"
CSV = HERE / "docs" / "figures" / "perception_sweep.csv"


def methods(names) -> list:
    """The methods by their sweep names (METHODS) or any method spec, labelled with the name."""
    tuned, blind = tuned_methods(load_tuned())
    known = {"ovruf_tuned": tuned, "ovruf_blind": blind}
    out = []
    for name in names:
        try:
            m = known.get(name) or parse_method(name)
        except ValueError as exc:
            raise UserError(f"--methods: {name}: {exc}") from None
        out.append(Method(m.name, m.params, name))
    return out


def perception(delay: float, noise: float, isolate: bool = False) -> str:
    """A cell's perception, as --perception takes it."""
    text = f"realistic:delay={delay:g},position_noise={noise:g}"
    return text + ("," + ISOLATED if isolate else "")


def cell_dir(delay: float, noise: float) -> str:
    return f"delay{delay * 1000:g}ms_noise{noise * 1000:g}mm"


def run(the_methods, seeds, delays, noises, out, isolate=False, resume=False, threads=None, logs=False,
        progress=True) -> dict:
    """Every cell's records: {(delay, noise): records}; each cell's trials go to out/<cell>/."""
    out = Path(out)
    cells = [(d, s) for d in delays for s in noises]
    records = {}
    start = time.monotonic()
    for i, (delay, noise) in enumerate(cells):
        text = perception(delay, noise, isolate)
        if progress:
            print(f"perception_sweep: cell {i + 1}/{len(cells)}: {text}", file=sys.stderr)
        the_plan = plan(the_methods, seeds, perception=text)

        def report(recs, o, order, text=text):
            return write_report(recs, o, title=f"Perception sweep: {text}", order=order, plots=False)

        results, _, _ = execute(the_plan, report, out=out / cell_dir(delay, noise), resume=resume,
                                logs=logs, threads=threads, progress=progress,
                                command="perception-sweep", command_line=sys.argv, flag="--")
        records[(delay, noise)] = results.records
        if progress:
            done = time.monotonic() - start
            print(f"perception_sweep: {i + 1} cells in {done:.0f} s; about "
                  f"{done / (i + 1) * (len(cells) - i - 1):.0f} s left", file=sys.stderr)
    return records


def rows(records: dict, labels, seeds) -> list[dict]:
    """One row per method and cell, in the order of labels, delays, noises."""
    origin = min(records)  # the least delay and, at it, the least noise
    by = {cell: {(r["method"], r["seed"]): r for r in recs} for cell, recs in records.items()}
    out = []
    for label in labels:
        base = [by[origin][(label, s)]["outcome"] == "success" for s in seeds]
        base_low = wilson(sum(base), len(base))[0]
        for (delay, noise), trials in sorted(by.items()):
            outcomes = [trials[(label, s)]["outcome"] for s in seeds]
            won = [o == "success" for o in outcomes]
            k, n = sum(won), len(won)
            low, high = wilson(k, n)
            hits = sum(o == "collision" for o in outcomes)
            out.append({"method": label, "delay_s": delay, "position_noise_m": noise,
                        "perception": trials[(label, seeds[0])].get("perception", ""), "n": n,
                        "successes": k, "success_rate": k / n, "wilson_low": low, "wilson_high": high,
                        "collisions": hits, "collision_rate": hits / n,
                        "mcnemar_p": mcnemar_exact(base, won), "breaks": k / n < base_low})
    return out


def write_csv(table: list[dict], path) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, COLUMNS, lineterminator="\n")
        w.writeheader()
        for r in table:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})


def heatmap(table: list[dict], path, seeds: int, isolate: bool = False) -> None:
    """One panel per method: delay across, position noise down, success rate (and interval) in each cell."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    labels = list(dict.fromkeys(r["method"] for r in table))
    delays = sorted({r["delay_s"] for r in table})
    noises = sorted({r["position_noise_m"] for r in table})
    cols = min(2, len(labels))
    nrows = -(-len(labels) // cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(5.2 * cols, 3.4 * nrows), squeeze=False,
                             constrained_layout=True)
    for ax in axes.flat[len(labels):]:
        ax.set_visible(False)
    for ax, label in zip(axes.flat, labels, strict=False):
        at = {(r["delay_s"], r["position_noise_m"]): r for r in table if r["method"] == label}
        grid = np.array([[at[(d, s)]["success_rate"] for d in delays] for s in noises])
        image = ax.imshow(grid, vmin=0.0, vmax=1.0, cmap="viridis", aspect="auto")
        for i, s in enumerate(noises):
            for j, d in enumerate(delays):
                r = at[(d, s)]
                text = f"{100 * r['success_rate']:.0f} %\n[{100 * r['wilson_low']:.0f}, " \
                       f"{100 * r['wilson_high']:.0f}]"
                ax.text(j, i, text, ha="center", va="center", fontsize=8,
                        color="black" if r["success_rate"] > 0.6 else "white",
                        fontweight="bold" if r["breaks"] else "normal")
        ax.set_xticks(range(len(delays)), [f"{d * 1000:g}" for d in delays])
        ax.set_yticks(range(len(noises)), [f"{s * 1000:g}" for s in noises])
        ax.set_xlabel("delay (ms)")
        ax.set_ylabel("position noise σ (mm)")
        ax.set_title(TITLES.get(label, label), fontsize=10)
    fig.colorbar(image, ax=axes, shrink=0.8, label="success rate")
    rest = "no heading noise, misses or command losses" if isolate else \
        "otherwise realistic: 60 Hz, 0.01 rad, 2 % missed, 3 % commands lost, Kalman"
    note = (f"Success over {seeds} paired protocol seeds ({rest}). Bold: below the Wilson interval of "
            "the least delay and noise.")
    fig.suptitle(textwrap.fill(note, 58 * cols), fontsize=9)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def numbers(text: str, flag: str) -> list[float]:
    try:
        values = sorted({float(x) for x in text.split(",") if x.strip()})
    except ValueError:
        raise UserError(f"{flag}: expected comma-separated numbers, got {text!r}") from None
    if not values:
        raise UserError(f"{flag}: give at least one value")
    return values


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__.split("\n\n", 2)[2],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=DEFAULT_TRIALS, metavar="N",
                    help=f"protocol seeds 0 .. N-1, the same in every cell (default {DEFAULT_TRIALS})")
    ap.add_argument("--methods", default=",".join(METHODS),
                    help="comma-separated: ovruf_tuned (the committed tuned weights), ovruf_blind (the "
                    "same blind to interference) or a method name such as uvf, orca "
                    f"(default {','.join(METHODS)})")
    ap.add_argument("--delays", default=",".join(f"{d:g}" for d in DELAYS), metavar="S,...",
                    help="comma-separated camera delays in seconds (default 0,0.02,0.045,0.1)")
    ap.add_argument("--noises", default=",".join(f"{s:g}" for s in NOISES), metavar="M,...",
                    help="comma-separated position noise sigmas in metres (default 0,0.0013,0.005)")
    ap.add_argument("--isolate", action="store_true",
                    help="heading noise, missed detections and lost commands 0 in every cell (default: "
                    "realistic's 0.01 rad, 2 %% and 3 %%)")
    ap.add_argument("--out", default="results/perception_sweep", metavar="DIR",
                    help="the run directory, one subdirectory per cell (default results/perception_sweep)")
    ap.add_argument("--resume", action="store_true", help="run only the trials DIR's cells lack")
    ap.add_argument("--csv", default=str(CSV), metavar="FILE",
                    help="the table, one row per method and cell (default docs/figures/perception_sweep.csv)")
    ap.add_argument("--figure", default=str(FIGURE), metavar="FILE",
                    help="the heatmaps, a PNG (default docs/figures/perception_sweep.png)")
    ap.add_argument("--threads", type=int, default=None, metavar="N",
                    help="threads of the batch (default: one per CPU)")
    ap.add_argument("--logs", action="store_true",
                    help="also keep every trial's .npz log under DIR/<cell>/logs")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar or per-cell lines on stderr")
    args = ap.parse_args(argv)
    try:
        if args.seeds < 1:
            raise UserError(f"--seeds: must be >= 1, got {args.seeds}")
        names = [m.strip() for m in args.methods.split(",") if m.strip()]
        the_methods = methods(names)
        delays = numbers(args.delays, "--delays")
        noises = numbers(args.noises, "--noises")
        seeds = range(args.seeds)
        records = run(the_methods, seeds, delays, noises, args.out, args.isolate, args.resume,
                      args.threads, args.logs, progress=not args.no_progress)
        table = rows(records, names, seeds)
        write_csv(table, args.csv)
        heatmap(table, args.figure, args.seeds, args.isolate)
    except UserError as exc:
        print(f"perception_sweep: error: {exc}", file=sys.stderr)
        return 2
    for r in table:
        mark = "  breaks" if r["breaks"] else ""
        print(f"{r['method']:12} delay {r['delay_s'] * 1000:5g} ms  "
              f"noise {r['position_noise_m'] * 1000:4g} mm  "
              f"success {100 * r['success_rate']:5.1f} % [{100 * r['wilson_low']:.1f}, "
              f"{100 * r['wilson_high']:.1f}]  collisions {100 * r['collision_rate']:5.1f} %  "
              f"McNemar p {r['mcnemar_p']:.3g}{mark}")
    print(f"wrote {args.csv} and {args.figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
