"""User navigation methods and plugins, on real MuJoCo: register_method, --plugin, the entry point.

The examples in examples/plugins/ are the users' code: brake.py (a plugin file: OV-RUF's heading,
braking near an opponent ahead) and ovruf_vo/ (an installable package with an `ovruf.methods` entry
point: velocity obstacles). Each runs as a user would run it, and each is checked against an
oracle computed here from the trial logs.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO

import ovruf
from ovruf.cli import main
from ovruf.engine.batch import TrialSpec, run_trials
from ovruf.errors import UserError
from ovruf.navigation import METHODS, Method, parse_method, unregister_method
from ovruf.util import plugins

BRAKE = REPO / "examples" / "plugins" / "brake.py"
VO_PACKAGE = REPO / "examples" / "plugins" / "ovruf_vo"
MEASURED = ("outcome", "time_to_goal", "path_length", "path_ratio", "min_clearance", "danger_share",
            "energy", "turning_effort", "sim_time", "steps")


def _ovruf(*args, env=None, cwd=None):
    """The ovruf command in a fresh process, as a user runs it."""
    return subprocess.run([sys.executable, "-m", "ovruf.cli", *map(str, args)], capture_output=True,
                          text=True, env=env, cwd=cwd)


@pytest.fixture
def brake():
    """examples/plugins/brake.py loaded into this process, and forgotten afterwards."""
    plugin = plugins.load_plugin(str(BRAKE))
    yield plugin
    unregister_method("brake")
    plugins.unload(plugin)


def _records(out: Path) -> dict:
    """A run's records by (label, seed), their log paths resolved (a run stores them relative to it)."""
    lines = (out / "trials.jsonl").read_text().splitlines()
    records = {(r["method"], r["seed"]): r for r in map(json.loads, lines)}
    for r in records.values():
        if r.get("log"):
            r["log"] = str(out / r["log"])
    return records


# ---- a plugin file on the command line -----------------------------------------------------------


def test_a_plugin_file_runs_in_trials_as_a_built_in_method_does(tmp_path):
    out = tmp_path / "run"
    done = _ovruf("trials", "--plugin", BRAKE, "--methods", "brake:factor=1,ovruf,brake", "--trials", "3",
                  "--out", out)
    assert done.returncode == 0, done.stderr
    records = _records(out)
    for seed in range(3):
        mine, theirs = records[("brake:factor=1", seed)], records[("ovruf", seed)]
        # factor = 1 never slows down: OV-RUF's heading and speed law, so OV-RUF's trial to the bit
        assert {k: mine[k] for k in MEASURED} == {k: theirs[k] for k in MEASURED}
        a, b = np.load(mine["log"]), np.load(theirs["log"])
        for key in ("robot_pose", "opp_pos", "F", "omega", "power"):
            assert np.array_equal(a[key], b[key]), (seed, key)
        assert set(np.unique(a["case"])) <= {1, 2} and json.loads(str(a["meta"]))["cases"] == {
            "1": "braking", "2": "cruising"}
    # braking changes the trials: slower where an opponent is close ahead
    assert any(records[("brake", s)]["sim_time"] != records[("ovruf", s)]["sim_time"] for s in range(3))
    # the oracle of the braking case, from the logs: an opponent within 0.6 m, within 0.6 rad ahead
    for seed in range(3):
        log = np.load(records[("brake", seed)]["log"])
        for pose, opp, case in zip(log["robot_pose"], log["opp_pos"], log["case"], strict=True):
            x, y, yaw = pose
            close_ahead = any(math.dist((x, y), o) <= 0.6 and math.cos(math.atan2(o[1] - y, o[0] - x) - yaw)
                              >= math.cos(0.6) - 1e-12 for o in opp)
            assert case == (1 if close_ahead else 2)
    summary = (out / "summary.md").read_text()
    assert "| brake | 3 |" in summary


