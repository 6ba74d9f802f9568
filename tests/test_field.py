"""`ovruf field`: the plotted arrows are navigation's F at the grid points, computed independently."""

import imageio.v3 as iio
import numpy as np
import pytest

from ovruf.cli import main
from ovruf.navigation import fruf, ov_ruf, parse_method, ruf
from ovruf.report.fieldplot import field_grid, field_plot, grid_points
from ovruf.scenes.files import load_scenario

SINGLE = {"ruf": ruf, "fruf": fruf, "ovruf": ov_ruf}


def _expected(name, scenario, time, X, Y):
    """F and case from the one-obstacle functions on the nearest opponent, picked here by hand."""
    H = np.stack([X.ravel(), Y.ravel()], axis=-1)
    pos, vel = scenario.opponent_states(time)
    d = np.linalg.norm(H[:, None, :] - np.asarray(pos)[None], axis=-1)
    j = np.argmin(d, axis=1)
    T = np.broadcast_to(np.asarray(scenario.target, float), H.shape)
    F, case = SINGLE[name](H, T, np.asarray(pos)[j], np.asarray(vel)[j], parse_method(name).params)
    return F, np.asarray(case)


def test_plot_written_and_arrows_equal_navigation(tmp_path):
    scenario = load_scenario("crowd")  # several opponents: the nearest-obstacle choice matters
    out = tmp_path / "f.png"
    grids, quivers = field_plot(["ruf", "fruf", "ovruf"], scenario, 1.5, out, grid=0.25)
    img = iio.imread(out)
    assert img.ndim == 3 and img.shape[1] > img.shape[0] > 200  # three panels side by side
    for name, g, q in zip(("ruf", "fruf", "ovruf"), grids, quivers, strict=True):
        F, case = _expected(name, scenario, 1.5, g.X, g.Y)
        np.testing.assert_allclose(g.U.ravel(), F[:, 0], atol=1e-12)
        np.testing.assert_allclose(g.V.ravel(), F[:, 1], atol=1e-12)
        np.testing.assert_array_equal(g.case.ravel(), case)
        # What matplotlib draws: the quiver's own U, V and colour array.
        np.testing.assert_allclose(np.asarray(q.U), F[:, 0], atol=1e-12)
        np.testing.assert_allclose(np.asarray(q.V), F[:, 1], atol=1e-12)
        np.testing.assert_array_equal(np.asarray(q.get_array()), case)
    # The methods disagree somewhere near the opponents, or the picture would show nothing.
    assert np.abs(grids[0].U - grids[2].U).max() > 0.1


def test_far_from_every_opponent_the_field_points_at_the_target():
    scenario = load_scenario("crossing")
    g = field_grid("ovruf", scenario, 0.0, spacing=0.5)
    pos, _ = scenario.opponent_states(0.0)
    H = np.stack([g.X.ravel(), g.Y.ravel()], axis=-1)
    far = np.linalg.norm(H[:, None] - np.asarray(pos)[None], axis=-1).min(axis=1) > 0.8 + 1e-9
    A = np.asarray(scenario.target) - H[far]
    A /= np.linalg.norm(A, axis=1, keepdims=True)
    np.testing.assert_allclose(np.stack([g.U.ravel()[far], g.V.ravel()[far]], -1), A, atol=1e-12)
    assert (g.case.ravel()[far] == 5).all()
    assert far.sum() > 0.8 * far.size


def test_grid_covers_the_field_inside_the_walls():
    X, Y = grid_points(0.5)
    assert X.shape == (8, 10)
    assert X.min() == pytest.approx(-2.25) and X.max() == pytest.approx(2.25)
    assert Y.min() == pytest.approx(-1.75) and Y.max() == pytest.approx(1.75)


def test_window_limits_the_grid_and_keeps_the_arrows():
    scenario = load_scenario("crossing")
    g = field_grid("ovruf", scenario, 2.6, spacing=0.1, window=(-1.5, 2.5, -1.25, 1.25))
    assert g.X.shape == (25, 40)
    assert -1.5 < g.X.min() < g.X.max() < 2.5 and -1.25 < g.Y.min() < g.Y.max() < 1.25
    F, case = _expected("ovruf", scenario, 2.6, g.X, g.Y)
    np.testing.assert_allclose(np.stack([g.U.ravel(), g.V.ravel()], -1), F, atol=1e-12)
    np.testing.assert_array_equal(g.case.ravel(), case)


def test_cli_writes_png(tmp_path):
    out = tmp_path / "cli.png"
    assert main(["field", "--method", "ruf,ovruf:weights=3/2/3/1,R=0.9", "--scenario", "head_on",
                 "--time", "1", "--grid", "0.5", "--out", str(out)]) == 0
    assert iio.imread(out).shape[1] > 400


@pytest.mark.parametrize("argv, words", [
    (["--scenario", "nowhere"], "unknown scenario"),
    (["--method", "zigzag"], "zigzag"),
    (["--time", "-1"], "--time"),
    (["--window=-3,1,-1,1"], "inside the field"),
    (["--window", "1,2,3"], "four numbers"),
])
def test_cli_bad_input_exits_2_without_traceback(tmp_path, capsys, argv, words):
    assert main(["field", "--out", str(tmp_path / "x.png"), *argv]) == 2
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err
    assert not (tmp_path / "x.png").exists()


