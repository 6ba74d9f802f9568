"""Vector-field plots: a method's heading F over a grid of robot positions, as in the paper's Figs. 2-6.

`field_grid` is the pure part (numbers only); `field_plot` draws one panel per method with matplotlib.
The scene is frozen at time T: the opponents stand where `Scenario.opponent_states(T)` puts them and
move with the velocity it gives, or, under a perception, where it shows them then (`seen`: positions
and estimated velocities, with the true positions drawn as hollow circles), and the robot is
imagined at rest at every grid point, facing +x.
Only ORCA and UVF read the robot's velocity or yaw; the ring fields do not.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ovruf.errors import UserError, quote
from ovruf.navigation import Method, Navigator, parse_method
from ovruf.navigation.palette import UNKNOWN_RGB
from ovruf.protocol import FIELD
from ovruf.report.plotfit import fit
from ovruf.scenes.draw import scene_caption
from ovruf.util.atomic import atomic_path

PLOT_SUFFIXES = (".png", ".pdf", ".svg")  # what matplotlib writes without extra packages

FIELD_X, FIELD_Y = FIELD
DT_CONTROL = 0.01  # s; only stateful methods (ORCA) use it


@dataclass(frozen=True)
class FieldGrid:
    """The plotted numbers: grid points X, Y (ny, nx), heading components U, V and case (ny, nx)."""

    label: str
    X: np.ndarray
    Y: np.ndarray
    U: np.ndarray
    V: np.ndarray
    case: np.ndarray
    window: tuple  # (xmin, xmax, ymin, ymax) shown
    target: np.ndarray  # (2,)
    opp_pos: np.ndarray  # (K, 2)
    opp_vel: np.ndarray  # (K, 2)
    r: float
    R: float
    # False for a method without rings (ORCA's, a user's method registered with rings=False): its
    # panel draws none
    rings: bool = True
    # the method's own cases, ((number, name, rgb), ...); () for a method without cases: its arrows
    # are of one colour
    cases: tuple = ()
    # under a perception, the opponents' true positions (K, 2) beside the seen ones (opp_pos); None
    # where the method sees the exact state
    true_pos: np.ndarray | None = None
    # a team's robot (--team, --robot-index): its teammates at the time, (N - 1, 2) each; obstacles to
    # the method beside the opponents, drawn in blue. None for one robot
    mate_pos: np.ndarray | None = None
    mate_vel: np.ndarray | None = None


def check_window(window) -> tuple[float, float, float, float]:
    """(xmin, xmax, ymin, ymax) inside the field, non-empty; the whole field if None."""
    if window is None:
        return (*FIELD_X, *FIELD_Y)
    w = tuple(float(v) for v in window)
    if len(w) != 4 or not all(np.isfinite(w)):
        raise ValueError(f"window: expected four numbers xmin,xmax,ymin,ymax, got {quote(window)}")
    x0, x1, y0, y1 = w
    if not (FIELD_X[0] <= x0 < x1 <= FIELD_X[1] and FIELD_Y[0] <= y0 < y1 <= FIELD_Y[1]):
        raise ValueError(f"window: {x0:g},{x1:g},{y0:g},{y1:g} must be a non-empty box inside the field "
                         f"x {FIELD_X[0]:g}..{FIELD_X[1]:g}, y {FIELD_Y[0]:g}..{FIELD_Y[1]:g} m")
    return w


def grid_points(spacing: float = 0.125, window=None) -> tuple[np.ndarray, np.ndarray]:
    """Cell centres of a regular grid over the field (or `window` of it), about `spacing` metres
    apart, none on the window's edges."""
    if not spacing > 0:
        raise ValueError(f"spacing: must be > 0, got {spacing}")
    x0, x1, y0, y1 = check_window(window)
    nx = max(int(round((x1 - x0) / spacing)), 1)
    ny = max(int(round((y1 - y0) / spacing)), 1)
    x = x0 + (x1 - x0) / nx * (np.arange(nx) + 0.5)
    y = y0 + (y1 - y0) / ny * (np.arange(ny) + 0.5)
    return np.meshgrid(x, y)


