"""A method's cases are its own: names and colours a plugin declares reach its summary, its video
panels and its field plot, and OV-RUF's meaning of the same numbers never does.

The method here, "slowgo", labels a step 1 "slow" with an opponent within 0.6 m, else 2 "free": its
case 2 is OV-RUF's "reactive, interfering" by number only. "free" names its colour, "slow" takes the
user palette's first.
"""

from __future__ import annotations

import csv

import numpy as np
import pytest

import ovruf
from ovruf.cli import main
from ovruf.engine.batch import TrialSpec, run_trials
from ovruf.navigation import Method, speed_law, unregister_method
from ovruf.navigation.palette import CASE_RGB, PLUGIN_CASE_RGB

FREE = (0x33 / 255, 0xA0 / 255, 0x2C / 255)  # "#33a02c"
NEAR = 0.6  # m
OVRUF_WORDS = ("reactive", "interfering")  # OV-RUF's names of cases 1 to 4


def slowgo(obs, params):
    """Straight at the target, at the speed law's pace, half of it near an opponent."""
    F = obs.T - obs.H
    F = F / np.maximum(np.hypot(F[:, 0], F[:, 1]), 1e-9)[:, None]
    d = np.hypot(*(obs.O - obs.H[:, None, :]).transpose(2, 0, 1))  # (m, K)
    near = (d <= NEAR).any(axis=1) if d.size else np.zeros(len(obs.H), bool)
    v = speed_law(F, obs.theta, obs.HT_norm, obs.v_max)
    return F, np.where(near, 0.5 * v, v), np.where(near, 1, 2)


@pytest.fixture(scope="module")
def method():
    ovruf.register_method("slowgo", slowgo, summary="straight, slower near an opponent",
                          cases={1: "slow", 2: ("free", "#33a02c")}, replace=True)
    yield Method("slowgo")
    unregister_method("slowgo")


@pytest.fixture(scope="module")
def record(method, tmp_path_factory):
    (rec,) = run_trials([TrialSpec(method, 3)], log_dir=tmp_path_factory.mktemp("logs"))
    return rec


def test_the_registry_keeps_the_names_and_colours_it_was_given(method):
    info = method.info
    assert info.case_names == {1: "slow", 2: "free"}
    assert info.case_rgb == {1: PLUGIN_CASE_RGB[0], 2: pytest.approx(FREE)}
    # the user palette is none of the built-in cases' colours
    assert not {tuple(c) for c in PLUGIN_CASE_RGB} & {tuple(c) for c in CASE_RGB[1:]}
    # and the built-ins declare theirs the same way
    assert ovruf.navigation.METHODS["ruf"].case_rgb == {1: tuple(CASE_RGB[1]), 5: tuple(CASE_RGB[5])}


