"""The `ovruf` command: parse, call, print. Each subcommand lives in `ovruf.cli.commands.<name>`.

A subcommand module defines `register(subparsers)`, which adds its parser and sets `func` to a
callable taking the parsed arguments and returning an exit code. Bad input raises
`ovruf.errors.UserError`, which is printed as one line with exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

import mujoco

from ovruf import __version__
from ovruf.errors import UserError
from ovruf.util import plugins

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
    "view",
    "methods",
)

# The subcommands that name navigation methods: they take --plugin, and load the installed plugins
# (the ovruf.methods entry points) before they run.
PLUGIN_COMMANDS = ("trials", "sweep", "reproduce", "render", "view", "field", "methods")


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
        importlib.import_module(f"ovruf.cli.commands.{name}").register(sub)
    for name in PLUGIN_COMMANDS:
        sub.choices[name].add_argument(
            "--plugin", action="append", default=[], metavar="FILE.py|MODULE",
            help="load a plugin first: a Python file or an importable module that registers methods, "
            "outcomes or opponent behaviours (ovruf.register_method, ovruf.register_outcome, "
            "ovruf.register_behavior); repeatable. Under --backend ray a file's content goes to the "
            "workers with the trials")
    return parser


def load_plugins(args) -> None:
    """The installed plugins, then each --plugin in order; a broken one is a UserError."""
    if args.command not in PLUGIN_COMMANDS:
        return
    plugins.load_entry_points()
    for ref in args.plugin:
        plugins.load_plugin(ref)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # run.json records the command line
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        load_plugins(args)
        return int(args.func(args) or 0)
    except UserError as exc:
        print(f"ovruf {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"ovruf {args.command}: interrupted; finished results were kept", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (`ovruf robots --json | head`): nothing more to print. Python would
        # report the pipe again when it flushes stdout at exit, so stdout goes to devnull first.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141  # what a shell reports for a command ended by SIGPIPE


if __name__ == "__main__":
    sys.exit(main())