def test_a_plugins_parameters_are_checked_like_the_built_ins(brake, tmp_path, capsys):
    keys = "valid keys: distance, cone, factor"
    with pytest.raises(ValueError, match=rf"^speed: not a parameter of brake; {keys}$"):
        parse_method("brake:speed=1")
    with pytest.raises(ValueError, match=r"^distance: expected a number, got 'abc'$"):
        parse_method("brake:distance=abc")
    with pytest.raises(ValueError, match=r"^factor: must be within 0..1, got 2.0$"):
        parse_method("brake:factor=2")
    with pytest.raises(ValueError, match=r"^cone: given twice"):
        parse_method("brake:cone=1,cone=0.5")
    assert parse_method("brake:cone=pi/4").params.cone == math.pi / 4
    assert Method.from_mapping("brake", {"distance": 1}).params.distance == 1.0  # a TOML integer: a float
    # the command line: one line, exit 2, in the built-in methods' words
    for spec, words in (("brake:speed=1", f"speed: not a parameter of brake; {keys}"),
                        ("ruf:speed=1", "speed: not a parameter of ruf; valid keys: r, R")):
        assert main(["trials", "--methods", spec, "--out", str(tmp_path / "x")]) == 2
        assert capsys.readouterr().err == f"ovruf trials: error: --methods: {spec}: {words}\n"
    # an experiment file's [methods] table
    config = tmp_path / "e.toml"
    config.write_text('trials = 1\n[methods]\nslow = { method = "brake", params = { factor = 0.1 } }\n'
                      'bad = { method = "brake", params = { cone = 9 } }\n')
    assert main(["trials", "--config", str(config), "--out", str(tmp_path / "y")]) == 2
    assert capsys.readouterr().err == (f"ovruf trials: error: {config}: methods.bad: cone: must be in "
                                       "(0, pi], got 9.0\n")


def test_methods_lists_a_plugins_method_with_its_parameters_and_units():
    done = _ovruf("methods", "--json", "--plugin", BRAKE)
    assert done.returncode == 0, done.stderr
    listed = json.loads(done.stdout)
    assert list(listed)[:6] == ["ovruf", "ruf", "fruf", "apf", "uvf", "orca"]
    assert listed["brake"]["parameters"] == [{"key": "distance", "default": 0.6, "unit": "m"},
                                             {"key": "cone", "default": 0.6, "unit": "rad"},
                                             {"key": "factor", "default": 0.2, "unit": ""}]
    assert listed["brake"]["cases"] == {"1": "braking", "2": "cruising"} and not listed["brake"]["built_in"]
    assert listed["ovruf"]["parameters"][0] == {"key": "r", "default": 0.25, "unit": "m"}
    assert listed["ovruf"]["cases"]["2"] == "reactive, interfering"
    text = _ovruf("methods", "--plugin", BRAKE).stdout
    assert "brake: OV-RUF's heading" in text and "    distance = 0.6 m" in text


@pytest.mark.parametrize("command", ["trials", "sweep", "reproduce", "render", "field", "methods"])
def test_a_broken_plugin_is_one_line_naming_the_file_and_the_line(command, tmp_path, capsys):
    broken = tmp_path / "broken.py"
    broken.write_text("import ovruf\n\nsteps = 1 / 0\n")
    # the plugins load first: the command's own arguments are never looked at
    required = {"sweep": ["--config", str(tmp_path / "none.toml"), "--out", str(tmp_path / "o")]}
    argv = [command, "--plugin", str(broken), *required.get(command, [])]
    assert main(argv) == 2
    assert capsys.readouterr().err == (f"ovruf {command}: error: --plugin {broken}: line 3: "
                                       "ZeroDivisionError: division by zero\n")


def test_plugin_errors_of_every_kind_name_the_file(tmp_path, capsys):
    bad = tmp_path / "syntax.py"
    bad.write_text("def f(:\n    pass\n")
    cases = [
        (str(bad), f"--plugin {bad}: line 1: SyntaxError: "),
        (str(tmp_path / "missing.py"), f"{tmp_path / 'missing.py'}: no such plugin file"),
        ("no_such_module_xyz", "--plugin: no_such_module_xyz: no such file or module"),
    ]
    twice = tmp_path / "twice.py"
    twice.write_text("import ovruf\nfrom ovruf.navigation import Obs\n\n"
                     "ovruf.register_method('ruf', lambda obs: obs.T - obs.H)\n")
    cases.append((str(twice), f"--plugin {twice}: line 4: ValueError: name: the method 'ruf' is registered "
                              "already"))
    for ref, words in cases:
        assert main(["methods", "--plugin", ref]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"ovruf methods: error: {words}") and err.count("\n") == 1, err