def test_methods_lists_the_cases_with_their_colours(method, capsys):
    import json

    assert main(["methods", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert listed["slowgo"]["cases"] == {"1": "slow", "2": "free"}
    assert listed["slowgo"]["case_colours"] == {"1": "#9466bd", "2": "#33a02c"}
    assert listed["ovruf"]["case_colours"]["2"] == "#e69900"  # OV-RUF's orange stays its own


@pytest.mark.parametrize("cases, words", [
    ({1: ("slow", "green")}, "case 1 (slow): colour expected '#rrggbb'"),
    ({1: ("slow", (1.5, 0, 0))}, "case 1 (slow): colour expected"),
    ({1: ("slow", "#33a02c", "x")}, "case 1: expected a name or (name, colour)"),
    ({1: "a; b"}, "case 1: a name is printable text without ';'"),
])
def test_a_bad_case_declaration_names_the_field_and_the_case(cases, words, tmp_path, capsys):
    with pytest.raises(ValueError, match="^cases: bad's ") as err:
        ovruf.register_method("bad", slowgo, cases=cases)
    assert words in str(err.value)
    # from a plugin file: one line naming the file, exit 2
    plugin = tmp_path / "bad.py"
    plugin.write_text(f"import ovruf\nfrom numpy import zeros\n\novruf.register_method('bad', "
                      f"lambda obs: zeros((len(obs.H), 2)), cases={cases!r})\n")
    assert main(["methods", "--plugin", str(plugin)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"--plugin {plugin}: line 4:" in err and words in err


def test_the_summary_names_the_methods_own_cases(record, tmp_path):
    from ovruf.report.summary import summary_markdown, write_csv
    from ovruf.study.aggregates import aggregate

    case = np.load(record["log"])["case"]
    assert set(case.tolist()) == {1, 2}  # both cases occur on this seed
    (row,) = aggregate([record])
    assert row["case_names"] == "1 slow; 2 free"
    assert row["case2"] == pytest.approx(np.mean(case == 2)) and row["case3"] is None
    write_csv([row], tmp_path / "summary.csv")
    with open(tmp_path / "summary.csv", newline="") as f:
        (got,) = csv.DictReader(f)
    assert got["case_names"] == "1 slow; 2 free" and float(got["case2"]) == pytest.approx(row["case2"])
    md = summary_markdown([row], [])
    head = next(line for line in md.splitlines() if line.startswith("| method | 1 "))
    assert head == "| method | 1 slow | 2 free | min clearance (m) | time in danger |"
    assert not any(word in md for word in OVRUF_WORDS)


def test_a_video_panel_draws_the_methods_own_case_box_and_trail(record, monkeypatch):
    from ovruf.video.render import ComparisonRenderer, TrialLog, world_for_logs

    lg = TrialLog.load(record["log"])
    assert lg.case_names == {1: "1 slow", 2: "2 free"}
    renderer = ComparisonRenderer(world_for_logs([lg]), [lg], panel=(128, 96), fps=10)
    texts = []
    real = type(renderer.font).mask
    monkeypatch.setattr(type(renderer.font), "mask",
                        lambda self, text, *a, **k: texts.append(text) or real(self, text, *a, **k))
    try:
        p = renderer.panels[0]
        vertex_case = lg.case[p.trail_rows]
        np.testing.assert_allclose(p.trail_rgba[vertex_case == 2, :3],
                                   np.tile(FREE, (np.sum(vertex_case == 2), 1)))
        np.testing.assert_allclose(p.trail_rgba[vertex_case == 1, :3],
                                   np.tile(PLUGIN_CASE_RGB[0], (np.sum(vertex_case == 1), 1)))
        k = 0  # the first frame drawn at a step of case 2
        while lg.case[np.searchsorted(lg.t, k / renderer.fps, side="right") - 1] != 2:
            k += 1
        frame = renderer.render_frame(k)
        f = renderer.font
        pad = max(2, f.px // 3)
        y = pad + 2 * f.cell_h + f.cell_h // 2
        # the box's first cell is a space: the backdrop alone, 90 % the case's colour over the field
        pixel = frame[y, pad + f.cell_w // 2].astype(float)
        assert np.abs(pixel - 255 * np.array(FREE)).max() <= 0.1 * 255 + 2, pixel
        assert np.abs(pixel - 255 * CASE_RGB[2]).max() > 100  # not OV-RUF's case 2 orange
    finally:
        renderer.close()
    assert " case 2 free " in texts and not any(w in t for t in texts for w in OVRUF_WORDS)


def test_the_field_plot_colours_and_keys_the_methods_own_cases(method, tmp_path, monkeypatch):
    from figcheck import catch_saves
    from matplotlib.colors import to_rgb
    from matplotlib.quiver import Quiver

    from ovruf.report.fieldplot import field_plot
    from ovruf.scenes.files import load_scenario

    saved = catch_saves(monkeypatch)
    (g,), _ = field_plot([method], load_scenario("crossing"), 1.0, tmp_path / "f.png", grid=0.5)
    (s,) = saved
    fig = s["figure"]
    (ax,) = fig.axes
    assert set(g.case.ravel().tolist()) == {1, 2}
    # no rings (its parameters have no R), but its cases
    assert ax.get_title() == "slowgo (no rings)"
    (q,) = [c for c in ax.get_children() if isinstance(c, Quiver)]
    np.testing.assert_array_equal(np.asarray(q.get_array()), g.case.ravel())
    colours = q.get_facecolors()[:, :3]
    np.testing.assert_allclose(colours[g.case.ravel() == 2], np.tile(FREE, (np.sum(g.case == 2), 1)))
    (legend,) = fig.legends
    key = {t.get_text(): to_rgb(h.get_color()) for t, h in zip(legend.get_texts(), legend.legend_handles,
                                                                strict=True)}
    assert key["case 2 free"] == pytest.approx(FREE)
    assert key["case 1 slow"] == pytest.approx(PLUGIN_CASE_RGB[0])
    assert not any(w in t for t in key for w in OVRUF_WORDS) and not any("no cases" in t for t in key)


def test_a_log_without_case_colours_takes_the_registrys_else_the_user_palette():
    """A log whose meta carries no colours (one written by hand): the registry's entry when its cases
    are the log's, the user palette for a method this process does not know; no cases at all: none,
    so a case box shows its number on grey."""
    from ovruf.errors import UserError
    from ovruf.video.render import TrialLog

    def log(meta):
        n = 3
        return TrialLog.load({"t": np.arange(n) * 0.01, "robot_pose": np.zeros((n, 3)),
                              "opp_pos": np.zeros((n, 0, 2)), "case": np.ones(n, np.int8),
                              "target": np.ones(2), "meta": meta})

    assert log({"method": "ruf", "cases": {"1": "inside R", "5": "free"}}).case_colours == {
        1: tuple(CASE_RGB[1]), 5: tuple(CASE_RGB[5])}
    assert log({"method": "gone", "cases": {"1": "a", "4": "b"}}).case_colours == {
        1: PLUGIN_CASE_RGB[0], 4: PLUGIN_CASE_RGB[1]}
    bare = log({})
    assert bare.case_colours == {} and bare.case_names == {}
    with pytest.raises(UserError, match="meta cases"):
        _ = log({"cases": ["inside R"]}).case_names
    with pytest.raises(UserError, match="case_colours"):
        _ = log({"cases": {"1": "a"}, "case_colours": {"1": "red"}}).case_colours
