"""`ovruf reproduce`: the paper's experiment, our Table 1 and Table 2 beside the paper's, and its claims
(ovruf.paper.reproduce, which `ovruf.reproduce` runs too).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ovruf.cli.common import (
    add_behavior_flag,
    add_perception_flag,
    add_run_arguments,
    add_team_flag,
    gallery_clips,
    make_plan,
    print_run,
    print_sweep,
)
from ovruf.paper.reproduce import PERCEPTION_SECTION, REACTIVE, REACTIVE_TRIALS


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "reproduce",
        help="reproduce the paper's Table 1 and Table 2 and test its claims (ruf, fruf, ovruf, plus apf, "
        "uvf, orca)",
        description="Run the trial protocol for ruf, fruf and ovruf (the paper's rows), apf, uvf and orca "
        "(further rows), OV-RUF blind to interference and OV-RUF with the tuned weights of the committed "
        "study, on the same seeds, with the opponents aimed at the robot's line (DIR) and moving at random "
        "(DIR/random); write DIR/summary.md with our Table 1 and Table 2 beside the paper's and a verdict on "
        "each of its claims, DIR/summary.csv, DIR/trials.jsonl, logs, plots and DIR/report.html (all of it "
        "in one page, with clips of the seeds where ovruf and another method ended differently); and every "
        "method again seeing through a camera (realistic perception, DIR/realistic), for the same table "
        "and claims under it.",
    )
    add_run_arguments(p, default_out="results/reproduce")
    p.add_argument("--opponent-motion", default="both", choices=("aimed", "random", "both"),
                   help="run the opponents aimed at the start-target line, at random, or both (default; "
                   "the first in DIR, random in DIR/random), so that the claims show which verdicts depend "
                   "on the opponents' intent")
    p.add_argument("--retune", action="store_true",
                   help="derive the tuned weights again: run the committed study (its search, then its "
                   "held-out seeds; about 10,000 trials) into DIR/retune and use its result instead")
    add_behavior_flag(p, default="all", extra=". Here also all (default): scripted for the paper's tables "
                      "and claims, and a table of every method under " + " and ".join(REACTIVE)
                      + " (DIR/pursue, DIR/orca); a name runs everything under that behaviour alone")
    p.add_argument("--reactive-trials", type=int, default=REACTIVE_TRIALS, metavar="N",
                   help=f"seeds per method of the reactive-opponent table, the first N of the run's "
                   f"(default {REACTIVE_TRIALS}, at most --trials; 0 leaves the table out)")
    add_perception_flag(p, ". Here the experiment's runs see through it (its base plan's perception)")
    add_team_flag(p, ". Here every run of the experiment (--retune's study and the perception section "
                  "too) runs teams")
    p.add_argument("--perception-section", default=PERCEPTION_SECTION, metavar="PERCEPTION",
                   help="what every method sees when it runs once more on the same seeds, for the summary's "
                   "section on Table 1 and the claims through a camera's eyes (DIR/NAME, no plots): "
                   f"NAME[:key=value,...] (default {PERCEPTION_SECTION}; `ovruf methods` lists the "
                   "perceptions); none leaves the section out")
    # no --methods, --config, --opponents or --scenario here: make_plan takes absent ones as unset
    p.set_defaults(func=run)


def run(args) -> int:
    """`ovruf.reproduce`'s path: the flags as a plan, the runs, and the printed lines after each."""
    from ovruf.paper.reproduce import reproduce, reproduce_methods

    out = Path(args.default_out if args.out is None else args.out)
    # make_plan must not read the motion or the behaviour: here they may be "both" or "all", and
    # they are set per run
    base = make_plan(argparse.Namespace(**{**vars(args), "opponent_motion": None, "opponent_behavior": None}),
                     methods=reproduce_methods())

    def after_run(heading, the_plan, results, paths, rows):
        if heading is not None:
            print(heading)
        print_run(results, paths, rows, the_plan, "reproduce")

    def after_sweep(heading, results):
        print(heading)
        print_sweep(results)

    reproduce(base, out, opponent_motion=args.opponent_motion, opponent_behavior=args.opponent_behavior,
              reactive_trials=args.reactive_trials, retune=args.retune,
              perception_section=args.perception_section, plot_seeds=args.plot_seeds, on_run=after_run,
              gallery=gallery_clips(args),
              on_sweep=after_sweep, flag="--", resume=args.resume, logs=not args.no_logs,
              backend=args.backend, address=args.address, threads=args.threads, retries=args.retries,
              progress=not args.no_progress, command_line=getattr(args, "argv", None))
    if not args.no_logs:
        # a default run keeps a log per trial, some 200 MB here: say so where the user can act on it
        print(f"logs: {_megabytes(logs_size(out))} MB in {out} (--no-logs to skip)", file=sys.stderr)
    return 0


def logs_size(out: Path) -> int:
    """Bytes of the trial logs a reproduce run keeps: DIR/logs and each sub-run's DIR/*/logs."""
    return sum(f.stat().st_size for d in (out, *out.iterdir()) if (d / "logs").is_dir()
               for f in (d / "logs").iterdir() if f.is_file())


def _megabytes(n: int) -> str:
    mb = n / 1e6
    return f"{mb:.0f}" if mb >= 10 else f"{mb:.1f}"
