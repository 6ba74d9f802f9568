"""`ovruf sweep`: a grid or random study of a method's parameters, crossed with seeds."""

from __future__ import annotations

import shutil
from pathlib import Path

from ..backends import add_retries_flag
from ..errors import UserError
from ..provenance import provenance
from ..terminal import add_progress_flag


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep",
        help="grid or random search over a method's parameters, crossed with seeds",
        description="Run every configuration of a sweep file on the same seeds. Writes DIR/sweep.jsonl "
        "(one record per trial, with its parameters), DIR/summary.md and DIR/summary.csv (every "
        "configuration with its success rate, Wilson interval and mean time, best first) and, for a "
        "2-parameter grid, DIR/heatmap.png. See runners/sweep_*.toml for examples.",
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
    p.add_argument("--logs", action="store_true",
                   help="also keep each trial's log under DIR/logs/ (large for big sweeps)")
    add_progress_flag(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from ..backends import check_options
    from ..runfiles import check_manifest, jsonable, owned_out, read_records, run_missing
    from ..sweep import load_sweep, write_summary

    check_options(args.backend, args.threads, args.address, args.retries)
    sweep = load_sweep(args.config)
    try:
        specs = sweep.specs()  # the scenes too, before anything is written
    except ValueError as exc:  # protocol_scenario: opponents that cannot be placed
        raise UserError(f"{args.config}: opponents: {exc}") from None
    from ..robot import load_robot, robot_ref

    robot = None if args.robot is None else robot_ref(args.robot)
    if robot is not None:
        load_robot(robot)  # a bad robot fails now, before anything is written
    with owned_out(args.out, "sweep.jsonl", args.resume) as (out, jsonl):
        # A changed sweep file must not mix its records with the old ones.
        check_manifest(out / "run.json", sweep.manifest(robot), args.resume,
                       fixed={"method": "method", "opponents": "opponent count", "scenario": "scenario",
                              "robot": "robot"},
                       table="configurations",
                       provenance=provenance(getattr(args, "argv", None), sweep.seeds, len(specs)))
        if Path(args.config).resolve() != (out / "sweep.toml").resolve():
            shutil.copyfile(args.config, out / "sweep.toml")  # the study travels with its results

        values = {c.label: jsonable(c.values) for c in sweep.configurations}
        try:
            run_missing(jsonl, specs, args.resume, "sweep", progress=not args.no_progress,
                        annotate=lambda record: {**record, "sweep": values[record["method"]]},
                        backend=args.backend, address=args.address, threads=args.threads, robot=robot,
                        log_dir=out / "logs" if args.logs else None, retries=args.retries)
        finally:
            # after Ctrl-C too: the summary of the trials that finished
            records = read_records(jsonl)
            rows = write_summary(sweep, records, out) if records else []
        if rows:
            best = rows[0]
            print(f"{len(records)} trials; best: {best['method']} "
                  f"(success {100 * best['success_rate']:.1f} %, {best['trials']} trials)")
        for name in ("sweep.jsonl", "summary.md", "summary.csv", "heatmap.png"):
            if (out / name).exists():
                print(out / name)
    return 0
