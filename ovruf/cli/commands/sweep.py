"""`ovruf sweep`: a grid or random study of a method's parameters, crossed with seeds."""

from __future__ import annotations

from ovruf.cli.common import add_perception_flag, add_team_flag, add_timestep_flag, print_sweep
from ovruf.engine.backends import add_retries_flag
from ovruf.util.terminal import add_progress_flag


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep",
        help="grid or random search over a method's parameters, crossed with seeds",
        description="Run every configuration of a sweep file on the same seeds. Writes DIR/sweep.jsonl "
        "(one record per trial, with its parameters), DIR/summary.md and DIR/summary.csv (every "
        "configuration with its success rate, Wilson interval and mean time, best first) and, for a "
        "2-parameter grid, DIR/heatmap.png. With a [holdout] table the best configurations then run "
        "again on the held-out seeds beside the compared methods (DIR/holdout.jsonl, a held-out section "
        "in summary.md, DIR/tuned_METHOD.json). See runners/*.toml for examples.",
    )
    p.add_argument("--config", required=True, metavar="SWEEP.toml", help="the sweep file (TOML)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument("--backend", default="local", choices=("local", "ray"),
                   help="where the trials run: this process (default) or Ray tasks")
    p.add_argument("--address", default=None, metavar="ADDR",
                   help="with --backend ray: join the Ray cluster at ADDR (auto, or HOST:PORT); "
                   "without it a private Ray instance is started and stopped")
    add_retries_flag(p)
    p.add_argument("--threads", type=int, default=None, metavar="N",
                   help="CPUs to use: the batch's threads (local) or the private Ray instance's CPUs "
                   "(default: all)")
    p.add_argument("--resume", action="store_true",
                   help="keep DIR/sweep.jsonl and run only the trials it lacks")
    p.add_argument("--robot", default=None, metavar="NAME|FILE",
                   help="the robot: a bundled name (see `ovruf robots`) or an MJCF file (default: default); "
                   "on a cluster a file must exist on every node, a name resolves on each")
    p.add_argument("--opponent-motion", default=None, choices=("aimed", "random"),
                   help="how protocol opponents pick their headings: aimed at the start-target line "
                   "(default) or random (see docs/protocol.md); wins over the file's opponent_motion")
    p.add_argument("--opponent-behavior", default=None, metavar="NAME",
                   help="what the opponents do: scripted (their paths; default), pursue, orca, or a plugin's "
                   "(see docs/protocol.md); wins over the file's opponent_behavior")
    add_perception_flag(p, "; wins over the file's perception")
    add_team_flag(p, "; wins over the file's team")
    add_timestep_flag(p, " (wins over the file's timestep)")
    p.add_argument("--logs", action="store_true",
                   help="also keep each trial's log under DIR/logs/ (large for big sweeps)")
    add_progress_flag(p)
    p.set_defaults(func=run)


def run(args) -> int:
    """`ovruf.sweep`'s path: the file, the flags over its keys, the run, then the printed lines."""
    from ovruf.report.sweep import write_summary
    from ovruf.study.sweep import load_sweep
    from ovruf.study.sweep_run import run_sweep, with_overrides

    sweep = with_overrides(load_sweep(args.config), args.opponent_motion, args.opponent_behavior,
                           args.timestep, names=lambda key: "--" + key.replace("_", "-"),
                           perception=args.perception, team=args.team)
    print_sweep(run_sweep(sweep, args.out, write_summary, config=args.config, robot=args.robot,
                          resume=args.resume, logs=args.logs, backend=args.backend, address=args.address,
                          threads=args.threads, retries=args.retries, progress=not args.no_progress,
                          command_line=getattr(args, "argv", None), flag="--"))
    return 0
