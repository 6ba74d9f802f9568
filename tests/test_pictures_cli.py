"""--plot-seeds of `ovruf trials` and `ovruf reproduce`, and plot_seeds of ovruf.run and ovruf.reproduce,
on real MuJoCo (few, short trials): the plots draw the seeds asked for from the run's own records and
logs, and a seed the run does not hold is one line and exit code 2 before any trial runs."""

import json

import pytest
from figcheck import catch_saves
from matplotlib.container import BarContainer

import ovruf
from ovruf.cli import main

LONG = "ovruf:weights=0.5/0.5/1/1,interference_min_speed=inf"


def squeeze(text: str) -> str:
    return "".join(text.split())


def test_trials_draw_the_plot_seeds_from_the_runs_records(tmp_path, capsys, monkeypatch):
    out = tmp_path / "run"
    saved = catch_saves(monkeypatch)
    code = main(["trials", "--methods", f"ruf,{LONG}", "--trials", "4", "--seed", "3", "--opponents", "1",
                 "--plot-seeds", "6,3", "--out", str(out), "--no-progress"])
    assert code == 0, capsys.readouterr().err
    records = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]
    by = {(r["method"], r["seed"]): r for r in records}
    success, trajectories = saved
    assert [s["cut"] for s in saved] == [[], []]
    # success.png: each method's segments are its records' shares of each outcome
    ax = success["figure"].axes[0]
    bars = {c.get_label(): c.patches for c in ax.containers if isinstance(c, BarContainer)}
    for i, method in enumerate(["ruf", LONG]):
        mine = [r["outcome"] for r in records if r["method"] == method]
        for outcome, patches in bars.items():
            assert patches[i].get_height() == pytest.approx(100 * mine.count(outcome) / len(mine))
    assert [squeeze(t.get_text()) for t in ax.get_xticklabels()] == ["ruf", squeeze(LONG)]
    assert "protocol seeds 3..6 (1 scripted opponent, aimed motion)" in " ".join(ax.get_title().split())
    # trajectories.png: seeds 6 and 3 in that order, each with its record's outcome, nothing else
    panels = [a for a in trajectories["figure"].axes if a.get_xlabel() == "x (m)"]
    assert [squeeze(a.get_title()) for a in panels] == ["ruf", squeeze(LONG)]
    for a, method in zip(panels, ["ruf", LONG], strict=True):
        assert [t.get_text() for t in a.get_legend().get_texts()] == [
            f"protocol seed {s}: {by[(method, s)]['outcome']}" for s in (6, 3)]
    assert any(" ".join(t.split()) == "Trajectories, protocol seeds 3, 6 (1 scripted opponent, aimed motion)"
               for t in trajectories["titles"])


@pytest.mark.parametrize("argv, message", [
    (["--plot-seeds", "9"], "--plot-seeds: seed 9 was not run (this run's seeds: 3..4)"),
    (["--plot-seeds", "3,4,9-10"], "--plot-seeds: seeds 9, 10 were not run (this run's seeds: 3..4)"),
    (["--plot-seeds", "four"], "--plot-seeds: 'four' is not a seed or a range of seeds"),
    (["--plot-seeds", "3", "--no-logs"], "--plot-seeds: the trajectories plot draws the trials' logs"),
])
def test_a_plot_seed_the_run_does_not_hold_is_refused_before_anything_runs(tmp_path, capsys, argv, message):
    out = tmp_path / "run"
    assert main(["trials", "--methods", "ruf", "--trials", "2", "--seed", "3", "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"ovruf trials: error: {message}") and err.count("\n") == 1, err
    assert not (out / "trials.jsonl").exists()  # nothing ran


def test_reproduce_refuses_a_plot_seed_it_does_not_run(tmp_path, capsys):
    out = tmp_path / "rep"
    assert main(["reproduce", "--trials", "2", "--seed", "5", "--plot-seeds", "4", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == "ovruf reproduce: error: --plot-seeds: seed 4 was not run (this run's seeds: 5..6)\n"
    assert not out.exists() or not any(out.rglob("trials.jsonl"))
    with pytest.raises(ovruf.UserError, match=r"^plot_seeds: seed 4 was not run \(this run's seeds: 5\.\.6"):
        ovruf.reproduce(out, trials=2, seed=5, plot_seeds=[4])


def test_ovruf_run_takes_plot_seeds_as_the_command_does(tmp_path, monkeypatch):
    saved = catch_saves(monkeypatch)
    ovruf.run(["ruf"], seeds=[2, 8, 5], opponents=1, out=tmp_path / "run", plot_seeds="8")
    trajectories = saved[1]
    (panel,) = [a for a in trajectories["figure"].axes if a.get_xlabel() == "x (m)"]
    assert [t.get_text().split(":")[0] for t in panel.get_legend().get_texts()] == ["protocol seed 8"]
    with pytest.raises(ovruf.UserError, match=r"^plot_seeds: seed 3 was not run \(this run's seeds: 2, 5, 8"):
        ovruf.run(["ruf"], seeds=[2, 8, 5], out=tmp_path / "other", plot_seeds=[3])
    with pytest.raises(ovruf.UserError, match=r"^plot_seeds: only meaningful with out=DIR"):
        ovruf.run(["ruf"], seeds=[2], plot_seeds=[2])
    assert not (tmp_path / "other").exists() or not (tmp_path / "other" / "trials.jsonl").exists()
