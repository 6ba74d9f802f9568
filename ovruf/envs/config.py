"""What an ovruf env is built from: its settings (EnvConfig) and its reward (RewardParams), both frozen
and checked, and the stand-in method of the records of episodes a policy drove (PolicyDriver).

A bad value is a ValueError naming the parameter, as everywhere in ovruf's Python API.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from ovruf.errors import UserError, quote
from ovruf.navigation import METHODS, OVRUFParams
from ovruf.navigation.params import integer
from ovruf.opponents.behaviors import BEHAVIORS, behavior_info
from ovruf.opponents.behaviors import DEFAULT as DEFAULT_BEHAVIOR
from ovruf.perception.registry import NONE, parse_perception
from ovruf.protocol import HOMES, PROTOCOL_OPPONENTS, control_substeps
from ovruf.scenes.files import load_scenario
from ovruf.scenes.model import Scenario
from ovruf.sim.control import ControllerParams

ACTION_TYPES = ("heading", "torque")
OBSERVATION_TYPES = ("box", "dict")
MAX_ACTION_REPEAT = 2000  # a whole 20 s episode in one env step


def _finite(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{name}: expected a number, got {quote(value)}")
    if not math.isfinite(value):
        raise ValueError(f"{name}: must be finite, got {quote(value)}")
    return float(value)


@dataclass(frozen=True)
class RewardParams:
    """The reward of one env step (docs/envs.md, "Reward").

    progress * (distance before - distance after) - time * dt, where the distance is the robot
    centre's to the target (m) and dt the step (0.01 s); on the step that ends the episode, plus
    success, or minus collision or wall. Other endings (timeout, diverged, a registered outcome)
    add nothing.

    Attributes:
        progress: Per metre of progress toward the target (1/m).
        success: Added on the step that ends in success.
        collision: Subtracted on the step that ends in a collision.
        wall: Subtracted on the step that ends at a wall.
        time: Subtracted per second of the episode (1/s).
    """

    progress: float = field(default=1.0, metadata={"unit": "1/m"})
    success: float = 10.0
    collision: float = 10.0
    wall: float = 10.0
    time: float = field(default=0.1, metadata={"unit": "1/s"})

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, _finite(f.name, getattr(self, f.name)))

    def terminal(self) -> dict[str, float]:
        """The reward added on the step that ends an episode, by outcome."""
        return {"success": self.success, "collision": -self.collision, "wall": -self.wall}


def _behavior(value, where: str = "opponent_behavior") -> str:
    """A registered opponent behaviour's name (ovruf.opponents.behaviors, as ovruf trials --opponent-behavior
    takes it: the built-ins and any registered with ovruf.register_behavior, installed plugins'
    included)."""
    if not isinstance(value, str) or not value.strip():
        raise ValueError(f"{where}: expected an opponent behaviour's name ({', '.join(BEHAVIORS)}), "
                         f"got {quote(value)}")
    try:
        return behavior_info(value.strip()).name
    except ValueError as exc:  # "behavior: unknown opponent behavior 'x'; known opponent behaviors: ..."
        raise ValueError(f"{where}: {exc}") from None


def _perception(value, where: str = "perception"):
    """A Perception from a Perception or its text, as `ovruf trials --perception` takes it."""
    try:
        return parse_perception(value)
    except ValueError as exc:  # an unknown name's message names the field already
        text = str(exc)
        raise ValueError(text if text.startswith(f"{where}: ") else f"{where}: {text}") from None


def _reward(value) -> RewardParams:
    if value is None:
        return RewardParams()
    if isinstance(value, RewardParams):
        return value
    if isinstance(value, Mapping):
        known = {f.name for f in dataclasses.fields(RewardParams)}
        unknown = sorted(set(value) - known)
        if unknown:
            raise ValueError(f"reward: unknown key {quote(unknown[0])} (known: {', '.join(sorted(known))})")
        try:
            return RewardParams(**value)
        except ValueError as exc:
            raise ValueError(f"reward: {exc}") from None
    raise ValueError(f"reward: expected a RewardParams or a mapping of its fields, got {quote(value)}")


def _label(value) -> str:
    if not isinstance(value, str) or not value.strip():
        raise ValueError(f"label: expected a non-empty string, got {quote(value)}")
    if any(ord(c) < 32 or ord(c) == 127 for c in value):
        raise ValueError(f"label: must not hold control characters, got {quote(value)}")
    name = value.strip().partition(":")[0]
    if name in METHODS:
        # its records would pass for the method's own in a report beside ovruf trials
        raise ValueError(f"label: {quote(value)} names the registered method {quote(name)}; give a policy's "
                         "records a label of their own")
    return value.strip()


@dataclass(frozen=True)
class EnvConfig:
    """An env's settings, as `gymnasium.make("ovruf.envs:ovruf/Navigate-v0", **kwargs)` takes them.

    Attributes:
        robot: A bundled name or an MJCF file (None: the default robot).
        n_opponents: Opponents of a protocol scene (default 3; with a fixed scenario, its own count).
        opponent_behavior: What the opponents do, a name as `ovruf trials --opponent-behavior` takes
            it: "scripted" (along their scene's paths), "pursue", "orca", or a registered one (None:
            a fixed scenario's own opponent_behavior, else "scripted").
        scenario: A Scenario, a named scene or a scene file, run by every episode (None: protocol
            scenes from seeds).
        action_type: "heading" or "torque".
        observation_type: "box" or "dict".
        observed_opponents: The K nearest opponents the observation holds (default n_opponents).
        reward: RewardParams or a mapping of its fields.
        controller: ControllerParams of the heading and speed loops.
        label: The method label of the records of episodes a policy drove.
        timestep: The physics step in seconds (None: the field's 2 ms), one that divides the 10 ms
            control step (0.001, 0.0025, 0.005, ...): a step stays 10 ms.
        perception: What the observation and a reference method see, a Perception or its text as
            `ovruf trials --perception` takes it ("none", "friendly", "realistic",
            "realistic:delay=0.08", a registered one; None: a fixed scenario's own, else "none").
        action_repeat: The control period in control steps: one env step holds its action for this
            many 10 ms control steps (default 1). A heading action holds its heading in the field's
            frame, a torque action its torques; the rewards of the steps held add up.
        normalize_actions: Heading actions in [-1, 1] x [-1, 1], mapped onto [-pi, pi] and the
            speed share [0, 1] (default False: radians and the share as they are). Torque actions
            are in [-1, 1] either way.
        episode_statistics: `info["episode"] = {"r", "l", "t"}` on the step that ends an episode,
            as Gymnasium's RecordEpisodeStatistics writes it (default False, which leaves room for
            that wrapper: it refuses an info that has the key).
    """

    robot: str | Path | None = None
    n_opponents: int | None = None
    opponent_behavior: str | None = None
    scenario: Scenario | str | Path | None = None
    action_type: str = "heading"
    observation_type: str = "box"
    observed_opponents: int | None = None
    reward: RewardParams | Mapping | None = None
    controller: ControllerParams | None = None
    label: str = "policy"
    timestep: float | None = None
    perception: object = None
    action_repeat: int = 1
    normalize_actions: bool = False
    episode_statistics: bool = False

    def __post_init__(self) -> None:
        if self.robot is not None and not isinstance(self.robot, str | Path):
            raise ValueError(f"robot: expected a bundled robot's name or an MJCF file, got "
                             f"{quote(self.robot)}")
        for name, allowed in (("action_type", ACTION_TYPES), ("observation_type", OBSERVATION_TYPES)):
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name}: expected {' or '.join(repr(a) for a in allowed)}, "
                                 f"got {quote(getattr(self, name))}")
        scenario = self.scenario
        if scenario is not None:
            scenario = resolve_scenario(scenario, "scenario")
            object.__setattr__(self, "scenario", scenario)
        if self.opponent_behavior is not None:
            behavior = _behavior(self.opponent_behavior)
        elif scenario is not None and scenario.opponent_behavior is not None:
            # as ovruf trials --scenario FILE runs the file's behaviour unless a flag says another
            behavior = _behavior(scenario.opponent_behavior, f"scenario {scenario.name!r}: opponent_behavior")
        else:
            behavior = DEFAULT_BEHAVIOR
        object.__setattr__(self, "opponent_behavior", behavior)
        k = self.n_opponents
        if k is not None:
            k = integer("n_opponents", k, minimum=0)
            if k > len(HOMES):
                raise ValueError(f"n_opponents: at most {len(HOMES)} opponents fit the world, got {quote(k)}")
            if scenario is not None and k != scenario.n_opponents:
                raise ValueError(f"n_opponents: {k}, but the scenario {scenario.name!r} has "
                                 f"{scenario.n_opponents} opponent(s); leave n_opponents out")
        else:
            k = PROTOCOL_OPPONENTS if scenario is None else scenario.n_opponents
        object.__setattr__(self, "n_opponents", k)
        seen = self.observed_opponents
        seen = k if seen is None else integer("observed_opponents", seen, minimum=0, maximum=len(HOMES))
        object.__setattr__(self, "observed_opponents", seen)
        object.__setattr__(self, "reward", _reward(self.reward))
        if self.controller is not None and not isinstance(self.controller, ControllerParams):
            raise ValueError(f"controller: expected a ControllerParams, got {quote(self.controller)}")
        object.__setattr__(self, "label", _label(self.label))
        if self.timestep is not None:
            step = _finite("timestep", self.timestep)
            control_substeps(step, "timestep")
            object.__setattr__(self, "timestep", step)
        if self.perception is not None:
            seen = _perception(self.perception)
        elif scenario is not None and getattr(scenario, "perception", None) is not None:
            seen = _perception(scenario.perception, f"scenario {scenario.name!r}: perception")
        else:
            seen = NONE
        object.__setattr__(self, "perception", seen)
        object.__setattr__(self, "action_repeat", integer("action_repeat", self.action_repeat, minimum=1,
                                                          maximum=MAX_ACTION_REPEAT))
        for name in ("normalize_actions", "episode_statistics"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name}: expected True or False, got {quote(getattr(self, name))}")

    @classmethod
    def from_kwargs(cls, kwargs: dict) -> EnvConfig:
        """The settings from an env's keyword arguments; an unknown one is a ValueError naming it."""
        known = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(kwargs) - set(known))
        if unknown:
            raise ValueError(f"{unknown[0]}: not a parameter of ovruf/Navigate-v0 (its parameters: "
                             f"{', '.join(known)}, render_mode, render_size)")
        return cls(**kwargs)


def resolve_scenario(value, where: str) -> Scenario:
    """A Scenario from a Scenario, a named scene or a scene file; ValueError naming `where`."""
    if isinstance(value, Scenario):
        return value
    if isinstance(value, str | Path):
        try:
            return load_scenario(value)
        except UserError as exc:
            raise ValueError(f"{where}: {exc}") from None
    raise ValueError(f"{where}: expected a Scenario, a named scene or a .json file, got {quote(value)}")


@dataclass(frozen=True)
class _NoCases:
    cases: tuple = ()
    case_colours: tuple = ()
    n_cases: None = None


@dataclass(frozen=True)
class PolicyDriver:
    """The method of a record whose episode a policy drove (no reference method).

    It has a label, no parameters and no cases: its log's case column is 0 and its record's
    case_shares null.

    Attributes:
        label: The records' method label (EnvConfig's `label`).
        name: Always "policy".
        params: Always None.
    """

    label: str
    name: str = "policy"
    params: None = None

    @property
    def info(self) -> _NoCases:
        return _NoCases()

    @property
    def rings(self) -> tuple[float, float]:
        default = OVRUFParams()
        return float(default.r), float(default.R)
