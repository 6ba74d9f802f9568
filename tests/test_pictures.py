"""The run's pictures: labels that wrap instead of being cut, success.png's stacked outcomes against the
records' own counts, trajectories.png's seeds as asked for, and every plot naming its scenes and seeds.

Records and logs here are written by hand (known outcomes, known paths), so that what a plot draws is
checked against numbers counted in the test; tests/test_pictures_cli.py runs the flags end to end on
real MuJoCo."""

import numpy as np
import pytest
from figcheck import catch_saves
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.container import BarContainer, ErrorbarContainer
from scipy.stats import binomtest

from ovruf.errors import UserError
from ovruf.report.labels import BREAK_AFTER, FINER, run_caption, seed_list, wrap_label
from ovruf.report.plotseeds import MAX_PLOT_SEEDS, check_plot_seeds, parse_plot_seeds
from ovruf.report.summary import plot_success, plot_trajectories, write_report
from ovruf.study.aggregates import aggregate

LONG = "ovruf:weights=0.5/0.5/1/1,interference_min_speed=inf"  # reproduce's longest label


def squeeze(text: str) -> str:
    """A text without its whitespace: what a wrapped label must still say, line breaks aside."""
    return "".join(text.split())


# ---------------------------------------------------------------------------------------------------
# Words


def test_a_label_wraps_after_its_separators_then_its_underscores():
    assert wrap_label(LONG, 26) == "ovruf:weights=0.5/0.5/1/1,\ninterference_min_speed=inf"
    # no separator inside interference_min_speed=: it stands alone on a longer line...
    assert wrap_label(LONG, 14).split("\n") == ["ovruf:weights=", "0.5/0.5/1/1,", "interference_min_speed=",
                                                "inf"]
    # ...unless underscores may break too, or words
    assert wrap_label(LONG, 14, at=FINER).split("\n") == ["ovruf:weights=", "0.5/0.5/1/1,", "interference_",
                                                          "min_speed=inf"]
    assert max(map(len, wrap_label(LONG, 5, break_words=True).split("\n"))) == 5
    assert wrap_label("OV-RUF   light", 8) == "OV-RUF\nlight"  # spaces as textwrap's
    assert wrap_label("ruf", 1) == "ruf"


@settings(max_examples=300, deadline=None)
@given(st.text(alphabet="ab_=,:/. ", min_size=1, max_size=60), st.integers(1, 40), st.booleans(),
       st.sampled_from([BREAK_AFTER, FINER]))
def test_a_wrapped_label_keeps_every_character_and_its_width(text, width, split, at):
    lines = wrap_label(text, width, break_words=split, at=at).split("\n")
    assert squeeze("".join(lines)) == squeeze(text)
    for line in lines:
        if split:
            assert len(line) <= width
        elif len(line) > width:
            # only a chunk with no break point inside may stand longer than the width
            inner = line.rstrip(at)
            assert " " not in line and not any(c in inner for c in at), (line, width)


def test_seeds_and_scenes_in_words():
    assert seed_list([5, 0, 1, 2, 3, 17, 9, 10]) == "0..3, 5, 9, 10, 17"
    assert seed_list([4]) == "4" and seed_list([0, 1]) == "0, 1"
    protocol = [{"seed": s, "scenario": f"protocol:{s}", "n_opponents": 3, "opponent_motion": "aimed",
                 "opponent_behavior": "scripted"} for s in range(6)]
    assert run_caption(protocol) == "protocol seeds 0..5 (3 scripted opponents, aimed motion)"
    assert run_caption(protocol, seeds=[5, 0]) == "protocol seeds 0, 5 (3 scripted opponents, aimed motion)"
    random = [{**r, "scenario": r["scenario"] + ":random", "opponent_motion": "random",
               "opponent_behavior": "pursue", "perception": "realistic"} for r in protocol[:1]]
    assert run_caption(random) == ("protocol seed 0 (3 pursue opponents, random motion; seen through "
                                   "realistic)")
    fixed = [{"seed": 0, "scenario": "crossing", "opponent_behavior": "scripted", "perception": "none"}]
    assert run_caption(fixed) == "scene crossing, seed 0 (scripted opponents)"
    assert run_caption([{"seed": 1}, {"seed": 2}]) == "seeds 1, 2"  # records that name no scene


