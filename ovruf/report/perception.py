"""What a run's summary says of its perception: what the methods saw, and how far it was from the truth.

Reads records only (trials.jsonl's perception fields, ovruf.perception.record). Records of `none`
carry no perception at all, and their summaries get nothing from here.
"""

from __future__ import annotations

import json
from collections.abc import Sequence

from ovruf.util.markdown import DASH, cell

# (record field, column heading, scale, digits): each a mean over the method's trials
ERRORS = (("opp_pos_error_mean", "opponent position error (mm), mean", 1000.0, 1),
          ("opp_pos_error_p95", "p95", 1000.0, 1),
          ("opp_vel_error_mean", "opponent velocity error (m/s), mean", 1.0, 3),
          ("opp_vel_error_p95", "p95", 1.0, 3),
          ("robot_pos_error_mean", "robot position error (mm)", 1000.0, 1))


def seen_through(records: Sequence[dict]) -> list[str]:
    """The perceptions other than none the records name, in the order they first appear."""
    return list(dict.fromkeys(str(r["perception"]) for r in records
                              if r.get("perception") not in (None, "none")))


def _mean(records: Sequence[dict], key: str, scale: float, digits: int) -> str:
    values = [r[key] for r in records if isinstance(r.get(key), int | float)]
    return f"{scale * sum(values) / len(values):.{digits}f}" if values else DASH


def _share(records: Sequence[dict], key: str, of) -> str:
    """A count's share of its opportunities over the records (of(record): its opportunities)."""
    mine = [r for r in records if isinstance(r.get(key), int) and of(r)]
    total = sum(of(r) for r in mine)
    return f"{100 * sum(r[key] for r in mine) / total:.1f} %" if total else DASH


def perception_markdown(records: Sequence[dict], order: Sequence[str]) -> str:
    """A section naming the perception the methods saw through and, per method (of `order`, then
    the others), the mean over its trials of each trial's estimation errors, and the shares of
    missed detections and lost commands; "" where every record saw the exact state."""
    labels = seen_through(records)
    if not labels:
        return ""
    lines = ["", "## Perception", ""]
    for label in labels:
        params = next(r.get("perception_params") for r in records if r.get("perception") == label)
        said = ", ".join(f"{k}={v if isinstance(v, str) else json.dumps(v)}"
                         for k, v in (params.items() if isinstance(params, dict) else ()))
        lines.append(f"The methods saw `{cell(label)}`" + (f" ({said})" if said else "") + ", not the exact "
                     "state (docs/protocol.md, \"Perception\"); outcomes are judged on the true state.")
    lines += ["", "Estimation errors |seen - true| over each trial's control steps (and opponents), "
              "averaged over the method's trials; missed detections are a share of the objects the "
              "arrived frames should have shown, lost commands a share of the control steps.", ""]
    several = len(labels) > 1
    lines += ["| method | " + ("perception | " if several else "") + "trials | "
              + "".join(f"{heading} | " for _, heading, _, _ in ERRORS)
              + "missed detections | lost commands |",
              "|---|" + ("---|" if several else "") + "---|" * (len(ERRORS) + 3)]
    methods = list(dict.fromkeys([*[m for m in order if any(r["method"] == m for r in records)],
                                  *(r["method"] for r in records)]))
    for method in methods:
        for label in labels:
            mine = [r for r in records if r["method"] == method and r.get("perception") == label]
            if not mine:
                continue
            errors = "".join(f"{_mean(mine, key, scale, digits)} | " for key, _, scale, digits in ERRORS)
            missed = _share(mine, "missed_detections",
                            lambda r: r.get("frames", 0) * (1 + r.get("n_opponents", 0)))
            lost = _share(mine, "lost_commands", lambda r: r.get("steps", 0))
            lines.append(f"| {cell(method)} | " + (f"{cell(label)} | " if several else "")
                         + f"{len(mine)} | {errors}{missed} | {lost} |")
    return "\n".join(lines) + "\n"
