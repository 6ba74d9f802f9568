"""Progress bars for the commands: drawn on stderr only when it is a terminal, so that a log file or a
CI console never fills with carriage returns, and never when the user asked for none."""

from __future__ import annotations

import sys

from tqdm import tqdm


def progress_bar(enabled: bool = True, force: bool = False, **kwargs) -> tqdm:
    """A tqdm bar (kwargs as tqdm's) on stderr, disabled unless enabled and stderr is a terminal;
    with `force`, whenever enabled (a notebook's stderr is no terminal, but shows a bar)."""
    return tqdm(file=sys.stderr, dynamic_ncols=True,
                disable=not (enabled and (force or sys.stderr.isatty())), **kwargs)


def add_progress_flag(parser) -> None:
    parser.add_argument("--no-progress", action="store_true",
                        help="no progress bar (one is drawn on stderr only when it is a terminal)")
