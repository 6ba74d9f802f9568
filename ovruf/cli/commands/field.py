"""`ovruf field`: quiver plots of a method's heading F over the field (the paper's Figs. 2-6)."""

from __future__ import annotations

import math

from ovruf.cli.commands.scene_flags import add_scene_flags, plan_scene, scene_plan
from ovruf.cli.common import add_perception_flag
from ovruf.errors import UserError


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "field",
        help="plot a method's heading field over the field at one instant",
        description="Quiver plot of the heading F over a grid of robot positions, for the scene at time T: "
        "opponents with velocity arrows and R/r rings, the target, arrows coloured by the method's own "
        "cases. "
        "Several methods are drawn side by side.",
    )
    p.add_argument("--method", default="ovruf",
                   help="method, or a comma list for panels side by side (default ovruf), e.g. "
                   "ruf,fruf,ovruf; NAME:key=value,... sets parameters")
    add_scene_flags(p, "field")
    p.add_argument("--time", type=float, default=0.0, help="scene time T in seconds (default 0)")
    p.add_argument("--grid", type=float, default=0.125, help="grid spacing in metres (default 0.125)")
    p.add_argument("--window", default=None, metavar="XMIN,XMAX,YMIN,YMAX",
                   help="show only this box of the field, in metres (default: the whole field); "
                   "write --window=-1.5,2.5,-1.25,1.25 when XMIN is negative")
    add_perception_flag(p, ". Here: the field as the method computes it from what it sees at T in a "
                        "trial of --seed (the camera's latest frame that has arrived and the estimated "
                        "velocities; the robot's own pose plays no part, as it stands at every arrow), "
                        "with the opponents' true positions drawn as dotted circles; T at most 20 s")
    p.add_argument("--out", default="field.png", help="output PNG (default field.png)")
    p.set_defaults(func=run)


def run(args) -> int:
    from ovruf.report.fieldplot import field_plot

    if not (math.isfinite(args.time) and args.time >= 0):
        raise UserError(f"--time: must be a finite time >= 0 s, got {args.time}")
    if not (math.isfinite(args.grid) and 0.02 <= args.grid <= 1.0):
        raise UserError(f"--grid: spacing must be within 0.02..1 m, got {args.grid}")
    from ovruf.engine.plan import parse_methods, split_methods

    methods = parse_methods(split_methods([str(args.method)]), where="--method")
    if not methods:
        raise UserError("--method: give at least one method")
    from ovruf.report.fieldplot import check_window

    window = None
    if args.window is not None:
        try:
            window = check_window([float(v) for v in str(args.window).split(",")])
        except ValueError as exc:
            raise UserError(f"--window {args.window}: {exc}") from None
    the_plan, seed = scene_plan(args, perception=args.perception)
    scenario = plan_scene(the_plan, seed)
    seen, seen_by = None, ""
    if not the_plan.perception.exact:
        from ovruf.perception.snapshot import seen_opponents

        seen = seen_opponents(the_plan.perception, scenario, seed, args.time)
        seen_by = f"{the_plan.perception.label} (seed {seed})"
    field_plot(methods, scenario, args.time, args.out, grid=args.grid, window=window, seen=seen,
               seen_by=seen_by)
    print(args.out)
    return 0
