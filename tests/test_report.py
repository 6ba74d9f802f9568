"""Reports from records and logs: CSV columns and values, Markdown tables and p-values, PNG plots, and the
paper comparison whose note follows the measured numbers."""

import csv
import re

import matplotlib.image
import numpy as np
import pytest

from ovruf.paper.tables import PAPER_TABLE1, reproduce_markdown, reproduce_report
from ovruf.report.summary import write_report
from ovruf.study.aggregates import SUMMARY_COLUMNS, aggregate
from ovruf.study.stats import mcnemar_exact, wilson


def make_log(path, seed, bend):
    n = 50
    x = np.linspace(-2.0, 2.0, n)
    pose = np.stack([x, bend * np.sin(np.linspace(0, np.pi, n)), np.zeros(n)], axis=1)
    opp = np.stack([np.zeros(n), np.linspace(1.0, -1.0, n)], axis=1)[:, None, :]
    np.savez(path, t=np.arange(n) * 0.01, robot_pose=pose, opp_pos=opp, opp_vel=np.zeros_like(opp),
             case=np.ones(n, np.int8), F=np.ones((n, 2)), obstacle=np.zeros(n, np.int8),
             start=np.array([-2.0, 0.0]), target=np.array([2.0, 0.0]), omega=np.zeros(n),
             power=np.zeros(n), meta="{}")


def rec(method, seed, outcome, logdir=None, t=7.0, length=4.5):
    r = {"method": method, "seed": seed, "outcome": outcome, "opponent_behavior": "scripted",
         "time_to_goal": t if outcome == "success" else None, "path_length": length,
         "path_ratio": length / 3.9, "case_shares": [0.4, 0.3, 0.1, 0.05, 0.15], "steps": 700,
         "min_clearance": 0.3, "danger_share": 0.01, "turning_effort": 0.2, "energy": 3.0}
    if logdir is not None:
        r["log"] = f"logs/{method}_{seed}.npz"
    return r


@pytest.fixture
def run(tmp_path):
    (tmp_path / "logs").mkdir()
    outcomes = {"a": ["success"] * 8 + ["collision", "timeout"],
                "b": ["success", "collision", "collision", "wall"] + ["success"] * 2 + ["collision"] * 4}
    records = []
    for m, outs in outcomes.items():
        for seed, o in enumerate(outs):
            make_log(tmp_path / "logs" / f"{m}_{seed}.npz", seed, 0.2 * seed)
            records.append(rec(m, seed, o, tmp_path))
    return tmp_path, records


def test_write_report_files(run):
    out, records = run
    paths, returned = write_report(records, out)
    with open(paths["csv"], newline="") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0])[: len(SUMMARY_COLUMNS)] == list(SUMMARY_COLUMNS)
    want = aggregate(records)
    assert returned == want  # the rows the command prints its success lines from
    for got, exp in zip(rows, want, strict=True):
        assert got["method"] == exp["method"] and int(got["trials"]) == exp["trials"]
        for c in ("success_rate", "success_ci_low", "mean_path_length", "case1"):
            assert float(got[c]) == pytest.approx(exp[c])
    assert float(rows[0]["success_ci_high"]) == pytest.approx(wilson(8, 10)[1])
    md = paths["md"].read_text()
    assert "| a | 10 | 80 % [49, 94]" in md  # rate and Wilson interval in points
    a = np.array([o == "success" for o in ["success"] * 8 + ["collision", "timeout"]])
    b = np.array([r["outcome"] == "success" for r in records if r["method"] == "b"])
    p = mcnemar_exact(a, b)
    assert re.search(rf"\| a \| b \| 10 \| {int(np.sum(a & ~b))} \| {int(np.sum(~a & b))} \| {p:.3g} \|", md)
    for key in ("success", "trajectories"):
        img = matplotlib.image.imread(paths[key])
        assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 300
        assert img[..., :3].std() > 0.01  # something is drawn


def test_trajectories_skip_missing_logs(run):
    from ovruf.report.summary import plot_trajectories

    out, records = run
    assert plot_trajectories(records, out, out / "t.png", per_method=3) == 6
    (out / "logs" / "a_0.npz").unlink()
    assert plot_trajectories(records, out, out / "t.png", per_method=3) == 5


