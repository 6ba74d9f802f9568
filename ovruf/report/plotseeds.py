"""Which seeds a run's trajectories plot shows: `--plot-seeds 0,5,17` (or a range, `10-14` or
`10..14`, or both, `0,10-14`) of `ovruf trials` and `ovruf reproduce`, `plot_seeds` of ovruf.run and
ovruf.reproduce (the same text, or integers).

Checked against the run's seeds before any trial runs, so that a seed the run does not hold is an
error at once, not an empty panel after the trials.
"""

from __future__ import annotations

import itertools
import re
from collections.abc import Sequence

from ovruf.errors import UserError, clip, quote
from ovruf.report.labels import seed_list

MAX_PLOT_SEEDS = 10  # a colour each from matplotlib's ten-colour cycle; more would share colours
# at most 19 digits: no seed of a run is longer (engine.limits.MAX_SEED), and int() of a huge one is slow
_ITEM = re.compile(r"^(\d{1,19})(?:(?:-|\.\.)(\d{1,19}))?$")


def _too_many(where: str, n: int | None = None) -> UserError:
    """n: how many were asked for; None: more than MAX_PLOT_SEEDS (an iterable is read no further)."""
    return UserError(f"{where}: {n if n is not None else f'more than {MAX_PLOT_SEEDS}'} seeds; the "
                     f"trajectories plot shows at most {MAX_PLOT_SEEDS}, a colour each")


def parse_plot_seeds(value, where: str = "--plot-seeds") -> tuple[int, ...] | None:
    """The seeds asked for, in the order given, each once; None for None (the default: the first
    three seeds every method ran). value: "0,5,17", "10-14", "10..14", an int or integers."""
    if value is None:
        return None
    if isinstance(value, str):
        seeds: list[int] = []
        for item in value.split(","):
            m = _ITEM.match(item.strip())
            if m is None:
                raise UserError(f"{where}: {clip(item.strip())!r} is not a seed or a range of seeds; give "
                                "e.g. 0,5,17 or 10-14")
            first, last = int(m.group(1)), int(m.group(2) if m.group(2) is not None else m.group(1))
            if last < first:
                raise UserError(f"{where}: the range {item.strip()} runs backwards; write {last}-{first}")
            if last - first + 1 > MAX_PLOT_SEEDS:
                raise _too_many(where, last - first + 1)
            seeds.extend(range(first, last + 1))
    elif isinstance(value, int) and not isinstance(value, bool):
        seeds = [value]
    else:
        try:
            seeds = list(itertools.islice(value, MAX_PLOT_SEEDS + 1))  # a range(10**30) is never listed
        except TypeError:
            raise UserError(f"{where}: expected seeds such as \"0,5,17\" or [0, 5, 17], got {quote(value)}") \
                from None
        for s in seeds:
            if isinstance(s, bool) or not hasattr(s, "__index__") or int(s) < 0:
                raise UserError(f"{where}: seeds are integers >= 0, got {quote(s)}")
        seeds = [int(s) for s in seeds]
    seeds = list(dict.fromkeys(seeds))
    if not seeds:
        raise UserError(f"{where}: no seed given; give at least one, e.g. 0,5,17")
    if len(seeds) > MAX_PLOT_SEEDS:
        raise _too_many(where, len(seeds) if isinstance(value, str) else None)
    return tuple(seeds)


def check_plot_seeds(value, run_seeds: Sequence[int], where: str = "--plot-seeds", logs: bool = True,
                     ) -> tuple[int, ...] | None:
    """parse_plot_seeds(value), each of which `run_seeds` (the run's) must hold; the plot draws from
    the trials' logs, so `logs` False with seeds asked for is an error too."""
    seeds = parse_plot_seeds(value, where)
    if seeds is None:
        return None
    if not logs:
        what = "--no-logs" if where.startswith("--") else "logs=False"
        raise UserError(f"{where}: the trajectories plot draws the trials' logs, and {what} keeps none")
    held = run_seeds if isinstance(run_seeds, range) else set(run_seeds)
    missing = [s for s in seeds if s not in held]
    if missing:
        ranged = isinstance(run_seeds, range) and run_seeds.step == 1 and len(run_seeds) > 1
        ran = f"{run_seeds.start}..{run_seeds.stop - 1}" if ranged else clip(seed_list(run_seeds))
        raise UserError(f"{where}: seed{'s' if len(missing) > 1 else ''} {', '.join(map(str, missing))} "
                        f"{'were' if len(missing) > 1 else 'was'} not run (this run's seeds: {ran})")
    return seeds
