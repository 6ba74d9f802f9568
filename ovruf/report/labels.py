"""Words on the plots: labels wrapped at their own break points, and the scenes and seeds a plot names.

A method's label is often one long word to textwrap ("ovruf:weights=0.5/0.5/1/1,interference_min_speed=inf"):
it has no space to break at, so a title or tick label made of it was cut at the figure's or the
panel's edge. wrap_label breaks after the characters that separate a spec's parts (, : ; / =) as
well as at spaces, and keeps every character but the spaces it breaks at.
"""

from __future__ import annotations

import re
import textwrap
from collections.abc import Iterable, Sequence

from ovruf.scenes.draw import scene_caption

# Where a label may break, coarsest first: between a spec's parameters, after a name or a key, inside a
# value (weights=0.5/0.5/1/1), inside a parameter's name (interference_ / min_ / speed)
TIERS = (",;", ",;:=", ",;:=/", ",;:=/_")
BREAK_AFTER = TIERS[2]  # every separator of a spec
FINER = TIERS[3]  # and underscores


def _wrapper(width: int, break_words: bool, at: str) -> textwrap.TextWrapper:
    wrapper = textwrap.TextWrapper(width=max(int(width), 1), break_long_words=break_words,
                                   break_on_hyphens=False)
    # A chunk is a run of spaces, or text up to and including a run of `at` characters, or text
    # without them: lines end at spaces or just after a separator (chunks are joined with nothing
    # between them, so a line break inside a label adds no character)
    sep = re.escape(at)
    wrapper.wordsep_simple_re = re.compile(rf"(\s+|[^\s{sep}]*[{sep}]+|[^\s{sep}]+)")
    return wrapper


def wrap_label(text: str, width: int, break_words: bool = False, at: str = BREAK_AFTER) -> str:
    """`text` on lines of at most `width` characters where its break points allow: spaces (a run of
    them becomes one space, or a line break) and just after any character of `at` (FINER adds
    underscores). break_words: a chunk longer than `width` is split too, else it stands alone on a
    longer line."""
    words = " ".join(str(text).split())
    return "\n".join(_wrapper(width, break_words, at).wrap(words)) or words


def seed_list(seeds: Iterable[int]) -> str:
    """Seeds in words, runs of three or more as ranges: "0..99", "0, 5, 17", "0..4, 9"."""
    seeds = sorted(set(int(s) for s in seeds))
    parts, i = [], 0
    while i < len(seeds):
        j = i
        while j + 1 < len(seeds) and seeds[j + 1] == seeds[j] + 1:
            j += 1
        if j - i >= 2:
            parts.append(f"{seeds[i]}..{seeds[j]}")
        else:
            parts.extend(str(s) for s in seeds[i:j + 1])
        i = j + 1
    return ", ".join(parts)


def _is_protocol(name) -> bool:
    return scene_caption(name).startswith("protocol seed ")


def _motion(record: dict) -> str:
    motion = record.get("opponent_motion")
    if motion:
        return str(motion)
    return "random" if str(record.get("scenario")).endswith(":random") else "aimed"


def run_caption(records: Sequence[dict], seeds: Iterable[int] | None = None) -> str:
    """The scenes and seeds of `records` (those of `seeds` alone, if given), their opponents and what
    the methods saw, in words for a plot's title: "protocol seeds 0..99 (3 scripted opponents, aimed
    motion)", "scene crossing, seed 0 (pursue opponents; seen through realistic)", or "seeds 0..9"
    for records that name no scene nor behaviour."""
    if seeds is not None:
        keep = {int(s) for s in seeds}
        records = [r for r in records if int(r["seed"]) in keep]
    shown = sorted({int(r["seed"]) for r in records})
    said = f"seed{'s' if len(shown) != 1 else ''} {seed_list(shown)}"
    names = {r.get("scenario") for r in records}
    fixed = sorted(str(n) for n in names if n is not None and not _is_protocol(n))
    behaviors = " and ".join(sorted({str(r["opponent_behavior"]) for r in records
                                     if r.get("opponent_behavior")}))
    if names and not fixed and None not in names:
        counts = " or ".join(map(str, sorted({r["n_opponents"] for r in records
                                             if isinstance(r.get("n_opponents"), int)})))
        motions = " and ".join(sorted({_motion(r) for r in records}))
        head = f"protocol {said}"
        noun = "opponent" if counts == "1" else "opponents"
        details = [" ".join(w for w in (counts, behaviors, noun) if w) + f", {motions} motion"]
    else:
        head = (f"scene{'s' if len(fixed) > 1 else ''} {', '.join(fixed)}, " if fixed else "") + said
        details = [f"{behaviors} opponents"] if behaviors else []
    seen = list(dict.fromkeys(str(r["perception"]) for r in records
                              if r.get("perception") not in (None, "none")))
    if seen:
        details.append(f"seen through {' and '.join(seen)}")
    return head + (f" ({'; '.join(details)})" if details else "")
