"""Opponent behaviours: what the opponents do during a trial, a registry as the methods' is.

    scripted   each opponent follows its scene's pre-drawn path (the protocol's; the default)
    pursue     each heads for the robot at its first segment's speed, turning at most 2 rad/s
    orca       each walks through goals of its own, avoiding the others and the robot (pyrvo)

A behaviour is an opponents part of the task (ovruf.opponents.scripted has the hooks), built once per
Batch by its factory from an OpponentSetup. A user's behaviour is a registration, through the same
plugins as methods (a --plugin file, a module, the `ovruf.methods` entry points):

    import ovruf
    ovruf.register_opponents("still", lambda setup: Still(setup), "opponents that stand at their starts")

Every behaviour commands the same servos, every control step, so the physics stays MuJoCo's. Its
random draws come from PCG64([seed, 1]), never from the scene's PCG64(seed), so that every behaviour
meets the scene of the seed (docs/protocol.md, "Opponent behaviour").
"""

from __future__ import annotations

import inspect
import re
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ovruf.errors import UserError, quote
from ovruf.opponents.orca import OrcaOpponents
from ovruf.opponents.pursue import PursueOpponents
from ovruf.opponents.scripted import ScriptedOpponents
from ovruf.util.plugins import load_entry_points, located

DEFAULT = "scripted"
_NAME = re.compile(r"^[a-z][a-z0-9_-]*$")


@dataclass(frozen=True, eq=False)
class OpponentSetup:
    """What a behaviour's factory is told about the Batch its part serves.

    nsim: the Batch's slots (the part's arrays are per slot; the hooks get slot ids); k: opponents per
    trial; dt: the control period (s); t_grid: the control times 0, dt, ..., the time limit (s).
    """

    nsim: int
    k: int
    dt: float
    t_grid: np.ndarray

    @property
    def rows(self) -> int:
        return len(self.t_grid)


@dataclass(frozen=True)
class BehaviorInfo:
    """One registry entry: factory(setup) -> an opponents part; summary: one line for listings;
    built_in: its outputs are trusted (a user's part is checked at every call); source: its file."""

    name: str
    factory: Callable
    summary: str = ""
    built_in: bool = False
    source: str = ""


BEHAVIORS: dict[str, BehaviorInfo] = {}


def register_opponents(name: str, factory: Callable, summary: str = "", *, replace: bool = False,
                       _built_in: bool = False) -> BehaviorInfo:
    """Add an opponent behaviour under `name` (lower-case letters, digits, _ and -).

    factory(setup: OpponentSetup) returns a part with initialize_episode(slots, scenes, seeds) ->
    (m, K, 2) start positions, command(state) -> (pos, vel) servo setpoints (m, K, 2) each, and
    end_episode(slot) (optional). replace: take the place of a behaviour of that name (a plugin
    loaded again); otherwise a name in use is a ValueError.
    """
    if not isinstance(name, str) or not _NAME.match(name):
        raise ValueError(f"name: a behaviour name is lower-case letters, digits, _ and -, starting with a "
                         f"letter, got {quote(name)}")
    if name in BEHAVIORS and not replace:
        raise ValueError(f"name: the opponent behaviour {name!r} is registered already")
    if name in BEHAVIORS and BEHAVIORS[name].built_in and not _built_in:
        raise ValueError(f"name: {name!r} is a built-in opponent behaviour")
    if not callable(factory):
        raise ValueError(f"factory: {name}: expected factory(setup) -> an opponents part, got "
                         f"{quote(factory)}")
    info = BehaviorInfo(name, factory, str(summary), _built_in, _where(factory))
    BEHAVIORS[name] = info
    return info


def unregister_opponents(name: str) -> None:
    """Remove a user's behaviour (tests; the built-in ones stay)."""
    info = BEHAVIORS.get(name)
    if info is not None and info.built_in:
        raise ValueError(f"name: {name!r} is a built-in opponent behaviour")
    BEHAVIORS.pop(name, None)


def _where(obj) -> str:
    code = getattr(obj, "__code__", None)
    if code is not None:
        return code.co_filename
    return str(getattr(inspect.getmodule(obj), "__file__", "") or "")


