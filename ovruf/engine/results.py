"""What a run gives back: its records, and the summaries the reports compute from them."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ovruf.study.aggregates import aggregate, paired_tests


@dataclass
class Results:
    """The records of a run and what the reports compute from them. records: those of trials.jsonl
    (docs/files.md); with `out`, all of the directory's, a resumed run's earlier ones included."""

    records: list[dict]
    order: list[str] = field(default_factory=list)  # method labels, as the run gave them
    out: Path | None = None  # where the files are, when the run wrote any

    def _ordered(self) -> list[dict]:
        rank = {label: i for i, label in enumerate(self.order)}
        return sorted(self.records, key=lambda r: rank.get(r["method"], len(rank)))

    def summary(self) -> list[dict]:
        """One row per method, in the run's order: the columns of summary.csv (docs/files.md)."""

        return aggregate(self._ordered())

    def paired_tests(self) -> list[dict]:
        """For every two methods: the seeds both ran (pairs), those only a or only b succeeded on,
        and the exact McNemar p-value."""

        return paired_tests(self._ordered())  # the module's function, not this method

    def __repr__(self) -> str:
        rows = ", ".join(f"{r['method']} {r['successes']}/{r['trials']}" for r in self.summary())
        return f"Results({len(self.records)} trials: {rows or 'none'})"
