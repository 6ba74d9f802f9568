"""The perception section of `ovruf reproduce`'s summary: Table 1 again through a camera's eyes.

Every method of the main run ran again on the same seeds and scenes under a perception (by default
`realistic`: a 60 Hz camera, 45 ms late, with noise, missed detections and lost commands), so each
method is paired with itself seed by seed:

- success under the perception against success under the main run's (the exact state): an exact
  McNemar test on the seeds only one of the two runs succeeded on, Holm-adjusted over the methods
  (the family: "which methods lose?");
- the paper's claims judged again on the perception's records, the printed and the tuned weights
  each a column, Holm-adjusted over a column's rows, as the claims of the exact state are
  (ovruf.paper.claims); the velocity-mechanism row says whether OV-RUF's velocity term survives.
"""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from dataclasses import dataclass

from ovruf.paper import claims
from ovruf.paper.claims import ALPHA, CONTRADICTED, SUPPORTED, Labels, adjusted, evaluate
from ovruf.study.stats import holm, sign_test, wilson
from ovruf.study.teams import by_trial
from ovruf.util.markdown import DASH, cell, p_value

ABLATION = next(i for i, (key, _) in enumerate(claims.CLAIMS) if key == "ablation")


@dataclass(frozen=True)
class Loss:
    """One method on the seeds both runs hold: its successes and collisions under the reference
    (the main run's perception) and under the perception, and the exact McNemar test of success.

    only_reference, only_seen: the seeds only the reference run, or only the perception's, succeeded
    on; p: the two-sided exact test of them (stats.sign_test)."""

    label: str
    seeds: int
    successes: tuple[int, int]  # (reference, perception)
    collisions: tuple[int, int]
    only_reference: int
    only_seen: int
    p: float

    def rate(self, which: int, outcome: str = "success") -> float:
        counts = self.successes if outcome == "success" else self.collisions
        return counts[which] / self.seeds


def _by_seed(records, label: str) -> dict[int, dict]:
    # a team's trial is one record of the seed (ovruf.study.teams), not one of its robots'
    return {int(r["seed"]): r for r in by_trial(records) if r["method"] == label}


def losses(reference: Sequence[dict], seen: Sequence[dict], order: Sequence[str]) -> list[Loss]:
    """A Loss per label of `order` that both runs hold, on the seeds both ran it on."""
    out = []
    for label in order:
        ref, per = _by_seed(reference, label), _by_seed(seen, label)
        seeds = sorted(set(ref) & set(per))
        if not seeds:
            continue
        won = [(ref[s]["outcome"] == "success", per[s]["outcome"] == "success") for s in seeds]
        hit = [(ref[s]["outcome"] == "collision", per[s]["outcome"] == "collision") for s in seeds]
        only_ref = sum(a and not b for a, b in won)
        only_seen = sum(b and not a for a, b in won)
        out.append(Loss(label, len(seeds), (sum(a for a, _ in won), sum(b for _, b in won)),
                        (sum(a for a, _ in hit), sum(b for _, b in hit)), only_ref, only_seen,
                        sign_test(only_ref, only_seen)))
    return out


def _rate_cell(k: int, n: int) -> str:
    lo, hi = wilson(k, n)
    return f"{100 * k / n:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]"


def _points(loss: Loss, outcome: str = "success") -> float:
    return 100 * (loss.rate(1, outcome) - loss.rate(0, outcome))


def _count(n: int, word: str) -> str:
    return f"{n} {word}" + ("" if n == 1 else "s")


