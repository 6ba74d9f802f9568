"""runners/bench_navigation.py runs and reports what runners/bench.py reads (no timing is asserted)."""

import importlib.util

from conftest import REPO


def test_bench_navigation_reports_every_method():
    path = REPO / "runners" / "bench_navigation.py"
    spec = importlib.util.spec_from_file_location("bench_navigation", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = mod.bench_navigation(n_robots=20, n_obstacles=2, repeats=3)
    assert (out["n_robots"], out["n_obstacles"], out["repeats"]) == (20, 2, 3)
    assert set(out["methods"]) == {"ovruf", "ruf", "fruf", "apf", "uvf", "navigator_ovruf_step"}
    for row in out["methods"].values():
        assert row["median_us_per_call"] > 0
        assert abs(row["median_us_per_robot"] * 20 - row["median_us_per_call"]) < 1e-9
    assert out["median_us_per_call"] == out["methods"]["ovruf"]["median_us_per_call"]
    assert mod.main(["--robots", "5", "--obstacles", "0", "--repeats", "2"]) == 0
