"""reproduce's perception section: each method against itself on the same seeds, under the exact state
and under a camera. The tests on hand-made records check the counts, the exact tests and Holm's
adjustment against scipy and a hand-worked step-down; a short real run checks the section against
figures recomputed here from its two directories' records; the flag that leaves it out does."""

from __future__ import annotations

import json

import pytest
from scipy.stats import binomtest

from ovruf.cli import main
from ovruf.engine.rundir import read_records
from ovruf.paper.claims import CLAIMS, Labels, adjusted, evaluate
from ovruf.paper.perception import ABLATION, loss_sentence, losses, perception_markdown
from ovruf.perception.registry import parse_perception
from ovruf.study.tuned import load_tuned

SEEDS = 4


def exact_p(b: int, c: int) -> float:
    """The two-sided exact McNemar p as scipy gives it: a binomial test of b against b + c at 1/2."""
    return 1.0 if b + c == 0 else binomtest(b, b + c, 0.5).pvalue


def holm_by_hand(ps: list[float]) -> list[float]:
    order = sorted(range(len(ps)), key=lambda i: ps[i])
    out, running = [0.0] * len(ps), 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (len(ps) - rank) * ps[i]))
        out[i] = running
    return out


def rec(method: str, seed: int, outcome: str) -> dict:
    return {"method": method, "seed": seed, "outcome": outcome, "path_length": 4.0, "time_to_goal": 6.0,
            "case_shares": [0.5, 0.1, 0.0, 0.0, 0.4], "steps": 600}


def made_up() -> tuple[list[dict], list[dict]]:
    """30 seeds. Under none: a succeeds on all, b on 0..19, c on 0..9. Under the camera: a fails
    (collides) on 0..11, b on 0..4 but succeeds on 20..22, c is unchanged."""
    none, seen = [], []
    for s in range(30):
        none += [rec("a", s, "success"), rec("b", s, "success" if s < 20 else "collision"),
                 rec("c", s, "success" if s < 10 else "timeout")]
        seen += [rec("a", s, "collision" if s < 12 else "success"),
                 rec("b", s, "collision" if s < 5 or s >= 23 else "success"),
                 rec("c", s, "success" if s < 10 else "timeout")]
    return none, seen


def test_each_methods_loss_is_an_exact_mcnemar_test_on_its_own_seeds():
    none, seen = made_up()
    rows = losses(none, seen, ["a", "b", "c", "not-run"])
    assert [r.label for r in rows] == ["a", "b", "c"]  # a label neither run holds is left out
    a, b, c = rows
    assert (a.successes, a.only_reference, a.only_seen) == ((30, 18), 12, 0)
    assert (b.successes, b.only_reference, b.only_seen) == ((20, 18), 5, 3)
    assert (c.successes, c.only_reference, c.only_seen) == ((10, 10), 0, 0)
    assert a.collisions == (0, 12) and b.collisions == (10, 12) and c.collisions == (0, 0)
    assert [r.p for r in rows] == pytest.approx([exact_p(12, 0), exact_p(5, 3), 1.0])
    assert "loses 40 points" in loss_sentence(a, 0.001, "none", "realistic")
    assert "beyond chance" in loss_sentence(a, 0.001, "none", "realistic")
    assert "within chance" in loss_sentence(b, 0.7, "none", "realistic")
    assert "no seed changed" in loss_sentence(c, 1.0, "none", "realistic")


def test_the_section_adjusts_over_the_methods_and_judges_the_velocity_row_again():
    none, seen = made_up()
    # OV-RUF and its blind twin, tuned: under the camera blind loses seeds 0..9, OV-RUF keeps them
    for s in range(30):
        none += [rec("ov", s, "success"), rec("ov-blind", s, "success"),
                 rec("fruf", s, "success"), rec("ruf", s, "success")]
        seen += [rec("ov", s, "success"), rec("ov-blind", s, "collision" if s < 10 else "success"),
                 rec("fruf", s, "success"), rec("ruf", s, "success")]
    order = ["a", "b", "c", "ov", "ov-blind"]
    labels = Labels("ov", "ov-blind")
    md = perception_markdown(none, seen, order, labels, labels, parse_perception("realistic"))
    table = table_rows(md, "| method | success, none")
    raw = [exact_p(12, 0), exact_p(5, 3), 1.0, 1.0, exact_p(10, 0)]
    assert [r[0] for r in table] == order
    assert [r[5] for r in table] == [p_text(p) for p in raw]
    assert [r[6] for r in table] == [p_text(p) for p in holm_by_hand(raw)]
    # the velocity row under the camera, Holm over its column's six rows, as the claims' own
    column = evaluate(seen, labels)
    assert column[ABLATION].comparisons[0].favour == 10
    p_adj, word = adjusted(column)[ABLATION]
    assert p_adj == pytest.approx(holm_by_hand([r.p for r in column])[ABLATION])
    claims = table_rows(md[md.index("### The paper's claims under"):], "| claim")
    assert [r[0] for r in claims] == [c for _, c in CLAIMS]
    assert claims[ABLATION][7] == f"**{word}**"
    assert f"**{word}**" in md[md.index("velocity term"):]