def loss_sentence(loss: Loss, adjusted_p: float, reference: str, perception: str) -> str:
    """What the method loses under the perception, in one sentence from the measured numbers."""
    d = round(_points(loss))
    change = (f"loses {_count(-d, 'point')} of success" if d < 0
              else f"gains {_count(d, 'point')} of success" if d > 0 else "keeps its success rate")
    if adjusted_p < ALPHA:
        judged = "a change beyond chance"
    elif loss.p < ALPHA:
        judged = "significant alone, not once adjusted over the methods"
    elif loss.only_reference or loss.only_seen:
        judged = "within chance"
    else:
        judged = "no seed changed its outcome"
    collided = [100 * loss.rate(i, "collision") for i in (0, 1)]
    return (f"`{loss.label}` {change} ({100 * loss.rate(0):.0f} % under {reference}, "
            f"{100 * loss.rate(1):.0f} % under {perception}; {_count(loss.only_reference, 'seed')} "
            f"succeeded only under {reference}, {loss.only_seen} only under {perception}; p = "
            f"{p_value(loss.p)}, {p_value(adjusted_p)} after Holm: {judged}); it collides on "
            f"{collided[1]:.0f} % of the seeds against {collided[0]:.0f} %.")


def losses_table(rows: Sequence[Loss], adjusted_ps: Sequence[float], reference: str,
                 perception: str) -> list[str]:
    lines = [f"| method | success, {reference} | success, {perception} | change (points) | only {reference} "
             f"/ only {perception} succeeded | p | p (Holm) | collision, {reference} | "
             f"collision, {perception} |", "|---|---|---|---|---|---|---|---|---|"]
    for loss, adj in zip(rows, adjusted_ps, strict=True):
        lines.append(
            f"| {cell(loss.label)} | {_rate_cell(loss.successes[0], loss.seeds)} | "
            f"{_rate_cell(loss.successes[1], loss.seeds)} | {_points(loss):+.0f} | "
            f"{loss.only_reference} / {loss.only_seen} | {p_value(loss.p)} | {p_value(adj)} | "
            f"{_rate_cell(loss.collisions[0], loss.seeds)} | {_rate_cell(loss.collisions[1], loss.seeds)} |")
    return lines


def _mean(values) -> float | None:
    values = [v for v in values if v is not None]
    return statistics.fmean(values) if values else None


def sensing_line(seen: Sequence[dict]) -> str:
    """How far off the methods' view was, from the records' estimation errors ("" if they hold none)."""
    pos = _mean(r.get("opp_pos_error_mean") for r in seen)
    if pos is None:
        return ""
    vel = _mean(r.get("opp_vel_error_mean") for r in seen)
    vel95 = _mean(r.get("opp_vel_error_p95") for r in seen)
    robot = _mean(r.get("robot_pos_error_mean") for r in seen)
    text = (f"What the methods saw, over every trial: the opponents' positions {1000 * pos:.1f} mm off on "
            "average")
    if vel is not None:
        text += f", their velocities {vel:.3f} m/s (95th percentile {vel95:.3f} m/s on average)"
    if robot is not None:
        text += f", the robot's own position {1000 * robot:.1f} mm"
    detections = [(r["missed_detections"], r["frames"] * (1 + r.get("n_opponents", 0))) for r in seen
                  if r.get("missed_detections") is not None and r.get("frames")]
    lost = [(r["lost_commands"], r["steps"]) for r in seen
            if r.get("lost_commands") is not None and r.get("steps")]
    if detections:
        text += (f"; {100 * sum(a for a, _ in detections) / sum(b for _, b in detections):.1f} % of the "
                 "detections were missing")
    if lost:
        text += f", {100 * sum(a for a, _ in lost) / sum(b for _, b in lost):.1f} % of the commands lost"
    return text + "."


def _success(records, label: str) -> str:
    mine = _by_seed(records, label)
    if not mine:
        return DASH
    return f"{100 * sum(r['outcome'] == 'success' for r in mine.values()) / len(mine):.0f} %"


