"""`ovruf sweep`: the sweep file, its configurations, the summary and the command end to end.

The end-to-end tests run the real engine (MuJoCo) on a few short protocol trials; their summaries are
checked against rates recomputed here from sweep.jsonl with our own Wilson formula.
"""

from __future__ import annotations

import csv
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from ovruf.cli import main
from ovruf.engine.rundir import read_records
from ovruf.errors import UserError
from ovruf.navigation import OVRUFParams
from ovruf.study.sweep import load_sweep, parse_sweep
from ovruf.study.sweep_summary import summarize
from ovruf.util.jsonutil import jsonable

RUNNERS = Path(__file__).resolve().parents[1] / "runners"


def write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def wilson_by_hand(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    # Wilson (1927): centre (p + z^2/2n) / (1 + z^2/n), half-width z sqrt(p(1-p)/n + z^2/4n^2) / (1 + z^2/n).
    p = k / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return centre - half, centre + half


# --------------------------------------------------------------------------------------- the file


def test_grid_is_the_product_of_its_values_with_labels_that_give_the_parameters():
    sweep = parse_sweep({"method": "ovruf", "seeds": {"start": 5, "count": 3},
                         "params": {"r": 0.2},
                         "grid": {"weights": {"1": [1.0, 2.5]}, "R": [0.6, 0.8, 1.0]}}, "s.toml")
    assert sweep.keys == ("weights.1", "R")
    assert list(sweep.seeds) == [5, 6, 7]
    assert len(sweep.configurations) == 6
    labels = [c.label for c in sweep.configurations]
    assert labels[0] == "ovruf:weights=1/2/3/1,R=0.6"
    assert labels[-1] == "ovruf:weights=2.5/2/3/1,R=1"
    for c in sweep.configurations:
        p = c.method.params
        assert p.r == 0.2  # [params] applies to every configuration
        assert p.weights == (c.values["weights.1"], 2.0, 3.0, 1.0)  # only component 1 is swept
        assert p.R == c.values["R"]
    specs = sweep.specs()
    assert len(specs) == 18 and {s.seed for s in specs} == {5, 6, 7}
    # every configuration meets the same seeds
    assert all(sorted(s.seed for s in specs if s.method == c.method) == [5, 6, 7]
               for c in sweep.configurations)


def test_labels_parse_back_to_the_same_method():
    from ovruf.navigation import parse_method

    sweep = parse_sweep({"method": "ovruf", "seeds": {"count": 1},
                         "grid": {"weights": [[1, 1, 1, 0.5]], "gamma_threshold": [0.5, 1.25]}})
    for c in sweep.configurations:
        assert parse_method(c.label).params == c.method.params


def test_random_search_is_seeded_within_bounds_and_log_uniform_when_asked():
    doc = {"method": "ovruf", "seeds": {"count": 2},
           "random": {"n_samples": 200, "seed": 3, "R": {"low": 0.5, "high": 1.5},
                      "interference_min_speed": {"low": 0.001, "high": 1.0, "log": True}}}
    a = parse_sweep(doc)
    b = parse_sweep(doc)
    assert [c.label for c in a.configurations] == [c.label for c in b.configurations]
    other = parse_sweep({**doc, "random": {**doc["random"], "seed": 4}})
    assert [c.label for c in other.configurations] != [c.label for c in a.configurations]
    R = np.array([c.method.params.R for c in a.configurations])
    v = np.array([c.method.params.interference_min_speed for c in a.configurations])
    assert len(R) == 200 and R.min() >= 0.5 and R.max() <= 1.5
    assert v.min() >= 0.001 and v.max() <= 1.0
    # log-uniform: about half the draws below the geometric mean 0.0316, far fewer below the
    # arithmetic midpoint 0.5005 than a uniform draw would give (half)
    assert 0.35 < np.mean(v < math.sqrt(0.001)) < 0.65
    assert np.mean(v > 0.5005) < 0.2
    assert 0.35 < np.mean(R < 1.0) < 0.65


def test_the_weight_study_is_a_two_parameter_grid_of_distinct_weights():
    weights = load_sweep(RUNNERS / "sweep_weights.toml")
    assert weights.method == "ovruf" and weights.mode == "grid" and len(weights.keys) == 2
    assert len({c.method.params.weights for c in weights.configurations}) == len(weights.configurations)
    assert OVRUFParams().weights in {c.method.params.weights for c in weights.configurations}


def test_the_velocity_ablation_sets_the_spec_against_never_interfering():
    # interference_min_speed = inf: |Vo| >= inf never holds, so no obstacle ever interferes
    ablation = load_sweep(RUNNERS / "sweep_velocity_ablation.toml")
    speeds = [c.method.params.interference_min_speed for c in ablation.configurations]
    assert speeds == [OVRUFParams().interference_min_speed, math.inf]
    assert ablation.configurations[0].method.params == OVRUFParams()  # "as specified"


BAD = [
    ('method = "warp"\nseeds = {count = 2}\n[grid]\nr = [0.2]\n', "method", "unknown method 'warp'"),
    ('method = "ovruf"\nseeds = {count = 2}\n[grid]\nradius = [0.2]\n', "radius", "not a parameter"),
    ('method = "ovruf"\nseeds = {count = 2}\n[grid]\n', "grid", "empty"),
    ('method = "ovruf"\nseeds = {count = 2}\n[grid]\nr = []\n', "grid.r", "empty"),
    ('method = "ovruf"\nseeds = {count = 2}\n[grid]\nr = [0.2, 0.9]\n', "R: must exceed r", "0.9"),
    ('method = "ovruf"\nseeds = {count = 0}\n[grid]\nr = [0.2]\n', "seeds.count", ">= 1"),
    ('method = "ovruf"\n[grid]\nr = [0.2]\n', "seeds", "required"),
    ('method = "ovruf"\nseeds = {count = 2}\nr = 0.3\n[grid]\nR = [1.0]\n', "r", "unknown key"),
    ('method = "ovruf"\nseeds = {count = 2}\n', "grid", "exactly one of [grid] and [random]"),
    ('method = "ovruf"\nseeds = {count = 2}\n[random]\nn_samples = 3\nR = {low = 2, high = 1}\n',
     "random.R", "low must be below high"),
    ('method = "ruf"\nseeds = {count = 2}\n[grid]\nweights.1 = [1.0]\n', "weights", "not a parameter"),
    ('method = "ovruf"\nseeds = {count = 2}\n[grid]\nweights.7 = [1.0]\n', "grid.weights.7", "out of range"),
    ('method = "ovruf"\nseeds = {count = 2\n', "invalid TOML", ""),
]


@pytest.mark.parametrize("text, key, why", BAD, ids=[f"bad{i}" for i in range(len(BAD))])
def test_a_bad_sweep_file_is_a_user_error_naming_the_file_and_the_key(tmp_path, text, key, why):
    path = write(tmp_path / "bad.toml", text)
    with pytest.raises(UserError) as info:
        load_sweep(path)
    message = str(info.value)
    assert message.startswith(str(path)) and key in message and why in message
    assert len(message) < 300


@pytest.mark.parametrize("text", [BAD[0][0], BAD[1][0], BAD[2][0]], ids=["method", "parameter", "grid"])
def test_the_command_exits_2_with_one_line_on_a_bad_config(tmp_path, capsys, text):
    path = write(tmp_path / "bad.toml", text)
    assert main(["sweep", "--config", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count("\n") == 1
    assert err.startswith("ovruf sweep: error: ") and str(path) in err
    assert not (tmp_path / "out" / "sweep.jsonl").exists()


@pytest.mark.parametrize("opponents", [29, 99])
def test_too_many_opponents_exit_2_before_anything_is_written(tmp_path, capsys, opponents):
    # 28 homes in the world: more opponents failed in build_world, after run.json was written
    path = write(tmp_path / "many.toml", f'method = "ruf"\nseeds = {{count = 1}}\n'
                 f'opponents = {opponents}\n[grid]\nR = [0.8]\n')
    out = tmp_path / "out"
    assert main(["sweep", "--config", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == (f"ovruf sweep: error: {path}: opponents: at most 28 opponents fit the world, "
                   f"got {opponents}\n")
    assert not out.exists()


def test_the_most_opponents_that_fit_are_accepted():
    sweep = parse_sweep({"method": "ruf", "seeds": {"count": 1}, "opponents": 28, "grid": {"R": [0.8]}})
    assert sweep.opponents == 28 and sweep.specs()[0].scenario.n_opponents == 28


def test_opponents_beside_a_fixed_scenario_must_be_the_scenes_own(tmp_path):
    from ovruf.scenes.files import load_scenario

    n = load_scenario("crossing").n_opponents
    base = {"method": "ruf", "seeds": {"count": 1}, "scenario": "crossing", "grid": {"R": [0.8]}}
    plain, given = parse_sweep(base), parse_sweep({**base, "opponents": n})  # as ovruf trials takes it
    assert given.specs() == plain.specs() and given.specs()[0].scenario.n_opponents == n
    with pytest.raises(UserError, match=rf"opponents: a fixed scenario sets its own opponents \({n}\)"):
        parse_sweep({**base, "opponents": n + 1})


def test_a_missing_sweep_file_exits_2(tmp_path, capsys):
    assert main(["sweep", "--config", str(tmp_path / "none.toml"), "--out", str(tmp_path / "o")]) == 2
    assert "no such sweep file" in capsys.readouterr().err


# ------------------------------------------------------------------------------------------ summary


def record(label, seed, outcome, time=None):
    return {"method": label, "seed": seed, "outcome": outcome, "time_to_goal": time,
            "path_length": 4.0, "path_ratio": 1.0, "case_shares": [0, 0, 0, 0, 1], "steps": 100}


def test_summary_is_best_first_by_rate_then_lower_bound_then_time():
    sweep = parse_sweep({"method": "ovruf", "seeds": {"count": 8}, "grid": {"R": [0.6, 0.8, 1.0, 1.2]}})
    a, b, c, d = (cfg.label for cfg in sweep.configurations)
    records = (
        [record(a, s, "success", 7.0) for s in range(3)] + [record(a, 3, "collision")]        # 3/4
        + [record(b, s, "success", 9.0) for s in range(6)] + [record(b, s, "timeout") for s in (6, 7)]  # 6/8
        + [record(c, s, "success", 6.0) for s in range(3)] + [record(c, 3, "wall")]           # 3/4, faster
        + [record("ovruf:R=9", 0, "success", 1.0)]                                            # not ours
    )
    rows = summarize(sweep, records)
    # b ties a and c at 75 % but has the higher Wilson lower bound (8 trials); c is faster than a;
    # d has no records yet; the stranger is left out.
    assert [r["method"] for r in rows] == [b, c, a]
    assert [r["rank"] for r in rows] == [1, 2, 3]
    assert rows[0]["R"] == 0.8 and rows[0]["trials"] == 8 and rows[0]["successes"] == 6
    assert rows[0]["success_ci_low"] == pytest.approx(wilson_by_hand(6, 8)[0])
    assert rows[1]["mean_time_to_goal"] == 6.0 and rows[1]["wall_rate"] == 0.25


def test_a_line_cut_short_by_a_crash_is_dropped_and_truncated(tmp_path):
    path = tmp_path / "sweep.jsonl"
    path.write_text('{"method": "a", "seed": 0, "outcome": "wall"}\n{"method": "a", "se', encoding="utf-8")
    assert read_records(path) == [{"method": "a", "seed": 0, "outcome": "wall"}]
    assert path.read_text(encoding="utf-8") == '{"method": "a", "seed": 0, "outcome": "wall"}\n'


def test_records_hold_undefined_metrics_as_null_and_infinite_parameters_as_inf():
    # one encoder for trials.jsonl and sweep.jsonl: JSON has no NaN; a parameter of inf must stay inf
    from ovruf.engine.rundir import record_line

    sweep = load_sweep(RUNNERS / "sweep_velocity_ablation.toml")
    never = sweep.configurations[1]
    rec = {"method": never.label, "seed": 0, "outcome": "timeout", "time_to_goal": math.nan,
           "min_clearance": math.inf, "case_shares": [0.5, -math.inf], "params": {"r": 0.25},
           "sweep": jsonable(never.values)}
    line = record_line(rec)
    assert line.endswith("}\n") and line.count("\n") == 1
    back = json.loads(line)
    assert back["time_to_goal"] is None and back["min_clearance"] is None
    assert back["case_shares"] == [0.5, None]
    assert back["sweep"] == {"interference_min_speed": "inf"}
    assert float(back["sweep"]["interference_min_speed"]) == math.inf
    manifest = sweep.manifest()["configurations"][never.label]
    assert manifest["interference_min_speed"] == "inf"  # run.json keeps it too, for --resume


# ------------------------------------------------------------------------------------- end to end

SMALL = """
method = "ovruf"
seeds = { start = 0, count = 3 }
[grid]
weights.1 = [1.0, 3.0]
R = [0.6, 0.8]
"""


def lines(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines()]


@pytest.fixture(scope="module")
def small_sweep(tmp_path_factory):
    root = tmp_path_factory.mktemp("sweep")
    config = write(root / "small.toml", SMALL)
    out = root / "out"
    assert main(["sweep", "--config", str(config), "--out", str(out), "--threads", "2"]) == 0
    return config, out


def test_a_small_sweep_end_to_end_summary_rates_match_sweep_jsonl(small_sweep):
    config, out = small_sweep
    records = lines(out / "sweep.jsonl")
    assert len(records) == 4 * 3
    assert len({(r["method"], r["seed"]) for r in records}) == 12
    for r in records:
        assert set(r["sweep"]) == {"weights.1", "R"}
        assert r["params"]["R"] == r["sweep"]["R"] and r["params"]["weights"][0] == r["sweep"]["weights.1"]
    with open(out / "summary.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert [row["rank"] for row in rows] == ["1", "2", "3", "4"]
    assert {row["method"] for row in rows} == {r["method"] for r in records}
    for row in rows:
        mine = [r for r in records if r["method"] == row["method"]]
        k = sum(r["outcome"] == "success" for r in mine)
        assert int(row["trials"]) == len(mine) == 3 and int(row["successes"]) == k
        assert float(row["success_rate"]) == pytest.approx(k / 3)
        low, high = wilson_by_hand(k, 3)
        assert float(row["success_ci_low"]) == pytest.approx(low)
        assert float(row["success_ci_high"]) == pytest.approx(high)
        times = [r["time_to_goal"] for r in mine if r["outcome"] == "success"]
        if times:
            assert float(row["mean_time_to_goal"]) == pytest.approx(sum(times) / len(times))
        else:
            assert row["mean_time_to_goal"] == ""
        assert float(row["collision_rate"]) == pytest.approx(
            sum(r["outcome"] == "collision" for r in mine) / 3)
    rates = [float(row["success_rate"]) for row in rows]
    assert rates == sorted(rates, reverse=True)
    md = (out / "summary.md").read_text(encoding="utf-8")
    for row in rows:
        assert f"`{row['method']}`" in md
    assert "heatmap.png" in md


def test_a_two_parameter_grid_draws_a_heatmap(small_sweep):
    import matplotlib.image

    _, out = small_sweep
    image = matplotlib.image.imread(out / "heatmap.png")
    assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100
    assert np.std(image[..., :3]) > 0.05  # something is drawn


def test_resume_after_a_crash_loses_nothing_and_duplicates_nothing(small_sweep, tmp_path, capsys):
    config, first = small_sweep
    full = lines(first / "sweep.jsonl")
    out = tmp_path / "out"
    out.mkdir()
    kept = (first / "sweep.jsonl").read_text(encoding="utf-8").splitlines(keepends=True)[:5]
    (out / "sweep.jsonl").write_text("".join(kept) + kept[5 - 1][:20], encoding="utf-8")  # cut line
    # without --resume an existing sweep.jsonl is never overwritten
    assert main(["sweep", "--config", str(config), "--out", str(out)]) == 2
    assert "--resume" in capsys.readouterr().err
    assert main(["sweep", "--config", str(config), "--out", str(out), "--resume"]) == 0
    resumed = lines(out / "sweep.jsonl")
    assert len(resumed) == len(full)
    key = lambda r: (r["method"], r["seed"])  # noqa: E731
    assert sorted(resumed, key=key) == sorted(full, key=key)  # bit-identical records
    assert resumed[:5] == full[:5]  # the finished trials were kept as they were
    # the summary does not depend on the order the trials arrived in, to the last bit
    assert (out / "summary.csv").read_bytes() == (first / "summary.csv").read_bytes()


def test_summary_md_gives_the_paired_test_against_the_best(tmp_path):
    from ovruf.report.sweep import write_summary

    sweep = parse_sweep({"method": "ovruf", "seeds": {"count": 4}, "grid": {"R": [0.6, 0.8]}})
    a, b = (cfg.label for cfg in sweep.configurations)
    records = ([record(a, s, "success", 7.0) for s in (0, 1, 2)] + [record(a, 3, "collision")]
               + [record(b, s, "success", 7.0) for s in (0, 3)] + [record(b, s, "collision") for s in (1, 2)])
    rows = write_summary(sweep, records, tmp_path)
    assert [r["method"] for r in rows] == [a, b]
    # seeds 1 and 2: only a succeeded; seed 3: only b. Exact McNemar: 2 * P(X <= 1 | 3, 1/2) = 1.
    line = next(line for line in (tmp_path / "summary.md").read_text().splitlines() if f"`{b}`" in line)
    cells = [c.strip() for c in line.strip(" |").split(" | ")]
    # one test: Holm's adjustment leaves it as it is
    assert cells[-2:] == ["1 (2 / 1)", "1"]
    assert not (tmp_path / "heatmap.png").exists()  # one parameter: no heatmap


def test_the_ablation_never_interferes_end_to_end():
    # the TOML `inf` reaches the navigation: cases 2 and 4 (interfering) never fire, while OV-RUF as
    # specified uses them on the same seeds
    import tomllib

    from ovruf.engine.backends import run_specs

    doc = tomllib.loads((RUNNERS / "sweep_velocity_ablation.toml").read_text(encoding="utf-8"))
    doc["seeds"] = {"start": 0, "count": 6}
    sweep = parse_sweep(doc, "ablation")
    records = run_specs(sweep.specs(), threads=2)
    spec, never = (sweep.configurations[0].label, sweep.configurations[1].label)
    interfering = {label: sum(r["case_shares"][1] + r["case_shares"][3] for r in records
                              if r["method"] == label) for label in (spec, never)}
    assert interfering[never] == 0.0
    assert interfering[spec] > 0.0


def test_the_heatmap_cells_and_its_colour_bar_are_both_percent(tmp_path, monkeypatch):
    from figcheck import catch_saves
    from matplotlib.image import AxesImage

    from ovruf.report.sweep import write_summary

    saved = catch_saves(monkeypatch)
    sweep = parse_sweep({"method": "ovruf", "seeds": {"count": 4},
                         "grid": {"R": [0.6, 0.8], "r": [0.2, 0.25]}})
    wins = dict(zip((c.label for c in sweep.configurations), (4, 3, 1, 0), strict=True))
    records = [record(label, s, "success" if s < k else "collision", 7.0 if s < k else None)
               for label, k in wins.items() for s in range(4)]
    write_summary(sweep, records, tmp_path)
    (s,) = saved
    assert s["cut"] == []
    fig = s["figure"]
    heat, bar = fig.axes  # the cells, then the colour bar
    (image,) = [a for a in heat.get_children() if isinstance(a, AxesImage)]
    shown = np.ma.filled(image.get_array(), np.nan)
    cells = {}
    for text in heat.texts:
        x, y = text.get_position()
        cells[(round(y), round(x))] = text.get_text()
    # By hand: 4, 3, 1 and 0 successes of 4 are 100, 75, 25 and 0 %.
    assert sorted(cells.values()) == ["0 %", "100 %", "25 %", "75 %"]
    for (i, j), label in cells.items():
        assert float(label.removesuffix(" %")) == pytest.approx(shown[i, j])  # the colour is the number
    assert image.norm.vmin == 0 and image.norm.vmax == 100
    assert bar.get_ylim() == pytest.approx((0, 100))
    assert "%" in bar.get_ylabel()


def test_resume_refuses_a_record_of_another_configuration(small_sweep, tmp_path, capsys):
    # a record whose parameters are not its label's in run.json would be pooled into that label's row
    config, first = small_sweep
    out = tmp_path / "out"
    shutil.copytree(first, out)
    records = lines(out / "sweep.jsonl")
    R = records[3]["params"]["R"]
    records[3]["params"]["R"] = R + 0.25
    text = "".join(json.dumps(r) + "\n" for r in records)
    (out / "sweep.jsonl").write_text(text, encoding="utf-8")
    assert main(["sweep", "--config", str(config), "--out", str(out), "--resume"]) == 2
    err = capsys.readouterr().err
    assert err == (f"ovruf sweep: error: --resume: {out / 'sweep.jsonl'}: line 4: label "
                   f"{records[3]['method']!r} has other parameters than in run.json (R: {R + 0.25} there, "
                   f"{R} in run.json); remove the line or use another --out\n")
    assert (out / "sweep.jsonl").read_text(encoding="utf-8") == text
