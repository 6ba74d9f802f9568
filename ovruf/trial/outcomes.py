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

# Priorities of the built-in outcomes, and the default of a registered one: above success and
# timeout (a stalled robot did not succeed), below the physical endings (a touch is a collision
# whatever else a user's rule says).
PRIORITY = {"timeout": 0, "success": 10, "wall": 30, "collision": 40, "diverged": 50}
DEFAULT_PRIORITY = 20
_NAME_CHARS = set("abcdefghijklmnopqrstuvwxyz0123456789_")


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


_REGISTRY: dict[str, Outcome] = {}


def _colour(name: str, colour) -> tuple[float, float, float]:
    rgb = rgb_triple(colour)
    if rgb is None:
        raise ValueError(f"colour: expected 3 numbers in [0, 1] for {name!r}, got {quote(colour)}")
    return rgb


def register_outcome(name: str, rule: Callable, colour, priority: int | None = None, summary: str = "",
                     replace: bool = False) -> Outcome:
    """Add an outcome (after those registered before it, in the reports' columns).

    name: lower-case letters, digits and "_" (it becomes summary columns such as `<name>_rate`).
    rule(state) -> (m,) bool. priority: DEFAULT_PRIORITY if None (wins over success and timeout,
    loses to wall, collision and diverged). replace=True swaps the rule of an outcome of that name
    in place (a plugin loaded twice); otherwise a name already taken is a ValueError.
    """
    if not isinstance(name, str) or not name or not set(name) <= _NAME_CHARS or name[0].isdigit():
        raise ValueError(f"name: an outcome name is lower-case letters, digits and _, got {quote(name)}")
    if not callable(rule):
        raise ValueError(f"rule: expected a function of the state for {name!r}, got {quote(rule)}")
    if name in _REGISTRY and not replace:
        raise ValueError(f"name: the outcome {name!r} is registered already")
    if priority is None:
        priority = PRIORITY.get(name, DEFAULT_PRIORITY)
    if isinstance(priority, bool) or not isinstance(priority, int):
        raise ValueError(f"priority: expected an integer for {name!r}, got {quote(priority)}")
    outcome = Outcome(name, rule, _colour(name, colour), priority, str(summary))
    _REGISTRY[name] = outcome
    return outcome


def unregister_outcome(name: str) -> None:
    """Remove a registered outcome (tests; the built-in ones stay)."""
    if name in BUILT_IN:
        raise ValueError(f"name: {name!r} is a built-in outcome")
    _REGISTRY.pop(name, None)


def registered() -> tuple[Outcome, ...]:
    """Every outcome, in the reports' order."""
    return tuple(_REGISTRY.values())


def get(name: str) -> Outcome:
    return _REGISTRY[name]


def colour(name: str, default=(1.0, 1.0, 1.0)) -> tuple[float, float, float]:
    """The outcome's RGB; `default` for a name the registry lacks (an old record's)."""
    o = _REGISTRY.get(name)
    return default if o is None else o.colour


class _Names(Sequence):
    """The registered outcome names, read live: OUTCOMES sees outcomes registered after import."""

    def __getitem__(self, i):
        return tuple(_REGISTRY)[i]

    def __len__(self) -> int:
        return len(_REGISTRY)

    def __iter__(self) -> Iterator[str]:
        return iter(tuple(_REGISTRY))

    def __contains__(self, name) -> bool:
        return name in _REGISTRY

    def __repr__(self) -> str:
        return repr(tuple(_REGISTRY))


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
    register_outcome(_name, _rule, _rgb, summary=_summary)
BUILT_IN = tuple(_REGISTRY)
# their rules, in that order: the task checks these in one compiled call (ovruf.trial.kernels.judge_builtin)
BUILT_IN_RULES = (_reached, _collision, _wall, _timeout, _diverged)


__all__ = ["OUTCOMES", "Outcome", "register_outcome", "registered", "colour", "get", "BUILT_IN",
           "unregister_outcome"]