def survival_sentence(seen: Sequence[dict], reference: Sequence[dict], tuned: Labels, perception: str,
                      reference_label: str) -> str:
    """Whether the tuned OV-RUF's velocity term survives: the velocity-mechanism row of the tuned
    column under the perception (Holm over the column, as the claims), beside the same row under
    the reference."""
    seen_rows, ref_rows = evaluate(seen, tuned), evaluate(reference, tuned)
    row, ref = seen_rows[ABLATION], ref_rows[ABLATION]
    if row.missing is not None:
        return f"The velocity term could not be judged under {perception}: {row.missing}."
    p_adj, word = adjusted(seen_rows)[ABLATION]
    ref_adj, ref_word = adjusted(ref_rows)[ABLATION]
    c = row.comparisons[0]
    r = ref.comparisons[0] if ref.missing is None else None
    said = {SUPPORTED: "survives the camera", CONTRADICTED: "turns against it under the camera"}.get(
        word, "is not shown to survive the camera")
    return (f"**The tuned OV-RUF's velocity term {said}**: under {perception} `{tuned.ovruf}` succeeds on "
            f"{_success(seen, tuned.ovruf)} of the seeds, blind to interference on "
            f"{_success(seen, tuned.blind)} ({c.favour} seeds only with the term, {c.against} only blind; "
            f"p = {p_value(c.p)}, {p_value(p_adj)} after Holm over the column): **{word}**. Under "
            f"{reference_label} the same row reads {_success(reference, tuned.ovruf)} against "
            f"{_success(reference, tuned.blind)}" + (
                "" if ref.missing else f" ({r.favour} only with the term, {r.against} only blind; p = "
                f"{p_value(r.p)}, {p_value(ref_adj)} after Holm)") + f": {ref_word}." + (
                " The two verdicts differ on nearly the same counts: the camera changes little for the "
                "term, and the verdicts fall on either side of alpha." if r is not None and word != ref_word
                and abs(c.favour - r.favour) + abs(c.against - r.against) <= 4 else ""))


def _motion(records) -> str:
    motions = sorted({str(r["opponent_motion"]) for r in records if r.get("opponent_motion")})
    return f" ({', '.join(motions)} opponents)" if motions else ""


def perception_markdown(reference: Sequence[dict], seen: Sequence[dict], order: Sequence[str],
                        printed: Labels, tuned: Labels, perception, reference_label: str = "none",
                        where: str = "") -> str:
    """The section: the sensing it ran under, each method's loss (table, then a sentence a method),
    the claims judged again on `seen` (the printed and tuned columns), and whether the tuned
    velocity term survives. reference: the main run's records (under `reference_label`); seen:
    the same methods and seeds under `perception` (ovruf.perception.registry.Perception); where:
    the directory of its records, as the summary names it."""
    name = str(perception.label)
    rows = losses(reference, seen, order)
    ps = holm([r.p for r in rows])
    n = sorted({r.seeds for r in rows})
    params = ", ".join(f"{k} = {v}" for k, v in perception.params_dict().items())
    lines = ["", f"## Under a camera's eyes (`{name}` perception)", "",
             f"Every method again on the same {', '.join(map(str, n)) or 0} seeds and scenes{_motion(seen)}, "
             "but seeing the "
             f"world through `{name}` ({params or 'no parameters'}; docs/protocol.md, \"Perception\")"
             + (f", records in `{where}`" if where else "")
             + f", against the main run's `{reference_label}`. "
             "Each method is paired with itself seed by seed: an exact McNemar test on the seeds only one "
             "of the two runs succeeded on, Holm-adjusted over the methods. Outcomes are judged on the "
             "truth, as always; only what the methods see, and the commands that reach the robot, change."]
    sensing = sensing_line(seen)
    if sensing:
        lines += ["", sensing]
    lines += [""] + losses_table(rows, ps, reference_label, name) + [""]
    lines += [f"- {loss_sentence(r, p, reference_label, name)}" for r, p in zip(rows, ps, strict=True)]
    lines += ["", f"### The paper's claims under `{name}`", "",
              "The same rule as above (Holm over the six rows of a column), on the perception's records. "
              "The velocity-mechanism row puts OV-RUF against itself blind to interference, both seeing "
              "the same frames.", ""]
    lines += claims.claims_table([("printed", evaluate(seen, printed)), ("tuned", evaluate(seen, tuned))])
    lines += ["", survival_sentence(seen, reference, tuned, name, reference_label)]
    return "\n".join(lines) + "\n"
