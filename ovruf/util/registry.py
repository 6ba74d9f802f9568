"""One registry shape for every extension point: methods, outcomes, opponent behaviors, robots, scenes.

Each kind is a `Registry` (as Gymnasium's env registry is one table of specs): a mapping of names to
the kind's own entries, in registration order. The registry owns what all kinds share, so that they
cannot drift apart:

- the name rule: lower-case letters, digits, _ and -, starting with a letter (a name becomes a flag's
  value, a file's key and a summary column);
- the replace policy: a name in use is refused unless the registration says replace=True (a plugin
  loaded again), and a built-in is never replaced or removed (the protocol's records rest on them);
- the plugins: an unknown name, or a listing, first loads the installed packages of the kind's own
  entry-point group (once per process), so that an installed entry is found on a Ray worker or by a
  library user who loaded nothing;
- the message of an unknown name (`UnknownName`, a ValueError and a UserError listing the known names);
- where each entry was registered (file and line), and snapshot()/restore() for tests.

Built-ins register through the kind's public register_x as a user's entries do; the kind's module
then calls seal(), which marks every entry so far as built-in.
"""

from __future__ import annotations

import dataclasses
import inspect
import re
import sys
from collections.abc import Iterator, Mapping
from typing import Generic, TypeVar

from ovruf.errors import UserError, quote
from ovruf.util import plugins

T = TypeVar("T")

NAME = re.compile(r"^[a-z][a-z0-9_-]*$")
NAME_RULE = "lower-case letters, digits, _ and -, starting with a letter"


class UnknownName(UserError, ValueError):
    """A name no registry entry has, even after the installed plugins were loaded: a ValueError, as
    every bad argument of the registries is, and a UserError, so that a command that meets one
    (a record's outcome, say) ends with its one line, not a traceback."""


def defined_in(obj) -> str:
    """The file a function or class was defined in ("" if Python cannot say), for messages."""
    code = getattr(obj, "__code__", None)
    if code is not None:
        return code.co_filename
    return str(getattr(inspect.getmodule(obj), "__file__", "") or "")


def _caller() -> str:
    """'file:line' of the call to the kind's register_x (Registry.add is called from register_x)."""
    frame = sys._getframe(3)  # _caller <- Registry.add <- register_x <- the registration
    return f"{frame.f_code.co_filename}:{frame.f_lineno}" if frame is not None else ""


