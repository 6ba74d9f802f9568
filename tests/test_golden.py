"""Golden records and logs: the six built-in methods on 32 protocol seeds, bit for bit.

tests/golden/protocol.json.gz was written by the engine as it was before the Task seam (the commit that
added this file), so any refactor of the engine, the default task or the method registry must give
the same records and the same log arrays. Every measured field is compared as its exact JSON repr
(float repr round-trips), every log array by a SHA-256 of its dtype, shape and bytes, and the log's
meta by its fields (its scene by a SHA-256 of its JSON). Fields and meta keys the golden file lacks
(added later) are not compared; nor is anything that names a file of this checkout (the log path,
the robot path).

    python tests/test_golden.py --write     # regenerate (only for a deliberate change of results)
"""

from __future__ import annotations

import gzip
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
GOLDEN = HERE / "golden" / "protocol.json.gz"
METHODS = ("ruf", "fruf", "ovruf", "apf", "uvf", "orca")
SEEDS = range(32)
# what names a file of this checkout, not a result
UNCOMPARED = {"log", "robot"}


def _digest(a: np.ndarray) -> str:
    a = np.ascontiguousarray(a)
    h = hashlib.sha256(f"{a.dtype.str}{a.shape}".encode())
    h.update(a.tobytes())
    return h.hexdigest()


def _trial(record: dict) -> dict:
    """One trial's golden entry: its record's fields, each log array's digest, the log's meta."""
    log = np.load(record["log"])
    meta = json.loads(str(log["meta"]))
    return {
        "record": {k: v for k, v in record.items() if k not in UNCOMPARED},
        "arrays": {k: _digest(log[k]) for k in sorted(log.files) if k != "meta"},
        # the scene is the seed's protocol scene, long and the same for the six methods: its digest
        "meta": {k: _digest_json(v) if k == "scenario" else v for k, v in meta.items()
                 if k not in UNCOMPARED},
    }


def _digest_json(x) -> str:
    return hashlib.sha256(_line(x).encode()).hexdigest()


def run_golden(log_dir: Path) -> list[dict]:
    from ovruf.engine import TrialSpec, run_trials
    from ovruf.navigation import parse_method

    specs = [TrialSpec(parse_method(m), seed) for seed in SEEDS for m in METHODS]
    return [_trial(r) for r in run_trials(specs, log_dir=log_dir)]


def _line(x) -> str:
    return json.dumps(x, sort_keys=True, allow_nan=True)


def test_the_built_in_methods_give_the_golden_records_and_logs(tmp_path):
    golden = json.loads(gzip.decompress(GOLDEN.read_bytes()))
    assert golden["methods"] == list(METHODS) and golden["seeds"] == list(SEEDS)
    trials = run_golden(tmp_path)
    assert len(trials) == len(golden["trials"]) == len(METHODS) * len(SEEDS)
    for mine, theirs in zip(trials, golden["trials"], strict=True):
        where = f"{theirs['record']['method']} seed {theirs['record']['seed']}"
        for part in ("record", "arrays", "meta"):
            for key, value in theirs[part].items():
                assert key in mine[part], f"{where}: {part} lost {key}"
                assert _line(mine[part][key]) == _line(value), f"{where}: {part} {key}"
    # not vacuous: the golden trials differ from each other and end in more than one way
    outcomes = {t["record"]["outcome"] for t in golden["trials"]}
    assert {"success", "collision"} <= outcomes
    for m in METHODS:
        paths = {t["arrays"]["robot_pose"] for t in golden["trials"] if t["record"]["name"] == m}
        assert len(paths) == len(SEEDS), m


def _write() -> None:
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        trials = run_golden(Path(tmp))
    GOLDEN.parent.mkdir(exist_ok=True)
    # one trial a line: a changed trial is a one-line diff
    body = ",\n".join(_line(t) for t in trials)
    text = (f'{{"methods": {_line(list(METHODS))}, "seeds": {_line(list(SEEDS))}, '
            f'"trials": [\n{body}\n]}}\n')
    GOLDEN.write_bytes(gzip.compress(text.encode(), mtime=0))  # the same bytes for the same trials
    print(GOLDEN, len(trials), "trials")


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit(__doc__)
    _write()
