"""Where a trial's log lives: its file name, and its path as a run directory stores and reads it.

A run stores each record's "log" relative to the run directory (logs/ruf_0.npz), so that a moved or
copied run finds its own logs whatever the working directory.
"""

from __future__ import annotations

import hashlib
import re
from pathlib import Path


def safe(text: str) -> str:
    """A label as a file name: path separators and the like become '_'."""
    return re.sub(r"[^A-Za-z0-9._=+-]", "_", text)


def _unique(text: str) -> str:
    """text as a file name and, where that had to change a character, a short hash of text itself,
    so that labels such as "a/b" and "a b" (both "a_b") never share a file."""
    name = safe(text)
    if name != text:
        name += "-" + hashlib.sha256(text.encode("utf-8")).hexdigest()[:8]
    return name


def log_name(label: str, seed: int, behavior: str = "scripted", perception: str = "none",
             robot: int | None = None) -> str:
    """A trial's log file name, one per (label, seed, opponent behaviour, perception): the label as
    a file name (_unique); a behaviour other than scripted follows the seed ("ovruf_3.pursue.npz"),
    and then a perception other than none ("ovruf_3.realistic.npz", "ovruf_3.pursue.realistic_delay
    =0.1-<hash>.npz"), so that one directory can hold a seed under several of each."""
    tail = "" if behavior == "scripted" else f".{safe(behavior)}"
    if perception != "none":
        tail += f".{_unique(perception)}"
    if robot is not None:  # a team's trial: a log per robot ("ovruf_3.robot1.npz")
        tail += f".robot{int(robot)}"
    return f"{_unique(label)}_{int(seed)}{tail}.npz"


def log_file(record: dict, run_dir: str | Path) -> Path | None:
    """The `.npz` log a record names, or None: its path within run_dir (an absolute one, which
    relative_log keeps for a log outside the run, stays as it is: Path's join)."""
    raw = record.get("log")
    return Path(run_dir) / raw if raw else None


def relative_log(record: dict, run_dir: str | Path) -> dict:
    """The record as a run directory stores it: its log's path relative to run_dir when inside it."""
    raw = record.get("log")
    if not raw:
        return record
    try:
        return {**record, "log": Path(raw).resolve().relative_to(Path(run_dir).resolve()).as_posix()}
    except ValueError:  # a log outside the run directory keeps its absolute path
        return {**record, "log": str(Path(raw).resolve())}