class Registry(Mapping, Generic[T]):
    """Name -> entry of one kind. Reading it as a mapping sees what is registered now; lookup(),
    find() and names() load the kind's installed plugins first when they would otherwise miss.

    kind: the kind's word in messages' fields ("method"); noun: its name in prose ("opponent
    behavior"); group: its entry-point group ("ovruf.methods").
    """

    def __init__(self, kind: str, group: str, noun: str | None = None, plural: str | None = None):
        self.kind, self.group = kind, group
        self.noun = noun or kind
        self.plural = plural or f"{self.noun}s"
        self._entries: dict[str, T] = {}
        self._built_in: set[str] = set()
        self._origins: dict[str, str] = {}
        _ALL.append(self)

    # ---- the mapping: what is registered now
    def __getitem__(self, name: str) -> T:
        return self._entries[name]

    def __iter__(self) -> Iterator[str]:
        return iter(tuple(self._entries))

    def __len__(self) -> int:
        return len(self._entries)

    def __repr__(self) -> str:
        return f"Registry({self.kind!r}, {tuple(self._entries)!r})"

    # ---- registration
    def check_name(self, name) -> str:
        """`name` if it follows the name rule, else a ValueError naming the field."""
        if not isinstance(name, str) or not NAME.match(name):
            raise ValueError(f"name: a {self.noun} name is {NAME_RULE}, got {quote(name)}")
        return name

    def check_free(self, name: str, replace: bool) -> None:
        """The replace policy, before the kind builds its entry: a name in use needs replace=True,
        and a built-in is never replaced."""
        if name in self._entries and not replace:
            raise ValueError(f"name: the {self.noun} {name!r} is registered already (replace=True takes "
                             "its place)")
        if name in self._built_in:
            raise ValueError(f"name: {name!r} is a built-in {self.noun}")

    def check_entry(self, name, replace: bool, factory, expected: str) -> str:
        """The name rule, the replace policy and a callable factory (`expected` says what it should be),
        in that order: what every register_x checks before it builds its entry."""
        self.check_free(self.check_name(name), replace)
        if not callable(factory):
            raise ValueError(f"factory: {name}: expected {expected}, got {quote(factory)}")
        return name

    def add(self, name: str, entry: T, *, replace: bool = False) -> T:
        """Register `entry` under `name` (its place in the order kept when it replaces one)."""
        self.check_free(self.check_name(name), replace)
        self._entries[name] = entry
        self._origins[name] = _caller()
        return entry

    def remove(self, name: str) -> None:
        """Forget a user's entry (tests, a plugin unloaded); a built-in stays."""
        if name in self._built_in:
            raise ValueError(f"name: {name!r} is a built-in {self.noun}")
        self._entries.pop(name, None)
        self._origins.pop(name, None)

    def seal(self) -> None:
        """Mark every entry registered so far as built-in (the kind's module calls it once, after
        registering its own); an entry with a `built_in` field says so too."""
        for name, entry in self._entries.items():
            if dataclasses.is_dataclass(entry) and "built_in" in {f.name for f in dataclasses.fields(entry)}:
                self._entries[name] = dataclasses.replace(entry, built_in=True)
            self._built_in.add(name)

    def is_built_in(self, name: str) -> bool:
        return name in self._built_in

    @property
    def built_ins(self) -> tuple[str, ...]:
        return tuple(n for n in self._entries if n in self._built_in)

    def origin(self, name: str) -> str:
        """'file:line' where the entry was registered ("" for a name not registered)."""
        return self._origins.get(name, "")

    # ---- lookups that load the installed plugins
    def load_plugins(self) -> bool:
        """Load the installed plugins of the kind's entry-point group once; True if this call did."""
        return plugins.load_entry_points(self.group)

    def find(self, name: str) -> T | None:
        """The entry, loading the installed plugins if `name` is not registered; None if still not."""
        entry = self._entries.get(name)
        if entry is None and isinstance(name, str) and self.load_plugins():
            entry = self._entries.get(name)
        return entry

    def lookup(self, name: str) -> T:
        """The entry, or UnknownName listing the known ones (after loading the installed plugins)."""
        entry = self.find(name)
        if entry is None:
            raise UnknownName(self.unknown(name))
        return entry

    def names(self) -> tuple[str, ...]:
        """Every registered name, installed plugins' included, in registration order."""
        self.load_plugins()
        return tuple(self._entries)

    def unknown(self, name) -> str:
        """The one message of an unknown name."""
        installed = ", ".join(plugins.installed(self.group)) or "none"
        return (f"{self.kind}: unknown {self.noun} {quote(name)}; known {self.plural}: "
                f"{', '.join(self._entries)}; a plugin may provide it: --plugin FILE.py or MODULE, or an "
                f"installed package's {self.group!r} entry point (installed: {installed})")

    # ---- tests
    def snapshot(self) -> tuple:
        """The registry's state, for restore(): a test leaves the registry as it found it."""
        return dict(self._entries), set(self._built_in), dict(self._origins)

    def restore(self, state: tuple) -> None:
        entries, built_in, origins = state
        self._entries.clear()
        self._entries.update(entries)
        self._built_in, self._origins = set(built_in), dict(origins)


_ALL: list[Registry] = []


def registries() -> tuple[Registry, ...]:
    """Every registry made so far (one per kind, made when its module is imported)."""
    return tuple(_ALL)


__all__ = ["Registry", "UnknownName", "NAME", "NAME_RULE", "defined_in", "registries"]