def paper_like(rates, n=100, lengths=None):
    records = []
    for m, rate in rates.items():
        k = round(rate * n)
        for s in range(n):
            length = (lengths or {}).get(m, 4.6)
            records.append(rec(m, s, "success" if s < k else "collision", length=length, t=7.2))
    return records


def test_closeness_note_and_method_order(tmp_path):
    records = paper_like({"ruf": 0.7, "fruf": 0.8, "ovruf": 0.6}, n=20, lengths={"ovruf": 4.0})
    for r in records:
        if r["method"] == "fruf":
            r["min_clearance"] = 0.05
    md = reproduce_markdown(aggregate(records), [], records)
    assert "ovruf takes the most direct paths of the three" in md
    assert "fruf passes closest to the opponents" in md and "ovruf collides most (40 %)" in md
    paths, rows = write_report(records, tmp_path, order=["ovruf", "ruf"])
    with open(paths["csv"], newline="") as f:
        assert [row["method"] for row in csv.DictReader(f)] == ["ovruf", "ruf", "fruf"]
    assert [row["method"] for row in rows] == ["ovruf", "ruf", "fruf"]


def test_reproduce_note_follows_the_numbers():
    records = paper_like({"ruf": 0.74, "fruf": 0.82, "ovruf": 0.94, "orca": 0.5})
    md = reproduce_markdown(aggregate(records), [], records)
    assert "| ruf | 74 % [65, 82] | 74 % | 4.60 | 6.82 | 7.20 | 8.45 | 26 %" in md
    assert "| orca | 50 %" in md
    assert "ruf: success 74 % against the paper's 74 % (+0 points); the paper's figure is inside" in md
    assert "our order is ovruf > fruf > ruf, the same as the paper's" in md
    assert "0.81" in md and "0.79" in md  # the paper's implied speeds, 6.82/8.45 and 5.43/6.87
    assert f"{4.6 / 7.2:.2f}" in md  # and ours
    assert "ORCA assumes reciprocity" in md and "collision 50 %" in md
    # |T - S| from each record: path_length / path_ratio + GOAL_TOLERANCE (rec's ratio is to 3.9 m)
    records[0]["path_ratio"] = records[0]["path_length"] / 2.9
    md = reproduce_markdown(aggregate(records), [], records)
    assert "distances; ours are 3.00 to 4.00 m (mean 4.00 m)" in md
    # Turn the numbers around: the note must say the opposite.
    records = paper_like({"ruf": 0.95, "fruf": 0.60, "ovruf": 0.50})
    from ovruf.study.aggregates import paired_tests

    md = reproduce_markdown(aggregate(records), paired_tests(records), records)
    assert "ovruf: success 50 % against the paper's 94 % (-44 points); the paper's figure is outside" in md
    assert "not the same as the paper's" in md
    assert "ruf p = " in md and "significant at 5 %" in md
    assert "ORCA" not in md
    assert set(PAPER_TABLE1) == {"ruf", "fruf", "ovruf"}


def test_reproduce_summary_md(run):
    out, _ = run
    records = paper_like({"ruf": 0.7, "fruf": 0.8, "ovruf": 0.9}, n=20)
    paths, _ = reproduce_report(records, out)
    md = paths["md"].read_text()
    assert md.startswith("# Reproduction of the paper's Table 1 and Table 2")
    assert "## Table 2: OV-RUF's case shares" in md and "| 1 | 40.0 % | 42 % |" in md
    assert "## All results" in md and "### Paired comparison" in md


def test_closeness_note_counts_the_paper_methods_that_ran():
    # Only two of the paper's three methods ran (a resumed or partial reproduce): the note must not
    # speak of "the three".
    records = paper_like({"ruf": 0.7, "ovruf": 0.6}, n=20, lengths={"ovruf": 4.0})
    md = reproduce_markdown(aggregate(records), [], records)
    assert "ovruf takes the most direct paths of the two (path ratio" in md
    assert "of the three" not in md


