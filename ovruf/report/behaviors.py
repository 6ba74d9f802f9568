"""The reactive-opponent table of `ovruf reproduce`: every method under each opponent behaviour.

Reads records only (trials.jsonl's). Each behaviour ran the same methods on the same seeds, whose
scenes (starts, targets, opponents' starts) are the same under every behaviour, so a row compares one
method across behaviours seed by seed; the scripted column is cut to the seeds the others ran.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from ovruf.study.stats import wilson
from ovruf.util.markdown import DASH

SUMMARIES = {
    "scripted": "each opponent follows its pre-drawn path, whatever the robot does",
    "pursue": "each opponent heads for the robot at its drawn speed, turning at most 2 rad/s",
    "orca": "each opponent walks through goals of its own, avoiding the others and the robot (ORCA)",
}


def behaviors_of(records: Sequence[dict]) -> list[str]:
    """The opponent behaviours the records name (every record ovruf writes names its own)."""
    return sorted({str(r["opponent_behavior"]) for r in records if r.get("opponent_behavior")})


def opponents_line(records: Sequence[dict]) -> str:
    """One sentence naming what the records' opponents did, for a report's head ("" without records)."""
    names = behaviors_of(records)
    if not names:
        return ""
    said = "; ".join(f"`{b}`: {SUMMARIES.get(b, 'a plugin behaviour')}" for b in names)
    return f"Opponent behaviour {said} (docs/protocol.md)."


def _cell(records: Sequence[dict]) -> str:
    """Success with its Wilson interval, then the collision, wall and timeout rates."""
    n = len(records)
    if not n:
        return DASH
    k = sum(r["outcome"] == "success" for r in records)
    lo, hi = wilson(k, n)
    ends = "/".join(f"{100 * sum(r['outcome'] == o for r in records) / n:.0f}"
                    for o in ("collision", "wall", "timeout"))
    return f"{100 * k / n:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]; {ends}"


def behaviors_markdown(runs: Mapping[str, Sequence[dict]], order: Sequence[str], motion: str | None = None,
                       ) -> str:
    """A Markdown section: one row per method of `order`, a column per behaviour of `runs` (behaviour
    -> records), each the success rate with its Wilson 95 % interval and the collision rate, over the
    seeds every behaviour ran."""
    seeds = None
    for records in runs.values():
        mine = {int(r["seed"]) for r in records}
        seeds = mine if seeds is None else seeds & mine
    seeds = seeds or set()
    names = list(runs)
    lines = ["", "## Opponents that react", "",
             f"Every method again, with opponents that react to the robot (docs/protocol.md, \"Opponent "
             f"behaviour\"), on the {len(seeds)} seeds every behaviour ran"
             + (f" ({motion} scenes: the same starts and targets under each behaviour)" if motion else "")
             + ". Each cell: success with its Wilson 95 % interval; then collision / wall / timeout, "
             "in %.", ""]
    lines += [f"- `{b}`: {SUMMARIES.get(b, 'a plugin behaviour')}" for b in names]
    lines += ["", "| method | " + " | ".join(f"{b}" for b in names) + " |",
              "|---|" + "---|" * len(names)]
    for label in order:
        cells = []
        for b in names:
            mine = [r for r in runs[b] if r["method"] == label and int(r["seed"]) in seeds]
            cells.append(_cell(mine))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines += ["", "More seeds: `ovruf trials --opponent-behavior NAME --methods ruf,fruf,ovruf,apf,uvf,orca "
              "--trials 100` (or `ovruf reproduce --reactive-trials 100`).", ""]
    return "\n".join(lines)
