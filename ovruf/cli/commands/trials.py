"""`ovruf trials`: headless trials of navigation methods on seeded protocol scenes (or one fixed scene).

Every (method label, seed) pair is one trial. Records are appended to DIR/trials.jsonl and flushed as
each trial ends, so Ctrl-C or a crash keeps every finished trial and `--resume` runs only the missing
pairs. At the end DIR/summary.csv, DIR/summary.md and the plots are written from all of the records.

An experiment file (`--config FILE.toml`) holds what the flags hold, with a label per method:

    trials = 100            # seeds seed .. seed + trials - 1
    seed = 0
    opponents = 3           # protocol scenes with this many opponents; or
    # opponent_motion = "random"   # their headings at random, not aimed at the start-target line
    # opponent_behavior = "pursue" # what the opponents do: scripted (their paths), pursue, orca
    # perception = "realistic"     # what the methods see: none (exact; default), friendly, realistic,
    #                              # or "realistic:delay=0.08" (--perception's keys)
    # scenario = "crossing" # one fixed scene: a name or a .json file (relative to this file)
    # robot = "vss"         # a bundled name (ovruf robots), or a file: "my_robot.xml" (relative to this file)
    # timestep = 0.002      # the physics step (s); it must divide the 10 ms control period
    # team = 3              # robots of ours per trial (1 to 6): a record per robot
    # left_wheel = "..."   right_wheel = "..."   body = "..."
    # plugins = ["my_method.py"]  # files (relative to this file) or modules, loaded as --plugin
    [methods]
    baseline = "ruf"                           # label = a method spec, as --methods takes it
    "OV-RUF light" = { method = "ovruf", params = { weights = [1, 1, 1, 0.5] } }

Flags given on the command line win over the file.
"""

from __future__ import annotations

from ovruf.cli.commands.scene_flags import add_scene_flags
from ovruf.cli.common import (
    add_behavior_flag,
    add_perception_flag,
    add_run_arguments,
    add_team_flag,
    gallery_clips,
    make_plan,
    print_run,
)
from ovruf.engine.plan import Plan
from ovruf.engine.session import execute as execute_plan
from ovruf.report.plotseeds import check_plot_seeds
from ovruf.video.gallery import trials_report


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "trials",
        help="run seeded trials of navigation methods; write trials.jsonl, summary.csv/md and plots",
        description="Run every method on seeds SEED .. SEED+N-1 of the trial protocol (the same "
        "opponents on the same paths for every method), or on one fixed --scenario. Writes "
        "DIR/trials.jsonl (one record per trial, flushed as each ends), DIR/logs/*.npz, "
        "DIR/summary.csv, DIR/summary.md (with exact McNemar tests between methods), PNG plots and "
        "DIR/report.html (all of it in one page, with clips of the seeds where ovruf and another method "
        "ended differently).",
    )
    p.add_argument("--methods", nargs="+", default=None, metavar="METHOD",
                   help="methods from the registry, comma- or space-separated; NAME:key=value,... sets "
                   "parameters, e.g. ruf,fruf,ovruf:weights=1/1/1/0.5")
    p.add_argument("--config", default=None, metavar="FILE.toml",
                   help="an experiment file: settings and a label per method (flags win over it)")
    add_run_arguments(p, scene_flags=True)
    add_scene_flags(p, "trials")
    add_behavior_flag(p)
    add_perception_flag(p, "; wins over the --config file's perception and the scene file's")
    add_team_flag(p, "; wins over the --config file's team")
    p.set_defaults(func=run)


def execute(the_plan: Plan, args, command: str) -> int:
    """Run the plan's missing trials into DIR (--out, else the command's default) through
    ovruf.engine.session.execute, as ovruf.run does, then print each method's success and the files
    written."""
    out = args.default_out if args.out is None else args.out
    # before any trial runs: a seed the run does not hold is an error now, not an empty panel later
    plot_seeds = check_plot_seeds(args.plot_seeds, the_plan.seeds, logs=not args.no_logs)

    results, paths, rows = execute_plan(
        the_plan, trials_report(f"Trials ({command})", gallery_clips(args), plot_seeds), out=out,
        resume=args.resume, logs=not args.no_logs, backend=args.backend,
        address=args.address, threads=args.threads, retries=args.retries, progress=not args.no_progress,
        command=command, command_line=getattr(args, "argv", None), flag="--")
    print_run(results, paths, rows, the_plan, command)
    return 0


def run(args) -> int:
    return execute(make_plan(args), args, "trials")
