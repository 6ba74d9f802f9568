"""runners/bench.py flags what is not to be quoted: a figure measured at a load above the core count
(the load reader is injected: a fake /proc/loadavg), and a ratio above its ceiling."""

import json
import math
import os
import sys

from conftest import REPO

sys.path.insert(0, str(REPO / "runners"))  # the bench modules import their siblings
import bench  # noqa: E402
import bench_trust  # noqa: E402

TINY = dict(trials=1, methods=("ruf",), repeats=1, control_steps=2, render=False, nav_robots=5,
            nav_repeats=2, vector_envs=0, navground=False, compile=False, single_env_steps=0)
# the figures the tiny run measures (render, vector env, single env, navground and compile are off:
# NaN)
MEASURED = {"physics_limit_steps_per_s", "closed_loop_steps_per_s", "closed_loop_ratio", "protocol_seconds",
            "navigation_us_per_robot", "cpu_ms_per_trial", "perception_ratio"}


def _fake_loadavg(tmp_path, one_minute: float):
    path = tmp_path / "loadavg"
    path.write_text(f"{one_minute:.2f} 0.50 0.25 2/180 4242\n")
    return path


def test_the_load_is_read_from_the_first_field_and_without_the_file_from_the_os(tmp_path):

    assert bench_trust.read_load(str(_fake_loadavg(tmp_path, 7.25))) == 7.25
    assert bench_trust.read_load(str(tmp_path / "absent")) == os.getloadavg()[0]


def test_a_run_whose_load_exceeds_the_cores_is_flagged_in_the_json_and_the_printout(tmp_path, monkeypatch,
                                                                                   capsys):

    cores = os.cpu_count()
    loadavg = _fake_loadavg(tmp_path, cores + 0.5)
    real = bench.bench

    def tiny(**kw):  # main's sizes shrunk, with the load read from the fake file
        return real(threads=kw["threads"], load_reader=lambda: bench_trust.read_load(str(loadavg)),
                    **TINY)

    monkeypatch.setattr(bench, "bench", tiny)
    out = tmp_path / "bench.json"
    assert bench.main(["--quick", "--no-render", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    flagged = data["not_to_quote"]
    assert set(flagged) == MEASURED  # not the count (protocol_trials) nor the figures never measured
    for why in flagged.values():
        assert f"load average {cores + 0.5:.2f} above the {cores} cores" in why
    printed = capsys.readouterr().out
    for key in MEASURED:
        assert f"NOT TO BE QUOTED: {key}: load average" in printed
    assert "every figure may be quoted" not in printed


def test_a_quiet_run_is_not_flagged_and_its_ceiling_is_the_loop_with_no_python():
    result = bench.bench(load_reader=lambda: 0.0, **TINY)
    trust = result["trust"]
    # one repeat: the ratio is the closed loop against the same run's physics calls, never above
    assert trust["not_to_quote"] == {}
    assert trust["ceilings"]["closed_loop_ratio"] == result["details"]["python_budget"]["ceiling_ratio"]
    assert trust["loads"]["closed_loop_ratio"] == [0.0, 0.0]
    assert trust["loads"]["render_fps"] == []  # not measured: no reading
    assert "every figure may be quoted" in bench.table(result)
    assert "NOT TO BE QUOTED" not in bench.table(result)


def test_a_ratio_above_its_ceiling_is_flagged_at_any_load():

    loads = bench_trust.LoadLog(lambda: 0.5)
    for name in ("physics_limit", "closed_loop", "render", "renderer_limit"):
        loads.around(name, lambda: None)
    figures = {"closed_loop_ratio": 1.206, "render_ratio": 0.9, "physics_limit_steps_per_s": 1e5,
               "vector_env_ratio": math.nan}
    ceilings = {"closed_loop_ratio": (1.016, "the loop with no Python at all"),
                "render_ratio": (1.0, "the bare renderer"), "vector_env_ratio": (1.0, "unmeasured")}
    flags = bench_trust.not_to_quote(figures, loads, 2, ceilings)
    assert flags == {"closed_loop_ratio": "1.206 is above its ceiling 1.016 (the loop with no Python at all)"}
    assert bench_trust.lines(flags) == [f"NOT TO BE QUOTED: closed_loop_ratio: {flags['closed_loop_ratio']}"]
    # a load just at the core count is not above it; above it, both reasons are given
    assert bench_trust.not_to_quote({"closed_loop_ratio": 1.206}, bench_trust.LoadLog(lambda: 2.0), 2,
                                    ceilings) == {"closed_loop_ratio": flags["closed_loop_ratio"]}
    loaded = bench_trust.LoadLog(lambda: 3.0)
    loaded.around("closed_loop", lambda: None)
    assert bench_trust.not_to_quote({"closed_loop_ratio": 1.206}, loaded, 2, ceilings) == {
        "closed_loop_ratio": flags["closed_loop_ratio"] + "; load average 3.00 above the 2 cores"}


def test_the_load_is_read_on_both_sides_of_each_measurement_even_one_that_fails():

    readings = iter([1.0, 4.0, 2.0, 3.0])
    loads = bench_trust.LoadLog(lambda: next(readings))
    assert loads.around("closed_loop", lambda x: x * 2, 21) == 42

    def fails():
        raise RuntimeError("no")

    try:
        loads.around("navground", fails)
    except RuntimeError:
        pass
    assert loads.readings == {"closed_loop": [1.0, 4.0], "navground": [2.0, 3.0]}
    assert loads.peak("closed_loop") == 4.0 and loads.span("closed_loop", "navground") == [1.0, 4.0]
    assert math.isnan(loads.peak("render")) and loads.span("render") == []


def test_a_single_env_ratio_below_its_floor_or_under_load_is_flagged():
    # the single env steps its episodes' physics and more: below 1 it is the load's doing
    loads = bench_trust.LoadLog(lambda: 0.5)
    for name in ("single_env", "single_env_bare"):
        loads.around(name, lambda: None)
    floors = {"single_env_ratio": (1.0, "the bare physics of the same episodes")}
    figures = {"single_env_ratio": 0.93, "single_env_method_ratio": 3.1}
    assert bench_trust.not_to_quote(figures, loads, 2, {}, floors=floors) == {
        "single_env_ratio": "0.930 is below its floor 1.000 (the bare physics of the same episodes)"}
    loaded = bench_trust.LoadLog(lambda: 2.5)
    loaded.around("single_env_bare", lambda: None)
    flags = bench_trust.not_to_quote({"single_env_ratio": 1.7, "single_env_method_ratio": 3.1}, loaded, 2, {},
                                     floors=floors)
    assert flags == {key: "load average 2.50 above the 2 cores"
                     for key in ("single_env_ratio", "single_env_method_ratio")}