def test_plot_seeds_are_read_as_lists_and_ranges_and_checked_against_the_run():
    assert parse_plot_seeds(None) is None
    assert parse_plot_seeds("0,5,17") == (0, 5, 17)
    assert parse_plot_seeds("10-12") == parse_plot_seeds("10..12") == (10, 11, 12)
    assert parse_plot_seeds(" 4, 0-2 ,1") == (4, 0, 1, 2)  # in the order given, each once
    assert parse_plot_seeds(range(3)) == (0, 1, 2) and parse_plot_seeds(7) == (7,)
    assert check_plot_seeds("3,1", range(5)) == (3, 1)
    most = f"the trajectories plot shows at most {MAX_PLOT_SEEDS}"
    for bad, words in [("", "'' is not a seed"), ("x", "'x' is not a seed"), ("5-3", "runs backwards"),
                       ("-1", "'-1' is not a seed"), ("0-20", f"21 seeds; {most}"),
                       (range(10**30), f"more than {MAX_PLOT_SEEDS} seeds"), ([True], "integers >= 0"),
                       (2.5, "expected seeds such as"), ("1" * 5000, "is not a seed")]:
        with pytest.raises(UserError, match=r"^--plot-seeds: ") as err:
            parse_plot_seeds(bad)
        assert words in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(UserError, match=r"^--plot-seeds: seed 17 was not run \(this run's seeds: 0\.\.9\)$"):
        check_plot_seeds("0,17", range(10))
    with pytest.raises(UserError, match=r"^plot_seeds: seeds 3, 4 were not run \(this run's seeds: 0, 5\)$"):
        check_plot_seeds([3, 4], (0, 5), "plot_seeds")
    with pytest.raises(UserError, match=r"^--plot-seeds: the trajectories plot draws the trials' logs, and "
                                        r"--no-logs keeps none$"):
        check_plot_seeds("1", range(3), logs=False)


# ---------------------------------------------------------------------------------------------------
# Plots from records written by hand


def make_log(path, seed):
    """A straight run from (-2, y0) to (2, y0), y0 set by the seed, one opponent crossing it."""
    n = 40
    y0 = -1.5 + 0.3 * seed
    x = np.linspace(-2.0, 2.0, n)
    pose = np.stack([x, np.full(n, y0), np.zeros(n)], axis=1)
    opp = np.stack([np.zeros(n), np.linspace(1.0, -1.0, n)], axis=1)[:, None, :]
    np.savez(path, t=np.arange(n) * 0.01, robot_pose=pose, opp_pos=opp, opp_vel=np.zeros_like(opp),
             case=np.ones(n, np.int8), F=np.ones((n, 2)), obstacle=np.zeros(n, np.int8),
             start=pose[0, :2], target=pose[-1, :2], omega=np.zeros(n), power=np.zeros(n), meta="{}")
    return pose


def record(method, seed, outcome, scenario=None):
    return {"method": method, "seed": seed, "outcome": outcome, "opponent_behavior": "scripted",
            "scenario": scenario or f"protocol:{seed}", "n_opponents": 1, "opponent_motion": "aimed",
            "time_to_goal": 7.0 if outcome == "success" else None, "path_length": 4.0, "path_ratio": 1.0,
            "case_shares": [0.4, 0.3, 0.1, 0.05, 0.15], "steps": 700, "min_clearance": 0.3,
            "danger_share": 0.01, "turning_effort": 0.2, "energy": 3.0,
            "log": f"logs/{method.replace(':', '_').replace('/', '_').replace(',', '_')}_{seed}.npz"}


# how each method's ten seeds end: "a" every way there is, the long label never diverging
ENDS = {"a": ["success"] * 5 + ["collision", "collision", "wall", "timeout", "diverged"],
        LONG: ["success"] * 7 + ["timeout", "collision", "collision"]}


@pytest.fixture
def run(tmp_path):
    (tmp_path / "logs").mkdir()
    records, poses = [], {}
    for method, ends in ENDS.items():
        for seed, outcome in enumerate(ends):
            r = record(method, seed, outcome)
            poses[(method, seed)] = make_log(tmp_path / r["log"], seed)
            records.append(r)
    return tmp_path, records, poses


