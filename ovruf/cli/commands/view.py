"""`ovruf view`: watch a trial in MuJoCo's interactive viewer, live or replayed from its log.

Live, the methods' trials run one control step at a time at the wall clock's pace (`--speed`) on the
scene the flags name, as `ovruf render` takes it; with `--results DIR`, the stored trials of DIR are
replayed from their logs. ovruf.viewer.session.view is the same code path from Python.
"""

from __future__ import annotations

import argparse
import math
import sys

from ovruf.cli.commands.scene_flags import add_scene_flags, scene_plan
from ovruf.cli.common import add_perception_flag, add_timestep_flag
from ovruf.errors import UserError, quote

DEFAULT_METHODS = "ovruf"

# MuJoCo's own keys that matter here, after the viewer's (ovruf.viewer.keys.KEYS)
MUJOCO_KEYS = """and MuJoCo's own: Esc frees the camera (then the mouse looks around), [ and ] cycle the
cameras, Tab and Shift+Tab show the viewer's panels, F1 its help."""


def register(subparsers) -> None:
    from ovruf.viewer.keys import keys_help

    p = subparsers.add_parser(
        "view",
        help="watch a trial in MuJoCo's interactive viewer, live or replayed from --results DIR",
        description="Open MuJoCo's viewer (mujoco.viewer) on a trial: live, the method's trial runs at "
        "the wall clock's pace on the scene the flags name (the crossing scene unless --protocol or "
        "--scenario); with --results DIR, the stored trials of DIR are replayed from their logs. The "
        "field shows the trail in the case's colours, the heading arrow, the target, the R and r rings "
        "of the obstacle answered to, the case and the outcome, as the videos do. Needs a display.",
        epilog=f"keys in the window:\n{keys_help()}\n{MUJOCO_KEYS}",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_scene_flags(p, "render")
    p.add_argument("--method", "--methods", dest="methods", nargs="+", default=None, metavar="METHOD",
                   help=f"the methods to watch, comma- or space-separated (default {DEFAULT_METHODS}; with "
                   "--results, every stored one); Down and Up go from one to the next. NAME:key=value,... "
                   "sets parameters")
    p.add_argument("--results", default=None, metavar="DIR",
                   help="replay the stored trials of DIR/trials.jsonl (`ovruf trials`' logs) instead of "
                   "running them; --seed picks the first (default: the lowest stored)")
    p.add_argument("--speed", type=float, default=1.0,
                   help="simulated seconds per wall second (default 1: real time)")
    p.add_argument("--frames", type=int, default=None, metavar="K",
                   help="close the window after K refreshes (about 60 a second), e.g. for a scripted "
                   "screenshot (default: when you close it)")
    p.add_argument("--all-rings", action="store_true",
                   help="also draw the R and r rings, in grey, round every opponent the method is not "
                   "answering to (the videos draw those of the answered one only, in the case's colour)")
    p.add_argument("--robot", default=None, metavar="NAME|FILE",
                   help="the robot: a bundled name (see `ovruf robots`) or an MJCF file (default: the "
                   "robot the logs name, or default)")
    p.add_argument("--opponent-behavior", default=None, metavar="NAME",
                   help="what the opponents do in a live trial: scripted (their paths; default, or the scene "
                   "file's), pursue, orca, or a plugin's")
    add_perception_flag(p, "; with --results, the stored trials' own")
    add_timestep_flag(p, "; with --results, the stored trials' own")
    p.set_defaults(func=run)


def _check(args) -> None:
    if not (math.isfinite(args.speed) and 0.01 <= args.speed <= 100):
        raise UserError(f"--speed: must be within 0.01..100, got {quote(args.speed)}")
    if args.frames is not None and args.frames < 1:
        raise UserError(f"--frames: must be at least 1, got {args.frames}")
    from ovruf.engine.limits import MAX_SEED

    if args.seed is not None and not 0 <= args.seed < MAX_SEED:
        raise UserError(f"--seed: must be within 0 .. 2^63 - 1, got {quote(args.seed)}")


def _methods(args, default: str | None):
    from ovruf.engine.plan import check_labels, parse_methods, split_methods

    words = args.methods if args.methods else ([default] if default else None)
    if words is None:
        return None
    methods = parse_methods(split_methods(words), "--method")
    if not methods:
        raise UserError("--method: give at least one method")
    check_labels(methods, "--method")
    return methods


def run(args) -> int:
    _check(args)
    from ovruf.viewer import session

    if args.results is not None:
        given = [flag for flag, value in (
            ("--protocol", args.protocol), ("--scenario", args.scenario), ("--opponents", args.opponents),
            ("--opponent-motion", args.opponent_motion), ("--opponent-behavior", args.opponent_behavior),
            ("--timestep", args.timestep), ("--perception", args.perception)) if value not in (None, False)]
        if given:
            raise UserError(f"--results replays stored trials: {', '.join(given)} "
                            f"{'does' if len(given) == 1 else 'do'} not apply (--seed picks the trials)")
        methods = _methods(args, None)
        trials = session.ReplayTrials(args.results, None if methods is None else [m.label for m in methods],
                                      robot=args.robot)
        shown = session.watch(trials, 0, trials.first_seed(args.seed), speed=args.speed, frames=args.frames,
                              all_rings=args.all_rings)
    else:
        perception = None
        if args.perception is not None:
            from ovruf.perception.registry import check_perception

            perception = check_perception(args.perception, "--perception")
        if args.robot is not None:
            from ovruf.sim.robot import resolve_robot

            resolve_robot(args.robot, "--robot")  # an unknown name fails before the window opens
        the_plan, seed = scene_plan(args, _methods(args, DEFAULT_METHODS), robot=args.robot,
                                    opponent_behavior=args.opponent_behavior, timestep=args.timestep,
                                    perception=perception)
        shown = session.watch_plan(the_plan, seed, speed=args.speed, frames=args.frames,
                                   all_rings=args.all_rings)
    end = f", {shown['outcome']}" if shown["outcome"] else ""
    print(f"view: {shown['frames']} frames; last shown {shown['method']} on seed {shown['seed']} at "
          f"t = {shown['t']:.2f} s{end}", file=sys.stderr)
    return 0
