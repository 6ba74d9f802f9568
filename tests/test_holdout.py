"""`ovruf sweep` with a [holdout] table: the best configurations again on seeds the search never saw.

The end-to-end test runs a small study on real MuJoCo trials and checks the held-out section of
summary.md, the training table's Holm column and DIR/tuned_ovruf.json against figures computed here
from sweep.jsonl and holdout.jsonl: our own Wilson interval, exact binomial McNemar p-values by
hand (and scipy's binomial test where scipy is installed) and Holm's adjustment written out anew.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pytest

from ovruf.cli import main
from ovruf.engine.rundir import read_records
from ovruf.errors import UserError
from ovruf.study.stats import holm, sign_test
from ovruf.study.sweep import parse_sweep

REPO = Path(__file__).resolve().parents[1]
BRAKE = REPO / "examples" / "plugins" / "brake.py"

STUDY = """
method = "ovruf"
seeds = {start = 100, count = 5}
[grid]
weights.1 = [0.5, 3]
weights.2 = [0.5, 2]
[holdout]
seeds = {start = 0, count = 6}
compare = ["ruf", "brake:factor=0.5"]
top = 2
"""


def wilson_by_hand(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    p = k / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half) if k else 0.0, min(1.0, centre + half) if k < n else 1.0


def mcnemar_by_hand(b: int, c: int) -> float:
    n = b + c
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, i) for i in range(min(b, c) + 1)) / 2**n
    p = min(1.0, 2 * tail)
    try:
        from scipy.stats import binomtest
    except ImportError:
        return p
    assert binomtest(b, n, 0.5).pvalue == pytest.approx(p, rel=1e-9)
    return p


def holm_by_hand(ps: list[float]) -> list[float]:
    # Holm (1979): with p sorted ascending, reject H_(i) while p_(i) <= alpha / (m - i + 1); the
    # adjusted p_(i) is the largest (m - j + 1) p_(j) over j <= i, capped at 1.
    m = len(ps)
    ranked = sorted(range(m), key=lambda i: ps[i])
    adjusted = [0.0] * m
    for position, i in enumerate(ranked):
        candidates = [(m - j) * ps[ranked[j]] for j in range(position + 1)]
        adjusted[i] = min(1.0, max(candidates))
    return adjusted


def by_label(records) -> dict[str, dict[int, dict]]:
    out: dict[str, dict[int, dict]] = {}
    for r in records:
        out.setdefault(r["method"], {})[r["seed"]] = r
    return out


def discordant(a: dict, b: dict) -> tuple[int, int]:
    seeds = set(a) & set(b)
    return (sum(a[s]["outcome"] == "success" and b[s]["outcome"] != "success" for s in seeds),
            sum(b[s]["outcome"] == "success" and a[s]["outcome"] != "success" for s in seeds))


def table(md: str, heading: str) -> list[list[str]]:
    """The rows of the first Markdown table after `heading` (cells stripped, header and rule left out)."""
    lines = md[md.index(heading):].splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("|"))
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        rows.append([c.strip().strip("`") for c in line.strip().strip("|").split(" | ")])
    return rows


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    root = tmp_path_factory.mktemp("holdout")
    config = root / "study.toml"
    config.write_text(STUDY, encoding="utf-8")
    out = root / "out"
    assert main(["sweep", "--plugin", str(BRAKE), "--config", str(config), "--out", str(out),
                 "--threads", "2", "--no-progress"]) == 0
    return config, out


def test_the_best_of_the_search_runs_again_on_the_held_out_seeds_only(study):
    _, out = study
    train = by_label(read_records(out / "sweep.jsonl"))
    held = by_label(read_records(out / "holdout.jsonl"))
    # the best two by success, then the Wilson lower bound, then the mean time (computed here)
    def key(label):
        recs = list(train[label].values())
        k = sum(r["outcome"] == "success" for r in recs)
        times = [r["time_to_goal"] for r in recs if r["outcome"] == "success"]
        mean_time = sum(times) / len(times) if times else math.inf
        return (-k / len(recs), -wilson_by_hand(k, len(recs))[0], mean_time)
    order = sorted(train, key=key)
    best, second = order[:2]
    blind = best + ",interference_min_speed=inf"
    assert set(held) == {best, second, blind, "ruf", "brake:factor=0.5"}
    for label, recs in held.items():
        assert sorted(recs) == list(range(6)), label  # every held-out seed, none of the training's
    assert all(r["params"]["interference_min_speed"] is not None for r in held[best].values())
    assert {r["params"]["interference_min_speed"] for r in held[blind].values()} == {"inf"}
    assert {r["holdout"] for r in held[best].values()} == {"chosen"}
    assert {r["holdout"] for r in held[blind].values()} == {"ablation"}
    assert {r["holdout"] for r in held["brake:factor=0.5"].values()} == {"compared"}
    assert {r["opponent_motion"] for recs in held.values() for r in recs.values()} == {"aimed"}
    # a chosen configuration's trial on a held-out seed is the same trial as anywhere else: its
    # parameters give the same record as `ovruf trials` would (same seed, same scene)
    assert all(r["scenario"] == f"protocol:{s}" for s, r in held[best].items())


def test_the_held_out_section_agrees_with_the_records(study):
    _, out = study
    md = (out / "summary.md").read_text(encoding="utf-8")
    held = by_label(read_records(out / "holdout.jsonl"))
    rows = {row[0]: row for row in table(md, "## Held-out seeds")}
    assert set(rows) == set(held)
    for label, recs in held.items():
        k = sum(r["outcome"] == "success" for r in recs.values())
        low, high = wilson_by_hand(k, len(recs))
        assert rows[label][2] == str(len(recs))
        assert rows[label][3] == f"{100 * k / len(recs):.1f} %"
        assert rows[label][4] == f"{100 * low:.1f} % to {100 * high:.1f} %"
    tests = table(md, "| A | B |")
    chosen = [label for label in held if held[label][0]["holdout"] == "chosen"]
    blind = next(label for label in held if held[label][0]["holdout"] == "ablation")
    expected = [(c, m) for c in chosen for m in ("ruf", "brake:factor=0.5")] + [(chosen_best(out), blind)]
    assert {(row[0], row[1]) for row in tests} == set(expected) and len(tests) == len(expected)
    ps = {}
    for row in tests:
        b, c = discordant(held[row[0]], held[row[1]])
        assert (int(row[3]), int(row[4])) == (b, c)
        ps[(row[0], row[1])] = mcnemar_by_hand(b, c)
        assert float(row[5]) == pytest.approx(ps[(row[0], row[1])], rel=1e-2)
    adjusted = dict(zip(ps, holm_by_hand(list(ps.values())), strict=True))
    for row in tests:
        assert float(row[6]) == pytest.approx(adjusted[(row[0], row[1])], rel=1e-2)


def chosen_best(out: Path) -> str:
    return json.loads((out / "tuned_ovruf.json").read_text())["label"]


def test_the_training_table_gives_holm_adjusted_p_against_the_best(study):
    _, out = study
    md = (out / "summary.md").read_text(encoding="utf-8")
    train = by_label(read_records(out / "sweep.jsonl"))
    rows = table(md, "# Sweep")
    best = rows[0][1]
    others = [row for row in rows if row[1] != best]
    ps = [mcnemar_by_hand(*discordant(train[best], train[row[1]])) for row in others]
    for row, p, adjusted in zip(others, ps, holm_by_hand(ps), strict=True):
        assert float(row[-2].split(" ")[0]) == pytest.approx(p, rel=1e-2)
        assert float(row[-1]) == pytest.approx(adjusted, rel=1e-2)


def test_the_study_result_names_the_chosen_configuration_and_its_provenance(study):
    config, out = study
    result = json.loads((out / "tuned_ovruf.json").read_text(encoding="utf-8"))
    rows = table((out / "summary.md").read_text(encoding="utf-8"), "# Sweep")
    assert result["label"] == rows[0][1]
    assert result["params"]["weights"] == [result["values"]["weights.1"], result["values"]["weights.2"], 3, 1]
    import tomllib

    study_doc = tomllib.loads(config.read_text())
    assert result["study"] == {**study_doc, "opponent_motion": "aimed"}  # the study, to run again
    assert result["training"]["seeds"] == {"start": 100, "count": 5}
    assert result["holdout"]["seeds"] == {"start": 0, "count": 6}
    held = by_label(read_records(out / "holdout.jsonl"))
    for row in result["holdout"]["rows"]:
        recs = held[row["label"]].values()
        assert row["successes"] == sum(r["outcome"] == "success" for r in recs)
        assert row["trials"] == 6
    import mujoco

    import ovruf

    prov = result["provenance"]
    assert prov["ovruf_version"] == ovruf.__version__ and prov["mujoco_version"] == mujoco.__version__
    assert set(prov) == {"ovruf_version", "mujoco_version", "git_commit"}  # nothing of this machine


def test_a_resumed_held_out_stage_completes_it_to_the_same_bytes(study, tmp_path):
    config, first = study
    out = tmp_path / "out"
    out.mkdir()
    for name in ("sweep.jsonl", "run.json"):
        (out / name).write_bytes((first / name).read_bytes())
    lines = (first / "holdout.jsonl").read_text(encoding="utf-8").splitlines(keepends=True)
    (out / "holdout.jsonl").write_text("".join(lines[:7]) + lines[7][:30], encoding="utf-8")  # cut short
    # without --resume the held-out records are never overwritten
    assert main(["sweep", "--plugin", str(BRAKE), "--config", str(config), "--out", str(out)]) == 2
    assert main(["sweep", "--plugin", str(BRAKE), "--config", str(config), "--out", str(out), "--resume",
                 "--threads", "1", "--no-progress"]) == 0
    assert len(read_records(out / "holdout.jsonl")) == len(lines)
    assert (out / "tuned_ovruf.json").read_bytes() == (first / "tuned_ovruf.json").read_bytes()
    # a changed [holdout] table cannot resume into these records
    changed = tmp_path / "changed.toml"
    changed.write_text(STUDY.replace('"ruf", ', ""), encoding="utf-8")
    assert main(["sweep", "--plugin", str(BRAKE), "--config", str(changed), "--out", str(out),
                 "--resume"]) == 2


# ------------------------------------------------------------------------------------ the table


def doc(**holdout):
    return {"method": "ovruf", "seeds": {"start": 10, "count": 5}, "grid": {"R": [0.6, 0.8]},
            "holdout": {"seeds": {"start": 0, "count": 5}, **holdout}}


@pytest.mark.parametrize("holdout, key, why", [
    ({"seeds": {"start": 12, "count": 5}}, "holdout.seeds", "overlap the training seeds 10..14"),
    ({"seeds": {"start": 14, "count": 1}}, "holdout.seeds", "overlap"),
    ({"seeds": {"start": 0, "count": 0}}, "holdout.seeds.count", ">= 1"),
    ({"compare": ["warp"]}, "holdout.compare[0]", "warp"),
    ({"compare": "ruf"}, "holdout.compare", "a list"),
    ({"compare": ["ruf", "ruf"]}, "holdout.compare[1]", "given twice"),
    ({"compare": ["ovruf:R=0.6"]}, "holdout.compare[0]", "already a configuration"),
    ({"top": 3}, "holdout.top", "from 1 to the 2 configurations"),
    ({"top": 0}, "holdout.top", "from 1"),
    ({"bottom": 1}, "holdout.bottom", "unknown key"),
])
def test_a_bad_holdout_table_names_the_file_and_the_key(holdout, key, why):
    with pytest.raises(UserError) as info:
        parse_sweep(doc(**holdout), "study.toml")
    message = str(info.value)
    assert message.startswith(f"study.toml: {key}: ") and why in message, message


def test_seeds_just_outside_the_training_range_are_held_out_and_a_fixed_scene_has_none():
    assert parse_sweep(doc(seeds={"start": 15, "count": 3})).holdout.seeds == range(15, 18)
    assert parse_sweep(doc(seeds={"start": 5, "count": 5})).holdout.seeds == range(5, 10)
    with pytest.raises(UserError, match="holdout: a fixed scenario"):
        parse_sweep({**doc(), "scenario": "crossing"}, "study.toml")


def test_the_command_refuses_an_overlap_in_one_line_before_anything_runs(tmp_path, capsys):
    config = tmp_path / "s.toml"
    config.write_text(STUDY.replace("start = 0, count = 6", "start = 103, count = 6"), encoding="utf-8")
    assert main(["sweep", "--config", str(config), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "holdout.seeds" in err and "overlap" in err
    assert not (tmp_path / "out" / "sweep.jsonl").exists()


def test_holm_and_the_sign_test_against_hand_worked_values():
    # p = 0.01, 0.04, 0.03, 0.2: sorted 0.01 x 4, 0.03 x 3, 0.04 x 2, 0.2 x 1 -> 0.04, 0.09, 0.09, 0.2
    assert holm([0.01, 0.04, 0.03, 0.2]) == pytest.approx([0.04, 0.09, 0.09, 0.2])
    assert holm([0.5, 0.6]) == pytest.approx([1.0, 1.0])
    assert holm([]) == []
    # b = 7, c = 2: 2 (1 + 9 + 36) / 512
    assert sign_test(7, 2) == pytest.approx(92 / 512)
    assert sign_test(0, 0) == 1.0 and sign_test(3, 3) == 1.0
    with pytest.raises(ValueError):
        sign_test(-1, 2)


def test_the_sweep_says_whether_the_committed_study_came_back_byte_for_byte(study, tmp_path, monkeypatch,
                                                                             capsys):
    config, first = study
    committed = tmp_path / "committed.json"
    committed.write_bytes((first / "tuned_ovruf.json").read_bytes())
    monkeypatch.setattr("ovruf.study.tuned.committed_path", lambda: committed)

    def again(name):
        out = tmp_path / name
        out.mkdir()
        for f in ("sweep.jsonl", "holdout.jsonl", "run.json"):  # every trial done: nothing runs
            (out / f).write_bytes((first / f).read_bytes())
        capsys.readouterr()
        assert main(["sweep", "--plugin", str(BRAKE), "--config", str(config), "--out", str(out), "--resume",
                     "--no-progress"]) == 0
        return capsys.readouterr().out

    assert "the committed study's result, byte for byte" in again("same")
    doc = json.loads(committed.read_text())
    doc["provenance"]["git_commit"] = "0" * 40
    committed.write_text(json.dumps(doc, indent=1) + "\n")
    said = again("commit")
    assert "the same results; only its provenance differs (git_commit 0000" in said
    doc["holdout"]["rows"][0]["successes"] += 1
    committed.write_text(json.dumps(doc, indent=1) + "\n")
    assert "other results than the committed ones" in again("results")


def test_a_resumed_held_out_stage_refuses_a_record_of_another_configuration(study, tmp_path, capsys):
    # the search's records fix which configurations are held out, and with which parameters
    config, first = study
    out = tmp_path / "out"
    shutil.copytree(first, out)
    held = [json.loads(line) for line in (out / "holdout.jsonl").read_text(encoding="utf-8").splitlines()]
    row = next(i for i, r in enumerate(held) if "R" in r["params"])
    R = held[row]["params"]["R"]
    held[row]["params"]["R"] = R + 0.5
    text = "".join(json.dumps(r) + "\n" for r in held)
    (out / "holdout.jsonl").write_text(text, encoding="utf-8")
    summary = (out / "summary.md").read_bytes()
    capsys.readouterr()
    assert main(["sweep", "--plugin", str(BRAKE), "--config", str(config), "--out", str(out), "--resume",
                 "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"ovruf sweep: error: --resume: {out / 'holdout.jsonl'}: line {row + 1}: label "
                          f"{held[row]['method']!r} has other parameters than in the held-out plan "
                          f"(R: {R + 0.5} there, {R} in the held-out plan)")
    assert len(err.splitlines()) == 1
    assert (out / "holdout.jsonl").read_text(encoding="utf-8") == text
    assert (out / "summary.md").read_bytes() == summary  # the refused record was not summarised
