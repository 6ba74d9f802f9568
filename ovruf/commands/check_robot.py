"""`ovruf check-robot`: load a robot MJCF as the trials would, and print what was derived from it."""

from __future__ import annotations

import json

from ..protocol import V_MAX

_UNITS = {
    "wheel_radius": "m",
    "track_width": "m",
    "mass": "kg",
    "yaw_inertia": "kg m^2",
    "body_radius": "m",
    "wheel_damping": "N m s/rad",
    "torque_limit": "N m",
}


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "check-robot",
        help="check a robot MJCF and print the values derived from it",
        description="Load a robot MJCF under the custom-robot contract (the first free-jointed body, "
        "two wheel hinges with parallel horizontal axes, left at +y) and print its wheel radius, "
        "track width, mass, yaw inertia and body radius, as the controller will use them.",
    )
    p.add_argument("robot", metavar="ROBOT",
                   help="a bundled name (see `ovruf robots`) or an MJCF file")
    p.add_argument("--left-wheel", metavar="NAME", default=None,
                   help="name of the left wheel's hinge joint (default: found from the axes)")
    p.add_argument("--right-wheel", metavar="NAME", default=None,
                   help="name of the right wheel's hinge joint (default: found from the axes)")
    p.add_argument("--body", metavar="NAME", default=None,
                   help="the robot body (default: the first body under worldbody with a free joint)")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object: wheel_radius, track_width, mass, yaw_inertia, body_radius, "
                   "wheel_damping, torque_limit, left_wheel, right_wheel, and step_check")
    p.add_argument("--timestep", type=float, default=None, metavar="SECONDS",
                   help="the physics step to check the robot at (default the protocol's, 0.002): "
                   "20 protocol trials at it and at 1 ms must not diverge and must end alike; exit "
                   "code 1 if they do not")
    p.add_argument("--no-step-check", action="store_true",
                   help="only load the robot and print its figures (the step check takes a few seconds)")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..robot import resolve_robot
    from ..world import build_world

    file, name = resolve_robot(args.robot, "ROBOT")
    # Built as the trials build it: the robot must also assemble with the field and an opponent.
    world = build_world(args.robot, n_opponents=1, left_wheel=args.left_wheel, right_wheel=args.right_wheel,
                        body=args.body)
    info = world.robot
    check = None
    if not args.no_step_check:
        from ..api import check_timestep
        from ..protocol import DEFAULT_TIMESTEP
        from ..stepcheck import step_check

        timestep = DEFAULT_TIMESTEP if args.timestep is None else check_timestep(args.timestep, "--timestep")
        check = step_check(args.robot, timestep, left_wheel=args.left_wheel, right_wheel=args.right_wheel,
                           body=args.body)
    status = 0 if check is None or check.ok else 1

    if args.json:
        summary = info.summary()
        if check is not None:
            summary["step_check"] = {"timestep": check.timestep, "reference": check.reference,
                                     "seeds": check.seeds, "diverged": check.diverged,
                                     "disagree": check.disagree, "ok": check.ok}
        print(json.dumps(summary))
        return status
    # Where the torque limit meets the wheels' viscous loss: 2 tau / rho = 2 c_w v / rho^2.
    top_speed = info.torque_limit * info.wheel_radius / info.wheel_damping if info.wheel_damping > 0 else None
    label = info.path if name is None else f"{name} ({file})"
    print(f"{label}: body {info.body!r}, "
          f"wheels {info.left_wheel!r} (left) and {info.right_wheel!r} (right)")
    for key, unit in _UNITS.items():
        print(f"  {key:14s} {getattr(info, key):.6g} {unit}")
    if top_speed is not None:
        note = "" if top_speed >= V_MAX else f"  (below the protocol's {V_MAX} m/s)"
        print(f"  {'top_speed':14s} {top_speed:.6g} m/s at the torque limit, "
              f"against the wheels' damping{note}")
    if check is not None:
        print(check.line())
    return status
