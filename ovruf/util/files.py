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
    """A user's TOML file, parsed; bad TOML is a UserError."""
    return _parsed(path, what, "TOML", tomllib.loads, tomllib.TOMLDecodeError, lambda exc: f": {exc}")


def read_json(path: str | Path, what: str):
    """A user's JSON file, parsed; bad JSON (or JSON nested past Python's recursion limit) is a UserError."""
    return _parsed(path, what, "JSON", json.loads, json.JSONDecodeError,
                   lambda exc: f" at line {exc.lineno}, column {exc.colno}: {exc.msg}")


def _parsed(path, what: str, kind: str, loads, error: type[Exception], where):
    """loads of the file's text; its error (where(exc): the message's tail) and nesting past Python's
    recursion limit become UserErrors that name the file."""
    try:
        return loads(read_text(path, what))
    except error as exc:
        raise UserError(f"{path}: invalid {kind}{where(exc)}") from None
    except RecursionError:
        raise UserError(f"{path}: invalid {kind}: nested too deeply") from None
