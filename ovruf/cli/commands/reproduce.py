"""`ovruf reproduce`: the paper's experiment, our Table 1 and Table 2 beside the paper's, and its claims.

Runs the trial protocol (three opponents, seeded, paired) for the paper's three methods, ruf, fruf and
ovruf, with apf, uvf and orca as further rows; OV-RUF also runs blind to interference (the velocity
ablation), and with the tuned weights of the committed study (ovruf.study.tuned), blind and not. Then it
writes DIR/summary.md with the comparison, the paper's claims with a verdict each and an honest note
on where and why the numbers differ, plus everything `ovruf trials` writes. By default all of it runs
twice, with the opponents aimed at the robot's line (DIR) and moving at random (DIR/random), and the
six methods run again on the first seeds with opponents that react (DIR/pursue, DIR/orca), for a table
of every method under each opponent behaviour.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from ovruf.cli.commands.trials import add_behavior_flag, add_run_arguments, execute, make_plan
from ovruf.errors import UserError

BLIND = "interference_min_speed=inf"  # OV-RUF never sees interference: cases 2 and 4 never fire
REACTIVE = ("pursue", "orca")  # the behaviours of the reactive table, beside scripted
# Seeds of the reactive table: 2 x 6 x 20 trials keep a default run near a minute on 2 cores here
REACTIVE_TRIALS = 20


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "reproduce",
        help="reproduce the paper's Table 1 and Table 2 and test its claims (ruf, fruf, ovruf, plus apf, "
        "uvf, orca)",
        description="Run the trial protocol for ruf, fruf and ovruf (the paper's rows), apf, uvf and orca "
        "(further rows), OV-RUF blind to interference and OV-RUF with the tuned weights of the committed "
        "study, on the same seeds, with the opponents aimed at the robot's line (DIR) and moving at random "
        "(DIR/random); write DIR/summary.md with our Table 1 and Table 2 beside the paper's and a verdict on "
        "each of its claims, DIR/summary.csv, DIR/trials.jsonl, logs and plots.",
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
    # no --methods, --config, --opponents or --scenario here: make_plan takes absent ones as unset
    p.set_defaults(func=run)


def tuned_methods(tuned) -> tuple:
    """OV-RUF with the tuned weights, and the same blind to interference."""
    label = tuned.label
    blind = label + ("," if ":" in label else ":") + BLIND
    return tuned.as_method(label), tuned.as_method(blind, interference_min_speed=float("inf"))


def run(args) -> int:
    from ovruf.engine.rundir import read_records
    from ovruf.navigation import Method, parse_method
    from ovruf.paper.claims import Labels, claims_markdown
    from ovruf.paper.tables import REPRODUCE_METHODS, reproduce_report
    from ovruf.report.behaviors import behaviors_markdown
    from ovruf.report.summary import write_report
    from ovruf.study.tuned import NAME, load_tuned

    out = Path(args.default_out if args.out is None else args.out)
    if args.retune:
        tuned, source = _retune(args, out), "the study derived again in DIR/retune"
    else:
        tuned, source = load_tuned(), f"`{NAME}`, the committed study shipped with ovruf"
    blind = parse_method(f"ovruf:{BLIND}")
    tuned_ov, tuned_blind = tuned_methods(tuned)
    methods = [Method(name) for name in REPRODUCE_METHODS] + [blind, tuned_ov, tuned_blind]
    printed = Labels("ovruf", blind.label)
    retuned = Labels(tuned_ov.label, tuned_blind.label)

    # make_plan must not read the motion or the behaviour: here they may be "both" or "all", and
    # they are set per run below
    base = make_plan(argparse.Namespace(**{**vars(args), "opponent_motion": None, "opponent_behavior": None}),
                     methods=methods)
    behavior, reactive = _behaviors(args)
    base = dataclasses.replace(base, opponent_behavior=behavior)
    robot = (base.robot or {}).get("robot", "default")
    motions = ("aimed", "random") if args.opponent_motion == "both" else (args.opponent_motion,)
    order = [m.label for m in methods]
    runs = {}
    def plain(records, o, order_):
        return reproduce_report(records, o, order=order_, tuned=tuned_ov.label)

    # The other motions first: the main summary's claims read their records. They run only the
    # methods the claims compare, which keeps a default run of both motions within a minute here.
    # Each directory is its own engine run, as `ovruf trials` would run it: the order its records end
    # in (its batch's) is then trials' too, and summary.csv's means, which depend on that order in
    # their last digits, are trials' to the byte (tests/test_claims.py). One batch for the scripted
    # runs measured no faster: the same CPU, and a second or less of wall time.
    claimed = [m for m in methods if m.label in {*vars(printed).values(), *vars(retuned).values()}]
    for motion in motions[1:]:
        print(f"{motion} opponents, in {out / motion}:")
        execute(dataclasses.replace(base, opponent_motion=motion, methods=claimed), args, "reproduce",
                out=out / motion, report=plain)
        runs[motion] = read_records(out / motion / "trials.jsonl", repair=False)

    # The reactive behaviours' table: the six methods again on the first seeds, each behaviour in a
    # directory of its own (its records and summary), the main motion's scenes. Without plots: their
    # trajectories figure alone costs 2.8 s a directory here, a fifth of what the table adds
    reacted = {}
    n_reactive = min(len(base.seeds), args.reactive_trials)
    six = [m for m in methods if m.name in REPRODUCE_METHODS and m.label == m.name]
    for name in reactive if n_reactive else ():
        print(f"{name} opponents, {n_reactive} seeds, in {out / name}:")
        seeds = range(base.seeds.start, base.seeds.start + n_reactive)
        execute(dataclasses.replace(base, opponent_motion=motions[0], opponent_behavior=name, methods=six,
                                    seeds=seeds), args, "reproduce", out=out / name,
                report=lambda records, o, order_, name=name: write_report(
                    records, o, title=f"Trials (reproduce, {name} opponents)", order=order_, plots=False))
        reacted[name] = read_records(out / name / "trials.jsonl", repair=False)

    def report(records, o, order_):
        both = {motions[0]: records, **runs}
        claims = claims_markdown(both, printed, retuned, tuned, base.seeds, robot, order, source)
        if reacted:
            claims += behaviors_markdown({behavior: records, **reacted}, [m.label for m in six], motions[0])
        return reproduce_report(records, o, order=order_, appendix=claims, tuned=tuned_ov.label)

    if len(motions) > 1:
        print(f"{motions[0]} opponents, in {out}:")
    code = execute(dataclasses.replace(base, opponent_motion=motions[0]), args, "reproduce", out=out,
                   report=report)
    if not args.no_logs:
        # a default run keeps a log per trial, some 200 MB here: say so where the user can act on it
        print(f"logs: {_megabytes(logs_size(out))} MB in {out} (--no-logs to skip)", file=sys.stderr)
    return code


def logs_size(out: Path) -> int:
    """Bytes of the trial logs a reproduce run keeps: DIR/logs and each sub-run's DIR/*/logs."""
    return sum(f.stat().st_size for d in (out, *out.iterdir()) if (d / "logs").is_dir()
               for f in (d / "logs").iterdir() if f.is_file())


