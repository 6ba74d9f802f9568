"""A run's plan: its methods, seeds and scenes, checked, from what a user writes (method specs, seeds,
a robot, a scene), and the trials it is (TrialSpecs, every scene drawn before anything runs).

`ovruf trials` builds it from its flags and its --config file and `ovruf.run` from its arguments,
through the same `plan()`, so that the command and the API cannot run different trials.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from ovruf.engine.batch import TrialSpec
from ovruf.engine.limits import MAX_SEED, MAX_TRIALS
from ovruf.errors import UserError, clip, quote
from ovruf.navigation import Method, parse_method
from ovruf.navigation.registry import MethodInfo
from ovruf.opponents.behaviors import DEFAULT as DEFAULT_BEHAVIOR
from ovruf.opponents.behaviors import check_behavior
from ovruf.perception.registry import NONE, check_perception
from ovruf.protocol import DEFAULT_TIMESTEP, check_team, check_timestep
from ovruf.scenes.draw import check_motion, check_opponents, protocol_scenario
from ovruf.scenes.files import load_scenario
from ovruf.scenes.model import Scenario
from ovruf.scenes.team import draw_teammates
from ovruf.sim.robot import load_robot, robot_ref

DEFAULT_OPPONENTS = 3
DEFAULT_MOTION = "aimed"
DEFAULT_TRIALS = 100  # seeds per method of `ovruf trials` and `ovruf reproduce`


@dataclass(frozen=True)
class Plan:
    """What a run is: its methods (ovruf.navigation.Method, labels unique), seeds and scenes."""

    methods: tuple  # of Method
    seeds: Sequence[int]  # a range, or distinct seeds in order
    opponents: int
    scenario: object = None  # Scenario | None: None = the seeded protocol
    robot: dict | None = None  # build_world's keywords, or None for the bundled default robot
    opponent_motion: str | None = DEFAULT_MOTION  # protocol scenes' (scenarios.MOTIONS); None: a fixed scene
    opponent_behavior: str = "scripted"  # what the opponents do (ovruf.opponents.behaviors)
    timestep: float = DEFAULT_TIMESTEP  # s, the physics step; control stays at 100 Hz
    perception: object = NONE  # what the methods see (ovruf.perception.registry.Perception)
    team: int = 1  # robots of ours per trial (docs/protocol.md, "Teams")

    def world(self) -> dict:
        """The engine's world keywords (build_world's): the robot's and the timestep."""
        return {**(self.robot or {}), "timestep": self.timestep}

    def manifest(self, command: str) -> dict:
        """What fixes the records' meaning; a resumed run must agree with it."""
        return {
            "command": command,
            "methods": {m.label: {"name": m.name, "params": m.params_dict()} for m in self.methods},
            "opponents": None if self.scenario is not None else self.opponents,
            "opponent_motion": self.opponent_motion,
            "opponent_behavior": self.opponent_behavior,
            "scenario": None if self.scenario is None else self.scenario.to_json(),
            "robot": self.robot,
            "timestep": self.timestep,
            # only where there is one: a run without perception keeps the manifest it always had
            **({} if self.perception.exact else {"perception": self.perception.manifest()}),
            # likewise: a one-robot run keeps its manifest
            **({} if self.team == 1 else {"team": self.team}),
        }

    def specs(self, where: str = "opponents") -> list:
        """The trials, seed-major: an interrupted run still holds every method on its first seeds
        (paired). Every scene is drawn here, before anything is written."""

        specs = []
        for seed in self.seeds:
            scene = self.scenario
            if scene is None:
                try:
                    scene = protocol_scenario(seed, self.opponents, self.opponent_motion)
                except ValueError as exc:
                    raise UserError(f"{where}: {exc}") from None
            specs.extend(TrialSpec(m, seed, scene, self.opponent_behavior, self.perception, self.team)
                         for m in self.methods)
        return specs


# ---------------------------------------------------------------------------------------------------
# Methods from what a user writes


def split_methods(items: Iterable[str]) -> list[str]:
    """Method specs from words. A comma separates methods, except before a `key=value` with no
    `name:` of its own, which continues the previous method's parameters."""
    out: list[str] = []
    for item in items:
        for token in item.split(","):
            token = token.strip()
            if not token:
                continue
            if out and "=" in token and ":" not in token:
                out[-1] += "," + token
            else:
                out.append(token)
    return out


def parse_methods(specs: Iterable[str], where: str = "--methods") -> list:

    methods = []
    for text in specs:
        try:
            methods.append(parse_method(text))
        except (ValueError, TypeError) as exc:
            raise UserError(f"{where}: {clip(text)}: {exc}") from None
    return methods