def _method(method):
    if isinstance(method, Method):
        return method
    try:
        return parse_method(str(method))
    except ValueError as exc:
        raise UserError(f"--method {method}: {exc}") from None


def field_grid(method, scenario, time: float, spacing: float = 0.125, window=None, seen=None,
               mates=None) -> FieldGrid:
    """F and the case of `method` at every grid point, for the scene of `scenario` at `time` seconds;
    seen: the opponents' (positions, velocities) (K, 2) the method sees instead of the truth (a
    perception's, ovruf.perception.snapshot), or None. mates: a team's robot, (its target (2,), its
    teammates' positions and velocities (N - 1, 2)): the method's obstacles are then the opponents
    and the teammates (flagged, as in a team's trial), its target that robot's.

    One vectorised Navigator step serves the whole grid: each grid point is one "trial" of the batch.
    """
    method = _method(method)
    window = check_window(window)
    X, Y = grid_points(spacing, window)
    n = X.size
    H = np.stack([X.ravel(), Y.ravel()], axis=-1)
    pos, vel = scenario.opponent_states(float(time))
    pos = np.asarray(pos, dtype=float).reshape(-1, 2)
    vel = np.asarray(vel, dtype=float).reshape(-1, 2)
    true_pos = None
    if seen is not None:
        true_pos = pos
        pos = np.asarray(seen[0], dtype=float).reshape(pos.shape)
        vel = np.asarray(seen[1], dtype=float).reshape(vel.shape)
    K = pos.shape[0]
    target = np.asarray(scenario.target if mates is None else mates[0], dtype=float)
    T = np.broadcast_to(target, (n, 2)).copy()
    every_pos, every_vel, teammate = pos, vel, None
    if mates is not None:
        mate_pos, mate_vel = (np.asarray(a, dtype=float).reshape(-1, 2) for a in mates[1:])
        every_pos, every_vel = np.concatenate([pos, mate_pos]), np.concatenate([vel, mate_vel])
        teammate = np.broadcast_to(np.arange(len(every_pos)) >= K, (n, len(every_pos)))
    O = np.broadcast_to(every_pos, (n, len(every_pos), 2)).copy()
    Vo = np.broadcast_to(every_vel, (n, len(every_pos), 2)).copy()
    nav = Navigator(method, n)
    nav.reset(np.arange(n))
    out = nav.step(H, np.zeros(n), np.zeros((n, 2)), T, O, Vo, DT_CONTROL, teammate=teammate)
    F = np.asarray(out.F, dtype=float).reshape(n, 2)
    r, R = method.rings
    return FieldGrid(
        label=getattr(method, "label", None) or method.name,
        X=X,
        Y=Y,
        U=F[:, 0].reshape(X.shape),
        V=F[:, 1].reshape(X.shape),
        case=np.asarray(out.case).reshape(X.shape).astype(int),
        window=window,
        target=target,
        opp_pos=pos,
        opp_vel=vel,
        r=r,
        R=R,
        rings=method.info.rings,
        cases=tuple((c, name, method.info.case_rgb[c]) for c, name in method.info.cases),
        true_pos=true_pos,
        mate_pos=None if mates is None else every_pos[K:],
        mate_vel=None if mates is None else every_vel[K:],
    )


NO_CASES_RGB = (0.15, 0.15, 0.15)  # the arrows of a method without cases: no case's colour


def missing_note(g: FieldGrid) -> str:
    """What a panel lacks, for its title: "no rings", "no cases", "no rings or cases" or ""."""
    lacks = [what for what, has in (("rings", g.rings), ("cases", bool(g.cases))) if not has]
    return f"no {' or '.join(lacks)}" if lacks else ""


def case_colormap(g: FieldGrid):
    """(cmap, norm) mapping the method's case numbers themselves to its colours (grey between)."""
    from matplotlib.colors import BoundaryNorm, ListedColormap

    top = max(c for c, _, _ in g.cases)
    table = [UNKNOWN_RGB] * top
    for c, _, rgb in g.cases:
        table[c - 1] = rgb
    cmap = ListedColormap(table)
    return cmap, BoundaryNorm(np.arange(0.5, top + 1.0, 1.0), cmap.N)


