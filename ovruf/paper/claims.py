"""The paper's claims, each put to a paired test on the trials of a run (`ovruf reproduce`'s summary).

Every claim compares OV-RUF with its two baselines (or with itself blind to interference) on the seeds
both ran, so that each comparison is paired:

- success and collision: exact McNemar tests (the seeds only one of the two succeeded, or collided, on);
- path length and time to goal: exact sign tests over the seeds both reached the target on (which of
  the two was shorter, or faster; ties left out);
- the share of time in cases 2 and 4: an exact sign test of each trial's share against the paper's
  33 % (how many trials spent more, how many less): a test of the typical trial, as the paper's
  figure is one typical run.

A row's p-value is the largest of its comparisons' when all of them point the paper's way (each must
hold for the claim to hold), else the smallest of those that point the other way, times their number.
Holm's adjustment runs over the rows of one column. Verdict at alpha = 0.05: supported (adjusted
p < alpha, the paper's way), contradicted (adjusted p < alpha, the other way), not supported (neither).
The share row claims a figure, not a difference: it is contradicted when its test rejects 33 % and
supported when it does not.
"""

from __future__ import annotations

import statistics
from dataclasses import dataclass

import mujoco

from ovruf import __version__
from ovruf.paper.tables import PAPER_CASES, PAPER_TABLE1
from ovruf.study.stats import holm, sign_test, wilson
from ovruf.study.teams import by_trial
from ovruf.util.markdown import DASH, number, p_value

ALPHA = 0.05
INTERFERING_CASES = (2, 4)  # the cases that use the obstacle's velocity
PAPER_SHARE = round(sum(PAPER_CASES[c - 1] for c in INTERFERING_CASES), 10)
SUPPORTED, NOT_SUPPORTED, CONTRADICTED = "supported", "not supported", "contradicted"


@dataclass(frozen=True)
class Comparison:
    """One paired test: how many pairs went the claim's way and how many the other, and its p."""

    what: str  # e.g. "OV-RUF vs FRUF"
    favour: int
    against: int
    p: float
    pairs: int  # the pairs the test counted from (shared seeds, or shared successes)
    counts: tuple[str, str] = ("", "")  # what favour and against count, e.g. ("only OV-RUF succeeded", ...)


@dataclass(frozen=True)
class Row:
    claim: str
    paper: str
    ours: str  # our figures, in the paper's order
    comparisons: tuple[Comparison, ...]
    figure: bool = False  # a claimed figure (the share), not a claimed difference
    missing: str | None = None  # why the row could not be computed

    @property
    def against(self) -> bool:
        """Does any comparison point the other way?"""
        return any(c.against > c.favour for c in self.comparisons)

    @property
    def p(self) -> float:
        if self.missing is not None:
            return 1.0
        if self.figure or not self.against:
            return max(c.p for c in self.comparisons)
        other = [c.p for c in self.comparisons if c.against > c.favour]
        return min(1.0, len(other) * min(other))


def verdict(row: Row, adjusted: float) -> str:
    if row.missing is not None:
        return NOT_SUPPORTED
    if row.figure:
        return CONTRADICTED if adjusted < ALPHA else SUPPORTED
    if adjusted >= ALPHA:
        return NOT_SUPPORTED
    return CONTRADICTED if row.against else SUPPORTED


@dataclass(frozen=True)
class Labels:
    """The labels of the four methods a column compares."""

    ovruf: str
    blind: str  # the same OV-RUF with interference_min_speed = inf
    fruf: str = "fruf"
    ruf: str = "ruf"


def _by_seed(records) -> dict[str, dict[int, dict]]:
    # a team's trial is one record of the seed (ovruf.study.teams), not one of its robots'
    out: dict[str, dict[int, dict]] = {}
    for r in by_trial(records):
        out.setdefault(r["method"], {})[int(r["seed"])] = r
    return out


_VERB = {"success": "succeeded", "collision": "collided"}


