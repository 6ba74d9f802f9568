"""The claims section of `ovruf reproduce`: the verdict rule on hand-made records, the section of a
real (short) run against figures recomputed here from its records, and the committed tuned weights
that the section's tuned column runs."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import pytest

from ovruf.cli import main
from ovruf.engine.rundir import read_records
from ovruf.errors import UserError
from ovruf.paper.claims import CLAIMS, CONTRADICTED, NOT_SUPPORTED, SUPPORTED, Labels, adjusted, evaluate
from ovruf.study.tuned import committed_path, load_tuned

REPO = Path(__file__).resolve().parents[1]
LABELS = Labels("ov", "blind")


def binomial_p(b: int, c: int) -> float:
    n = b + c
    return 1.0 if n == 0 else min(1.0, 2 * sum(math.comb(n, i) for i in range(min(b, c) + 1)) / 2**n)


def rec(method, seed, outcome, path=None, time=None, shares=(0.5, 0.0, 0.0, 0.0, 0.5), steps=100):
    return {"method": method, "seed": seed, "outcome": outcome, "path_length": path,
            "time_to_goal": time, "case_shares": list(shares), "steps": steps}


def made_up() -> list[dict]:
    """40 seeds. ov succeeds on all but 0..3; fruf fails on 0..19, ruf on 0..24 (all collisions).
    ov's paths and times are shorter than both baselines' on every shared success but one; ov spends
    60 % of its steps in cases 2 and 4 on 30 trials, 10 % on 10; blind fails on 0..5."""
    out = []
    for s in range(40):
        out.append(rec("ov", s, "collision" if s < 4 else "success", None if s < 4 else 4.0 + (s == 39),
                       None if s < 4 else 6.0 + (s == 39),
                       (0.2, 0.5, 0.0, 0.1, 0.2) if s < 30 else (0.8, 0.1, 0.0, 0.0, 0.1)))
        out.append(rec("fruf", s, "collision" if s < 20 else "success", None if s < 20 else 4.5,
                       None if s < 20 else 6.5))
        out.append(rec("ruf", s, "collision" if s < 25 else "success", None if s < 25 else 4.6,
                       None if s < 25 else 6.6))
        out.append(rec("blind", s, "collision" if s < 6 else "success", 4.0, 6.0))
    return out


def test_the_verdicts_follow_the_stated_rule_on_hand_made_records():
    rows = evaluate(made_up(), LABELS)
    assert [r.claim for r in rows] == [c for _, c in CLAIMS]
    success, collision, path, time, share, ablation = rows
    # success: ov vs fruf on seeds 4..19 only ov (16), none only fruf; fruf vs ruf: 20..24 (5), none
    assert [(c.favour, c.against) for c in success.comparisons] == [(16, 0), (5, 0)]
    assert success.p == pytest.approx(max(binomial_p(16, 0), binomial_p(5, 0)))  # each must hold
    # collision: only ruf collided on 4..24 (21), only fruf on 4..19 (16), only ov never
    assert [(c.favour, c.against) for c in collision.comparisons] == [(21, 0), (16, 0)]
    # path and time over the shared successes 25..39 (ruf) and 20..39 (fruf); seed 39 ov is longer
    assert [(c.favour, c.against, c.pairs) for c in path.comparisons] == [(14, 1, 15), (19, 1, 20)]
    assert [(c.favour, c.against) for c in time.comparisons] == [(14, 1), (19, 1)]
    # share of cases 2 and 4: 30 trials at 60 %, 10 at 10 %: above 33 % 30, below 10
    assert (share.comparisons[0].favour, share.comparisons[0].against) == (30, 10)
    assert share.ours.startswith(f"{100 * (30 * 0.6 + 10 * 0.1) / 40:.1f} %")
    # ablation: only ov on 4, 5
    assert (ablation.comparisons[0].favour, ablation.comparisons[0].against) == (2, 0)
    raw = [binomial_p(5, 0), binomial_p(16, 0), binomial_p(14, 1), binomial_p(14, 1), binomial_p(30, 10),
           binomial_p(2, 0)]
    assert [r.p for r in rows] == pytest.approx(raw)
    # Holm over the six rows, by hand: sorted p times 6, 5, 4, ... with a running maximum
    order = sorted(range(6), key=lambda i: raw[i])
    holm, running = [0.0] * 6, 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (6 - rank) * raw[i]))
        holm[i] = running
    judged = adjusted(rows)
    assert [p for p, _ in judged] == pytest.approx(holm)
    words = [w for _, w in judged]
    # success: 2 / 32 = 0.0625 is not below 0.05, whatever the adjustment
    assert words[0] == NOT_SUPPORTED
    assert words[1:4] == [SUPPORTED] * 3
    assert words[4] == (CONTRADICTED if holm[4] < 0.05 else SUPPORTED) == CONTRADICTED
    assert words[5] == NOT_SUPPORTED  # 2 seeds cannot show it


def test_a_claim_the_records_go_against_is_contradicted_and_a_missing_method_is_no_support():
    records = [r for r in made_up() if r["method"] != "blind"]
    for r in records:  # ov now collides where the baselines succeed: seeds 25..39
        if r["method"] == "ov":
            r.update(outcome="collision" if r["seed"] >= 25 else "success", path_length=4.0, time_to_goal=6.0)
    rows = evaluate(records, LABELS)
    success = rows[0]
    # ov vs fruf: only ov on 4..19? no: ov succeeds on 0..24, fruf on 20..39: only ov 0..19, only fruf 25..39
    assert [(c.favour, c.against) for c in success.comparisons][0] == (20, 15)
    collision = rows[1]
    # ov collided on 25..39 only (15), ruf only on 0..24 (25): for the claim against ruf; fruf 0..19 (20)
    assert [(c.favour, c.against) for c in collision.comparisons] == [(25, 15), (20, 15)]
    assert rows[5].ours == "not run" and adjusted(rows)[5][1] == NOT_SUPPORTED
    # one comparison against: the row's p is that one's, times the one of them
    flipped = [dict(r, outcome="success") if r["method"] == "ruf" else r for r in records]
    row = evaluate(flipped, LABELS)[0]
    against = [c for c in row.comparisons if c.against > c.favour]
    assert len(against) == 1 and row.p == pytest.approx(against[0].p)
    assert adjusted(evaluate(flipped, LABELS))[0][1] == CONTRADICTED


# ----------------------------------------------------------------------------- a real short run


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    # two seeds: a lock-stepped run costs its longest trial's steps, so a third seed adds little
    # but the rerun of each of its four directories by `ovruf trials` pays for it again
    out = tmp_path_factory.mktemp("reproduce") / "out"
    assert main(["reproduce", "--trials", "2", "--no-logs", "--out", str(out), "--no-progress"]) == 0
    return out


def claim_rows(md: str, heading: str) -> list[list[str]]:
    lines = md[md.index(heading):].splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("| claim"))
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip().strip("|").split(" | ")])
    return rows


def test_reproduce_writes_the_claims_for_both_motions_from_its_own_records(short_run):
    out = short_run
    tuned = load_tuned()
    md = (out / "summary.md").read_text(encoding="utf-8")
    assert "## The paper's claims" in md and "5.43" in md
    for motion, where in (("aimed", out), ("random", out / "random")):
        records = read_records(where / "trials.jsonl")
        assert {r["opponent_motion"] for r in records} == {motion}
        labels = {r["method"] for r in records}
        assert {"ruf", "fruf", "ovruf", "ovruf:interference_min_speed=inf", tuned.label,
                tuned.label + ",interference_min_speed=inf"} <= labels
        rows = claim_rows(md, f"### {motion.capitalize()} opponents")
        assert [r[0] for r in rows] == [c for _, c in CLAIMS]
        for r in rows:
            assert r[4].strip("*") in (SUPPORTED, NOT_SUPPORTED, CONTRADICTED)
            assert r[7].strip("*") in (SUPPORTED, NOT_SUPPORTED, CONTRADICTED)

        def rate(label, records=records):
            mine = [x for x in records if x["method"] == label]
            return 100 * sum(x["outcome"] == "success" for x in mine) / len(mine)

        # the success row, OV-RUF / FRUF / RUF, printed and tuned
        assert rows[0][2] == " / ".join(f"{rate(m):.0f}" for m in ("ovruf", "fruf", "ruf")) + " %"
        assert rows[0][5] == " / ".join(f"{rate(m):.0f}" for m in (tuned.label, "fruf", "ruf")) + " %"
    # the random run holds only the methods the claims compare
    assert {r["method"] for r in read_records(out / "random" / "trials.jsonl")} == {
        "ruf", "fruf", "ovruf", "ovruf:interference_min_speed=inf", tuned.label,
        tuned.label + ",interference_min_speed=inf"}
    assert json.loads((out / "run.json").read_text())["opponent_motion"] == "aimed"
    assert json.loads((out / "random" / "run.json").read_text())["opponent_motion"] == "random"
    # the inconsistency note stays: the paper's 5.43 m in 6.87 s is 0.79 m/s
    assert "OV-RUF 0.79" in md
    # held out: the study trained on other seeds than 0..2
    assert "the tuned column is held out" in md


@pytest.mark.parametrize("where, flags", [
    ("", []),
    ("random", ["--opponent-motion", "random"]),
    # the reactive table's directories: ~10 s of CPU each, in the slow part
    pytest.param("pursue", ["--opponent-behavior", "pursue"], marks=pytest.mark.slow),
    pytest.param("orca", ["--opponent-behavior", "orca"], marks=pytest.mark.slow),
])
def test_each_of_reproduces_runs_is_the_run_ovruf_trials_gives(short_run, tmp_path, where, flags):
    # reproduce's orchestration (which runs go where, in what order, with which report) must not
    # change a record or a summary: each directory holds what `ovruf trials` writes for the same
    # methods (run.json's table, in its order), seeds and opponents
    mine = short_run / where
    manifest = json.loads((mine / "run.json").read_text(encoding="utf-8"))
    labels = list(manifest["methods"])
    seeds = manifest["provenance"][0]["seeds"]
    theirs = tmp_path / "trials"
    assert main(["trials", "--methods", ",".join(labels), "--seed", str(seeds["start"]), "--trials",
                 str(seeds["count"]), *flags, "--no-logs", "--out", str(theirs), "--no-progress"]) == 0
    ours_records = {(r["method"], r["seed"]): r for r in read_records(mine / "trials.jsonl")}
    their_records = {(r["method"], r["seed"]): r for r in read_records(theirs / "trials.jsonl")}
    assert len(ours_records) == len(labels) * seeds["count"]
    assert ours_records == their_records  # every field, the measured ones to the bit
    # the summaries: the table to the last digit (means depend on the records' order), the plots
    assert (mine / "summary.csv").read_bytes() == (theirs / "summary.csv").read_bytes()
    for name in ("success.png", "trajectories.png"):
        assert (mine / name).exists() == (where in ("", "random"))
        if (mine / name).exists():
            assert (mine / name).read_bytes() == (theirs / name).read_bytes(), name
    if where in ("pursue", "orca"):  # their summary.md is trials' own, but for its title and plots
        ours_md = (mine / "summary.md").read_text(encoding="utf-8").split("\n", 1)[1]
        their_md = (theirs / "summary.md").read_text(encoding="utf-8").split("\n", 1)[1]
        assert ours_md == their_md[:their_md.index("\n## Plots\n")]
    # the same experiment in run.json but for the command that ran it
    their_manifest = json.loads((theirs / "run.json").read_text(encoding="utf-8"))
    for m in (manifest, their_manifest):
        m.pop("command"), m.pop("provenance")
    assert manifest == their_manifest


@pytest.fixture(scope="module")
def one_motion_run(tmp_path_factory):
    """reproduce with one motion, on seeds that trained the tuned weights, without the reactive table
    (its directories are another test's): what the two tests below read."""
    out = tmp_path_factory.mktemp("one_motion") / "out"
    assert main(["reproduce", "--trials", "2", "--seed", str(load_tuned().training_seeds.start), "--no-logs",
                 "--out", str(out), "--opponent-motion", "random", "--reactive-trials", "0",
                 "--no-progress"]) == 0
    return out


def test_one_motion_only_runs_into_dir_alone(one_motion_run):
    out = one_motion_run
    assert not (out / "random").exists()
    assert {r["opponent_motion"] for r in read_records(out / "trials.jsonl")} == {"random"}
    md = (out / "summary.md").read_text(encoding="utf-8")
    assert "### Random opponents" in md and "### Aimed opponents" not in md


def test_seeds_that_trained_the_weights_are_flagged(one_motion_run):
    assert "not all held out" in (one_motion_run / "summary.md").read_text(encoding="utf-8")


# ------------------------------------------------------------------------------ the tuned weights


def test_the_committed_study_is_package_data_and_the_runners_copy_is_the_same_file():
    path = committed_path()
    assert path.parent == Path(__import__("ovruf.study").study.__file__).parent  # found through the package
    assert path.read_bytes() == (REPO / "runners" / "tuned_ovruf.json").read_bytes()
    data = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    assert path.name in data["ovruf.study"]
    tuned = load_tuned()
    study = tomllib.loads((REPO / "runners" / "tune_ovruf.toml").read_text())
    assert tuned.document["study"] == study  # the file holds the study that writes it
    assert tuned.training_seeds == range(1000, 1150) and tuned.holdout_seeds == range(0, 300)
    assert tuned.document["training"]["configurations"] == 3 * 3 * 3 * 2
    assert tuned.as_method().params.weights == tuple(tuned.params["weights"])
    best = tuned.document["training"]["rows"][0]
    assert best["label"] == tuned.label and best["rank"] == 1
    assert set(tuned.document["provenance"]) == {"ovruf_version", "mujoco_version", "git_commit"}


@pytest.mark.parametrize("edit, field", [
    (lambda d: d.update(format="other/9"), "format"),
    (lambda d: d.update(params={"weights": [1, 2]}), "params"),
    (lambda d: d["training"].update(seeds={"start": -1, "count": 3}), "training.seeds"),
    (lambda d: d.pop("study"), "study"),
])
def test_a_broken_result_file_names_itself_and_the_field(tmp_path, edit, field):
    doc = json.loads(committed_path().read_text())
    edit(doc)
    path = tmp_path / "tuned.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(UserError) as info:
        load_tuned(path)
    assert str(info.value).startswith(f"{path}: {field}: ")


@pytest.fixture(scope="module")
def small_study(tmp_path_factory):
    """A small study's result, written by `ovruf sweep`, for the committed one: the retune tests'."""
    where = tmp_path_factory.mktemp("study")
    study = where / "study.toml"
    study.write_text('method = "ovruf"\nseeds = {start = 500, count = 2}\n[grid]\nweights.1 = [0.5, 3]\n'
                     '[holdout]\nseeds = {start = 0, count = 2}\ncompare = ["ruf"]\n', encoding="utf-8")
    assert main(["sweep", "--config", str(study), "--out", str(where / "sweep"), "--no-progress"]) == 0
    return where / "sweep" / "tuned_ovruf.json"


def test_retune_runs_the_study_inside_the_result_again_to_the_same_bytes(small_study, tmp_path, monkeypatch):
    # `reproduce --retune` must derive the very same file from the copy of the study inside it
    result = small_study
    monkeypatch.setattr("ovruf.study.tuned.committed_path", lambda: result)
    out = tmp_path / "out"
    assert main(["reproduce", "--retune", "--trials", "2", "--no-logs", "--opponent-motion", "aimed",
                 "--reactive-trials", "0", "--out", str(out), "--no-progress"]) == 0
    assert (out / "retune" / "tuned_ovruf.json").read_bytes() == result.read_bytes()
    label = json.loads(result.read_text())["label"]
    assert label in {r["method"] for r in read_records(out / "trials.jsonl")}
    assert "derived again" in (out / "summary.md").read_text(encoding="utf-8")


@pytest.mark.slow  # the study and a reproduce again, at 5 ms: 11 s of CPU
def test_retune_runs_the_study_at_the_runs_own_timestep(small_study, tmp_path, monkeypatch):
    monkeypatch.setattr("ovruf.study.tuned.committed_path", lambda: small_study)
    out = tmp_path / "out"
    assert main(["reproduce", "--retune", "--timestep", "0.005", "--trials", "2", "--no-logs",
                 "--opponent-motion", "aimed", "--reactive-trials", "0", "--out", str(out),
                 "--no-progress"]) == 0
    for name in ("sweep.jsonl", "holdout.jsonl"):
        assert {r["timestep"] for r in read_records(out / "retune" / name)} == {0.005}, name
    assert {r["timestep"] for r in read_records(out / "trials.jsonl")} == {0.005}
