"""`ovruf reproduce`: the paper's experiment, our Table 1 and Table 2 beside the paper's, and its claims.

Runs the trial protocol (three opponents, seeded, paired) for the paper's three methods, ruf, fruf and
ovruf, with apf, uvf and orca as further rows; OV-RUF also runs blind to interference (the velocity
ablation), and with the tuned weights of the committed study (ovruf.tuned), blind and not. Then it
writes DIR/summary.md with the comparison, the paper's claims with a verdict each and an honest note
on where and why the numbers differ, plus everything `ovruf trials` writes. By default all of it runs
twice, with the opponents aimed at the robot's line (DIR) and moving at random (DIR/random).
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from ..errors import UserError
from .trials import add_run_arguments, execute, make_plan

BLIND = "interference_min_speed=inf"  # OV-RUF never sees interference: cases 2 and 4 never fire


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
    # no --methods, --config, --opponents or --scenario here: make_plan takes absent ones as unset
    p.set_defaults(func=run)


def tuned_methods(tuned) -> tuple:
    """OV-RUF with the tuned weights, and the same blind to interference."""
    label = tuned.label
    blind = label + ("," if ":" in label else ":") + BLIND
    return tuned.as_method(label), tuned.as_method(blind, interference_min_speed=float("inf"))


def run(args) -> int:
    from ..claims import Labels, claims_markdown
    from ..navigation import Method, parse_method
    from ..report import REPRODUCE_METHODS, write_report
    from ..runfiles import read_records
    from ..tuned import NAME, load_tuned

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

    # make_plan must not read the motion: here it is "both" or one of them, set per run below
    base = make_plan(argparse.Namespace(**{**vars(args), "opponent_motion": None}), methods=methods)
    robot = (base.robot or {}).get("robot", "default")
    motions = ("aimed", "random") if args.opponent_motion == "both" else (args.opponent_motion,)
    order = [m.label for m in methods]
    runs = {}
    def plain(records, o, order_):
        return write_report(records, o, reproduce=True, title="Trials (reproduce)", order=order_,
                            tuned=tuned_ov.label)

    # The other motions first: the main summary's claims read their records. They run only the
    # methods the claims compare, which keeps a default run of both motions within a minute here.
    claimed = [m for m in methods if m.label in {*vars(printed).values(), *vars(retuned).values()}]
    for motion in motions[1:]:
        print(f"{motion} opponents, in {out / motion}:")
        execute(dataclasses.replace(base, opponent_motion=motion, methods=claimed), args, "reproduce",
                out=out / motion, report=plain)
        runs[motion] = read_records(out / motion / "trials.jsonl", repair=False)

    def report(records, o, order_):
        both = {motions[0]: records, **runs}
        claims = claims_markdown(both, printed, retuned, tuned, base.seeds, robot, order, source)
        return write_report(records, o, reproduce=True, title="Trials (reproduce)", order=order_,
                            appendix=claims, tuned=tuned_ov.label)

    if len(motions) > 1:
        print(f"{motions[0]} opponents, in {out}:")
    return execute(dataclasses.replace(base, opponent_motion=motions[0]), args, "reproduce", out=out,
                   report=report)


def _retune(args, out: Path):
    """Run the committed study again into DIR/retune (its search, then its held-out seeds) and read
    the result it writes."""
    from ..sweep import parse_sweep
    from ..tuned import load_tuned
    from .sweep import run_sweep

    if any(getattr(args, k, None) for k in ("left_wheel", "right_wheel", "body")):
        raise UserError("--retune: a sweep takes the robot by --robot alone; leave out --left-wheel, "
                        "--right-wheel and --body, or name the wheels in the robot's file")
    committed = load_tuned()
    sweep = parse_sweep(committed.document["study"], f"{committed.path}: study")
    options = argparse.Namespace(out=str(out / "retune"), resume=args.resume, backend=args.backend,
                                 address=args.address, retries=getattr(args, "retries", None),
                                 threads=args.threads, robot=args.robot, logs=False,
                                 no_progress=args.no_progress, opponent_motion=None,
                                 argv=getattr(args, "argv", None))
    print(f"--retune: the study, in {out / 'retune'}:")
    if run_sweep(sweep, options) is None:
        raise UserError(f"--retune: the study in {out / 'retune'} did not finish; --resume completes it")
    return load_tuned(out / "retune" / f"tuned_{sweep.method}.json")
