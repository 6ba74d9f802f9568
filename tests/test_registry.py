"""Every extension point is one registry shape: methods, outcomes, opponent behaviors, perceptions,
robots and scenes take a user's entry from a plugin file and from an installed package's entry point, and keep
the same name rule, replace policy, unknown-name message and snapshot/restore."""

import json
import os
import subprocess
import sys
import textwrap

import pytest

import ovruf
from ovruf.navigation.registry import METHODS, method_info
from ovruf.opponents.behaviors import BEHAVIORS, behavior_info
from ovruf.perception.registry import PERCEPTIONS, perception_info
from ovruf.scenes.files import load_scenario
from ovruf.scenes.model import Scenario
from ovruf.scenes.named import NAMED_SCENARIOS
from ovruf.sim.assets import model_path
from ovruf.sim.robot import resolve_robot
from ovruf.sim.robots import ROBOTS
from ovruf.trial import outcomes
from ovruf.util import plugins
from ovruf.util.registry import UnknownName, registries


def _scene():
    return Scenario((-2.0, 0.0), (2.0, 0.0), (), "lonely")


def _method(name, *a, **kw):
    return ovruf.register_method(name, lambda obs: obs.T - obs.H, *a, **kw)


def _outcome(name, *a, **kw):
    return ovruf.register_outcome(name, lambda s: s.k < 0, *a, colour=(0, 0, 0), **kw)


def _behavior(name, *a, **kw):
    return ovruf.register_behavior(name, lambda setup: BEHAVIORS["scripted"].factory(setup), *a, **kw)


def _perception(name, *a, **kw):
    return ovruf.register_perception(name, lambda params, setup: None, None, *a, **kw)


def _robot(name, *a, **kw):
    return ovruf.register_robot(name, model_path("robots/vss/vss.xml"), *a, **kw)


def _scene_entry(name, *a, **kw):
    return ovruf.register_scene(name, _scene, *a, **kw)


# kind -> (its registry, register(name, ...) with a valid entry, a built-in name)
KINDS = {
    "method": (METHODS, _method, "ovruf"),
    "outcome": (outcomes.REGISTRY, _outcome, "success"),
    "behavior": (BEHAVIORS, _behavior, "scripted"),
    "perception": (PERCEPTIONS, _perception, "realistic"),
    "robot": (ROBOTS, _robot, "vss"),
    "scene": (NAMED_SCENARIOS, _scene_entry, "crossing"),
}


@pytest.mark.parametrize("kind", KINDS)
def test_every_kind_keeps_one_policy(kind):
    registry, register, built_in = KINDS[kind]
    noun = registry.noun
    with pytest.raises(ValueError, match=f"^name: a {noun} name is lower-case letters, digits, _ and -"):
        register("Mine!")
    entry = register("mine", summary="a user's")
    assert registry["mine"] is entry and registry.lookup("mine") is entry and not registry.is_built_in("mine")
    assert registry.origin("mine").startswith(f"{__file__}:")  # the registration's own line
    with pytest.raises(ValueError, match=f"^name: the {noun} 'mine' is registered already"):
        register("mine")
    again = register("mine", replace=True)  # a plugin loaded again
    assert registry["mine"] is again and list(registry).count("mine") == 1
    # a built-in is neither replaced nor removed, whatever the registration says
    with pytest.raises(ValueError, match=f"^name: the {noun} '{built_in}' is registered already"):
        register(built_in)
    with pytest.raises(ValueError, match=f"^name: '{built_in}' is a built-in {noun}"):
        register(built_in, replace=True)
    with pytest.raises(ValueError, match=f"^name: '{built_in}' is a built-in {noun}"):
        registry.remove(built_in)
    assert registry.is_built_in(built_in) and built_in in registry.built_ins
    # summary and replace are keywords: a third positional argument is a TypeError, not a summary
    with pytest.raises(TypeError):
        register("other", "a summary?")
    # an unknown name: one exception type, one message shape, the known names listed
    with pytest.raises(UnknownName, match=(f"^{kind}: unknown {noun} 'nope'; known {noun}s: .*{built_in}.*"
                                           f"mine.*an installed package's 'ovruf.{kind}s' entry point")):
        registry.lookup("nope")
    assert isinstance(UnknownName("x"), ValueError) and isinstance(UnknownName("x"), ovruf.UserError)
    # snapshot/restore: a test leaves the registry as it found it
    state = registry.snapshot()
    register("later")
    registry.remove("mine")
    registry.restore(state)
    assert "later" not in registry and registry["mine"] is again