def _bars(ax) -> dict[str, list]:
    """Each outcome's bar segments (Rectangles), by the outcome their container is labelled with."""
    return {c.get_label(): list(c.patches) for c in ax.containers if isinstance(c, BarContainer)}


def test_success_stacks_how_the_trials_ended_with_the_records_counts(run, monkeypatch):
    out, records, _ = run
    saved = catch_saves(monkeypatch)
    plot_success(aggregate(records), out / "success.png", records)
    (success,) = saved
    assert success["cut"] == []
    (ax,) = [a for a in success["figure"].axes if _bars(a)]
    bars = _bars(ax)
    assert list(bars) == ["success", "collision", "wall", "timeout", "diverged"]  # the registry's order
    for i, (method, ends) in enumerate(ENDS.items()):
        bottom = 0.0
        for outcome, patches in bars.items():
            share = 100 * ends.count(outcome) / len(ends)  # counted here, from the outcomes written
            assert patches[i].get_height() == pytest.approx(share), (method, outcome)
            assert patches[i].get_y() == pytest.approx(bottom), (method, outcome)  # stacked in order
            bottom += share
        assert bottom == pytest.approx(100.0)
    # the success share's Wilson 95 % interval, recounted with scipy's
    (bars_ci,) = [c for c in ax.containers if isinstance(c, ErrorbarContainer)]
    (segments,) = bars_ci.lines[2]
    for i, (seg, ends) in enumerate(zip(segments.get_segments(), ENDS.values(), strict=True)):
        k = ends.count("success")
        ci = binomtest(k, len(ends)).proportion_ci(0.95, method="wilson")
        assert seg[:, 0] == pytest.approx([i, i])
        # z = 1.96 here, scipy's exact 1.95996...: the same to 0.001 points
        assert sorted(seg[:, 1]) == pytest.approx([100 * ci.low, 100 * ci.high], abs=1e-3)
    # every label whole on its tick (wrapped, not cut), the scenes and seeds in the title
    ticks = [t.get_text() for t in ax.get_xticklabels()]
    assert [squeeze(t) for t in ticks] == ["a", squeeze(LONG)]
    assert "\n" in ticks[1]
    title = " ".join(ax.get_title().split())
    assert "protocol seeds 0..9 (1 scripted opponent, aimed motion)" in title
    (legend,) = success["figure"].legends
    assert [t.get_text() for t in legend.get_texts()][:5] == list(bars)
    # no diverged trial, no diverged segment; the four protocol endings always
    saved.clear()
    mine = [r for r in records if r["method"] == LONG]
    plot_success(aggregate(mine), out / "success.png", mine)
    assert list(_bars(saved[0]["figure"].axes[0])) == ["success", "collision", "wall", "timeout"]


def test_an_outcome_this_process_does_not_know_is_drawn_as_other(run, monkeypatch):
    out, records, _ = run
    records = [{**r, "outcome": "stalled"} if r["seed"] == 0 else r for r in records]  # a plugin's
    saved = catch_saves(monkeypatch)
    plot_success(aggregate(records), out / "success.png", records)
    ax = saved[0]["figure"].axes[0]
    bars = _bars(ax)
    assert [p.get_height() for p in bars["other"]] == pytest.approx([10.0, 10.0])
    assert [p.get_height() for p in bars["success"]] == pytest.approx([40.0, 60.0])


def _panels(fig):
    return [ax for ax in fig.axes if ax.get_xlabel() == "x (m)"]