def as_methods(methods, where: str = "methods") -> list:
    """Methods from the API's forms: a spec string ("ruf", "ovruf:R=1.2", or several comma-separated),
    a Method, a registered method (what register_method returned), a sequence of these, or a mapping
    {label: any of these} that names the results."""

    def one(item, label=None) -> list:
        if isinstance(item, str):
            found = parse_methods(split_methods([item]), where)
            if label is not None:
                if len(found) != 1:
                    raise UserError(f"{where}: {label}: one method per label, got {quote(item)}")
                found = [Method(found[0].name, found[0].params, label)]
            return found
        if isinstance(item, MethodInfo):
            return [Method(item.name, None, label)]
        if isinstance(item, Method):
            return [item if label is None else Method(item.name, item.params, label)]
        raise UserError(f"{where}: expected a method name, a 'name:key=value' string, a Method or a "
                        f"registered method, got {quote(item)}")

    try:
        if isinstance(methods, Mapping):
            found = [m for label, item in methods.items() for m in one(item, str(label))]
        elif isinstance(methods, str | Method | MethodInfo):
            found = one(methods)
        else:
            found = [m for item in methods for m in one(item)]
    except (ValueError, TypeError) as exc:
        raise UserError(f"{where}: {exc}") from None
    if not found:
        raise UserError(f"{where}: no method given; give at least one, e.g. ['ruf', 'ovruf']")
    check_labels(found, where)
    return found


def check_labels(methods: Sequence, where: str) -> None:
    """Labels name records, logs and table rows: unique, and free of characters that would break a
    line of trials.jsonl's readers or of summary.md (a newline, a tab, any control character)."""
    seen = set()
    for m in methods:
        if any(ord(ch) < 32 or ord(ch) == 127 for ch in m.label):
            raise UserError(f"{where}: the label {quote(m.label)} holds a control character (a newline, "
                            "a tab); labels are one line of printable text")
        if m.label in seen:
            raise UserError(f"{where}: the label {quote(m.label)} is given twice")
        seen.add(m.label)


# ---------------------------------------------------------------------------------------------------
# The plan


def _seeds(seeds, where: str) -> Sequence[int]:
    too_many = UserError(f"{where}: more than {MAX_TRIALS:,} seeds for one run; run it in parts")
    if isinstance(seeds, range):
        try:
            len(seeds)
        except OverflowError:  # range(10**30): longer than a C ssize_t
            raise too_many from None
        if len(seeds) > MAX_TRIALS:
            raise too_many
        if seeds.step != 1:
            seeds = tuple(seeds)
    else:
        try:
            # at most one past the cap: an endless iterator (itertools.count()) must not hang here
            seeds = tuple(itertools.islice(seeds, MAX_TRIALS + 1))
        except TypeError:
            raise UserError(f"{where}: expected seeds such as range(100) or [0, 5, 9], "
                            f"got {quote(seeds)}") from None
        for s in seeds:
            if isinstance(s, bool) or not hasattr(s, "__index__"):
                raise UserError(f"{where}: seeds are integers, got {quote(s)}")
        seeds = tuple(int(s) for s in seeds)
        if len(set(seeds)) != len(seeds):
            raise UserError(f"{where}: a seed is given twice")
        if seeds and seeds == tuple(range(seeds[0], seeds[0] + len(seeds))):
            seeds = range(seeds[0], seeds[0] + len(seeds))  # run.json then says start and count
    if len(seeds) == 0:
        raise UserError(f"{where}: no seed given; give at least one")
    if len(seeds) > MAX_TRIALS:
        raise too_many
    if min(seeds) < 0 or max(seeds) >= MAX_SEED:
        raise UserError(f"{where}: seeds must lie in 0 .. 2^63 - 1, got {quote(min(seeds))} .. "
                        f"{quote(max(seeds))}")
    return seeds


def check_type(value, types: tuple, where: str, what: str) -> None:
    """A UserError naming the argument `where` unless value is None or one of `types` (what: their
    words): a wrong type must not reach a file system call or C as a TypeError from deep inside."""
    if value is not None and (isinstance(value, bool) and bool not in types or not isinstance(value, types)):
        raise UserError(f"{where}: expected {what}, got {quote(value)}")