def _outcome(a: dict, b: dict, names: tuple[str, str], outcome: str, fewer: bool) -> Comparison:
    """McNemar on one outcome: favour = seeds where a has it and b not (or the reverse if fewer)."""
    seeds = sorted(set(a) & set(b))
    a_only = sum(1 for s in seeds if a[s]["outcome"] == outcome and b[s]["outcome"] != outcome)
    b_only = sum(1 for s in seeds if b[s]["outcome"] == outcome and a[s]["outcome"] != outcome)
    counts = (f"only {names[0]} {_VERB[outcome]}", f"only {names[1]} {_VERB[outcome]}")
    favour, against = (b_only, a_only) if fewer else (a_only, b_only)
    if fewer:
        counts = counts[::-1]
    return Comparison(f"{names[0]} vs {names[1]}", favour, against, sign_test(favour, against), len(seeds),
                      counts)


def _smaller(a: dict, b: dict, names: tuple[str, str], key: str, word: str) -> Comparison:
    """Sign test of a's `key` below b's, over the seeds both succeeded on."""
    seeds = [s for s in sorted(set(a) & set(b))
             if a[s]["outcome"] == "success" and b[s]["outcome"] == "success"
             and a[s].get(key) is not None and b[s].get(key) is not None]
    favour = sum(1 for s in seeds if a[s][key] < b[s][key])
    against = sum(1 for s in seeds if a[s][key] > b[s][key])
    return Comparison(f"{names[0]} vs {names[1]}", favour, against, sign_test(favour, against), len(seeds),
                      (f"{names[0]} {word}", f"{names[1]} {word}"))


def _rate(recs: dict, outcome: str) -> float:
    return sum(1 for r in recs.values() if r["outcome"] == outcome) / len(recs)


def _mean(recs: dict, key: str) -> float | None:
    values = [r[key] for r in recs.values() if r["outcome"] == "success" and r.get(key) is not None]
    return statistics.fmean(values) if values else None


def interfering_share(record: dict) -> float | None:
    shares = record.get("case_shares")
    if not shares or len(shares) < max(INTERFERING_CASES):
        return None
    return sum(shares[c - 1] for c in INTERFERING_CASES)


def _pooled_share(recs: dict) -> float | None:
    """Over every control step of every trial, as the Table 2 of the report pools them."""
    weighted = [(interfering_share(r), r.get("steps") or 0) for r in recs.values()]
    weighted = [(s, n) for s, n in weighted if s is not None]
    total = sum(n for _, n in weighted)
    return sum(s * n for s, n in weighted) / total if total else None


def _trio(values, unit: str, digits: int) -> str:
    return " / ".join(number(v, digits) for v in values) + f" {unit}"


def _paper() -> dict[str, str]:
    ov, fr, ru = PAPER_TABLE1["ovruf"], PAPER_TABLE1["fruf"], PAPER_TABLE1["ruf"]
    return {
        "success": _trio((100 * ov[0], 100 * fr[0], 100 * ru[0]), "%", 0),
        "collision": _trio((100 * ov[3], 100 * ru[3], 100 * fr[3]), "%", 0),
        "path": _trio((ov[1], ru[1], fr[1]), "m", 2),
        "time": _trio((ov[2], ru[2], fr[2]), "s", 2),
        "share": " + ".join(f"{100 * PAPER_CASES[c - 1]:.0f}" for c in INTERFERING_CASES)
        + f" = {100 * PAPER_SHARE:.0f} %",
        "ablation": "stated, not tested",
    }


CLAIMS = (
    ("success", "Success: OV-RUF > FRUF > RUF"),
    ("collision", "Collision rate lowest (OV-RUF / RUF / FRUF)"),
    ("path", "Path length shortest (OV-RUF / RUF / FRUF)"),
    ("time", "Completion time fastest (OV-RUF / RUF / FRUF)"),
    ("share", f"Cases {' and '.join(map(str, INTERFERING_CASES))} active about "
              f"{100 * PAPER_SHARE:.0f} % of the time"),
    ("ablation", "The velocity mechanism is essential (OV-RUF / blind to interference)"),
)


