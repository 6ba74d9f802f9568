"""Scene files: a scene read from JSON (docs/files.md), every entry checked, and load_scenario,
which takes a named scene or a file.

Any bad entry is a UserError naming the file and the entry, e.g. `x.json: opponents[1].start: ...`.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from ovruf.errors import UserError
from ovruf.scenes.model import OpponentPath, Scenario, Segment, check_name, short
from ovruf.scenes.named import NAMED_SCENARIOS, make_scene
from ovruf.util.files import read_json
from ovruf.util.registry import NAME


def scene_from_json(obj: object, source: str = "scenario") -> Scenario:
    """Build a scene from parsed JSON. Any bad entry raises UserError naming `source` and the entry."""
    try:
        return _parse(obj, source)
    except ValueError as exc:
        raise UserError(f"{source}: {exc}") from None
    except RecursionError:  # a structure nested past Python's limit, built by hand
        raise UserError(f"{source}: nested too deeply to be a scene") from None


def _expect_number(value: object, where: str) -> float:
    # bool is an int in Python; `true` as a duration is a mistake, not 1.
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{where}: expected a number, got {short(value)}")
    try:
        number = float(value)
    except OverflowError:  # an integer too large for a float, e.g. 401 digits
        raise ValueError(f"{where}: too large, got {short(value)}") from None
    if not math.isfinite(number):
        raise ValueError(f"{where}: must be finite, got {value}")
    return number


def _expect_point(value: object, where: str) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        raise ValueError(f"{where}: expected [x, y], got {short(value)}")
    return (_expect_number(value[0], f"{where}[0]"), _expect_number(value[1], f"{where}[1]"))


def _expect_keys(obj: object, where: str, required: tuple[str, ...], optional: tuple[str, ...]) -> dict:
    label = where or "top level"
    if not isinstance(obj, dict):
        raise ValueError(f"{label}: expected an object, got {json.dumps(obj)[:40]}")
    for key in required:
        if key not in obj:
            raise ValueError(f"{label}: missing key '{key}'")
    for key in obj:
        if key not in required + optional:
            known = ", ".join(required + optional)
            raise ValueError(f"{where + '.' if where else ''}{key}: unknown key (known: {known})")
    return obj


def _expect_list(value: object, where: str) -> list:
    if not isinstance(value, list):
        raise ValueError(f"{where}: expected a list, got {json.dumps(value)[:40]}")
    return value


def _parse(obj: object, source: str) -> Scenario:
    optional = ("opponents", "name", "opponent_behavior", "perception", "robots")
    robots = obj.get("robots") if isinstance(obj, dict) else None
    # a team's scene lists every robot in "robots" (robot 0 first); start and target, if also given,
    # must be robot 0's
    required = () if robots is not None else ("start", "target")
    top = _expect_keys(obj, "", required, optional + ("start", "target"))
    mates: list = []
    if robots is not None:
        pairs = []
        for j, raw in enumerate(_expect_list(robots, "robots")):
            r = _expect_keys(raw, f"robots[{j}]", ("start", "target"), ())
            pairs.append((_expect_point(r["start"], f"robots[{j}].start"),
                          _expect_point(r["target"], f"robots[{j}].target")))
        if not pairs:
            raise ValueError("robots: expected at least one robot, got []")
        (start, target), mates = pairs[0], pairs[1:]
        for key, value in (("start", start), ("target", target)):
            if key in top and _expect_point(top[key], key) != value:
                raise ValueError(f"{key}: differs from robots[0].{key}; give one of them")
    else:
        start = _expect_point(top["start"], "start")
        target = _expect_point(top["target"], "target")
    name = top.get("name", Path(source).stem)
    check_name(name)
    opponents = []
    for i, raw in enumerate(_expect_list(top.get("opponents", []), "opponents")):
        where = f"opponents[{i}]"
        o = _expect_keys(raw, where, ("start", "segments"), ())
        o_start = _expect_point(o["start"], f"{where}.start")
        segments = []
        for n, rs in enumerate(_expect_list(o["segments"], f"{where}.segments")):
            sw = f"{where}.segments[{n}]"
            s = _expect_keys(rs, sw, ("duration", "velocity"), ())
            duration = _expect_number(s["duration"], f"{sw}.duration")
            velocity = _expect_point(s["velocity"], f"{sw}.velocity")
            try:
                segments.append(Segment(duration, velocity))
            except ValueError as exc:  # Segment's own checks ("duration: must be >= 0"), with the path
                raise ValueError(f"{sw}.{exc}") from None
        opponents.append(OpponentPath(o_start, tuple(segments)))
    behavior = top.get("opponent_behavior")
    if behavior is not None and not (isinstance(behavior, str) and NAME.match(behavior)):
        raise ValueError(f"opponent_behavior: expected a behaviour's name (scripted, pursue, orca or a "
                         f"plugin's), got {json.dumps(behavior)}")
    perception = top.get("perception")
    if perception is not None and not (isinstance(perception, str) and perception.strip()):
        raise ValueError(f"perception: expected a perception such as \"realistic\" or "
                         f"\"realistic:delay=0.08\", got {json.dumps(perception)}")
    return Scenario(start, target, tuple(opponents), name, behavior, perception, tuple(mates))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A named scene, or a JSON scene file. Bad input raises UserError naming the file and the entry."""
    text = str(name_or_path)
    if NAMED_SCENARIOS.find(text) is not None:
        return make_scene(text)
    path = Path(text)
    if path.suffix.lower() != ".json" and not path.exists():
        names = ", ".join(NAMED_SCENARIOS)
        raise UserError(f"unknown scenario '{text}': choose one of {names}, or give a .json file")
    return scene_from_json(read_json(path, "scenario"), source=text)


__all__ = ["scene_from_json", "load_scenario"]
