"""`ovruf field`: quiver plots of a method's heading F over the field (the paper's Figs. 2-6)."""

from __future__ import annotations

import math

from ovruf.cli.commands.scene_flags import add_scene_flags, plan_scene, scene_plan
from ovruf.cli.common import add_perception_flag, add_team_flag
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
    add_team_flag(p, ". Here: the field of robot --robot-index of that team, its target that robot's and "
                  "its teammates obstacles where the method's own trial of --seed had them at T (drawn "
                  "in blue; velocities from the log's last control step)")
    p.add_argument("--robot-index", type=int, default=None, metavar="J",
                   help="with --team N: whose field, 0 .. N-1 (default 0)")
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
    the_plan, seed = scene_plan(args, perception=args.perception, team=args.team)
    scenario = plan_scene(the_plan, seed)
    mates = None
    if args.robot_index is not None and not 0 <= args.robot_index < the_plan.team:
        raise UserError(f"--robot-index: must be 0 .. {the_plan.team - 1} for a team of {the_plan.team}, "
                        f"got {args.robot_index}")
    if the_plan.team > 1:
        mates = _teammates(methods, scenario, seed, the_plan.team, args.robot_index or 0, args.time)
    seen, seen_by = None, ""
    if not the_plan.perception.exact:
        from ovruf.perception.snapshot import seen_opponents

        seen = seen_opponents(the_plan.perception, scenario, seed, args.time)
        seen_by = f"{the_plan.perception.label} (seed {seed})"
    field_plot(methods, scenario, args.time, args.out, grid=args.grid, window=window, seen=seen,
               seen_by=seen_by, mates=mates, robot_index=args.robot_index or 0)
    print(args.out)
    return 0


def _teammates(methods, scenario, seed: int, team: int, j: int, time: float) -> list:
    """Per method, field_grid's mates for robot j: its target, and its teammates' positions and
    velocities at `time` in the method's own trial of the seed (a team's positions depend on how its
    robots drove); after the trial's end, where it ended."""
    import tempfile

    import numpy as np

    from ovruf.engine.batch import TrialSpec, run_trials
    from ovruf.scenes.team import team_of

    _, targets = team_of(seed, team, scenario)
    out = []
    with tempfile.TemporaryDirectory(prefix="ovruf-field-") as tmp:
        records = run_trials([TrialSpec(m, seed, scenario, team=team) for m in methods], log_dir=tmp)
        for m in methods:
            mine = [r for r in records if r["method"] == m.label]
            longest = max(mine, key=lambda r: r["steps"])
            with np.load(longest["log"]) as log:
                pose, dt = log["team_pose"], float(log["t"][1] - log["t"][0])
            row = min(int(round(time / dt)), len(pose) - 1)
            vel = (pose[row, :, :2] - pose[row - 1, :, :2]) / dt if row else np.zeros((team, 2))
            others = [k for k in range(team) if k != j]
            out.append((targets[j], pose[row, others, :2], vel[others]))
    return out