def evaluate(records, labels: Labels) -> list[Row]:
    """The claims' rows for one column: OV-RUF under labels.ovruf, on the records given."""
    by = _by_seed(records)
    paper = _paper()
    rows = []
    needs = {"success": (labels.ovruf, labels.fruf, labels.ruf), "ablation": (labels.ovruf, labels.blind),
             "share": (labels.ovruf,)}
    for key, claim in CLAIMS:
        missing = [label for label in needs.get(key, (labels.ovruf, labels.ruf, labels.fruf))
                   if not by.get(label)]
        if missing:
            rows.append(Row(claim, paper[key], "not run", (), key == "share",
                            f"no trials of {', '.join(missing)}"))
            continue
        ov = by[labels.ovruf]
        if key == "success":
            fr, ru = by[labels.fruf], by[labels.ruf]
            ours = _trio((100 * _rate(ov, "success"), 100 * _rate(fr, "success"), 100 * _rate(ru, "success")),
                         "%", 0)
            comps = (_outcome(ov, fr, ("OV-RUF", "FRUF"), "success", fewer=False),
                     _outcome(fr, ru, ("FRUF", "RUF"), "success", fewer=False))
        elif key == "collision":
            ru, fr = by[labels.ruf], by[labels.fruf]
            ours = _trio([100 * _rate(x, "collision") for x in (ov, ru, fr)], "%", 0)
            comps = (_outcome(ov, ru, ("OV-RUF", "RUF"), "collision", fewer=True),
                     _outcome(ov, fr, ("OV-RUF", "FRUF"), "collision", fewer=True))
        elif key in ("path", "time"):
            field = "path_length" if key == "path" else "time_to_goal"
            ru, fr = by[labels.ruf], by[labels.fruf]
            ours = _trio([_mean(x, field) for x in (ov, ru, fr)], "m" if key == "path" else "s", 2)
            word = "shorter" if key == "path" else "faster"
            comps = (_smaller(ov, ru, ("OV-RUF", "RUF"), field, word),
                     _smaller(ov, fr, ("OV-RUF", "FRUF"), field, word))
        elif key == "share":
            shares = [s for s in (interfering_share(r) for r in ov.values()) if s is not None]
            if not shares:
                rows.append(Row(claim, paper[key], "no cases", (), True, "OV-RUF's records hold no cases"))
                continue
            above = sum(1 for s in shares if s > PAPER_SHARE)
            below = sum(1 for s in shares if s < PAPER_SHARE)
            pooled = _pooled_share(ov)
            ours = (f"{100 * pooled:.1f} %" if pooled is not None else DASH) + \
                f" (median trial {100 * statistics.median(shares):.1f} %)"
            figure = f"{100 * PAPER_SHARE:.0f} %"
            comps = (Comparison(f"OV-RUF's trials against {figure}", above, below, sign_test(above, below),
                                len(shares), (f"above {figure}", f"below {figure}")),)
        else:
            bl = by[labels.blind]
            ours = _trio((100 * _rate(ov, "success"), 100 * _rate(bl, "success")), "% success", 0)
            comps = (_outcome(ov, bl, ("OV-RUF", "blind"), "success", fewer=False),)
        rows.append(Row(claim, paper[key], ours, comps, key == "share"))
    return rows


def adjusted(rows: list[Row]) -> list[tuple[float, str]]:
    """(Holm-adjusted p, verdict) for each row, the family being the column's rows."""
    ps = holm([r.p for r in rows])
    return [(p, verdict(r, p)) for r, p in zip(rows, ps, strict=True)]