def test_every_kind_has_a_registry_and_an_entry_point_group_of_its_own():
    groups = {r.kind: r.group for r in registries()}
    assert groups == {kind: f"ovruf.{kind}s" for kind in KINDS}
    assert set(groups.values()) == set(plugins.GROUPS)


PLUGIN = '''
import numpy as np
import ovruf
from ovruf.scenes.model import OpponentPath, Scenario, Segment
from ovruf.sim.assets import model_path


class Still:
    def __init__(self, setup):
        self.k = setup.k

    def initialize_episode(self, slots, scenes, seeds):
        starts = [[o.start for o in s.scenario.opponents] for s in scenes]
        return np.array(starts, dtype=float).reshape(len(slots), self.k, 2)

    def command(self, state):
        return state.O.copy(), np.zeros_like(state.O)


class Blind:
    """What the methods see: the opponents where they are, never their velocities."""

    def __init__(self, params, setup):
        pass

    def initialize_episode(self, slots, start, seeds):
        pass

    def see(self, state):
        from ovruf.navigation.obs import State

        return State(state.H, state.theta, state.omega, state.Vr, state.T, state.O, 0.0 * state.Vo,
                     state.ids, state.dt, state.k)


def wall_scene():
    return Scenario((-2.0, 0.0), (2.0, 0.0), (OpponentPath((0.0, 0.0), (Segment(1.0, (0.0, 0.0)),)),),
                    "{prefix}-scene")


def register_method():
    ovruf.register_method("{prefix}-method", lambda obs: obs.T - obs.H, summary="straight at the target")


def register_outcome():
    # ends a trial at its first step: the outcome every trial of the run gets
    ovruf.register_outcome("{prefix}-outcome", lambda s: s.t >= 0, colour=(0.5, 0.5, 0.5), priority=60)


def register_behavior():
    ovruf.register_behavior("{prefix}-behavior", Still, summary="opponents that stand")


def register_perception():
    ovruf.register_perception("{prefix}-perception", Blind, summary="no velocities")


def register_robot():
    ovruf.register_robot("{prefix}-robot", model_path("robots/vss/vss.xml"), summary="the VSS robot again")


def register_scene():
    ovruf.register_scene("{prefix}-scene", wall_scene, summary="one opponent in the middle")
'''


def _ovruf(*args, env=None):
    return subprocess.run([sys.executable, "-m", "ovruf.cli", *map(str, args)], capture_output=True,
                          text=True, env=env)


def test_a_plugin_file_registers_every_kind(tmp_path):
    path = tmp_path / "kinds.py"
    path.write_text(PLUGIN.replace("{prefix}", "file") + "\n" + "\n".join(
        f"register_{kind}()" for kind in KINDS) + "\n")
    plugin = plugins.load_plugin(str(path))
    try:
        assert method_info("file-method").source == str(path)
        assert outcomes.get("file-outcome").priority == 60
        assert behavior_info("file-behavior").source == str(path)
        assert perception_info("file-perception").source == str(path)
        assert resolve_robot("file-robot") == (model_path("robots/vss/vss.xml"), "file-robot")
        assert load_scenario("file-scene").name == "file-scene"
        for kind, (registry, _, _) in KINDS.items():
            assert registry.origin(f"file-{kind}").startswith(f"{path}:"), kind
    finally:
        plugins.unload(plugin)
    # the command line: one trial that names each kind, its outcome the plugin's
    out = tmp_path / "run"
    done = _ovruf("trials", "--plugin", path, "--methods", "file-method", "--robot", "file-robot",
                  "--scenario", "file-scene", "--opponent-behavior", "file-behavior", "--perception",
                  "file-perception", "--trials", "1", "--out", out)
    assert done.returncode == 0, done.stderr
    (record,) = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]
    assert (record["method"], record["outcome"], record["scenario"], record["perception"]) == (
        "file-method", "file-outcome", "file-scene", "file-perception")


