"""examples/train_or_evaluate.py: policies through the env, written as a run that ovruf's report and
record reader take like any other, beside the built-ins on the same seeds."""

import importlib.util
from pathlib import Path

import pytest

from ovruf.engine.rundir import read_records
from ovruf.study.aggregates import paired_tests

REPO = Path(__file__).resolve().parent.parent
EXAMPLE = REPO / "examples" / "train_or_evaluate.py"


def _example():
    spec = importlib.util.spec_from_file_location("train_or_evaluate", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


# pursue: the same check under reacting opponents (7 s of CPU), in the slow part
@pytest.mark.parametrize("behavior", ["scripted", pytest.param("pursue", marks=pytest.mark.slow)])
def test_the_example_writes_a_run_the_reports_read_and_its_ovruf_is_ovruf_trials(tmp_path, behavior):
    out = tmp_path / "eval"
    argv = ["--seeds", "3", "--baselines", "ovruf", "--out", str(out), "--opponent-behavior", behavior]
    assert _example().main(argv) == 0
    records = read_records(out / "trials.jsonl", repair=False)  # checked field by field
    assert {r["opponent_behavior"] for r in records} == {behavior}
    by = {(r["method"], r["seed"]): r for r in records}
    assert sorted(by) == sorted((m, s) for m in ("random", "ovruf-env", "ovruf") for s in range(3))
    for seed in range(3):
        env, engine = by[("ovruf-env", seed)], by[("ovruf", seed)]
        assert {k: v for k, v in env.items() if k != "method"} == {k: v for k, v in engine.items()
                                                                   if k != "method"}
    assert {r["name"] for r in records if r["method"] == "random"} == {"policy"}
    # the paired tests count, per pair, the seeds only one of the two succeeded on
    success = {key: r["outcome"] == "success" for key, r in by.items()}
    tests = {(t["a"], t["b"]): t for t in paired_tests(records)}
    for a, b in (("random", "ovruf"), ("ovruf-env", "ovruf")):
        t = tests[(a, b)]
        assert t["pairs"] == 3
        assert t["a_only"] == sum(success[(a, s)] and not success[(b, s)] for s in range(3))
        assert t["b_only"] == sum(success[(b, s)] and not success[(a, s)] for s in range(3))
    assert tests[("ovruf-env", "ovruf")]["p"] == 1.0
    md = (out / "summary.md").read_text()
    assert "| ovruf-env | ovruf | 3 | 0 | 0 | 1 |" in md and "| random | 3 |" in md
    assert (out / "summary.csv").exists() and (out / "success.png").exists()