def claims_table(columns: list[tuple[str, list[Row]]]) -> list[str]:
    """One Markdown table: the claim, the paper's figure, and per column our figures, the row's p
    (Holm-adjusted) and the verdict."""
    judged = [(title, rows, adjusted(rows)) for title, rows in columns]
    head = ["claim", "paper"]
    for title, _, _ in judged:
        head += [f"ours, {title}", "p (Holm)", "verdict"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for i, (_, claim) in enumerate(CLAIMS):
        cells = [claim, judged[0][1][i].paper]
        for _, rows, verdicts in judged:
            row, (p, word) = rows[i], verdicts[i]
            cells += [row.ours, DASH if row.missing else f"{p_value(row.p)} ({p_value(p)})", f"**{word}**"]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def comparisons_table(columns: list[tuple[str, list[Row]]]) -> list[str]:
    """Every comparison behind the verdicts, with its counts."""
    lines = ["| column | claim | comparison | pairs | counts | p |", "|---|---|---|---|---|---|"]
    for title, rows in columns:
        for row in rows:
            for c in row.comparisons:
                lines.append(f"| {title} | {row.claim} | {c.what} | {c.pairs} | {c.favour} {c.counts[0]}, "
                             f"{c.against} {c.counts[1]} | {p_value(c.p)} |")
    return lines


def verdicts(rows: list[Row]) -> list[str]:
    return [word for _, word in adjusted(rows)]


# ------------------------------------------------------------------------------- the whole section


_RULE = (
    "Each row compares OV-RUF with its baselines (or with itself blind to interference) on the seeds "
    "both ran: exact McNemar tests for success and collision, exact sign tests over the seeds both "
    "reached the target on for path length and time, and for the share of time in cases 2 and 4 an "
    "exact sign test of each trial's share against the paper's figure. A row's p is the largest of its "
    "comparisons' when all point the paper's way (each must hold), else the smallest of those that point "
    "the other way times their number; in brackets, Holm-adjusted over the rows of the column. At "
    f"alpha = {ALPHA}: **supported** (adjusted p below alpha, the paper's way), **contradicted** (below "
    "alpha, the other way), **not supported** (neither). The share row claims a figure: contradicted "
    "when its test rejects the figure, else supported."
)


def _success_by_motion(runs: dict, order) -> list[str]:
    lines = ["| method | " + " | ".join(f"success, {m} opponents" for m in runs) + " |",
             "|---|" + "---|" * len(runs)]
    ran = [label for label in order if all(any(r["method"] == label for r in recs) for recs in runs.values())]
    for label in ran:
        cells = []
        for recs in runs.values():
            mine = [r for r in recs if r["method"] == label]
            k = sum(r["outcome"] == "success" for r in mine)
            lo, hi = wilson(k, len(mine))
            cells.append(f"{100 * k / len(mine):.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return lines


def _study(tuned, seeds: range, robot, source: str) -> list[str]:
    doc = tuned.document
    training, held = doc["training"], doc["holdout"]
    grid = doc["study"].get("grid") or doc["study"].get("random") or {}
    lines = ["", "### The tuned weights", "",
             f"From {source} (`ovruf reproduce --retune` derives it again): a "
             f"{training.get('mode', 'grid')} search over {', '.join(_flat(grid))} "
             f"({training.get('configurations', '?')} configurations) of `{tuned.method}` on seeds "
             f"{tuned.training_seeds.start}..{tuned.training_seeds.stop - 1}, {tuned.opponent_motion} "
             f"opponents, robot `{tuned.robot}`, chose `{tuned.label}`."]
    ranked = training.get("rows") or []
    if ranked:
        tied = [r for r in ranked[1:] if r.get("successes") == ranked[0].get("successes")]
        if tied:
            lines[-1] += (f" {len(tied)} other configuration{'s' if len(tied) > 1 else ''} ("
                          + ", ".join(f"`{r['label']}`" for r in tied) + ") succeeded as often there; the "
                          "search's order then takes the better Wilson bound and the shorter mean time.")
    overlap = set(seeds) & set(tuned.training_seeds)
    if overlap:
        lines.append(f"**This run's seeds are not all held out**: {len(overlap)} of them trained the "
                     "weights, so the tuned column overrates them.")
    else:
        lines.append(f"This run's seeds ({seeds.start}..{seeds.stop - 1}) are not among them: the tuned "
                     "column is held out.")
    rows = {r["label"]: r for r in held.get("rows", [])}
    chosen = rows.get(tuned.label)
    if chosen:
        lo, hi = wilson(chosen["successes"], chosen["trials"])
        tests = [t for t in held.get("tests", []) if t["a"] == tuned.label]
        parts = [f"{t['b']} {100 * rows[t['b']]['success_rate']:.0f} % (p = {p_value(t['p'])})"
                 for t in tests if t["b"] in rows]
        lines += ["", f"On the study's own held-out seeds {tuned.holdout_seeds.start}.."
                  f"{tuned.holdout_seeds.stop - 1} it succeeded on {100 * chosen['success_rate']:.1f} % "
                  f"[{100 * lo:.0f}, {100 * hi:.0f}] of {chosen['trials']}; beside it "
                  + "; ".join(parts) + " (exact McNemar, unadjusted)."]
        if len(seeds) < chosen["trials"]:
            lines.append(f"The tuned column above rests on this run's {len(seeds)} seeds, the study's on "
                         f"{chosen['trials']}: a difference the study shows may fall short of significance "
                         "here.")
    prov = doc["provenance"]
    lines += ["", f"Computed with ovruf {prov.get('ovruf_version')} and MuJoCo "
              f"{prov.get('mujoco_version')} at code commit `{prov.get('git_commit')}`."]
    if prov.get("ovruf_version") != __version__ or prov.get("mujoco_version") != mujoco.__version__:
        lines.append(f"This run uses ovruf {__version__} and MuJoCo {mujoco.__version__}: derive the weights "
                     "again (`--retune`) to be sure they still hold.")
    if (robot or "default") != tuned.robot:
        lines.append(f"The weights were tuned on the robot `{tuned.robot}`, not this run's "
                     f"`{robot}`: `--retune` tunes them on this one.")
    return lines


def _flat(table: dict, prefix: str = "") -> list[str]:
    out = []
    for key, value in table.items():
        if isinstance(value, dict) and not any(k in value for k in ("low", "high")):
            out += _flat(value, f"{prefix}{key}.")
        elif key not in ("n_samples", "seed"):
            out.append(f"{prefix}{key}")
    return out


def claims_markdown(runs: dict, printed: Labels, tuned_labels: Labels, tuned, seeds: range,
                    robot=None, order=(), source: str = "the committed study") -> str:
    """The claims section of `ovruf reproduce`'s summary.md: one table per opponent motion (runs:
    motion -> that run's records), the comparisons behind it, which verdicts change with the motion,
    and where the tuned weights came from."""
    lines = ["", "## The paper's claims", "",
             "Columns: the paper's figure; ours with the printed weights (3, 2, 3, 1); ours with the tuned "
             f"weights `{tuned_labels.ovruf}`, on the same seeds, which the search that chose them never "
             "ran (below). OV-RUF first, then the methods the claim names, in the order given.", "",
             _RULE]
    columns_by_motion = {}
    for motion, records in runs.items():
        columns = [("printed", evaluate(records, printed)), ("tuned", evaluate(records, tuned_labels))]
        columns_by_motion[motion] = columns
        lines += ["", f"### {motion.capitalize()} opponents", ""] + claims_table(columns)
    if len(runs) > 1:
        changed = []
        motions = list(columns_by_motion)
        for c, title in enumerate(("printed", "tuned")):
            words = {m: verdicts(columns_by_motion[m][c][1]) for m in motions}
            for i, (_, claim) in enumerate(CLAIMS):
                seen = {m: words[m][i] for m in motions}
                if len(set(seen.values())) > 1:
                    changed.append(f"{claim} ({title}: " + ", ".join(f"{w} with {m}" for m, w in seen.items())
                                   + ")")
        lines += ["", "Verdicts that depend on the opponents' intent: "
                  + ("; ".join(changed) if changed else "none; every verdict is the same for both motions")
                  + ".", ""] + _success_by_motion(runs, order)
    lines += ["", "### The comparisons behind the verdicts", ""]
    for motion, columns in columns_by_motion.items():
        lines += [f"{motion.capitalize()} opponents:", ""] + comparisons_table(columns) + [""]
    lines += _study(tuned, seeds, robot, source)
    return "\n".join(lines) + "\n"
