"""MuJoCo's own log while ovruf runs trials.

MuJoCo's default log handler prints every warning to the console and appends it to MUJOCO_LOG.TXT in
the current directory. A robot that diverges warns in every trial it runs: thousands of lines on
stderr, from several threads at once, across the progress bar, and a log file left in whatever
directory the user ran from. ovruf counts every warning of every simulation itself (the Batch's
warning counters), names them in the trial's record (`warning`) and sums them up in the run's note, so
while trials run (run_trials) and while the Gymnasium env steps, `quiet()` turns both outputs of the
default handler off (MjLogConfig), and puts the configuration back as it was after. A warning callback
of the user's own (mujoco.set_mju_user_warning) is not the default handler and still hears every
warning.
"""

from __future__ import annotations

import threading

import mujoco

_lock = threading.Lock()
_depth = 0  # quiet() blocks open, in every thread: the first saves the configuration, the last restores it
_saved = None


class _Quiet:
    """quiet()'s block: a plain context manager rather than a generator's, as a single env enters
    one at every step. The quiet configuration is the saved one with both outputs off, kept for as
    long as the saved one's topics stay the same (its log file path means nothing with the file off)."""

    __slots__ = ("config", "topics")

    def __init__(self) -> None:
        self.config = None
        self.topics = None

    def __enter__(self) -> None:
        global _depth, _saved
        with _lock:
            if _depth == 0:
                _saved = mujoco.MjLogConfig.get()
                if self.config is None or _saved.topics != self.topics:
                    config = self.config = mujoco.MjLogConfig.get()
                    config.logto_console = False
                    config.logto_file = False
                    self.topics = config.topics
                self.config.set()
            _depth += 1

    def __exit__(self, *exc) -> None:
        global _depth, _saved
        with _lock:
            _depth -= 1
            if _depth == 0:
                _saved.set()
                _saved = None


_QUIET = _Quiet()


def quiet() -> _Quiet:
    """Inside the block MuJoCo's default log handler neither prints nor writes its log file."""
    return _QUIET