def draw_field(ax, g: FieldGrid, opponent_radius: float = 0.1):
    """One panel: arrows coloured by case, opponents with velocity arrows and rings, the target.

    The colours are the method's own cases'; a method without cases gets arrows of one colour, one
    without rings (g.rings False) no rings, and its title says what it lacks. Returns the Quiver
    artist (its U, V are the plotted F, its array the case numbers).
    """
    from matplotlib.patches import Circle, Rectangle

    dx = abs(g.X[0, 1] - g.X[0, 0]) if g.X.shape[1] > 1 else 0.125
    # scale_units="xy": a unit F is drawn 0.8 grid steps long, so neighbours never overlap.
    arrows = dict(angles="xy", scale_units="xy", scale=1.0 / (0.8 * dx), width=0.0035, headwidth=3.5,
                  headlength=4.0, zorder=2)
    if g.cases:
        cmap, norm = case_colormap(g)
        q = ax.quiver(g.X, g.Y, g.U, g.V, g.case, cmap=cmap, norm=norm, **arrows)
    else:
        q = ax.quiver(g.X, g.Y, g.U, g.V, color=NO_CASES_RGB, **arrows)
    ax.add_patch(Rectangle((FIELD_X[0], FIELD_Y[0]), FIELD_X[1] - FIELD_X[0], FIELD_Y[1] - FIELD_Y[0],
                           fill=False, lw=1.5, ec="k", zorder=1))
    for o, v in zip(g.opp_pos, g.opp_vel, strict=True):
        if g.rings:
            ax.add_patch(Circle(o, g.R, fill=False, ls="--", lw=1.0, ec="0.25", zorder=3))
            ax.add_patch(Circle(o, g.r, fill=False, ls="-", lw=1.2, ec="0.1", zorder=3))
        ax.add_patch(Circle(o, opponent_radius, fc="0.15", ec="k", zorder=4))
        if np.hypot(*v) > 1e-9:
            # Drawn as 1 s of motion, so its length reads in metres per second.
            ax.annotate("", xy=o + v, xytext=o, zorder=5,
                        arrowprops=dict(arrowstyle="-|>", color="crimson", lw=2.0, shrinkA=0, shrinkB=0))
    for o, v in zip(() if g.mate_pos is None else g.mate_pos, () if g.mate_vel is None else g.mate_vel,
                    strict=True):
        ax.add_patch(Circle(o, opponent_radius, fc="#56b4e9", ec="k", zorder=4))
        if np.hypot(*v) > 1e-9:
            ax.annotate("", xy=o + v, xytext=o, zorder=5,
                        arrowprops=dict(arrowstyle="-|>", color="#0072b2", lw=2.0, shrinkA=0, shrinkB=0))
    for o in () if g.true_pos is None else g.true_pos:
        ax.add_patch(Circle(o, opponent_radius, fill=False, ls=":", lw=1.4, ec="k", zorder=6))
    ax.plot(*g.target, marker="*", ms=16, mfc="gold", mec="k", zorder=5)
    x0, x1, y0, y1 = g.window
    ax.set_xlim(x0 - 0.05, x1 + 0.05)
    ax.set_ylim(y0 - 0.05, y1 + 0.05)
    ax.set_aspect("equal")
    note = missing_note(g)
    ax.set_title(f"{g.label} ({note})" if note else g.label)
    ax.set_xlabel("x (m)")
    return q


