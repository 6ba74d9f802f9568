"""runners/bench_navigation.py runs and reports what runners/bench.py reads: figures that hold together
(per robot is per call over the robots, the headline is OV-RUF's row, the timer times what it calls)."""

import importlib.util
import json
import time

from conftest import REPO


def _load():
    path = REPO / "runners" / "bench_navigation.py"
    spec = importlib.util.spec_from_file_location("bench_navigation", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_bench_navigation_reports_every_method():
    mod = _load()
    out = mod.bench_navigation(n_robots=20, n_obstacles=2, repeats=3)
    assert (out["n_robots"], out["n_obstacles"], out["repeats"]) == (20, 2, 3)
    assert set(out["methods"]) == {"ovruf", "ruf", "fruf", "apf", "uvf", "navigator_ovruf_step"}
    for row in out["methods"].values():
        assert row["median_us_per_call"] > 0
        assert abs(row["median_us_per_robot"] * 20 - row["median_us_per_call"]) < 1e-9
    assert out["median_us_per_call"] == out["methods"]["ovruf"]["median_us_per_call"]
    assert out["median_us_per_robot"] == out["methods"]["ovruf"]["median_us_per_robot"]


def test_the_timer_calls_the_method_as_often_as_asked_and_times_each_call():
    # the oracle: a call that sleeps 2 ms lasts at least 2000 us (a sleep never ends early), and far
    # less than the 1 s that a timer counting all the repeats together would give
    mod = _load()
    calls = [0]

    def nap():
        calls[0] += 1
        time.sleep(0.002)

    us = mod._median_us(nap, 40)
    assert calls[0] == 40 + 3  # the repeats, after three warm-up calls
    assert 2000 <= us < 40 * 2000


def test_main_prints_the_figures_for_the_sizes_it_was_given(capsys):
    mod = _load()
    assert mod.main(["--robots", "5", "--obstacles", "0", "--repeats", "2"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert (out["n_robots"], out["n_obstacles"], out["repeats"]) == (5, 0, 2)
    assert abs(out["median_us_per_robot"] * 5 - out["median_us_per_call"]) < 1e-9