def _megabytes(n: int) -> str:
    mb = n / 1e6
    return f"{mb:.0f}" if mb >= 10 else f"{mb:.1f}"


def _behaviors(args) -> tuple[str, tuple[str, ...]]:
    """The behaviour of the paper's runs and those of the reactive table: "all" is scripted and
    REACTIVE; a name is that behaviour alone."""
    from ovruf.opponents.behaviors import DEFAULT, check_behavior

    if args.reactive_trials < 0:
        raise UserError(f"--reactive-trials: must be >= 0, got {args.reactive_trials}")
    if args.opponent_behavior == "all":
        return DEFAULT, REACTIVE
    return check_behavior(args.opponent_behavior, "--opponent-behavior"), ()


def _retune(args, out: Path):
    """Run the committed study again into DIR/retune (its search, then its held-out seeds) and read
    the result it writes."""
    from ovruf.cli.commands.sweep import run_sweep, with_timestep
    from ovruf.study.sweep import parse_sweep
    from ovruf.study.tuned import load_tuned

    if any(getattr(args, k, None) for k in ("left_wheel", "right_wheel", "body")):
        raise UserError("--retune: a sweep takes the robot by --robot alone; leave out --left-wheel, "
                        "--right-wheel and --body, or name the wheels in the robot's file")
    committed = load_tuned()
    sweep = parse_sweep(committed.document["study"], f"{committed.path}: study")
    sweep = with_timestep(sweep, getattr(args, "timestep", None))  # the study at the run's own step
    options = argparse.Namespace(out=str(out / "retune"), resume=args.resume, backend=args.backend,
                                 address=args.address, retries=getattr(args, "retries", None),
                                 threads=args.threads, robot=args.robot, logs=False,
                                 no_progress=args.no_progress, opponent_motion=None,
                                 argv=getattr(args, "argv", None))
    print(f"--retune: the study, in {out / 'retune'}:")
    if run_sweep(sweep, options) is None:
        raise UserError(f"--retune: the study in {out / 'retune'} did not finish; --resume completes it")
    return load_tuned(out / "retune" / f"tuned_{sweep.method}.json")
