"""runners/bench.py: the smallest configuration runs end to end and reports every key (no timing asserted)."""

import importlib.util
import json
import math
import subprocess
import sys

from conftest import REPO

BENCH = REPO / "runners" / "bench.py"


def _load():
    sys.path.insert(0, str(REPO / "runners"))  # bench.py imports its sibling bench modules
    spec = importlib.util.spec_from_file_location("bench", BENCH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_bench_reports_every_key_positive_and_finite():
    mod = _load()
    out = mod.bench(trials=2, methods=("ruf", "fruf", "ovruf"), repeats=1, control_steps=2,
                    panel=(64, 64), render_frames=3, nav_robots=10, nav_obstacles=3, nav_repeats=3)
    figures = out["figures"]
    assert tuple(figures) == mod.KEYS
    assert set(mod.KEYS) == {
        "physics_limit_steps_per_s", "closed_loop_steps_per_s", "closed_loop_ratio", "protocol_seconds",
        "protocol_trials", "render_fps", "renderer_limit_fps", "render_ratio", "navigation_us_per_robot"}
    for key, value in figures.items():
        assert math.isfinite(value) and value > 0, key
    assert figures["protocol_trials"] == 6
    # the ratios are the quotients of the figures they name
    assert math.isclose(figures["closed_loop_ratio"],
                        figures["closed_loop_steps_per_s"] / figures["physics_limit_steps_per_s"])
    assert math.isclose(figures["render_ratio"], figures["render_fps"] / figures["renderer_limit_fps"])
    assert out["details"]["nsim"] == 6  # the bare run had as many simulations as the engine
    assert out["details"]["render"]["panels"] == 3
    text = mod.table(out)
    for key in mod.KEYS:
        assert key in text
    assert "constant controls" in text and "turn" in text


def test_bench_help_explains_every_flag():
    res = subprocess.run([sys.executable, str(BENCH), "--help"], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    for flag in ("--quick", "--json", "--repeats", "--threads", "--no-render"):
        assert flag in res.stdout
    assert res.stdout.count("--") >= 6


def test_bench_json_file_has_exactly_the_keys(tmp_path, monkeypatch):
    mod = _load()
    real = mod.bench

    def tiny(**kw):  # main's sizes shrunk: the CLI path, not the timings, is under test
        return real(trials=1, methods=("ovruf",), repeats=1, threads=kw["threads"], render=kw["render"],
                    control_steps=2, nav_robots=5, nav_repeats=2)

    monkeypatch.setattr(mod, "bench", tiny)
    out = tmp_path / "bench.json"
    assert mod.main(["--quick", "--no-render", "--json", str(out), "--threads", "1"]) == 0
    data = json.loads(out.read_text())
    assert tuple(data) == mod.KEYS
    assert data["protocol_trials"] == 1
    assert all(math.isnan(data[k]) for k in ("render_fps", "renderer_limit_fps", "render_ratio"))
    assert data["physics_limit_steps_per_s"] > 0
