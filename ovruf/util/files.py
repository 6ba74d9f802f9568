"""Reading the files a user hands us: every problem is a UserError that names the file.

A leaf beside ovruf.errors, so that scene files, experiment files and run directories read the same
way without importing one another.
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

from ovruf.errors import UserError


def read_text(path: str | Path, what: str) -> str:
    """The text of a user's file; `what` names it in the message ("scenario", "config", ...)."""
    try:
        return Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise UserError(f"{path}: no such {what} file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"{path}: cannot read: {exc}") from None


def read_toml(path: str | Path, what: str) -> dict:
    try:
        return tomllib.loads(read_text(path, what))
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{path}: invalid TOML: {exc}") from None
    except RecursionError:
        raise UserError(f"{path}: invalid TOML: nested too deeply") from None


def read_json(path: str | Path, what: str):
    """A user's JSON file, parsed; bad JSON (or JSON nested past Python's recursion limit) is a UserError."""
    try:
        return json.loads(read_text(path, what))
    except json.JSONDecodeError as exc:
        raise UserError(f"{path}: invalid JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}") from None
    except RecursionError:
        raise UserError(f"{path}: invalid JSON: nested too deeply") from None