@pytest.fixture(scope="module")
def installed_kinds(tmp_path_factory):
    """A tiny package with one entry point per kind, installed with pip into a directory of its own
    (put on PYTHONPATH, the shared environment untouched), as tests/test_plugins.py installs ovruf_vo."""
    src = tmp_path_factory.mktemp("src") / "ovruf_kinds"
    src.mkdir()
    (src / "ovruf_kinds.py").write_text(PLUGIN.replace("{prefix}", "pkg"))
    points = "\n".join(f'[project.entry-points."ovruf.{kind}s"]\n{kind} = "ovruf_kinds:register_{kind}"\n'
                       for kind in KINDS)
    (src / "pyproject.toml").write_text(textwrap.dedent('''\
        [build-system]
        requires = ["setuptools>=61"]
        build-backend = "setuptools.build_meta"

        [project]
        name = "ovruf-kinds"
        version = "0.1.0"

        [tool.setuptools]
        py-modules = ["ovruf_kinds"]

        ''') + points)
    target = tmp_path_factory.mktemp("site")
    done = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                           "--no-build-isolation", "--target", str(target), str(src)],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(target), os.environ.get("PYTHONPATH", "")])}


LOOKUPS = {
    "method": "from ovruf.navigation import method_info as f; print(f('pkg-method').name)",
    "outcome": "from ovruf.trial.outcomes import get as f; print(f('pkg-outcome').name)",
    "behavior": "from ovruf.opponents.behaviors import behavior_info as f; print(f('pkg-behavior').name)",
    "perception": ("from ovruf.perception.registry import perception_info as f; "
                   "print(f('pkg-perception').name)"),
    "robot": "from ovruf.sim.robot import resolve_robot as f; print(f('pkg-robot')[1])",
    "scene": "from ovruf.scenes.files import load_scenario as f; print(f('pkg-scene').name)",
}


def test_an_installed_package_registers_every_kind_through_its_own_group(installed_kinds, tmp_path):
    # a library user loads nothing: the first lookup of an unknown name loads that kind's group, and
    # only that one (the other kinds' entries are not registered yet)
    checks = "; ".join(f"from ovruf.util.registry import registries as R; import ovruf.{m}" for m in (
        "navigation", "trial.outcomes", "opponents.behaviors", "perception.registry", "sim.robots",
        "scenes.named"))
    for kind, code in LOOKUPS.items():
        others = [k for k in KINDS if k != kind]
        probe = (f"{checks}; {code}; print(sorted(r.kind for r in R() if any(n.startswith('pkg-') "
                 f"for n in r)))")
        done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                              env=installed_kinds)
        assert done.returncode == 0, done.stderr
        name, kinds = done.stdout.strip().splitlines()
        assert name == f"pkg-{kind}" and kinds == repr([kind]), (kind, others, done.stdout)
    # the commands load every group: the listings show the package's entries, and one trial names
    # each kind
    done = _ovruf("methods", "--json", env=installed_kinds)
    assert done.returncode == 0 and "pkg-method" in json.loads(done.stdout), done.stderr
    done = _ovruf("robots", "--json", env=installed_kinds)
    assert done.returncode == 0 and "pkg-robot" in [r["name"] for r in json.loads(done.stdout)], done.stderr
    out = tmp_path / "run"
    done = _ovruf("trials", "--methods", "pkg-method", "--robot", "pkg-robot", "--scenario", "pkg-scene",
                  "--opponent-behavior", "pkg-behavior", "--perception", "pkg-perception", "--trials", "1",
                  "--out", out, env=installed_kinds)
    assert done.returncode == 0, done.stderr
    (record,) = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]
    assert (record["method"], record["outcome"], record["scenario"], record["perception"]) == (
        "pkg-method", "pkg-outcome", "pkg-scene", "pkg-perception")
