"""Named scenes: the same thing as a scene file, built in or a user's, in one registry.

    ovruf trials --scenario crossing                    # a built-in
    ovruf.register_scene("corner", corner, summary="one opponent waits in a corner")   # a user's

A scene's factory takes no arguments and returns a Scenario. The built-in ones go from (-2, 0) to
(2, 0).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from ovruf.errors import UserError
from ovruf.protocol import V_MAX
from ovruf.scenes.draw import protocol_scenario
from ovruf.scenes.model import OpponentPath, Scenario, Segment
from ovruf.util.plugins import located
from ovruf.util.registry import Registry, defined_in


@dataclass(frozen=True)
class SceneInfo:
    """One registry entry: factory() -> Scenario; summary: one line for listings; built_in: it ships
    with ovruf; source: the factory's file."""

    name: str
    factory: Callable[[], Scenario]
    summary: str = ""
    built_in: bool = False
    source: str = ""


NAMED_SCENARIOS: Registry[SceneInfo] = Registry("scene", "ovruf.scenes")


def register_scene(name: str, factory: Callable[[], Scenario], *, summary: str = "",
                   replace: bool = False) -> SceneInfo:
    """Add a named scene, which `--scenario NAME` (and scenario = "NAME" in a file) runs.

    Args:
        name: lower-case letters, digits, _ and -, starting with a letter.
        factory: factory() -> Scenario, called each time the scene is asked for.
        summary: one line for listings.
        replace: take the place of a user's scene of that name (a plugin loaded again); otherwise a
            name in use is a ValueError. A built-in scene is never replaced.

    Returns:
        The SceneInfo registered; the scene itself is made when asked for (make_scene).

    Raises:
        ValueError: a bad name, a name in use, or a factory that is not callable.
    """
    NAMED_SCENARIOS.check_entry(name, replace, factory, "factory() -> Scenario")
    info = SceneInfo(name, factory, str(summary), False, defined_in(factory))
    return NAMED_SCENARIOS.add(name, info, replace=replace)


def unregister_scene(name: str) -> None:
    """Remove a user's scene (tests; the built-in ones stay)."""
    NAMED_SCENARIOS.remove(name)


def make_scene(name: str) -> Scenario:
    """The scene `name` (UnknownName if no registry entry has it); a user's factory's mistakes are
    UserErrors naming the scene, its file and line."""
    info = NAMED_SCENARIOS.lookup(name)
    if info.built_in:
        return info.factory()
    try:
        scene = info.factory()
    except UserError:
        raise
    except Exception as exc:
        raise UserError(f"scene {name}: {located(exc, info.source or None)}") from None
    if not isinstance(scene, Scenario):
        raise UserError(f"scene {name}: its factory returned a {type(scene).__name__}, not a Scenario")
    return scene


_S, _T = (-2.0, 0.0), (2.0, 0.0)


def crossing() -> Scenario:
    """The paper's Fig. 7: one opponent crosses the robot's path, timed to meet it midway.

    At its top speed the robot reaches the midpoint (0, 0) after 2 m / 0.7 m/s = 2.86 s; an opponent
    moving at 0.4 m/s straight down starts that far above the midpoint, so both arrive together.
    It carries on across the field and then stands.
    """
    speed = 0.4  # m/s
    meet = math.dist(_S, (0.0, 0.0)) / V_MAX
    y0 = speed * meet
    end_y = -1.6
    seg = Segment((y0 - end_y) / speed, (0.0, -speed))
    return Scenario(_S, _T, (OpponentPath((0.0, y0), (seg,)),), "crossing")


def head_on() -> Scenario:
    """An opponent comes straight at the robot along its line, 5 cm off it so no method sees an exact tie."""
    speed = 0.4  # m/s
    opp = OpponentPath((1.6, 0.05), (Segment(3.2 / speed, (-speed, 0.0)),))
    return Scenario(_S, _T, (opp,), "head_on")


def overtake() -> Scenario:
    """A slower opponent ahead on the same line, going the same way: the robot must pass it."""
    speed = 0.25  # m/s, well below the robot's 0.7
    opp = OpponentPath((-1.2, 0.0), (Segment(10.0, (speed, 0.0)),))
    return Scenario(_S, _T, (opp,), "overtake")


def static() -> Scenario:
    """Three standing opponents on and near the straight path."""
    opps = tuple(OpponentPath(p) for p in ((-0.6, 0.0), (0.4, 0.2), (1.2, -0.15)))
    return Scenario(_S, _T, opps, "static")


CROWD_SEED = 7


def crowd() -> Scenario:
    """Eight opponents moving by the protocol's rules (a fixed seed), from its start and target."""
    s = protocol_scenario(CROWD_SEED, n_opponents=8)
    return Scenario(s.start, s.target, s.opponents, "crowd")



for _make in (crossing, head_on, overtake, static, crowd):
    register_scene(_make.__name__, _make, summary=_make.__doc__.splitlines()[0])
NAMED_SCENARIOS.seal()  # the five above: never replaced


__all__ = ["NAMED_SCENARIOS", "SceneInfo", "register_scene", "unregister_scene", "make_scene", "CROWD_SEED"]