def _records(tmp_path, methods):
    (tmp_path / "logs").mkdir(exist_ok=True)
    records = []
    for m in methods:
        for seed, outcome in enumerate(["success", "collision", "timeout", "wall"]):
            make_log(tmp_path / "logs" / f"{m}_{seed}.npz", seed, 0.2 * seed)
            records.append({**rec(m, seed, outcome, tmp_path), "scenario": f"protocol:{seed}"})
    return records


@pytest.mark.parametrize("methods", [["ovruf"], ["ruf", "fruf", "ovruf"]])
def test_plots_keep_their_titles_and_legends_inside(tmp_path, monkeypatch, methods):
    from figcheck import catch_saves

    saved = catch_saves(monkeypatch)
    write_report(_records(tmp_path, methods), tmp_path)
    # each plot is saved under a temporary name beside its own and renamed (ovruf.util.atomic)
    assert [s["path"].rsplit("/", 1)[1].split(".")[1] for s in saved] == ["success", "trajectories"]
    assert (tmp_path / "success.png").exists() and (tmp_path / "trajectories.png").exists()
    for s in saved:
        assert s["cut"] == [], s["path"]
    success, trajectories = saved
    assert success["titles"] and trajectories["titles"]
    assert trajectories["legends"]  # the seeds' outcomes at least


def _marker_key(line):
    """What tells a marker apart on the plot: its shape and whether it is hollow."""
    return line.get_marker(), str(line.get_markerfacecolor()) == "none"


def test_trajectories_have_units_and_a_key_for_every_marker(tmp_path, monkeypatch):
    from figcheck import catch_saves

    saved = catch_saves(monkeypatch)
    records = _records(tmp_path, ["ruf", "ovruf"])
    records[2]["outcome"] = "diverged"  # ruf's seed 2; ovruf's timed out
    write_report(records, tmp_path)
    fig = saved[1]["figure"]
    panels = [ax for ax in fig.axes if ax.get_title() in ("ruf", "ovruf")]
    assert len(panels) == 2
    for ax in panels:
        assert (ax.get_xlabel(), ax.get_ylabel()) == ("x (m)", "y (m)")
    (key,) = fig.legends
    named = {_marker_key(h): h.get_label() for h in key.legend_handles
             if h.get_marker() not in (None, "None")}
    assert len(named) == len(set(named.values()))  # one marker, one meaning
    drawn = {_marker_key(line) for ax in panels for line in ax.lines
             if line.get_marker() not in (None, "None", "")}
    assert drawn <= set(named), f"markers drawn without a name in the key: {drawn - set(named)}"
    labels = " | ".join(named.values())
    for words in ("start", "target", "opponent", "success", "collision", "timeout", "diverged"):
        assert words in labels
    # The panels differ in one marker each: ruf's diverged end, ovruf's timed-out end.
    ruf, ovruf = ({_marker_key(line) for line in ax.lines} for ax in panels)
    assert ruf ^ ovruf == {("P", False), ("D", False)}
    lines = {h.get_label(): h.get_linestyle() for h in key.legend_handles}
    assert lines[next(k for k in lines if k.startswith("robot path"))] == "-"
    assert lines[next(k for k in lines if k.startswith("opponent path"))] == "--"


def test_the_markdown_helpers_write_an_undefined_value_as_the_reports_dash():
    from ovruf.util.markdown import DASH, interval, number, p_value, percent

    assert DASH == "–" and percent(None) == number(None) == DASH
    assert percent(0.4213) == "42 %" and percent(0.4213, 1) == "42.1 %"
    assert number(1 / 3) == "0.33" and number(2 / 3, 3) == "0.667"
    assert interval(0.1234, 0.5678) == "[12, 57]"
    assert p_value(0.012345) == "0.0123" and p_value(1e-4) == "0.0001" and p_value(3.2e-5) == "3.2e-05"


def test_the_opponents_sentence_names_the_behaviours_the_records_name():
    from ovruf.report.behaviors import behaviors_of, opponents_line

    records = [rec("a", 0, "success"), {**rec("a", 1, "success"), "opponent_behavior": "pursue"}]
    assert behaviors_of(records) == ["pursue", "scripted"]
    assert "`pursue`: each opponent heads for the robot" in opponents_line(records)
    bare = [{k: v for k, v in r.items() if k != "opponent_behavior"} for r in records]
    assert behaviors_of(bare) == [] and opponents_line(bare) == ""