def legend_handles(grids: list[FieldGrid]) -> list:
    """Legend entries: each method's own cases that occur in its panel (an entry that is not every
    cased panel's names the panels it is theirs), an entry for the panels without cases, then the
    scene's marks, with the rings only if some panel draws them."""
    from matplotlib.lines import Line2D

    cased = [g for g in grids if g.cases]
    plain = [g.label for g in grids if not g.cases]
    ringed = [g for g in grids if g.rings]
    entries: dict[tuple, list[str]] = {}  # (number, name, rgb) -> the panels that declare it
    for g in cased:
        for entry in g.cases:
            entries.setdefault(entry, []).append(g.label)
    present = {(g.label, int(c)) for g in cased for c in np.unique(g.case)}
    handles = []
    for (c, name, rgb), labels in sorted(entries.items(), key=lambda e: e[0][0]):
        if not any((label, c) in present for label in labels):
            continue
        whose = "" if len(labels) == len(cased) else f" ({', '.join(labels)})"
        handles.append(Line2D([], [], color=rgb, lw=5, label=f"case {c} {name}{whose}"))
    if plain:
        handles.append(Line2D([], [], color=NO_CASES_RGB, lw=5,
                              label=f"{', '.join(plain)}: heading F, no cases"))
    handles.append(Line2D([], [], color="crimson", lw=2, label="opponent velocity (1 s of motion)"))
    if any(g.true_pos is not None for g in grids):
        handles += [Line2D([], [], color="0.15", marker="o", ms=9, lw=0,
                           label="opponent, as the method sees it"),
                    Line2D([], [], color="k", marker="o", ms=9, mfc="none", ls=":", lw=0,
                           label="opponent, where it truly is")]
    if ringed:
        handles += [Line2D([], [], color="0.1", lw=1.2, label=_radius_label("r", ringed)),
                    Line2D([], [], color="0.25", lw=1.0, ls="--", label=_radius_label("R", ringed))]
    handles.append(Line2D([], [], color="gold", marker="*", ms=12, mec="k", lw=0, label="target"))
    return handles


def _radius_label(name: str, grids: list[FieldGrid]) -> str:
    """The legend's text for ring `name` ("r" or "R"): 'R = 0.8 m' when every panel draws that
    radius, else each value with its panels' labels, 'R = 0.8 m (ruf, ovruf), 1.2 m (apf:R=1.2)'."""
    by_value: dict[float, list[str]] = {}
    for g in grids:
        by_value.setdefault(getattr(g, name), []).append(g.label)
    if len(by_value) == 1:
        return f"{name} = {next(iter(by_value)):g} m"
    return f"{name} = " + ", ".join(f"{v:g} m ({', '.join(labels)})" for v, labels in by_value.items())


def field_plot(methods, scenario, time: float, out, grid: float = 0.125, dpi: int = 110, window=None,
               seen=None, seen_by: str = "", mates=None, robot_index: int | None = None):
    """Write a PNG with one field panel per method, side by side. Returns (FieldGrids, Quivers).
    seen, seen_by: the opponents as a perception shows them (field_grid's), and its words for the
    title. mates: per method, field_grid's mates (a team's robot robot_index), or None."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    if Path(out).suffix.lower() not in PLOT_SUFFIXES:
        raise UserError(f"--out {out}: a field plot is written as {', '.join(PLOT_SUFFIXES)}; "
                        "give a name ending in one of them")
    if isinstance(methods, str):
        methods = [m for m in methods.split(",") if m]
    grids = [field_grid(m, scenario, time, spacing=grid, window=window, seen=seen,
                        mates=None if mates is None else mates[i]) for i, m in enumerate(methods)]
    if not grids:
        raise UserError("--method: give at least one method")
    x0, x1, y0, y1 = grids[0].window
    aspect = (y1 - y0) / (x1 - x0)
    fig, axes = plt.subplots(1, len(grids), figsize=(5.6 * len(grids), 5.6 * aspect + 1.6), squeeze=False,
                             dpi=dpi, layout="constrained")
    quivers = []
    for i, (ax, g) in enumerate(zip(axes[0], grids, strict=True)):
        quivers.append(draw_field(ax, g))
        if i == 0:
            ax.set_ylabel("y (m)")
    name = scene_caption(getattr(scenario, "name", None)) or "scenario"
    title = fig.suptitle(f"heading F over the field: {name} at t = {time:g} s (robot at rest at each arrow)"
                         + (f"; the opponents as {seen_by} shows them" if seen_by else "")
                         + (f"; robot {robot_index} of a team, its teammates (blue) where its trial had "
                            "them" if mates is not None else ""))
    handles = legend_handles(grids)
    fit(fig, titles=[title, *(ax.title for ax in axes[0])], legends=[
        lambda ncols: fig.legend(handles=handles, loc="outside lower center", ncols=ncols, fontsize=8,
                                 frameon=False)])
    try:
        with atomic_path(out, "field plot") as tmp:
            fig.savefig(tmp, dpi=dpi)
    finally:
        plt.close(fig)
    return grids, quivers