def p_text(p: float) -> str:
    return f"{p:.3g}" if p >= 1e-4 else f"{p:.1e}"


def table_rows(md: str, head: str) -> list[list[str]]:
    lines = md[md.index(head):].splitlines()
    rows = []
    for line in lines[2:]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip().strip("|").split(" | ")])
    return rows


# ----------------------------------------------------------------------------- a real short run


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce_perception") / "out"
    assert main(["reproduce", "--trials", str(SEEDS), "--opponent-motion", "aimed", "--reactive-trials", "0",
                 "--no-logs", "--out", str(out), "--no-progress"]) == 0
    return out


def test_the_section_is_the_two_runs_records_compared_seed_by_seed(short_run):
    out = short_run
    none = read_records(out / "trials.jsonl")
    seen = read_records(out / "realistic" / "trials.jsonl")
    assert {r.get("perception") for r in none} == {None}  # the main run is the exact state's, untouched
    assert {r["perception"] for r in seen} == {"realistic"}
    order = list(json.loads((out / "run.json").read_text(encoding="utf-8"))["methods"])
    assert sorted((r["method"], r["seed"]) for r in seen) == sorted((r["method"], r["seed"]) for r in none)
    md = (out / "summary.md").read_text(encoding="utf-8")
    assert "## Under a camera's eyes (`realistic` perception)" in md
    assert not (out / "realistic" / "trajectories.png").exists()  # no plots for the section
    table = table_rows(md, "| method | success, none")
    assert [r[0] for r in table] == order
    raw = []
    for label, row in zip(order, table, strict=True):
        ok = {r["seed"]: r["outcome"] == "success" for r in none if r["method"] == label}
        ok_seen = {r["seed"]: r["outcome"] == "success" for r in seen if r["method"] == label}
        b = sum(ok[s] and not ok_seen[s] for s in ok)
        c = sum(ok_seen[s] and not ok[s] for s in ok)
        assert row[4] == f"{b} / {c}"
        assert row[1].startswith(f"{100 * sum(ok.values()) / SEEDS:.0f} %")
        assert row[2].startswith(f"{100 * sum(ok_seen.values()) / SEEDS:.0f} %")
        raw.append(exact_p(b, c))
    assert [r[5] for r in table] == [p_text(p) for p in raw]
    assert [r[6] for r in table] == [p_text(p) for p in holm_by_hand(raw)]
    # the velocity row, tuned, from the camera's records
    tuned = load_tuned()
    blind = tuned.label + ",interference_min_speed=inf"
    claims = table_rows(md[md.index("### The paper's claims under"):], "| claim")

    def rate(label):
        return 100 * sum(r["outcome"] == "success" for r in seen if r["method"] == label) / SEEDS

    assert claims[ABLATION][5] == f"{rate(tuned.label):.0f} / {rate(blind):.0f} % success"


@pytest.mark.slow  # a second tiny reproduce (6 s); the section's own test runs by default
def test_the_flag_leaves_the_section_out_and_a_bad_one_is_one_line(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["reproduce", "--trials", "1", "--opponent-motion", "aimed", "--reactive-trials", "0",
                 "--perception-section", "none", "--no-logs", "--out", str(out), "--no-progress"]) == 0
    assert not (out / "realistic").exists()
    assert "Under a camera's eyes" not in (out / "summary.md").read_text(encoding="utf-8")
    capsys.readouterr()
    assert main(["reproduce", "--trials", "1", "--perception-section", "realistic:delay=-1",
                 "--out", str(tmp_path / "bad"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--perception-section" in err and "delay" in err and "\n" not in err
    assert not (tmp_path / "bad" / "trials.jsonl").exists()