def behavior_info(name: str) -> BehaviorInfo:
    """The registry entry; an unknown name loads the installed plugins once and looks again (a Ray
    worker, a library user). ValueError naming the known ones."""
    info = BEHAVIORS.get(name)
    if info is None and load_entry_points():
        info = BEHAVIORS.get(name)
    if info is None:
        raise ValueError(f"unknown opponent behaviour {quote(name)}; known: {', '.join(BEHAVIORS)}")
    return info


def check_behavior(name, where: str) -> str:
    """A behaviour name from a flag or a file, or a UserError naming `where`."""
    if not isinstance(name, str) or not name.strip():
        raise UserError(f"{where}: expected an opponent behaviour's name ({', '.join(BEHAVIORS)}), "
                        f"got {quote(name)}")
    try:
        return behavior_info(name.strip()).name
    except ValueError as exc:
        raise UserError(f"{where}: {exc}") from None


def make_opponents(name: str, setup: OpponentSetup):
    """The opponents part of behaviour `name` for one Batch (a user's checked at every call)."""
    info = behavior_info(name)
    if info.built_in:
        return info.factory(setup)
    try:
        part = info.factory(setup)
    except Exception as exc:
        raise UserError(f"opponent behaviour {name}: {located(exc, info.source or None)}") from None
    return _Checked(part, info, setup)


class _Checked:
    """A user's opponents part: its mistakes (an exception, a wrong shape, a NaN) are UserErrors
    naming the behaviour, its file and line, not a traceback from inside the engine."""

    def __init__(self, part, info: BehaviorInfo, setup: OpponentSetup):
        self.part, self.info, self.k = part, info, setup.k
        self.name = info.name

    def _call(self, hook: str, *args):
        fn = getattr(self.part, hook, None)
        if fn is None:
            if hook == "end_episode":
                return None
            raise UserError(f"opponent behaviour {self.name}: its part has no {hook}()")
        try:
            return fn(*args)
        except UserError:
            raise
        except Exception as exc:
            raise UserError(f"opponent behaviour {self.name}: {hook}: "
                            f"{located(exc, self.info.source or None)}") from None

    def _array(self, hook: str, what: str, value, m: int) -> np.ndarray:
        try:
            a = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            a = None
        if a is None or a.shape != (m, self.k, 2):
            shape = None if a is None else a.shape
            raise UserError(f"opponent behaviour {self.name}: {hook} must give {what} of shape "
                            f"({m}, {self.k}, 2), got {shape}")
        if not np.isfinite(a).all():
            raise UserError(f"opponent behaviour {self.name}: {hook} gave a non-finite {what}")
        return a

    def initialize_episode(self, slots, scenes, seeds):
        start = self._call("initialize_episode", slots, scenes, seeds)
        return self._array("initialize_episode", "start positions", start, len(slots))

    def command(self, state):
        out = self._call("command", state)
        if not (isinstance(out, tuple) and len(out) == 2):
            raise UserError(f"opponent behaviour {self.name}: command must return (pos, vel), got "
                            f"{type(out).__name__}")
        return (self._array("command", "positions", out[0], state.m),
                self._array("command", "velocities", out[1], state.m))

    def end_episode(self, slot: int) -> None:
        self._call("end_episode", slot)


register_opponents(
    "scripted", lambda s: ScriptedOpponents(s.nsim, s.k, s.rows, s.dt, s.t_grid),
    "each opponent follows its scene's pre-drawn path (the protocol's)", _built_in=True)
register_opponents(
    "pursue", PursueOpponents,
    "each opponent heads for the robot at its first segment's speed, turning at most 2 rad/s",
    _built_in=True)
register_opponents(
    "orca", OrcaOpponents,
    "each opponent walks through random goals, avoiding the others and the robot (ORCA, pyrvo)",
    _built_in=True)

__all__ = ["BEHAVIORS", "BehaviorInfo", "OpponentSetup", "register_opponents", "unregister_opponents",
           "behavior_info", "check_behavior", "make_opponents", "DEFAULT"]