# ---- register_method in the engine ---------------------------------------------------------------


@dataclass(frozen=True)
class WaitParams:
    wait: float = field(default=0.5, metadata={"unit": "s"})


class Wait:
    """Stands still for `wait` seconds of each trial, then heads straight at the target with the speed
    law; counts its steps per trial (state kept by trial id, cleared by reset) to check t and ids."""

    def __init__(self, params, n):
        self.params, self.n = params, n
        self.steps = np.full(n, -1)
        self.seen = []

    def reset(self, ids):
        self.steps[ids] = 0

    def step(self, obs):
        m, K = len(obs.H), obs.O.shape[1]
        shapes = (obs.H.shape, obs.theta.shape, obs.Vr.shape, obs.omega.shape, obs.T.shape, obs.O.shape,
                  obs.Vo.shape, obs.ids.shape, obs.t.shape)
        assert shapes == ((m, 2), (m,), (m, 2), (m,), (m, 2), (m, K, 2), (m, K, 2), (m,), (m,))
        assert np.all(self.steps[obs.ids] >= 0)  # reset before its first step
        np.testing.assert_array_equal(obs.t, self.steps[obs.ids] * obs.dt)  # the trial's own clock
        self.steps[obs.ids] += 1
        self.seen.append(obs.ids.copy())
        A = obs.T - obs.H
        F = A / np.hypot(A[:, 0], A[:, 1])[:, None]
        waiting = obs.t < self.params.wait
        v_des = np.where(waiting, 0.0, 0.7)
        return F, v_des


@pytest.fixture
def wait_method():
    made = []

    def factory(params, n):
        made.append(Wait(params, n))
        return made[-1]

    ovruf.register_method("wait", factory, params=WaitParams, summary="waits, then drives straight",
                          kind="factory")
    yield made
    unregister_method("wait")


def test_a_stateful_user_method_in_the_engine_repeats_at_any_batch_size(wait_method, tmp_path):
    specs = [TrialSpec(parse_method(m), seed) for seed in (0, 1, 2) for m in ("wait", "wait:wait=1", "ovruf")]
    a = run_trials(specs, batch_size=2, threads=1, log_dir=tmp_path / "a")
    b = run_trials(specs[::-1], threads=2, log_dir=tmp_path / "b")[::-1]
    for x, y in zip(a, b, strict=True):
        assert {k: x[k] for k in MEASURED} == {k: y[k] for k in MEASURED}
    # one object per method and batch, for the batch's slots: 2, then all 9 at once
    assert [w.n for w in wait_method] == [2, 2, 9, 9]
    assert all(len(np.concatenate(w.seen)) > 100 for w in wait_method)
    for rec in a:
        if rec["name"] != "wait":
            continue
        log = np.load(rec["log"])
        wait = rec["params"]["wait"]
        still = log["t"] < wait - 0.05  # v_des 0 until `wait`: the robot has not left its start
        moved = np.hypot(*(log["robot_pose"][:, :2] - log["robot_pose"][0, :2]).T)
        assert moved[still].max() < 2e-3 and moved[-1] > 0.3
        assert rec["case_shares"] is None and np.all(log["case"] == 0)
        assert rec["params"] == {"wait": wait}


def test_a_plain_function_is_a_stateless_method_with_the_speed_law(tmp_path):
    def straight(obs, params):  # F only: v_des from the speed law
        A = obs.T - obs.H
        return A / np.hypot(A[:, 0], A[:, 1])[:, None]

    ovruf.register_method("straight", straight, summary="straight at the target")
    try:
        from ovruf.scenes.model import Scenario

        free = Scenario((-2.0, 0.0), (2.0, 1.0), (), "free")
        mine, apf = run_trials([TrialSpec(Method("straight"), 0, free), TrialSpec(Method("apf"), 0, free)])
        # APF with no opponent within R is A and the speed law: the same trial, to rounding
        assert mine["outcome"] == apf["outcome"] == "success" and mine["steps"] == apf["steps"]
        assert mine["path_length"] == pytest.approx(apf["path_length"], rel=1e-9)
        assert METHODS["straight"].function is straight and METHODS["straight"].keys == ()
    finally:
        unregister_method("straight")