def test_trajectories_show_the_seeds_asked_for_each_named(run, monkeypatch):
    out, records, poses = run
    saved = catch_saves(monkeypatch)
    assert plot_trajectories(records, out, out / "t.png", seeds=[7, 2, 9]) == 6
    (trajectories,) = saved
    assert trajectories["cut"] == []
    fig = trajectories["figure"]
    panels = _panels(fig)
    assert [squeeze(ax.get_title()) for ax in panels] == ["a", squeeze(LONG)]  # whole, wrapped
    for ax, (method, ends) in zip(panels, ENDS.items(), strict=True):
        key = [t.get_text() for t in ax.get_legend().get_texts()]
        assert key == [f"protocol seed {s}: {ends[s]}" for s in (7, 2, 9)]
        # each seed's robot path is its log's, in its own colour
        paths = {line.get_label(): line for line in ax.lines if line.get_label() in key}
        for s in (7, 2, 9):
            line = paths[f"protocol seed {s}: {ends[s]}"]
            np.testing.assert_array_equal(line.get_xydata(), poses[(method, s)][:, :2])
        assert len({str(line.get_color()) for line in paths.values()}) == 3
    said = "Trajectories, protocol seeds 2, 7, 9 (1 scripted opponent, aimed motion)"
    assert any(" ".join(t.split()) == said for t in trajectories["titles"]), trajectories["titles"]
    # write_report's default: the first three seeds
    saved.clear()
    write_report(records, out)
    fig = next(s for s in saved if ".trajectories." in s["path"])["figure"]
    assert [t.get_text().split(":")[0] for t in _panels(fig)[0].get_legend().get_texts()] == [
        "protocol seed 0", "protocol seed 1", "protocol seed 2"]


def test_a_fixed_scene_is_named_with_its_seed(tmp_path, monkeypatch):
    (tmp_path / "logs").mkdir()
    records = [record("ruf", 0, "success", scenario="crossing")]
    make_log(tmp_path / records[0]["log"], 0)
    saved = catch_saves(monkeypatch)
    write_report(records, tmp_path)
    success, trajectories = saved
    title = " ".join(success["figure"].axes[0].get_title().split())
    assert "scene crossing, seed 0 (scripted opponents)" in title
    assert [t.get_text() for t in _panels(trajectories["figure"])[0].get_legend().get_texts()] == [
        "crossing, seed 0: success"]
    assert any("scene crossing, seed 0" in " ".join(t.split()) for t in trajectories["titles"])


def test_a_field_panel_and_a_heatmap_wrap_long_labels_and_name_the_scene(tmp_path, monkeypatch):
    from ovruf.report.fieldplot import field_plot
    from ovruf.report.sweep import write_summary
    from ovruf.scenes.files import load_scenario
    from ovruf.study.sweep import parse_sweep

    saved = catch_saves(monkeypatch)
    longer = LONG + ",gamma_threshold=0.5,R=0.9,r=0.2"  # wider than its 5.6 in panel at 12 pt
    field_plot([longer, "ruf"], load_scenario("crossing"), 1.0, tmp_path / "f.png", grid=0.5)
    (s,) = saved
    assert s["cut"] == []
    assert [squeeze(ax.get_title()) for ax in s["figure"].axes] == [squeeze(longer), "ruf"]
    assert any(" ".join(t.split()).startswith("heading F over the field: crossing at t = 1 s")
               for t in s["titles"])

    saved.clear()
    sweep = parse_sweep({"method": "ovruf", "seeds": {"count": 3},
                         "grid": {"interference_min_speed": [0.05, 0.2], "gamma_threshold": [0.5, 0.8]}})
    records = [record(c.label, s, "success") for c in sweep.configurations for s in range(3)]
    write_summary(sweep, records, tmp_path / "sweep")
    (s,) = saved
    assert s["cut"] == []
    (title,) = [t for t in s["titles"] if t.startswith("ovruf")]
    assert " ".join(title.split()) == ("ovruf: success rate of each cell's 3 trials, protocol seeds 0..2 "
                                       "(1 scripted opponent, aimed motion)")


def test_a_panels_key_goes_to_the_corner_that_hides_the_fewest_points():
    from ovruf.report.summary import _quiet_corner

    rng = np.random.default_rng(0)
    everywhere = rng.uniform([-2.5, -2.0], [2.5, 2.0], size=(4000, 2))
    # by hand: the lower right box of a 3-row key is x >= 0.25 m, y <= -2 + 4 * (3 * 0.065 + 0.04) m
    bare = everywhere[~((everywhere[:, 0] >= 0.25) & (everywhere[:, 1] <= -1.06))]
    assert _quiet_corner(bare, 3) == "lower right"
    assert _quiet_corner(np.array([[-2.0, -1.9], [-1.5, -1.5]]), 3) == "upper left"  # ties: the first
    assert _quiet_corner(np.array([[-2.0, 1.9], [-2.0, -1.9]]), 3) == "upper right"