def test_a_field_plot_of_apf_R_1_2_draws_R_1_2(tmp_path):
    """The rings are the method's own (Method.rings), not OV-RUF's default R = 0.8 m."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    from ovruf.report.fieldplot import draw_field

    scenario = load_scenario("crossing")
    (g,), _ = field_plot(["apf:R=1.2"], scenario, 0.0, tmp_path / "apf.png", grid=0.5)
    assert (g.r, g.R) == (0.25, 1.2)
    fig, ax = plt.subplots()
    draw_field(ax, g)
    dashed = [p.radius for p in ax.patches if isinstance(p, Circle) and p.get_linestyle() == "--"]
    plt.close(fig)
    assert dashed == [1.2] * scenario.n_opponents


def test_the_legend_names_each_panels_radius_when_they_differ():
    from ovruf.report.fieldplot import legend_handles

    scenario = load_scenario("crossing")
    grids = [field_grid(m, scenario, 0.0, spacing=0.5) for m in ("ruf", "apf:R=1.2", "ovruf:r=0.3")]
    labels = [h.get_label() for h in legend_handles(grids)]
    assert "r = 0.25 m (ruf, apf:R=1.2), 0.3 m (ovruf:r=0.3)" in labels
    assert "R = 0.8 m (ruf, ovruf:r=0.3), 1.2 m (apf:R=1.2)" in labels
    same = [h.get_label() for h in legend_handles(grids[:1] * 2)]
    assert "r = 0.25 m" in same and "R = 0.8 m" in same


@pytest.mark.parametrize("methods", [["ovruf"], ["ruf", "fruf", "ovruf"]])
def test_the_field_plot_keeps_its_title_and_legend_inside(tmp_path, monkeypatch, methods):
    from figcheck import catch_saves

    saved = catch_saves(monkeypatch)
    field_plot(methods, load_scenario("crossing"), 1.0, tmp_path / "f.png", grid=0.5)
    (s,) = saved
    assert s["cut"] == []
    assert any(t.startswith("heading F over the field") for t in s["titles"])
    assert any("target" in texts for texts in s["legends"])


def _rings(ax):
    from matplotlib.patches import Circle

    # the opponents' bodies are filled discs; the rings are outlines
    return [p.radius for p in ax.patches if isinstance(p, Circle) and not p.get_fill()]


def test_orca_has_no_rings_but_its_own_cases(tmp_path, monkeypatch):
    from figcheck import catch_saves
    from matplotlib.quiver import Quiver

    scenario = load_scenario("crossing")
    saved = catch_saves(monkeypatch)
    field_plot(["ruf", "orca"], scenario, 1.0, tmp_path / "f.png", grid=0.5)
    field_plot(["orca"], scenario, 1.0, tmp_path / "orca.png", grid=0.5)
    both, alone = (s["figure"] for s in saved)
    assert [s["cut"] for s in saved] == [[], []]
    ruf, orca = both.axes
    n = scenario.n_opponents
    assert sorted(_rings(ruf)) == [0.25] * n + [0.8] * n  # RUF's rings r and R round each opponent
    assert _rings(orca) == []
    (q_ruf,), (q_orca,) = ([c for c in ax.get_children() if isinstance(c, Quiver)] for ax in (ruf, orca))
    # both coloured by their cases (ORCA labels a step inside R case 1, else 5, as RUF does)
    g_orca = field_grid("orca", scenario, 1.0, spacing=0.5)
    np.testing.assert_array_equal(np.asarray(q_orca.get_array()), g_orca.case.ravel())
    assert set(g_orca.case.ravel()) == {1, 5} and q_ruf.get_array() is not None
    assert orca.get_title() == "orca (no rings)" and ruf.get_title() == "ruf"
    (legend,) = both.legends
    texts = [t.get_text() for t in legend.get_texts()]
    assert "r = 0.25 m" in texts and "R = 0.8 m" in texts  # RUF's, with no ORCA value beside them
    assert "case 1 inside R" in texts and "case 5 free" in texts  # the two methods' own, shared
    assert not [t for t in texts if "no cases" in t or "reactive" in t]
    # ORCA alone: its cases, and nothing of the rings it does not draw
    (legend,) = alone.legends
    texts = [t.get_text() for t in legend.get_texts()]
    assert not [t for t in texts if t.startswith(("r =", "R ="))]
    assert "case 1 inside R" in texts


def test_each_methods_legend_entries_are_its_own_cases():
    """RUF's case 1 is "inside R", OV-RUF's "reactive": one key entry each, naming its panels, in the
    method's colour; the case both call "free", in the same grey, is one entry."""
    from ovruf.navigation.palette import CASE_RGB
    from ovruf.report.fieldplot import legend_handles

    scenario = load_scenario("crossing")
    grids = [field_grid(m, scenario, 1.5, spacing=0.25) for m in ("ruf", "fruf", "ovruf")]
    assert {2, 5} <= set(grids[2].case.ravel())  # OV-RUF's case 2 shows
    colour = {h.get_label(): tuple(h.get_color()) for h in legend_handles(grids)}
    assert colour["case 1 inside R (ruf, fruf)"] == tuple(CASE_RGB[1])
    assert colour["case 2 reactive, interfering (ovruf)"] == tuple(CASE_RGB[2])
    assert colour["case 5 free"] == tuple(CASE_RGB[5])
    assert not [label for label in colour if label.startswith("case 2") and "ovruf" not in label]