def test_a_user_methods_mistakes_are_user_errors_naming_it(tmp_path):
    def short(obs):
        return np.zeros(2)

    def raising(obs):
        return {}["missing"]

    def cased(obs):
        return np.ones((len(obs.H), 2)), None, np.full(len(obs.H), 7)

    ovruf.register_method("short", short)
    ovruf.register_method("raising", raising)
    ovruf.register_method("cased", cased, cases={1: "one"})
    try:
        for name, words in (("short", r"^method short: step returned F of shape \(2,\) for 1 rows"),
                            ("raising", rf"^method raising: step: {__file__}: line \d+: KeyError: 'missing'"),
                            ("cased", r"^method cased: step returned cases \[7\]")):
            with pytest.raises(UserError, match=words):
                run_trials([TrialSpec(Method(name), 0)])
    finally:
        for name in ("short", "raising", "cased"):
            unregister_method(name)
    with pytest.raises(ValueError, match="^params: bad: NotFrozen must be a frozen dataclass"):
        @dataclass
        class NotFrozen:
            x: float = 1.0

        ovruf.register_method("bad", short, params=NotFrozen)
    with pytest.raises(ValueError, match="^name: "):
        ovruf.register_method("Bad-Name", short)
    with pytest.raises(ValueError, match="^name: 'ovruf' is a built-in method"):
        unregister_method("ovruf")


# ---- an installed package: the entry point -----------------------------------------------------


@pytest.fixture(scope="module")
def installed_vo(tmp_path_factory):
    """examples/plugins/ovruf_vo installed with pip (into a directory of its own, put on PYTHONPATH, so
    that the shared environment is untouched): its entry point is real package metadata."""
    target = tmp_path_factory.mktemp("site")
    src = tmp_path_factory.mktemp("src") / "ovruf_vo"
    shutil.copytree(VO_PACKAGE, src)  # pip builds in the source tree; keep the repository clean
    done = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                           "--no-build-isolation", "--target", str(target), str(src)],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert list(target.glob("ovruf_vo-*.dist-info/entry_points.txt"))
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(target), os.environ.get("PYTHONPATH", "")])}


def _blocked_straight_ahead(H, T, O, Vo, horizon=1.5, reach=0.25, v_max=0.7):
    """Whether driving at v_max straight at T meets an opponent within the horizon: closest approach
    of each opponent, one at a time, in plain floats (the VO test the method applies to heading A)."""
    ax, ay = T[0] - H[0], T[1] - H[1]
    norm = math.hypot(ax, ay)
    ax, ay = ax / norm, ay / norm
    for (ox, oy), (vx, vy) in zip(O, Vo, strict=True):
        dx, dy = H[0] - ox, H[1] - oy
        wx, wy = v_max * ax - vx, v_max * ay - vy
        ww = wx * wx + wy * wy
        t = 0.0 if ww == 0 else min(max(-(dx * wx + dy * wy) / ww, 0.0), horizon)
        if math.hypot(dx + wx * t, dy + wy * t) <= reach:
            return True
    return False


def test_an_installed_package_is_found_through_its_entry_point(installed_vo, tmp_path):
    done = _ovruf("methods", "--json", env=installed_vo)
    assert done.returncode == 0, done.stderr
    vo = json.loads(done.stdout)["vo"]
    assert vo["cases"] == {"1": "clear", "2": "deviating", "3": "blocked"}
    assert {p["key"]: p["unit"] for p in vo["parameters"]}["horizon"] == "s"
    out = tmp_path / "run"
    done = _ovruf("trials", "--methods", "vo,vo:samples=4", "--trials", "2", "--out", out, env=installed_vo)
    assert done.returncode == 2 and "samples: must be an odd number >= 3" in done.stderr  # its own check
    done = _ovruf("trials", "--methods", "vo", "--trials", "4", "--out", out, env=installed_vo)
    assert done.returncode == 0, done.stderr
    records = _records(out)
    rows = 0
    for rec in records.values():
        log = np.load(rec["log"])
        for pose, opp, vel, case in zip(log["robot_pose"][:-1], log["opp_pos"], log["opp_vel"], log["case"],
                                        strict=False):
            if math.dist(pose[:2], log["target"]) < 0.05:
                continue
            blocked = _blocked_straight_ahead(pose[:2], log["target"], opp, vel)
            assert (case != 1) == blocked, (rec["seed"], case)
            rows += 1
    assert rows > 1000
    assert {r["outcome"] for r in records.values()} == {"success"}
    # a library user need not load anything: an unknown name loads the installed plugins
    code = "from ovruf.navigation import parse_method; print(parse_method('vo:horizon=2').params.horizon)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=installed_vo)
    assert done.stdout.strip() == "2.0", done.stderr
    # without the package, the same command says what it knows
    done = _ovruf("trials", "--methods", "vo", "--trials", "1", "--out", tmp_path / "none")
    assert done.returncode == 2 and "unknown method 'vo'; known methods: ovruf, ruf" in done.stderr


