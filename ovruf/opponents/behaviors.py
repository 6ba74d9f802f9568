"""Opponent behaviors: what the opponents do during a trial, a registry of the methods' shape.

    scripted   each opponent follows its scene's pre-drawn path (the protocol's; the default)
    pursue     each heads for the robot at its first segment's speed, turning at most 2 rad/s
    orca       each walks through goals of its own, avoiding the others and the robot (pyrvo)

A behavior is an opponents part of the task (ovruf.opponents.scripted has the hooks), built once per
Batch by its factory from an OpponentSetup. A user's behavior is a registration, through the same
plugins as methods (a --plugin file, a module, the `ovruf.behaviors` entry points):

    import ovruf
    ovruf.register_behavior("still", Still, summary="opponents that stand at their starts")

Every behaviour commands the same servos, every control step, so the physics stays MuJoCo's. Its
random draws come from PCG64([seed, 1]), never from the scene's PCG64(seed), so that every behaviour
meets the scene of the seed (docs/protocol.md, "Opponent behaviour").
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ovruf.errors import UserError, quote
from ovruf.opponents.orca import OrcaOpponents
from ovruf.opponents.pursue import PursueOpponents
from ovruf.opponents.scripted import ScriptedOpponents
from ovruf.util.plugins import located
from ovruf.util.registry import Registry, defined_in

DEFAULT = "scripted"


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


BEHAVIORS: Registry[BehaviorInfo] = Registry("behavior", "ovruf.behaviors", noun="opponent behavior")


def register_behavior(name: str, factory: Callable, *, summary: str = "",
                      replace: bool = False) -> BehaviorInfo:
    """Add an opponent behavior under `name` (lower-case letters, digits, _ and -, starting with a letter).

    Args:
        name: the behavior's name (`--opponent-behavior NAME`, a scene file's "opponent_behavior").
        factory: factory(setup: OpponentSetup) returns a part with initialize_episode(slots, scenes,
            seeds) -> (m, K, 2) start positions, command(state) -> (pos, vel) servo setpoints (m, K, 2)
            each, and end_episode(slot) (optional).
        summary: one line for `ovruf methods`, which lists the behaviors after the methods.
        replace: take the place of a user's behavior of that name (a plugin loaded again); otherwise
            a name in use is a ValueError. A built-in behavior is never replaced.

    Returns:
        The BehaviorInfo registered.

    Raises:
        ValueError: a message naming the argument at fault.
    """
    BEHAVIORS.check_entry(name, replace, factory, "factory(setup) -> an opponents part")
    return BEHAVIORS.add(name, BehaviorInfo(name, factory, str(summary), False, defined_in(factory)),
                         replace=replace)


def unregister_behavior(name: str) -> None:
    """Remove a user's behavior (tests; the built-in ones stay)."""
    BEHAVIORS.remove(name)


def behavior_info(name: str) -> BehaviorInfo:
    """The registry entry; an unknown name loads the installed plugins once and looks again (a Ray
    worker, a library user). UnknownName (a ValueError) naming the known ones."""
    return BEHAVIORS.lookup(name)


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


register_behavior(
    "scripted", lambda s: ScriptedOpponents(s.nsim, s.k, s.rows, s.dt, s.t_grid),
    summary="each opponent follows its scene's pre-drawn path (the protocol's)")
register_behavior(
    "pursue", PursueOpponents,
    summary="each opponent heads for the robot at its first segment's speed, turning at most 2 rad/s")
register_behavior(
    "orca", OrcaOpponents,
    summary="each opponent walks through random goals, avoiding the others and the robot (ORCA, pyrvo)")
BEHAVIORS.seal()  # the three above are the built-ins: trusted, and never replaced

__all__ = ["BEHAVIORS", "BehaviorInfo", "OpponentSetup", "register_behavior", "unregister_behavior",
           "behavior_info", "check_behavior", "make_opponents", "DEFAULT"]