def plan(methods, seeds=range(100), robot=None, scenario=None, opponents=None, opponent_behavior=None,
         opponent_motion=None, left_wheel=None, right_wheel=None, body=None, timestep=None,
         perception=None, names: Callable[[str], str] | None = None, team=None) -> Plan:
    """A checked Plan; every bad value is a UserError naming it (`names(key)`: its flag or file key,
    by default the keyword itself).

    opponents None: 3 on protocol scenes, and a fixed scenario's own (another count is refused).
    opponent_motion None: "aimed" on protocol scenes. opponent_behavior None: the scenario's, if it
    names one, else "scripted". timestep None: 2 ms; it must divide the 10 ms control period.
    perception None: the scenario's, if it names one, else none (the exact state). team None: the
    scenario's robots if it lists several, else 1; 1 to 6 robots of ours per trial.
    """

    name = names or (lambda key: key)
    methods = list(methods)
    seeds = _seeds(seeds, name("seeds"))
    if len(seeds) * len(methods) > MAX_TRIALS:
        raise UserError(f"{name('seeds')}: {len(seeds)} seeds x {len(methods)} methods is more than "
                        f"{MAX_TRIALS:,} trials for one run; run it in parts")

    scene_ref = None  # the scene's file or name, for messages about its keys
    if scenario is not None:
        ref = scenario
        scenario = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        scene_ref = ref if isinstance(ref, str | Path) else scenario.name
        if opponents is not None and opponents != scenario.n_opponents:
            raise UserError(f"{name('opponents')}: a fixed scenario ({name('scenario')}) sets its own "
                            f"opponents ({scenario.n_opponents}); give one or the other")
        opponents = scenario.n_opponents
        where = f"{scene_ref}: opponents"
        if opponent_motion is not None:
            raise UserError(f"{name('opponent_motion')}: a fixed scenario ({name('scenario')}) moves its "
                            "opponents along its own paths; give one or the other")
    else:
        opponents = DEFAULT_OPPONENTS if opponents is None else opponents
        if isinstance(opponents, bool) or not isinstance(opponents, int):
            raise UserError(f"{name('opponents')}: expected an integer, got {quote(opponents)}")
        if opponents < 0:
            raise UserError(f"{name('opponents')}: must be >= 0, got {quote(opponents)}")
        where = name("opponents")
        opponent_motion = check_motion(DEFAULT_MOTION if opponent_motion is None else opponent_motion,
                                       name("opponent_motion"))
    check_opponents(opponents, where)

    if opponent_behavior is not None:
        behavior = check_behavior(opponent_behavior, name("opponent_behavior"))
    elif scenario is not None and scenario.opponent_behavior is not None:
        behavior = check_behavior(scenario.opponent_behavior, f"{scenario.name}: opponent_behavior")
    else:
        behavior = DEFAULT_BEHAVIOR

    timestep = DEFAULT_TIMESTEP if timestep is None else check_timestep(timestep, name("timestep"))
    if perception is not None:
        perception = check_perception(perception, name("perception"))
    elif scenario is not None and scenario.perception is not None:
        perception = check_perception(scenario.perception, f"{scene_ref}: perception")
    else:
        perception = NONE

    if team is not None:
        team = check_team(team, name("team"))
    listed = 1 if scenario is None else scenario.n_robots
    if listed > 1 and team not in (None, listed):
        raise UserError(f"{name('team')}: the scene {scene_ref} lists {listed} robots, got {team}; "
                        "give one or the other")
    team = listed if team is None else team
    if team > 1 and scenario is None:  # the teammates' draw, checked before anything is written
        for seed in seeds:
            try:
                draw_teammates(seed, team, protocol_scenario(seed, opponents, opponent_motion))
            except ValueError as exc:
                raise UserError(f"{name('team')}: {exc}; up to 5 robots find room on every seed "
                                "(0 to 999), 6 on about two in three") from None

    robot_kw = {"robot": robot, "left_wheel": left_wheel, "right_wheel": right_wheel, "body": body}
    for key, what in (("robot", "a bundled robot's name or an MJCF file"),
                      ("left_wheel", "the left wheel joint's name"),
                      ("right_wheel", "the right wheel joint's name"),
                      ("body", "the robot body's name")):
        check_type(robot_kw[key], (str, Path) if key == "robot" else (str,), name(key), what)
    robot_kw = {k: (str(v) if isinstance(v, Path) else v) for k, v in robot_kw.items() if v is not None}
    if robot_kw:

        if "robot" in robot_kw:  # a bundled name stays a name: a Ray worker resolves it too
            robot_kw["robot"] = robot_ref(robot_kw["robot"], name("robot"))
        # Check the robot now, before any output is written; the engine builds it again per world.
        load_robot(robot_kw.get("robot"), left_wheel=robot_kw.get("left_wheel"),
                   right_wheel=robot_kw.get("right_wheel"), body=robot_kw.get("body"))
    return Plan(tuple(methods), seeds, int(opponents), scenario, robot_kw or None, opponent_motion, behavior,
                timestep, perception, team)
