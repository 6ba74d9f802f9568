"""The run's pictures: labels that wrap instead of being cut, and every plot naming its scenes and seeds.

Records here are written by hand, so that what a plot says is checked against what the test wrote."""

from figcheck import catch_saves
from hypothesis import given, settings
from hypothesis import strategies as st

from ovruf.report.labels import BREAK_AFTER, FINER, run_caption, seed_list, wrap_label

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
    assert run_caption(protocol) == "protocol seeds 0..5 (3 aimed scripted opponents)"
    assert run_caption(protocol, seeds=[5, 0]) == "protocol seeds 0, 5 (3 aimed scripted opponents)"
    random = [{**r, "scenario": r["scenario"] + ":random", "opponent_motion": "random",
               "opponent_behavior": "pursue", "perception": "realistic"} for r in protocol[:1]]
    assert run_caption(random) == "protocol seed 0 (3 random pursue opponents; seen through realistic)"
    fixed = [{"seed": 0, "scenario": "crossing", "opponent_behavior": "scripted", "perception": "none"}]
    assert run_caption(fixed) == "scene crossing, seed 0 (scripted opponents)"
    assert run_caption([{"seed": 1}, {"seed": 2}]) == "seeds 1, 2"  # records that name no scene


# ---------------------------------------------------------------------------------------------------
# Plots from records written by hand


def record(method, seed, outcome, scenario=None):
    return {"method": method, "seed": seed, "outcome": outcome, "opponent_behavior": "scripted",
            "scenario": scenario or f"protocol:{seed}", "n_opponents": 1, "opponent_motion": "aimed",
            "time_to_goal": 7.0 if outcome == "success" else None, "path_length": 4.0, "path_ratio": 1.0,
            "case_shares": [0.4, 0.3, 0.1, 0.05, 0.15], "steps": 700, "min_clearance": 0.3,
            "danger_share": 0.01, "turning_effort": 0.2, "energy": 3.0,
            "log": f"logs/{method.replace(':', '_').replace('/', '_').replace(',', '_')}_{seed}.npz"}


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
                                       "(1 aimed scripted opponents)")
