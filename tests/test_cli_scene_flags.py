"""The scene flags `trials`, `render` and `field` share: the same flags, the scene they name, and a
flag that cannot apply refused with one line (exit 2), never silently ignored."""

import pytest

from ovruf.cli import build_parser, main
from ovruf.cli.commands.scene_flags import plan_scene, scene_plan
from ovruf.cli.common import make_plan
from ovruf.navigation import parse_method
from ovruf.scenes.draw import protocol_scenario, scene_caption
from ovruf.scenes.files import load_scenario

SCENE_FLAGS = {"--protocol", "--scenario", "--seed", "--opponents", "--opponent-motion"}
COMMANDS = ("trials", "render", "field")


def _parser(command):
    return build_parser()._subparsers._group_actions[0].choices[command]


def test_the_three_commands_take_the_same_scene_flags_each_explained():
    for command in COMMANDS:
        actions = _parser(command)._option_string_actions
        assert SCENE_FLAGS <= set(actions), command
        for flag in SCENE_FLAGS:
            assert len(actions[flag].help) > 30, (command, flag)
    assert _parser("render")._option_string_actions["--opponent-motion"].choices == ("aimed", "random")
    # reproduce has no fixed scene: its help must not offer one
    reproduce = _parser("reproduce")
    assert "--scenario" not in reproduce._option_string_actions
    assert "--scenario" not in reproduce.format_help()


def _args(*argv):
    return build_parser().parse_args(list(argv))


@pytest.mark.parametrize("command", ["render", "field"])
def test_protocol_and_seed_name_that_protocol_scene(command):
    the_plan, seed = scene_plan(_args(command, "--protocol", "--seed", "2"), opponent_behavior="scripted")
    assert seed == 2 and plan_scene(the_plan, seed) == protocol_scenario(2, 3, "aimed")
    the_plan, seed = scene_plan(_args(command, "--protocol", "--seed", "5", "--opponents", "2",
                                      "--opponent-motion", "random"), opponent_behavior="scripted")
    assert plan_scene(the_plan, seed) == protocol_scenario(5, 2, "random")
    # no flag: the crossing scene; --scenario: that one
    the_plan, seed = scene_plan(_args(command))
    assert plan_scene(the_plan, seed) == load_scenario("crossing") and seed == 0
    the_plan, _ = scene_plan(_args(command, "--scenario", "head_on"))
    assert the_plan.scenario == load_scenario("head_on")


def test_render_runs_the_trials_of_the_protocol_scene_of_its_seed():
    methods = [parse_method("ruf"), parse_method("ovruf")]
    the_plan, _ = scene_plan(_args("render", "--protocol", "--seed", "7"), methods)
    specs = the_plan.specs()
    assert [(s.method.label, s.seed) for s in specs] == [("ruf", 7), ("ovruf", 7)]
    assert all(s.scenario == protocol_scenario(7) for s in specs)


def test_a_fixed_scene_takes_a_seed_only_for_opponents_that_react():
    methods = [parse_method("ruf")]
    the_plan, seed = scene_plan(_args("render", "--scenario", "crossing", "--seed", "3",
                                      "--opponent-behavior", "orca"), methods, opponent_behavior="orca")
    assert seed == 3 and the_plan.specs()[0].seed == 3  # orca's draws come from PCG64([3, 1])
    the_plan = make_plan(_args("trials", "--methods", "ruf", "--scenario", "crossing", "--seed", "4",
                               "--opponent-behavior", "orca"))
    assert list(the_plan.seeds) == [4] and the_plan.scenario.name == "crossing"


@pytest.mark.parametrize("argv, words", [
    (["render", "--seed", "7"], "--seed: the fixed scenario 'crossing' (the default) is the same for every"),
    (["field", "--seed", "2"], "add --protocol"),
    (["field", "--scenario", "head_on", "--seed", "2"], "--seed: the fixed scenario 'head_on' (--scenario)"),
    (["trials", "--methods", "ruf", "--scenario", "crossing", "--seed", "3"], "--seed: the fixed scenario"),
    (["render", "--protocol", "--scenario", "crossing"], "--protocol and --scenario: give one of them"),
    (["field", "--protocol", "--scenario", "crossing"], "--protocol and --scenario: give one of them"),
    (["trials", "--methods", "ruf", "--protocol", "--scenario", "crossing"], "--protocol and --scenario"),
    (["render", "--opponents", "4"], "--opponents: the default scene, crossing, has its own opponents (1)"),
    (["field", "--opponent-motion", "random"], "--opponent-motion: a fixed scenario (crossing)"),
    (["field", "--scenario", "static", "--opponents", "2"], "--opponents: a fixed scenario (--scenario)"),
    (["trials", "--methods", "ruf", "--scenario", "crossing", "--opponent-motion", "random"],
     "--opponent-motion: a fixed scenario (crossing)"),
    (["field", "--protocol", "--opponents", "99"], "--opponents: at most 28 opponents"),
    (["field", "--protocol", "--seed", "-1"], "--seed: must be >= 0"),
    (["render", "--results", "nowhere", "--opponents", "2"], "--results replays stored trials: --opponents"),
])
def test_a_flag_that_does_not_apply_is_refused_in_one_line(tmp_path, capsys, argv, words):
    suffix = {"render": ".mp4", "field": ".png", "trials": ""}[argv[0]]
    out = tmp_path / f"out{suffix}"
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def test_protocol_wins_over_the_config_files_scene(tmp_path):
    config = tmp_path / "x.toml"
    config.write_text('scenario = "crossing"\n[methods]\nbase = "ruf"\n')
    assert make_plan(_args("trials", "--config", str(config))).scenario.name == "crossing"
    the_plan = make_plan(_args("trials", "--config", str(config), "--protocol", "--trials", "2"))
    assert the_plan.scenario is None and list(the_plan.seeds) == [0, 1]


def test_field_shows_a_protocol_seed_and_says_so_in_its_title(tmp_path, monkeypatch):
    from figcheck import catch_saves

    saved = catch_saves(monkeypatch)
    out = tmp_path / "f.png"
    assert main(["field", "--protocol", "--seed", "2", "--method", "ruf", "--grid", "0.5",
                 "--out", str(out)]) == 0
    (s,) = saved
    # the title may be wrapped to the figure's width
    assert any(" ".join(t.split()).startswith("heading F over the field: protocol seed 2 at t = 0 s")
               for t in s["titles"]), s["titles"]


def test_scene_captions_name_the_scene_and_the_seed_that_matters():
    assert scene_caption("protocol:7") == "protocol seed 7"
    assert scene_caption("protocol:12:random", 12) == "protocol seed 12, random motion"
    assert scene_caption("crossing", 0) == "crossing"  # scripted: the seed changes nothing
    assert scene_caption("crossing", 3, seeded=True) == "crossing, seed 3"
    assert scene_caption("protocol:x") == "protocol:x"  # a user's scene merely named so
    assert scene_caption(None, 4) == "seed 4" and scene_caption(None) == ""
