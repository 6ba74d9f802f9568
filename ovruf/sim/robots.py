"""The robots a user can name instead of giving a file (`--robot vss`): the bundled ones and a user's,
in one registry (ovruf.util.registry).

    ovruf.register_robot("mine", "models/mine.xml", summary="our league's robot")   # --robot mine
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ovruf.errors import quote
from ovruf.sim.assets import MODELS, model_path
from ovruf.util.registry import Registry


@dataclass(frozen=True)
class BundledRobot:
    """A robot a user can name instead of giving a file: its MJCF file and a one-line summary.
    built_in: it ships with ovruf (in ovruf.models)."""

    name: str
    path: Path
    summary: str = ""
    built_in: bool = False

    @property
    def file(self) -> str:
        """A bundled robot's file within ovruf.models ("robots/vss/vss.xml"); another's file name."""
        inside = self.path.is_relative_to(MODELS)
        return self.path.relative_to(MODELS).as_posix() if inside else self.path.name


# Name -> robot, in the order `ovruf robots` lists them; "default" is what runs without --robot.
ROBOTS: Registry[BundledRobot] = Registry("robot", "ovruf.robots")


def register_robot(name: str, file: str | Path, *, summary: str = "", replace: bool = False) -> BundledRobot:
    """Add a robot that `--robot NAME` (and robot = "NAME" in a file) runs.

    Args:
        name: lower-case letters, digits, _ and -, starting with a letter.
        file: the robot's MJCF file (the robot contract of docs/robots.md); a relative path is taken
            from the working directory, where the registration runs.
        summary: one line for `ovruf robots`.
        replace: take the place of a user's robot of that name (a plugin loaded again); otherwise a
            name in use is a ValueError. A bundled robot is never replaced.

    Returns:
        The BundledRobot registered.

    Raises:
        ValueError: a message naming the argument at fault (a file that is not there, say).
    """
    ROBOTS.check_free(ROBOTS.check_name(name), replace)
    if not isinstance(file, str | Path) or not Path(file).expanduser().is_file():
        raise ValueError(f"file: {name}: expected the robot's MJCF file, got {quote(str(file))} "
                         "(no such file)")
    path = Path(file).expanduser().absolute()
    return ROBOTS.add(name, BundledRobot(name, path, str(summary)), replace=replace)


register_robot("default", model_path("robots/default/robot.xml"),
               summary="the protocol's robot: a RoboCup F180-size disc on two wheels and two casters")
register_robot("vss", model_path("robots/vss/vss.xml"),
               summary="an IEEE Very Small Size Soccer robot: a 7.5 cm cube on two wheels and two skids")
register_robot("burger", model_path("robots/burger/burger.xml"),
               summary="TurtleBot3 Burger-sized: a square body behind the axle, one rear caster")
ROBOTS.seal()  # the bundled three: never replaced


def unregister_robot(name: str) -> None:
    """Remove a user's robot (tests; the bundled ones stay)."""
    ROBOTS.remove(name)


__all__ = ["ROBOTS", "BundledRobot", "register_robot", "unregister_robot"]
