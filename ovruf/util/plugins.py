"""Plugins: Python files or modules that register methods, outcomes, opponent behaviors, perceptions,
robots or scenes.

    ovruf trials --plugin my_method.py --methods brake,ovruf       # a file: it need not be installed
    ovruf trials --plugin my_package.nav --methods brake            # an importable module
    pip install my-method-package                                   # an entry point: nothing to pass

A plugin registers what it adds when it is loaded, through `ovruf.register_method`,
`ovruf.register_outcome`, `ovruf.register_behavior`, `ovruf.register_perception`,
`ovruf.register_robot` and `ovruf.register_scene`. Installed packages announce theirs in the
entry-point group of each kind (GROUPS; in pyproject.toml: `[project.entry-points."ovruf.methods"]
brake = "my_pkg"`); an entry point names a module, imported, or a function, imported and called with
no arguments. A kind's registry loads its own group on the first lookup it would miss
(ovruf.util.registry); the commands load them all.

A file is read once and run as a module of its own (named after its content, so that the same file
gives the same module, and its classes pickle, in every process); `loaded()` lists what this
process has loaded, as `Plugin`s that carry a file's source, so that a Ray worker can load the same
plugins without the file (backends sends them with each chunk). A plugin that fails to load is a
UserError naming the file and the line.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.metadata
import re
import sys
import traceback
import types
from dataclasses import dataclass
from pathlib import Path

from ovruf.errors import UserError
from ovruf.util.files import read_text

# one entry-point group per registry kind (ovruf.util.registry), in the order load_entry_points() runs them
GROUPS = ("ovruf.methods", "ovruf.outcomes", "ovruf.behaviors", "ovruf.perceptions", "ovruf.robots",
          "ovruf.scenes")


@dataclass(frozen=True)
class Plugin:
    """A loaded plugin: a module's name, or a file's path and source (what a worker needs)."""

    ref: str  # what the user gave: a path or a module name
    module: str  # the module's name in sys.modules
    source: str | None = None  # a file's text; None for an importable module
    path: str | None = None  # a file's resolved path, for messages


_LOADED: dict[str, Plugin] = {}  # module name -> Plugin, in load order
_GROUPS_LOADED: set[str] = set()  # the entry-point groups this process has loaded


def is_file_ref(ref: str) -> bool:
    return ref.endswith(".py") or "/" in ref or "\\" in ref or Path(ref).is_file()


def load_plugin(ref: str, where: str = "--plugin") -> Plugin:
    """Load a plugin file (FILE.py) or module (package.module) once; return it.

    Every failure is a UserError `where FILE: line N: Error: message` (the plugin's own line)."""
    ref = str(ref).strip()
    if not ref:
        raise UserError(f"{where}: expected a plugin file (.py) or module name")
    if is_file_ref(ref):
        path = Path(ref).expanduser().resolve()
        source = read_text(path, "plugin")
        return load_source(source, str(path), ref, where)
    if not re.fullmatch(r"[A-Za-z_][\w.]*", ref):
        raise UserError(f"{where}: {ref}: not a .py file or a module name")
    if ref in _LOADED:
        return _LOADED[ref]
    try:
        importlib.import_module(ref)
    except ModuleNotFoundError as exc:
        if exc.name and (ref == exc.name or ref.startswith(exc.name + ".")):
            raise UserError(f"{where}: {ref}: no such file or module") from None
        raise UserError(f"{where}: {ref}: {located(exc)}") from None
    except (Exception, SystemExit) as exc:  # a plugin's own bug: name its line, not ours
        raise UserError(f"{where}: {ref}: {_failed(exc)}") from None
    plugin = _LOADED[ref] = Plugin(ref, ref)
    return plugin


def load_source(source: str, path: str, ref: str | None = None, where: str = "--plugin") -> Plugin:
    """Run a plugin file's source as a module (once per content); `path` names it in messages."""
    digest = hashlib.sha256(source.encode()).hexdigest()[:12]
    stem = re.sub(r"\W", "_", Path(path).stem) or "plugin"
    name = f"ovruf_plugin_{stem}_{digest}"
    if name in _LOADED:
        return _LOADED[name]
    module = types.ModuleType(name)
    module.__file__ = path
    sys.modules[name] = module  # before running it: its dataclasses look their module up
    try:
        code = compile(source, path, "exec")
        exec(code, module.__dict__)
    except SyntaxError as exc:
        del sys.modules[name]
        raise UserError(f"{where} {path}: line {exc.lineno}: SyntaxError: {exc.msg}") from None
    except (Exception, SystemExit) as exc:
        del sys.modules[name]
        raise UserError(f"{where} {path}: {_failed(exc, path)}") from None
    plugin = _LOADED[name] = Plugin(ref or path, name, source, path)
    return plugin


def located(exc: BaseException, path: str | None = None) -> str:
    """'line N: Error: message' at the deepest frame of `path` (or of any file outside ovruf)."""
    frames = traceback.extract_tb(exc.__traceback__)
    here = str(Path(__file__).resolve().parent.parent)  # the ovruf package
    mine = [f for f in frames if (f.filename == path if path else not f.filename.startswith(here))]
    text = f"{type(exc).__name__}: {exc}".strip().splitlines()[0]
    if not mine:
        return text
    f = mine[-1]
    at = "" if path and f.filename == path else f"{f.filename}: "
    return f"{at}line {f.lineno}: {text}"


def _failed(exc: BaseException, path: str | None = None) -> str:
    """located(), and for sys.exit (which would end the command with the plugin's own code, silently)
    what it was."""
    text = located(exc, path)
    if isinstance(exc, SystemExit):
        at = text[:text.rindex("SystemExit")]
        text = (f"{at}sys.exit({exc.code!r}) while the plugin was loaded (a plugin registers what it "
                "adds, and returns)")
    return text


def loaded() -> tuple[Plugin, ...]:
    """The plugins this process loaded through load_plugin/load_source, in order."""
    return tuple(_LOADED.values())


def unload(plugin: Plugin) -> None:
    """Forget a loaded plugin (its module and its place in loaded()), so that loading it again runs
    it again; what it registered stays registered (unregister that first). For tests."""
    _LOADED.pop(plugin.module, None)
    if plugin.source is not None:
        sys.modules.pop(plugin.module, None)


def load_all(plugins) -> None:
    """Load what `loaded()` gave in another process (a Ray worker): sources run, modules import."""
    for p in plugins:
        if p.source is not None:
            load_source(p.source, p.path or p.ref, p.ref)
        else:
            load_plugin(p.module)


def load_entry_points(group: str | None = None, force: bool = False) -> bool:
    """Load every installed plugin of an entry-point group (None: of every group), once per process.

    Returns True if this call loaded any (False: they were loaded before). A broken one is a
    UserError naming its entry point, file and line."""
    todo = [g for g in ((group,) if group else GROUPS) if force or g not in _GROUPS_LOADED]
    for g in todo:
        _GROUPS_LOADED.add(g)
        for ep in importlib.metadata.entry_points(group=g):
            where = f"entry point {ep.name} = {ep.value!r} ({g})"
            try:
                obj = ep.load()
                if not isinstance(obj, types.ModuleType) and callable(obj):
                    obj()
            except (Exception, SystemExit) as exc:
                raise UserError(f"{where}: {_failed(exc)}") from None
    return bool(todo)


def installed(group: str) -> tuple[str, ...]:
    """The names of the installed entry points of `group`, sorted (for messages)."""
    return tuple(sorted(ep.name for ep in importlib.metadata.entry_points(group=group)))


def snapshot() -> tuple:
    """What this process has loaded, for restore() (tests)."""
    return dict(_LOADED), set(_GROUPS_LOADED)


def restore(state: tuple) -> None:
    loaded_, groups = state
    _LOADED.clear()
    _LOADED.update(loaded_)
    _GROUPS_LOADED.clear()
    _GROUPS_LOADED.update(groups)


__all__ = ["Plugin", "load_plugin", "load_source", "loaded", "load_all", "load_entry_points", "unload",
           "located", "installed", "snapshot", "restore", "GROUPS"]
