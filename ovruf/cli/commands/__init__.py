"""Subcommands of the `ovruf` CLI, one module each (see ovruf/cli.py)."""
