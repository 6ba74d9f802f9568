"""`ovruf check-robot`: load a robot MJCF as the trials would, print what was derived from it, drive it
(ovruf.study.drivecheck) and check its physics step (ovruf.study.stepcheck); exit code 1 if it fails
either."""

from __future__ import annotations

import json

from ovruf.protocol import V_MAX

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
        help="check a robot MJCF, print the values derived from it, and drive it",
        description="Load a robot MJCF under the custom-robot contract (the first free-jointed body, "
        "two wheel hinges with parallel horizontal axes, left at +y) and print its wheel radius, "
        "track width, mass, yaw inertia and body radius, as the controller will use them. Then drive "
        "it with the trials' controller in the empty field: a target 1 m ahead must be reached in 5 s "
        "and a 90-degree turn in place settle in 2 s (it prints the times, the top speed and the peak "
        "yaw rate, and for a robot that fails why and the likely fix); then the step check. Exit code "
        "1 if the robot fails the drive or the step check.",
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
                   "wheel_damping, torque_limit, left_wheel, right_wheel, drive_check and step_check")
    p.add_argument("--timestep", type=float, default=None, metavar="SECONDS",
                   help="the physics step to check the robot at (default the protocol's, 0.002): "
                   "the drive runs at it, and 20 protocol trials at it and at 1 ms must not diverge "
                   "and must end alike; exit code 1 if they do not")
    p.add_argument("--no-step-check", action="store_true",
                   help="skip the step check (it takes a few seconds); the drive check still runs")
    p.set_defaults(func=run)


def run(args) -> int:
    from ovruf.sim.robot import resolve_robot
    from ovruf.sim.world import build_world

    file, name = resolve_robot(args.robot, "ROBOT")
    # Built as the trials build it: the robot must also assemble with the field and an opponent.
    world = build_world(args.robot, n_opponents=1, left_wheel=args.left_wheel, right_wheel=args.right_wheel,
                        body=args.body)
    info = world.robot
    from ovruf.protocol import DEFAULT_TIMESTEP, check_timestep
    from ovruf.study.drivecheck import drive_check

    timestep = DEFAULT_TIMESTEP if args.timestep is None else check_timestep(args.timestep, "--timestep")
    wheels = dict(left_wheel=args.left_wheel, right_wheel=args.right_wheel, body=args.body)
    drive = drive_check(args.robot, timestep, **wheels)
    # a robot that does not drive times out alike at every step: the step check would call it fine
    skip_steps = args.no_step_check or not (drive.ok or drive.warning)
    check = None
    if not skip_steps:
        from ovruf.study.stepcheck import step_check

        check = step_check(args.robot, timestep, **wheels)
    status = 0 if drive.ok and (check is None or check.ok) else 1

    if args.json:
        summary = info.summary()
        summary["drive_check"] = drive.summary()
        if check is not None:
            summary["step_check"] = {"timestep": check.timestep, "reference": check.reference,
                                     "seeds": check.seeds, "diverged": check.diverged,
                                     "disagree": check.disagree, "ok": check.ok}
        elif not args.no_step_check:
            summary["step_check"] = None  # not run: the robot does not drive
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
    print(drive.line())
    if check is not None:
        print(check.line())
    elif not args.no_step_check:
        print("step check: not run, as the robot does not drive")
    return status
