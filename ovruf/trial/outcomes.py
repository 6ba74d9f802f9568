"""How a trial ends: one ordered registry of outcomes, each a name, a rule and a colour.

The registry's order is the order of the reports' columns (summary.csv, summary.md, sweeps). Each
control step the task asks every rule about the state it has just read, over all running trials at
once; a trial ends at the first step where any rule holds. When several hold on one step the outcome
with the highest priority is the trial's (ties go to the worse outcome: a diverged simulation is a
diverged trial even if it also touched an opponent).

    import ovruf

    def stalled(state):          # (m,) bool over the running trials
        return (state.t >= 1.0) & (abs(state.v) < 0.01)

    ovruf.register_outcome("stalled", stalled, colour=(0.6, 0.4, 0.8))

A rule sees the state of docs/internals.md ("The Task seam"): H, theta, omega, v, Vr, T, O, Vo,
t, k, max_steps, dt, ids, touched_opponent, touched_wall, warnings. It returns an (m,) bool array (or
anything numpy reads as one). Rules run on every control step: keep them vectorised.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from ovruf.errors import quote
from ovruf.navigation.palette import rgb_triple
from ovruf.protocol import GOAL_TOLERANCE
from ovruf.util.registry import Registry

# Priorities of the built-in outcomes, and the default of a registered one: above success and
# timeout (a stalled robot did not succeed), below the physical endings (a touch is a collision
# whatever else a user's rule says).
PRIORITY = {"timeout": 0, "success": 10, "wall": 30, "collision": 40, "diverged": 50}
DEFAULT_PRIORITY = 20


@dataclass(frozen=True)
class Outcome:
    """One way a trial ends. rule(state) -> (m,) bool; colour: RGB in [0, 1] for plots and videos;
    priority: which outcome a trial gets when several rules hold on one step (the highest)."""

    name: str
    rule: Callable
    colour: tuple[float, float, float]
    priority: int = DEFAULT_PRIORITY
    summary: str = ""


def _reached(s):
    return np.hypot(s.H[:, 0] - s.T[:, 0], s.H[:, 1] - s.T[:, 1]) <= GOAL_TOLERANCE


def _collision(s):
    return s.touched_opponent


def _wall(s):
    return s.touched_wall


def _timeout(s):
    return s.k >= s.max_steps


def _diverged(s):
    # a NaN or inf anywhere in the state read makes the sum non-finite
    m = len(s.ids)
    total = (s.H[:, 0] + s.H[:, 1] + s.theta + s.omega + s.v
             + s.O.reshape(m, -1).sum(axis=1) + s.Vo.reshape(m, -1).sum(axis=1))
    return ~np.isfinite(total) | s.warnings.any(axis=1)


REGISTRY: Registry[Outcome] = Registry("outcome", "ovruf.outcomes")


def _colour(name: str, colour) -> tuple[float, float, float]:
    rgb = rgb_triple(colour)
    if rgb is None:
        raise ValueError(f"colour: expected 3 numbers in [0, 1] for {name!r}, got {quote(colour)}")
    return rgb


def register_outcome(name: str, rule: Callable, *, summary: str = "", replace: bool = False, colour,
                     priority: int | None = None) -> Outcome:
    """Add a way for a trial to end, as `ovruf.register_outcome`.

    The outcome comes after those registered before it in the reports' columns: summary.csv gets
    `<name>_rate` and its interval, summary.md a column, a sweep's summary a rate, videos its colour.

    Args:
        name: Lower-case letters, digits, `_` and `-`, starting with a letter (it becomes summary
            columns such as `<name>_rate`).
        rule: `rule(state) -> (m,) bool` over the running trials' state (docs/internals.md, "The Task
            seam"), checked on every control step; a rule that raises, returns another shape or NaN
            is a UserError naming the outcome, file and line.
        summary: One line describing it.
        replace: Swap in the rule of a user's outcome of that name, in its place (a plugin loaded
            again); otherwise a name in use is a ValueError. A built-in outcome is never replaced.
        colour: Its colour in videos and plots, 3 numbers (RGB) in [0, 1].
        priority: Which outcome wins when several hold on one step, the highest: diverged 50,
            collision 40, wall 30, success 10, timeout 0; None: DEFAULT_PRIORITY (20), which wins
            over success and timeout and loses to wall, collision and diverged.

    Returns:
        The registered `Outcome`.

    Raises:
        ValueError: A bad name, a name already taken without `replace` (or a built-in's), a rule that
            is not callable, a priority that is not an integer, or a colour that is not 3 numbers in
            [0, 1].
    """
    REGISTRY.check_free(REGISTRY.check_name(name), replace)
    if not callable(rule):  # the outcome's factory is its rule, and the message says so
        raise ValueError(f"rule: expected a function of the state for {name!r}, got {quote(rule)}")
    if priority is None:
        priority = PRIORITY.get(name, DEFAULT_PRIORITY)
    if isinstance(priority, bool) or not isinstance(priority, int):
        raise ValueError(f"priority: expected an integer for {name!r}, got {quote(priority)}")
    return REGISTRY.add(name, Outcome(name, rule, _colour(name, colour), priority, str(summary)),
                        replace=replace)


def unregister_outcome(name: str) -> None:
    """Remove a registered outcome (tests; the built-in ones stay)."""
    REGISTRY.remove(name)


def registered() -> tuple[Outcome, ...]:
    """Every outcome, in the reports' order."""
    return tuple(REGISTRY.values())


def get(name: str) -> Outcome:
    """The outcome `name`; an unknown one loads the installed plugins first, then is UnknownName."""
    return REGISTRY.lookup(name)


def colour(name: str) -> tuple[float, float, float]:
    """The outcome's RGB."""
    return get(name).colour


class _Names(Sequence):
    """The registered outcome names, read live: OUTCOMES sees outcomes registered after import."""

    def __getitem__(self, i):
        return tuple(REGISTRY)[i]

    def __len__(self) -> int:
        return len(REGISTRY)

    def __iter__(self) -> Iterator[str]:
        return iter(tuple(REGISTRY))

    def __contains__(self, name) -> bool:
        return name in REGISTRY

    def __repr__(self) -> str:
        return repr(tuple(REGISTRY))


OUTCOMES: Sequence[str] = _Names()

# the protocol's outcomes (docs/protocol.md), in the reports' order; colour-blind-safe Okabe-Ito
# hues, white for a diverged simulation
for _name, _rule, _rgb, _summary in (
    ("success", _reached, (0.00, 0.62, 0.45), "the robot's centre within 0.1 m of the target"),
    ("collision", _collision, (0.84, 0.15, 0.10), "a contact between the robot and an opponent"),
    ("wall", _wall, (0.84, 0.37, 0.00), "a contact between the robot and a wall"),
    ("timeout", _timeout, (0.90, 0.60, 0.00), "none of these within the time limit"),
    ("diverged", _diverged, (1.00, 1.00, 1.00), "a MuJoCo warning or a non-finite state"),
):
    register_outcome(_name, _rule, summary=_summary, colour=_rgb)
REGISTRY.seal()  # the protocol's five: never replaced (the task judges them in one compiled call)
BUILT_IN = REGISTRY.built_ins
# their rules, in that order: the task checks these in one compiled call (ovruf.trial.kernels.judge_builtin)
BUILT_IN_RULES = (_reached, _collision, _wall, _timeout, _diverged)


def _touched_team(s):
    return s.touched_team


# A team's outcome (docs/protocol.md, "Teams"), outside the registry: a one-robot trial never has it,
# so its reports keep their columns. Above wall (30) and success, below an opponent's contact (40).
COLLISION_TEAM = Outcome("collision_team", _touched_team, (0.80, 0.47, 0.65), 35,
                         "a contact between two robots of one team: both end")
TEAM_OUTCOMES = ("collision_team",)


def known(name) -> bool:
    """An outcome a record may hold: a registered one, or a team's."""
    return name in OUTCOMES or name in TEAM_OUTCOMES


__all__ = ["OUTCOMES", "REGISTRY", "Outcome", "register_outcome", "registered", "colour", "get", "BUILT_IN",
           "unregister_outcome", "COLLISION_TEAM", "TEAM_OUTCOMES", "known"]
