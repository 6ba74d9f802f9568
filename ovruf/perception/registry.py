"""The perceptions: a registry of the methods' shape, and the stage a task asks what its methods see.

    none        the exact state at the control step (the default; today's records, to the bit)
    friendly    a 60 Hz camera, 0.3 mm and 0.003 rad of noise, 2 % missed, 45 ms late, 1 % of commands lost
    realistic   the same with 1.3 mm, 0.01 rad and 3 % of commands lost

A user's perception (an occlusion model, another estimator) is a registration, through the same
plugins as methods (a --plugin file, a module, the `ovruf.perceptions` entry points):

    import ovruf
    ovruf.register_perception("occluded", Occluded, params=OccludedParams)

factory(params, setup) gives a stage (ovruf.perception.stage has its hooks) for one Batch; `params`
is a frozen dataclass (the defaults) or an instance of one (a preset, as `realistic` is).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

from ovruf.errors import UserError, quote
from ovruf.navigation.registry import parse_pairs
from ovruf.perception.camera import Camera
from ovruf.perception.params import FRIENDLY, REALISTIC, NoPerception
from ovruf.perception.stage import checked_stage
from ovruf.util.registry import Registry, defined_in

DEFAULT = "none"


@dataclass(frozen=True)
class PerceptionInfo:
    """One registry entry: factory(params, setup) -> a stage (None: the exact state); params_type
    and defaults: its parameters' dataclass and the values a bare name gives; keys: the fields a
    user may set; summary: one line for listings; built_in; source: its file."""

    name: str
    factory: Callable
    params_type: type
    defaults: object
    keys: tuple[str, ...]
    summary: str = ""
    built_in: bool = False
    source: str = ""


PERCEPTIONS: Registry[PerceptionInfo] = Registry("perception", "ovruf.perceptions")


def register_perception(name: str, factory: Callable, params=None, *, summary: str = "",
                        replace: bool = False) -> PerceptionInfo:
    """Add a perception under `name` (lower-case letters, digits, _ and -, starting with a letter).

    Args:
        name: the perception's name (`--perception NAME[:key=value,...]`, a file's "perception").
        factory: factory(params, setup: PerceptionSetup) returns a stage with initialize_episode(slots,
            start, seeds), see(state) -> State and optionally command_lost(state) -> (m,) bool,
            end_episode(slot) and record_fields(slot) -> dict (ovruf.perception.stage).
        params: a frozen dataclass type whose fields all have defaults, or an instance of one (a
            preset); None: no parameters.
        summary: one line for `ovruf methods`, which lists the perceptions after the behaviours.
        replace: take the place of a user's perception of that name (a plugin loaded again);
            otherwise a name in use is a ValueError. A built-in perception is never replaced.

    Returns:
        The PerceptionInfo registered.

    Raises:
        ValueError: a message naming the argument at fault.
    """
    PERCEPTIONS.check_entry(name, replace, factory, "factory(params, setup) -> a perception stage")
    if params is None:
        params = NoPerception
    params_type = params if isinstance(params, type) else type(params)
    if not dataclasses.is_dataclass(params_type) or not params_type.__dataclass_params__.frozen:
        raise ValueError(f"params: {name}: expected a frozen dataclass or an instance of one, "
                         f"got {quote(params)}")
    try:
        defaults = params_type() if isinstance(params, type) else params
    except (TypeError, ValueError) as exc:
        raise ValueError(f"params: {name}: {params_type.__name__}() must give the defaults ({exc})") from None
    keys = tuple(f.name for f in dataclasses.fields(params_type))
    info = PerceptionInfo(name, factory, params_type, defaults, keys, str(summary), False,
                          defined_in(factory))
    return PERCEPTIONS.add(name, info, replace=replace)


def unregister_perception(name: str) -> None:
    """Remove a user's perception (tests; the built-in ones stay)."""
    PERCEPTIONS.remove(name)


def perception_info(name: str) -> PerceptionInfo:
    """The registry entry; an unknown name loads the installed plugins once and looks again."""
    return PERCEPTIONS.lookup(name)


@dataclass(frozen=True)
class Perception:
    """A perception: its registry name, its parameters (None: the entry's defaults) and its label
    (None: the name), which records and summaries carry."""

    name: str = DEFAULT
    params: object = None
    label: str | None = None

    def __post_init__(self):
        info = perception_info(self.name)
        if self.params is None:
            object.__setattr__(self, "params", info.defaults)
        elif not isinstance(self.params, info.params_type):
            raise ValueError(f"params: {self.name} takes {info.params_type.__name__}, "
                             f"got {type(self.params).__name__}")
        if self.label is None:
            object.__setattr__(self, "label", self.name)

    @property
    def exact(self) -> bool:
        """The exact state: no stage at all (records and logs are those of a run without perception)."""
        return self.name == DEFAULT

    @property
    def info(self) -> PerceptionInfo:
        return perception_info(self.name)

    def params_dict(self) -> dict:
        return dataclasses.asdict(self.params)

    def manifest(self) -> dict:
        """What a run directory's run.json says of it (a resumed run must agree)."""
        return {"label": self.label, "name": self.name, "params": self.params_dict()}

    def __str__(self) -> str:
        return str(self.label)


def parse_perception(text) -> Perception:
    """'name' or 'name:key=value,...' -> Perception labelled with the text (stripped); a Perception
    is returned as it is. A ValueError names the field at fault."""
    if isinstance(text, Perception):
        return text
    if not isinstance(text, str) or not text.strip():
        raise ValueError("expected a perception such as 'realistic'; known perceptions: "
                         f"{', '.join(PERCEPTIONS)}")
    label = text.strip()
    name, _, rest = label.partition(":")
    info = perception_info(name.strip())
    if rest.strip() and not info.keys:
        raise ValueError(f"{info.name}: takes no parameters, got {quote(label)}")
    # every value converted to its default's type, as a user's method's are
    values = parse_pairs(dataclasses.replace(info, built_in=False), label, rest, "perception")
    params = dataclasses.replace(info.defaults, **values) if values else info.defaults
    if info.name == DEFAULT and label != DEFAULT:
        label = DEFAULT
    return Perception(info.name, params, label)


def check_perception(value, where: str) -> Perception:
    """A perception from a flag, a file or an argument, or a UserError naming `where`."""
    try:
        return parse_perception(value)
    except ValueError as exc:
        raise UserError(f"{where}: {exc}") from None


def make_stage(perception: Perception, setup):
    """The stage of `perception` for one Batch, or None for the exact state (a user's checked at every
    call: ovruf.perception.stage)."""
    if perception.exact:
        return None
    info = perception.info
    if info.built_in:
        return info.factory(perception.params, setup)
    return checked_stage(perception, setup)


register_perception("none", lambda params, setup: None,
                    summary="the exact state at each control step (the default)")
register_perception("friendly", Camera, FRIENDLY,
                    summary="a 60 Hz camera: 0.3 mm, 0.003 rad, 2 % missed, 45 ms late, 1 % commands lost")
register_perception("realistic", Camera, REALISTIC,
                    summary="a 60 Hz camera: 1.3 mm, 0.01 rad, 2 % missed, 45 ms late, 3 % commands lost")
PERCEPTIONS.seal()
NONE = Perception()

__all__ = ["PERCEPTIONS", "PerceptionInfo", "Perception", "register_perception", "unregister_perception",
           "perception_info", "parse_perception", "check_perception", "make_stage", "DEFAULT", "NONE"]
