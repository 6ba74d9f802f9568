"""`ovruf demo`: OV-RUF's heading and case for a few example scenes, one per case, as a table.

No simulation: it calls the navigation library directly, so it runs in a second on any machine and
shows what the five cases of the paper (eq. 5, Figs. 2 to 6) do.
"""

from __future__ import annotations

import math

import numpy as np

from ovruf.errors import UserError

# (what the scene shows, obstacle position O (m), obstacle velocity Vo (m/s)); robot H = (0, 0),
# target T = (2, 0), so the straight path runs along +x. "{side}" is filled in from the heading the
# method computes: which way a tie goes is the method's choice (RUF's clockwise rule passes above this
# obstacle, OV-RUF passes below, away from its motion), so no label can be typed in for all of them.
SCENES = (
    ("obstacle off the path (Fig. 2)", (0.30, 0.40), (0.00, 0.30)),
    ("on the path, moving clear (Fig. 3)", (0.40, 0.30), (0.00, 0.30)),
    ("on the path, moving into the detour (Fig. 4)", (0.40, 0.30), (0.00, -0.30)),
    ("close, moving clear (Fig. 5)", (0.12, 0.16), (0.00, 0.30)),
    ("close, moving into the detour (Fig. 6)", (0.12, 0.16), (0.00, -0.30)),
    ("far away", (1.00, 1.00), (0.30, 0.00)),
    ("dead ahead, moving up (tie: {side})", (0.50, 0.00), (0.00, 0.30)),
)
ROBOT = (0.0, 0.0)
TARGET = (2.0, 0.0)
SIDE_TOL = 1e-6  # |F_y| at or below this is straight on (APF's F has no sideways part at all here)


def side(F) -> str:
    """Which side of the +x path a heading F takes: "pass above" (+y), "pass below" or "straight on"."""
    if F[1] > SIDE_TOL:
        return "pass above"
    if F[1] < -SIDE_TOL:
        return "pass below"
    return "straight on"


def scene_label(what: str, F) -> str:
    """A scene's text with "{side}" replaced by side(F)."""
    return what.replace("{side}", side(F))


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "demo",
        help="print OV-RUF's heading and case for example scenes, one per case",
        description="Print a table of example scenes, one per case of OV-RUF (paper eq. 5): the robot at "
        "(0, 0) heads for a target at (2, 0) past one obstacle. For each scene the table gives the "
        "obstacle's position O and velocity Vo, its distance d and angle |gamma| off the path, the "
        "case (1-2 avoidance ring r < d <= R, 3-4 danger zone d <= r, 2 and 4 when the obstacle's "
        "motion interferes, 5 free) and the heading F the method commands. No physics is run.",
    )
    p.add_argument("--method", default="ovruf",
                   help="method name or spec, e.g. ovruf, ruf, 'ovruf:weights=1/1/1/0.5' (default ovruf)")
    p.set_defaults(func=run)


def table(method_text: str = "ovruf") -> str:
    """The demo table as text (ValueError on a bad method spec)."""
    from ovruf.navigation import Navigator, parse_method

    method = parse_method(method_text)
    n = len(SCENES)
    H = np.tile(ROBOT, (n, 1))
    T = np.tile(TARGET, (n, 1))
    O = np.array([[s[1]] for s in SCENES], dtype=float)
    Vo = np.array([[s[2]] for s in SCENES], dtype=float)
    theta = np.zeros(n)  # the robot faces its target
    out = Navigator(method, n).step(H, theta, np.zeros((n, 2)), T, O, Vo, 0.01)
    p = method.params
    head = [f"method {method.label}: {method.info.summary}"]
    if hasattr(p, "r") and hasattr(p, "R"):
        head.append(f"r = {p.r:g} m, R = {p.R:g} m; robot H = (0, 0), target T = (2, 0), robot facing +x")
    rows = [("scene", "O (m)", "Vo (m/s)", "d (m)", "|gamma|", "case", "F", "heading", "v_des")]
    for i, (what, o, v) in enumerate(SCENES):
        d = math.hypot(o[0] - ROBOT[0], o[1] - ROBOT[1])
        gamma = abs(math.degrees(math.atan2(o[1] - ROBOT[1], o[0] - ROBOT[0])))
        F = out.F[i]
        rows.append((
            scene_label(what, F),
            f"({o[0]:.2f}, {o[1]:.2f})",
            f"({v[0]:+.2f}, {v[1]:+.2f})",
            f"{d:.2f}",
            f"{gamma:.1f} deg",
            str(int(out.case[i])),
            f"({F[0]:+.3f}, {F[1]:+.3f})",
            f"{math.degrees(math.atan2(F[1], F[0])):+.1f} deg",
            f"{out.v_des[i]:.2f} m/s",
        ))
    widths = [max(len(r[c]) for r in rows) for c in range(len(rows[0]))]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join([*head, "", *lines])


def run(args) -> int:
    try:
        text = table(args.method)
    except ValueError as exc:
        why = str(exc).removeprefix("method: ")
        raise UserError(f"--method: {why}") from None
    print(text)
    return 0
