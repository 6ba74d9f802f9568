"""`ovruf reproduce`: the paper's experiment, our Table 1 and Table 2 beside the paper's.

Runs the trial protocol (three opponents, seeded, paired) for the paper's three methods, ruf, fruf and
ovruf, with apf, uvf and orca as further rows, then writes DIR/summary.md with the comparison and an
honest note on where and why the numbers differ, plus everything `ovruf trials` writes.
"""

from __future__ import annotations

from .trials import add_run_arguments, execute, make_plan


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "reproduce",
        help="reproduce the paper's Table 1 and Table 2 (ruf, fruf, ovruf, plus apf, uvf, orca)",
        description="Run the trial protocol for ruf, fruf and ovruf (the paper's rows) and apf, uvf and orca "
        "(further rows) on the same seeds, and write DIR/summary.md with our Table 1 and Table 2 beside "
        "the paper's, DIR/summary.csv, DIR/trials.jsonl, logs and plots.",
    )
    add_run_arguments(p, default_out="results/reproduce")
    # no --methods, --config, --opponents or --scenario here: make_plan takes absent ones as unset
    p.set_defaults(func=run)


def run(args) -> int:
    from ..navigation import Method
    from ..report import REPRODUCE_METHODS

    methods = [Method(name) for name in REPRODUCE_METHODS]
    return execute(make_plan(args, methods=methods), args, "reproduce", reproduce=True)
