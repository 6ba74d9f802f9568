"""Where a run's records came from, for run.json: the software, the machine, the seeds and the command.

Records are bit-for-bit repeatable for the same ovruf and MuJoCo, so these are what a reader needs to
repeat a run or to tell two runs' records apart.
"""

from __future__ import annotations

import os
import platform
import shlex
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

import mujoco

from ovruf import __version__

_CHECKOUT = Path(__file__).resolve().parents[2]  # ovruf/engine/provenance.py -> the checkout


def git_commit() -> tuple[str | None, bool | None]:
    """(commit, dirty) of the checkout ovruf runs from; (None, None) for an installed wheel."""
    if not (_CHECKOUT / ".git").exists() or not (_CHECKOUT / "pyproject.toml").exists():
        return None, None
    try:
        commit = subprocess.run(["git", "-C", str(_CHECKOUT), "rev-parse", "HEAD"], capture_output=True,
                                text=True, timeout=10, check=True).stdout.strip()
        status = subprocess.run(["git", "-C", str(_CHECKOUT), "status", "--porcelain", "--", "ovruf",
                                 "models"], capture_output=True, text=True, timeout=10, check=True).stdout
    except (OSError, subprocess.SubprocessError):  # no git on this machine, or not a repository
        return None, None
    return commit or None, bool(status.strip())


def code_commit(exclude: tuple[str, ...] = ()) -> str | None:
    """The last commit that changed ovruf's code or models (paths in `exclude`, relative to the
    checkout, left out), or None outside a git checkout. Unlike HEAD it stays the same across commits
    that change nothing a result depends on, such as the commit that adds a result computed here."""
    if not (_CHECKOUT / ".git").exists() or not (_CHECKOUT / "pyproject.toml").exists():
        return None
    paths = ["ovruf", "models", *(f":(exclude){p}" for p in exclude)]
    try:
        commit = subprocess.run(["git", "-C", str(_CHECKOUT), "log", "-1", "--format=%H", "--", *paths],
                                capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return commit or None


def provenance(command_line: list[str] | str | None, seeds: Sequence[int] | None, trials: int) -> dict:
    """One run's provenance. command_line: the words after `ovruf` (None: sys.argv's), or a string
    kept as it is (a run from Python); seeds: the seeds it covers (None for a fixed scene's repeats),
    a range as its start and count; trials: how many trials it asked for, finished ones included."""
    if isinstance(command_line, str):
        line = command_line
    else:
        line = shlex.join(["ovruf", *(sys.argv[1:] if command_line is None else command_line)])
    if seeds is None:
        seed_info = None
    elif isinstance(seeds, range) and seeds.step == 1:
        seed_info = {"start": seeds.start, "count": len(seeds)}
    else:
        seed_info = {"list": [int(s) for s in seeds], "count": len(seeds)}
    commit, dirty = git_commit()
    return {
        "ovruf_version": __version__,
        "mujoco_version": mujoco.__version__,
        "python_version": platform.python_version(),
        "platform": platform.platform(),
        "cpu_count": os.cpu_count(),
        "git_commit": commit,
        "git_dirty": dirty,
        "seeds": seed_info,
        "trials": int(trials),
        "command_line": line,
    }
