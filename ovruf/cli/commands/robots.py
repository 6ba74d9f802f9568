"""`ovruf robots`: the bundled robots a `--robot NAME` can name, with what the contract derives from each."""

from __future__ import annotations

import json


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "robots",
        help="list the bundled robots (names for --robot) with their mass, wheels and size",
        description="List the robots that ship with ovruf, one line each: the name that --robot and "
        "check-robot take, a summary, and the mass, wheel radius, track width and body radius derived "
        "from the model as the trials derive them. Any other robot is given as an MJCF file.",
    )
    p.add_argument("--json", action="store_true",
                   help="print a JSON list, one object per robot: name, summary, file and the values "
                   "`check-robot --json` prints")
    p.set_defaults(func=run)


def run(args) -> int:
    from ovruf.sim.robot import load_robot
    from ovruf.sim.robots import ROBOTS

    rows = []
    for name in ROBOTS.names():  # an installed plugin's robots too
        bundled = ROBOTS[name]
        _, info = load_robot(name)
        rows.append({"name": name, "summary": bundled.summary, "file": str(bundled.path), **info.summary()})
    if args.json:
        print(json.dumps(rows))
        return 0
    # one aligned table: the name, the figures, then the summary, so that the columns read down
    table = [(r["name"], f"{r['mass']:.3g} kg", f"wheels {r['wheel_radius']:.3g} m",
              f"track {r['track_width']:.3g} m", f"radius {r['body_radius']:.3g} m", r["summary"])
             for r in rows]
    widths = [max(len(row[i]) for row in table) for i in range(len(table[0]) - 1)]
    for row in table:
        print("  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=False)) + "  " + row[-1])
    return 0
