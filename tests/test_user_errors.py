"""A user's code gets its own errors: one line naming the method (or outcome, plugin, action element),
and where, never a trial that quietly ends "diverged" or a traceback from ovruf."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

import ovruf
from ovruf.cli import main
from ovruf.engine.batch import TrialSpec, run_trials
from ovruf.errors import UserError
from ovruf.navigation import METHODS, Method, Navigator, parse_method, unregister_method
from ovruf.scenes.model import Scenario
from ovruf.trial.outcomes import register_outcome, unregister_outcome
from ovruf.util import plugins

NEAR = Scenario((-0.5, 0.0), (0.5, 0.0), (), "near")  # no opponent, the target 1 m ahead
FAR = Scenario((-2.0, 0.0), (2.0, 0.0), (), "far")


def _toward(obs):
    A = obs.T - obs.H
    return A / np.hypot(A[:, 0], A[:, 1])[:, None]


@pytest.fixture
def registered():
    """register_method through this, and every name is unregistered afterwards."""
    names = []

    def register(name, fn, *args, **kw):
        names.append(name)
        return ovruf.register_method(name, fn, *args, **kw)

    yield register
    for name in names:
        unregister_method(name)


def _step(name):
    """One Navigator step of one trial: H at the origin, the target at (3, 4), one opponent far off."""
    nav = Navigator(Method(name), 1)
    O = np.array([[[5.0, -5.0]]])
    return nav.step(np.zeros((1, 2)), np.zeros(1), np.zeros((1, 2)), np.array([[3.0, 4.0]]), O,
                    np.zeros_like(O), 0.01)


# ---- function or factory: said, never guessed from a parameter's name ---------------------------


class _Toward:
    def __init__(self, params, n):
        self.n = n

    def step(self, obs):
        return _toward(obs)


def test_function_or_factory_is_said_not_guessed_from_names(registered):
    def f(observation, p):  # a function whose parameters are not named obs, params
        return _toward(observation)

    def make(params, n):
        return _Toward(params, n)

    registered("f", f)
    assert METHODS["f"].function is f
    np.testing.assert_allclose(_step("f").F, [[0.6, 0.8]], rtol=1e-15)  # (3, 4) / 5
    registered("make", make)  # a factory function without kind: taken for a function, and said so
    with pytest.raises(UserError, match=r"^method make: make\(obs, params\) returned a _Toward, an object "
                                        r"with step\(\); .*register_method\(\.\.\., kind='factory'\)$"):
        _step("make")
    registered("made", make, kind="factory")
    np.testing.assert_allclose(_step("made").F, [[0.6, 0.8]], rtol=1e-15)
    registered("cls", _Toward)  # a class is a factory
    np.testing.assert_allclose(_step("cls").F, [[0.6, 0.8]], rtol=1e-15)
    with pytest.raises(ValueError, match=r"^kind: odd: expected 'function' .* or 'factory'"):
        registered("odd", f, kind="stateless")
    with pytest.raises(ValueError, match=r"^kind: klass: _Toward is a class"):
        registered("klass", _Toward, kind="function")


# ---- obs is read-only ----------------------------------------------------------------------------


def test_a_method_cannot_write_into_what_it_is_given(registered):
    def move_them(obs):
        obs.O[:] = 100.0
        return _toward(obs)

    def clock(obs):
        obs.t += 1.0
        return _toward(obs)

    registered("move-them", move_them)
    registered("clock", clock)
    O = np.array([[[1.0, 1.0]]])
    t = np.zeros(1)
    nav = Navigator(Method("move-them"), 1)
    with pytest.raises(UserError, match=r"^method move-them: step: .*test_user_errors.py: line \d+: "
                                        r"ValueError: assignment destination is read-only"):
        nav.step(np.zeros((1, 2)), np.zeros(1), np.zeros((1, 2)), np.array([[3.0, 4.0]]), O, O * 0, 0.01)
    assert O.tolist() == [[[1.0, 1.0]]]
    with pytest.raises(UserError, match="read-only"):
        Navigator(Method("clock"), 1).step(np.zeros((1, 2)), np.zeros(1), np.zeros((1, 2)),
                                           np.array([[3.0, 4.0]]), O, O * 0, 0.01, t=t)
    assert t.tolist() == [0.0]


# ---- non-finite outputs and parameters -------------------------------------------------------------


def test_a_non_finite_output_names_the_method_seed_and_time_and_keeps_finished_trials(registered):
    def late(obs):  # NaN from t = 2 s on, once the other trial has ended (at 1.86 s)
        F = _toward(obs)
        F[obs.t > 1.995] = np.nan
        return F

    def fast(obs):
        return _toward(obs), np.full(len(obs.H), np.inf)

    registered("late", late)
    registered("fast", fast)
    delivered = []
    specs = [TrialSpec(Method("ruf"), 4, NEAR), TrialSpec(Method("late", label="late-one"), 7, FAR)]
    with pytest.raises(UserError, match=r"^method late-one: returned a non-finite F at seed 7, "
                                        r"t = 2\.000 s$"):
        run_trials(specs, on_record=delivered.append, threads=1)
    assert [(r["method"], r["seed"], r["outcome"]) for r in delivered] == [("ruf", 4, "success")]
    assert delivered[0]["sim_time"] < 2.0
    with pytest.raises(UserError, match=r"^method fast: returned a non-finite v_des at seed 5, "
                                        r"t = 0\.000 s$"):
        run_trials([TrialSpec(Method("fast"), 5, NEAR)], threads=1)


def test_a_non_finite_output_stops_the_command_and_the_api(registered, tmp_path, capsys):
    plugin = tmp_path / "nanny.py"
    plugin.write_text("import numpy as np\nimport ovruf\n\n"
                      "ovruf.register_method('nanny', lambda obs: np.full((len(obs.H), 2), np.nan))\n")
    try:
        assert main(["trials", "--plugin", str(plugin), "--methods", "nanny", "--trials", "1", "--seed", "3",
                     "--no-logs", "--out", str(tmp_path / "run")]) == 2
        err = capsys.readouterr().err
        assert err == "ovruf trials: error: method nanny: returned a non-finite F at seed 3, t = 0.000 s\n"
        with pytest.raises(UserError, match="^method nanny: returned a non-finite F at seed 2"):
            ovruf.run("nanny", seeds=[2], threads=1)
    finally:
        unregister_method("nanny")
        for p in plugins.loaded():
            if p.path == str(plugin):
                plugins.unload(p)


@dataclass(frozen=True)
class _Gain:
    gain: float = 1.0
    weights: tuple = (1.0, 1.0)


def test_a_nan_parameter_of_a_users_method_is_refused_where_it_is_given(registered):
    registered("gained", lambda obs, params: _toward(obs), params=_Gain)
    for text, key in (("gained:gain=nan", "gain"), ("gained:weights=1/nan", "weights")):
        with pytest.raises(ValueError, match=rf"^{key}: must not be NaN$"):
            parse_method(text)
    with pytest.raises(ValueError, match=r"^gain: must not be NaN$"):
        Method.from_mapping("gained", {"gain": float("nan")})
    with pytest.raises(ValueError, match=r"^weights: must not be NaN$"):
        Method("gained", _Gain(weights=(1.0, float("nan"))))  # the API's own way in
    assert parse_method("gained:gain=inf").params.gain == float("inf")  # inf is a value a user may mean


# ---- outcome rules are checked as methods are -------------------------------------------------------


def _raises(state):
    return state.nothing


def _wrong_shape(state):
    return np.zeros((state.m, 2), dtype=bool)


def _nan(state):
    return np.full(state.m, np.nan)


def test_an_outcome_rules_mistakes_name_the_outcome_its_file_and_line():
    here = __file__
    cases = ((_raises, rf"^outcome bad: rule: {here}: line \d+: AttributeError: "),
             (_wrong_shape, rf"^outcome bad: {here}: line {_wrong_shape.__code__.co_firstlineno}: rule "
                            r"returned bool of shape \(1, 2\) for 1 trials; expected \(1,\) bool$"),
             (_nan, rf"^outcome bad: {here}: line {_nan.__code__.co_firstlineno}: rule returned NaN"))
    for rule, pattern in cases:
        register_outcome("bad", rule, colour=(0.5, 0.5, 0.5))
        try:
            with pytest.raises(UserError, match=pattern):
                run_trials([TrialSpec(Method("ruf"), 0, NEAR)], threads=1)
        finally:
            unregister_outcome("bad")


# ---- plugins: sys.exit, an unknown method, an experiment file's plugins ------------------------------


def test_a_plugin_that_exits_at_import_is_one_line_and_exit_2(tmp_path, capsys):
    plugin = tmp_path / "leaves.py"
    plugin.write_text("import sys\n\nsys.exit(7)\n")
    assert main(["methods", "--plugin", str(plugin)]) == 2
    err = capsys.readouterr().err
    assert err == (f"ovruf methods: error: --plugin {plugin}: line 3: sys.exit(7) while the plugin was "
                   "loaded (a plugin registers what it adds, and returns)\n")


def test_an_unknown_method_names_the_way_out(tmp_path, capsys):
    assert main(["trials", "--methods", "dodge", "--trials", "1", "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown method 'dodge'" in err
    assert "a plugin may provide it: --plugin FILE.py or MODULE" in err
    assert "'ovruf.methods' entry point (installed: navground)" in err  # ovruf's own, optional one


def test_an_experiment_file_loads_its_plugins_relative_to_itself(tmp_path, capsys, monkeypatch):
    from ovruf.cli.common import read_config

    folder = tmp_path / "exp"
    folder.mkdir()
    plugin = folder / "mine.py"
    plugin.write_text("import numpy as np\nimport ovruf\n\n\ndef mine(obs, params):\n"
                      "    A = obs.T - obs.H\n    return A / np.hypot(A[:, 0], A[:, 1])[:, None]\n\n\n"
                      "ovruf.register_method('mine', mine)\n")
    config = folder / "exp.toml"
    config.write_text('plugins = ["mine.py"]\n[methods]\nstraight = "mine"\n')
    monkeypatch.chdir(tmp_path)  # not the file's folder
    try:
        _, methods = read_config(str(config))
        assert [(m.label, m.name) for m in methods] == [("straight", "mine")]
        assert METHODS["mine"].source == str(plugin)
        assert [p.path for p in plugins.loaded()].count(str(plugin)) == 1  # what Ray workers are sent
    finally:
        unregister_method("mine")
        for p in plugins.loaded():
            if p.path == str(plugin):
                plugins.unload(p)
    config.write_text('plugins = "mine.py"\n[methods]\nstraight = "ruf"\n')
    assert main(["trials", "--config", str(config), "--out", str(tmp_path / "run")]) == 2
    assert capsys.readouterr().err == (f"ovruf trials: error: {config}: plugins: expected a list of plugin "
                                       "files (.py) or module names, got 'mine.py'\n")
    config.write_text('plugins = ["gone.py"]\n')
    assert main(["trials", "--config", str(config), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(folder / "gone.py") in err, err


# ---- the Gymnasium env's actions -----------------------------------------------------------------


def test_a_non_finite_action_names_its_element_seed_and_time():
    from ovruf.envs.navigate import NavigateEnv
    from ovruf.envs.vector import NavigateVectorEnv

    env = NavigateEnv()
    env.reset(seed=3)
    env.step(np.array([0.1, 0.5]))
    with pytest.raises(ValueError, match=r"^action\[1\]: the speed must be a finite number, got nan "
                                         r"\(seed 3, t = 0\.010 s\)$"):
        env.step(np.array([0.1, np.nan]))
    env.close()
    envs = NavigateVectorEnv(num_envs=2, action_type="torque")
    envs.reset(seed=0)
    with pytest.raises(ValueError, match=r"^actions\[1, 0\]: the left torque must be a finite number, got "
                                         r"-inf \(seed \d+, t = 0\.000 s\)$"):
        envs.step(np.array([[0.1, 0.5], [-np.inf, 0.2]]))
    envs.close()