# ---- Ray workers load the same plugins ------------------------------------------------------------


def test_ray_workers_run_a_plugin_file_that_only_the_driver_has(tmp_path):
    pytest.importorskip("ray")
    copy = tmp_path / "my_brake.py"
    shutil.copy(BRAKE, copy)
    plugin = plugins.load_plugin(str(copy))
    try:
        copy.unlink()  # the workers cannot read it: its source travels with the chunks
        from ovruf.engine.backends import run_specs

        specs = [TrialSpec(parse_method(m), seed) for seed in (0, 1) for m in ("brake", "brake:distance=0.3")]
        local = run_specs(specs)
        remote = run_specs(specs, backend="ray", threads=2, chunk_size=1)
        assert [{**r, "log": None} for r in local] == remote
        assert {r["name"] for r in remote} == {"brake"}
    finally:
        unregister_method("brake")
        plugins.unload(plugin)


# ---- videos and field plots of a user's method ----------------------------------------------------


def test_videos_and_field_plots_cope_with_a_method_without_cases(wait_method, tmp_path, monkeypatch):
    from ovruf.video.render import ComparisonRenderer, TrialLog, world_for_logs

    recs = run_trials([TrialSpec(Method("wait"), 4), TrialSpec(Method("ovruf"), 4)], log_dir=tmp_path)
    logs = [TrialLog.load(r["log"]) for r in recs]
    assert logs[0].case_names == {} and logs[1].case_names[2] == "2 reactive, interfering"
    renderer = ComparisonRenderer(world_for_logs(logs), logs, panel=(128, 96), fps=10)
    texts = []
    real = type(renderer.font).mask

    def mask(self, text, *args, **kwargs):
        texts.append(text)
        return real(self, text, *args, **kwargs)

    monkeypatch.setattr(type(renderer.font), "mask", mask)
    frame = renderer.render_frame(3)
    assert frame.shape == (96, 256, 3)
    # one case box, OV-RUF's; none for the method without cases
    assert sum(t.startswith(" case ") for t in texts) == 1
    renderer.close()
    # the field plot steps the user's method through its Navigator as it steps the built-in ones
    done = _ovruf("field", "--plugin", BRAKE, "--method", "brake,ovruf", "--grid", "0.5", "--out",
                  tmp_path / "field.png")
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "field.png").stat().st_size > 1000


def test_a_sweep_over_a_plugins_parameter(tmp_path):
    config = tmp_path / "s.toml"
    config.write_text('method = "brake"\nseeds = {start = 0, count = 2}\n[grid]\nfactor = [1.0, 0.2]\n')
    done = _ovruf("sweep", "--plugin", BRAKE, "--config", config, "--out", tmp_path / "out")
    assert done.returncode == 0, done.stderr
    lines = [json.loads(line) for line in (tmp_path / "out" / "sweep.jsonl").read_text().splitlines()]
    assert sorted((r["method"], r["seed"]) for r in lines) == [
        ("brake:factor=0.2", 0), ("brake:factor=0.2", 1), ("brake:factor=1", 0), ("brake:factor=1", 1)]
    assert {r["sweep"]["factor"] for r in lines} == {1.0, 0.2}
    done = _ovruf("sweep", "--config", config, "--out", tmp_path / "without")  # no plugin, no method
    assert done.returncode == 2 and "unknown method 'brake'" in done.stderr
