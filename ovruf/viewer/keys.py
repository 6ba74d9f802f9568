"""The viewer's keys: a table with no imports, so that `ovruf view --help` lists them cheaply."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Key:
    """A key of the viewer: its GLFW key code (what key_callback receives), its name and action."""

    code: int
    name: str
    action: str
    help: str


# Keys mujoco.viewer leaves alone in a passive window (letters, digits, Tab, Esc, [ and ] toggle its
# own flags, panels and cameras: tried one by one under Xvfb, reading back the viewer's options)
KEYS = (
    Key(32, "Space", "pause", "pause or resume"),
    Key(262, "Right", "step", "pause, then one control step (10 ms) per press"),
    Key(259, "Backspace", "restart", "the trial again from its start"),
    Key(267, "Page Down", "next_seed", "the next seed"),
    Key(266, "Page Up", "previous_seed", "the previous seed"),
    Key(264, "Down", "next_method", "the next method"),
    Key(265, "Up", "previous_method", "the previous method"),
)
ACTIONS = {k.code: k.action for k in KEYS}


def keys_help() -> str:
    """The keys, one a line, as `ovruf view --help` and docs/viewer.md list them."""
    width = max(len(k.name) for k in KEYS)
    return "\n".join(f"  {k.name:<{width}}  {k.help}" for k in KEYS)
