"""The `ovruf` command: parse, call, print. Each subcommand lives in `ovruf.commands.<name>`.

A subcommand module defines `register(subparsers)`, which adds its parser and sets `func` to a
callable taking the parsed arguments and returning an exit code. Bad input raises
`ovruf.errors.UserError`, which is printed as one line with exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

import mujoco

from . import __version__
from .errors import UserError

# One module per subcommand keeps this file thin and lets each grow on its own.
SUBCOMMANDS = (
    "demo",
    "sweep",
    "check_robot",
    "robots",
    "trials",
    "reproduce",
    "field",
    "render",
)


def build_parser() -> argparse.ArgumentParser:
    # argparse exits 2 with a one-line message on usage errors already, as UserError does
    parser = argparse.ArgumentParser(
        prog="ovruf",
        description="OV-RUF navigation in MuJoCo: trials, tables, videos and field plots.",
    )
    parser.add_argument("--version", action="version",
                        version=f"ovruf {__version__} (MuJoCo {mujoco.__version__})")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMANDS:
        importlib.import_module(f"ovruf.commands.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # run.json records the command line
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except UserError as exc:
        print(f"ovruf {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"ovruf {args.command}: interrupted; finished results were kept", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
