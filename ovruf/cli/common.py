"""What the commands share: the flags of a run, the plan from the flags and an experiment file, and
the lines printed after a run. The commands import this module, never one another.
"""

from __future__ import annotations

import dataclasses
import json
import shlex
import sys
from pathlib import Path

from ovruf.cli.commands.scene_flags import check_fixed_seed, check_scene_flags
from ovruf.engine.backends import add_retries_flag, check_options
from ovruf.engine.limits import MAX_SEED, MAX_TRIALS
from ovruf.engine.plan import DEFAULT_TRIALS, Plan, check_labels, parse_methods, plan, split_methods
from ovruf.engine.results import Results
from ovruf.errors import UserError, quote
from ovruf.navigation import METHODS, Method, parse_method
from ovruf.opponents.behaviors import check_behavior
from ovruf.perception.params import ESTIMATORS, PerceptionParams
from ovruf.perception.registry import PERCEPTIONS
from ovruf.protocol import MAX_TEAM
from ovruf.report.html import GALLERY, check_gallery
from ovruf.report.plotseeds import MAX_PLOT_SEEDS
from ovruf.scenes.draw import check_motion
from ovruf.sim.assets import is_robot_name
from ovruf.study import tuned as tuned_study
from ovruf.study.stepcheck import finer_step
from ovruf.study.sweep_run import FILES as SWEEP_FILES
from ovruf.study.sweep_run import SweepResults
from ovruf.util.files import read_toml
from ovruf.util.plugins import is_file_ref, load_plugin
from ovruf.util.terminal import add_progress_flag

CONFIG_KEYS = ("trials", "seed", "opponents", "opponent_motion", "opponent_behavior", "perception",
               "scenario", "robot", "left_wheel", "right_wheel", "body", "timestep", "plugins", "methods",
               "team")
METHOD_KEYS = ("method", "params")


# ---------------------------------------------------------------------------------------------------
# Flags


def add_behavior_flag(p, default=None, extra: str = "") -> None:
    """--opponent-behavior: what the opponents do (ovruf.opponents.behaviors), a different axis from
    --opponent-motion, which says how scripted paths are drawn."""
    p.add_argument("--opponent-behavior", default=default, metavar="NAME",
                   help="what the opponents do: scripted (follow the scene's paths; default), pursue (head "
                   "for the robot), orca (walk to goals of their own, avoiding each other and the robot), "
                   f"or a plugin's (ovruf.register_behavior); see docs/protocol.md{extra}")


def perception_help() -> str:
    """--perception's help: the perceptions registered now (a --plugin's are loaded after the parser is
    built) and the built-in camera's keys with their units."""
    def what(f) -> str:  # the unit, the estimator's choices, or a probability's range
        if f.name == "estimator":
            return " (" + "|".join(ESTIMATORS) + ")"
        return f" ({f.metadata['unit']})" if f.metadata.get("unit") else " (0..1)"

    keys = ", ".join(f.name + what(f) for f in dataclasses.fields(PerceptionParams))
    return (f"what the methods see: {', '.join(PERCEPTIONS)} (none, the exact state, is the default; "
            "friendly and realistic are a 60 Hz overhead camera, late, noisy and incomplete), or a "
            "plugin's (ovruf.register_perception). NAME:key=value,... sets a camera's keys: "
            f"{keys}; e.g. realistic:delay=0.08,estimator=regression; see docs/protocol.md, \"Perception\"")


def add_team_flag(p, extra: str = "") -> None:
    """--team N: robots of ours per trial (docs/protocol.md, "Teams")."""
    p.add_argument("--team", type=int, default=None, metavar="N",
                   help=f"robots of ours per trial, 1 to {MAX_TEAM} (default 1, or a scene file's robots): "
                   "teammates' starts and targets drawn from the seed, each robot the trial's method, "
                   f"one record per robot; see docs/protocol.md{extra}")


def add_perception_flag(p, extra: str = "") -> None:
    """--perception: what the methods see (ovruf.perception), a trial's axis as the behaviour is."""
    p.add_argument("--perception", default=None, metavar="NAME[:key=value,...]",
                   help=perception_help() + extra)


def add_timestep_flag(p, extra: str = "") -> None:
    """--timestep: the physics step; navigation and control stay at 100 Hz."""
    p.add_argument("--timestep", type=float, default=None, metavar="SECONDS",
                   help="the physics timestep (default 0.002); it must divide the 10 ms control period "
                   f"(0.001, 0.002, 0.0025, 0.005, 0.01), so that control stays at 100 Hz, and be at least "
                   f"0.0001{extra}")


def add_run_arguments(p, default_out: str = "results/trials", scene_flags: bool = False) -> None:
    """The flags `trials` and `reproduce` share; `default_out` is where --out defaults to.
    scene_flags: the command adds the scene flags (scene_flags.add_scene_flags), --seed among them."""
    # --trials defaults to None, not DEFAULT_TRIALS, so that a --config file's `trials` can apply
    fixed = "; 1 with a fixed --scenario, whose trials would only repeat each other" if scene_flags else ""
    p.add_argument("--trials", type=int, default=None, metavar="N",
                   help=f"trials per method: seeds SEED .. SEED+N-1 (default {DEFAULT_TRIALS}{fixed})")
    if not scene_flags:
        p.add_argument("--seed", type=int, default=None, metavar="S", help="first seed (default 0)")
    p.add_argument("--robot", default=None, metavar="NAME|FILE",
                   help="the robot: a bundled name (see `ovruf robots`) or an MJCF file (default: default)")
    p.add_argument("--left-wheel", default=None, metavar="NAME", help="the robot's left wheel joint")
    p.add_argument("--right-wheel", default=None, metavar="NAME", help="the robot's right wheel joint")
    p.add_argument("--body", default=None, metavar="NAME", help="the robot's body (default: the first "
                   "free-jointed body)")
    add_timestep_flag(p)
    p.add_argument("--threads", type=int, default=None, metavar="N",
                   help="threads of the batch (local) or CPUs of a private Ray instance (default: all)")
    p.add_argument("--backend", default="local", choices=("local", "ray"),
                   help="where trials run: this process (default) or Ray tasks")
    p.add_argument("--address", default=None, metavar="ADDR",
                   help="with --backend ray: join the Ray cluster at ADDR (auto, or HOST:PORT)")
    add_retries_flag(p)
    p.add_argument("--out", default=None, metavar="DIR", help=f"output directory (default {default_out})")
    p.add_argument("--resume", action="store_true",
                   help="keep DIR/trials.jsonl and run only the (method, seed) pairs it lacks")
    p.add_argument("--no-logs", action="store_true",
                   help="do not keep per-trial logs (DIR/logs/*.npz); trajectory plots need them")
    p.add_argument("--gallery", type=int, default=None, metavar="N",
                   help="at most N clips in DIR/report.html's gallery: seeds where ovruf and another method "
                   "ended differently, replayed from the logs (default 4)")
    p.add_argument("--no-gallery", action="store_true",
                   help="no clips in DIR/report.html (the same as --gallery 0)")
    p.add_argument("--plot-seeds", default=None, metavar="SEEDS",
                   help="the seeds DIR/trajectories.png shows, each one the run runs: e.g. 0,5,17, a range "
                   f"10-14, or both (at most {MAX_PLOT_SEEDS}; default: the first three every method ran)")
    add_progress_flag(p)
    p.set_defaults(default_out=default_out)


# ---------------------------------------------------------------------------------------------------
# The plan of a run: ovruf.engine.plan's, from the flags and the file


def read_config(path: str) -> tuple[dict, list | None]:
    """The experiment file's settings (paths made relative to it) and its methods, or UserError."""
    p = Path(path)
    data = read_toml(p, "config")
    for key in data:
        if key not in CONFIG_KEYS:
            raise UserError(f"{path}: {key}: unknown key (known: {', '.join(CONFIG_KEYS)})")
    settings = {}
    if "timestep" in data:
        settings["timestep"] = data["timestep"]  # api.plan checks it, naming this file's key
    for key in ("trials", "seed", "opponents", "team"):
        if key in data:
            v = data[key]
            if isinstance(v, bool) or not isinstance(v, int):
                raise UserError(f"{path}: {key}: expected an integer, got {quote(v)}")
            settings[key] = v
    for key in ("opponent_motion", "opponent_behavior", "perception", "scenario", "robot", "left_wheel",
                "right_wheel", "body"):
        if key in data:
            v = data[key]
            if not isinstance(v, str) or not v:
                raise UserError(f"{path}: {key}: expected a string, got {quote(v)}")
            # a file is relative to this file; a bundled robot's or a scene's name is not a file
            if key == "robot":
                file = not is_robot_name(v)
            else:
                file = key == "scenario" and v.lower().endswith(".json")
            if file:
                v = str((p.parent / v).resolve()) if not Path(v).is_absolute() else v
            settings[key] = v
    if "opponent_motion" in settings:
        check_motion(settings["opponent_motion"], f"{path}: opponent_motion")
    if "opponent_behavior" in settings:
        check_behavior(settings["opponent_behavior"], f"{path}: opponent_behavior")
    if "plugins" in data:
        _load_plugins(data["plugins"], p, path)
    methods = None
    if "methods" in data:
        table = data["methods"]
        if not isinstance(table, dict) or not table:
            raise UserError(f"{path}: methods: expected a table of label = method, e.g. "
                            f"[methods] baseline = \"ruf\"")
        methods = []
        for label, entry in table.items():
            where = f"{path}: methods.{label}"
            try:
                if isinstance(entry, str):
                    m = parse_method(entry)
                    methods.append(Method(m.name, m.params, label))
                elif isinstance(entry, dict):
                    for key in entry:
                        if key not in METHOD_KEYS:
                            raise UserError(f"{where}.{key}: unknown key (known: {', '.join(METHOD_KEYS)})")
                    name = entry.get("method", label)
                    params = entry.get("params", {})
                    if not isinstance(name, str):
                        raise UserError(f"{where}.method: expected a method name, got {quote(name)}")
                    if not isinstance(params, dict):
                        raise UserError(f"{where}.params: expected a table, got {quote(params)}")
                    methods.append(Method.from_mapping(name, params, label=label))
                else:
                    raise UserError(f"{where}: expected a method spec string or a table, got {quote(entry)}")
            except (ValueError, TypeError) as exc:
                raise UserError(f"{where}: {exc}") from None
    return settings, methods


def _load_plugins(refs, p: Path, path: str) -> None:
    """The file's `plugins = [...]`, as --plugin takes them (a file relative to the experiment file),
    loaded before its methods are read; under Ray their content travels as --plugin's does."""
    if not isinstance(refs, list) or not all(isinstance(r, str) and r for r in refs):
        raise UserError(f"{path}: plugins: expected a list of plugin files (.py) or module names, "
                        f"got {refs!r}")
    for ref in refs:
        if is_file_ref(ref) and not Path(ref).expanduser().is_absolute():
            ref = str((p.parent / ref).resolve())
        load_plugin(ref, where=f"{path}: plugins")


def make_plan(args, methods: list | None = None) -> Plan:
    """Flags over the config file over the defaults, through ovruf.api.plan; every bad value is a
    UserError naming its flag or the file's key."""
    check_scene_flags(args, None)
    settings, config_methods = ({}, None)
    if getattr(args, "config", None):
        settings, config_methods = read_config(args.config)
        if getattr(args, "protocol", False):
            settings.pop("scenario", None)  # a flag wins over the file: --protocol over its scene

    def pick(name):
        value = getattr(args, name, None)
        return settings.get(name) if value is None else value

    def src(name):
        """Where a setting came from, for messages: its flag, or the config file's key."""
        if name == "seeds":
            name = "trials" if getattr(args, "seed", None) is None and "seed" not in settings else "seed"
        if getattr(args, name, None) is None and name in settings:
            return f"{args.config}: {name}"
        return "--" + name.replace("_", "-")

    if methods is None:
        if args.methods is not None:
            methods = parse_methods(split_methods(args.methods))
            where = "--methods"
            if not methods:
                raise UserError(f"--methods: no method in {quote(' '.join(args.methods))}; give at least "
                                "one, e.g. --methods ruf,ovruf")
        elif config_methods:
            methods = config_methods
            where = f"{args.config}: methods"
        else:
            raise UserError(f"--methods: give at least one method (known: {', '.join(METHODS)}), "
                            "or a --config file with a [methods] table")
        check_labels(methods, where)
    scenario_ref = pick("scenario")
    trials = pick("trials")
    if trials is None:
        # a fixed scene is deterministic: more trials of it would only repeat the first
        trials = 1 if scenario_ref is not None else DEFAULT_TRIALS
    if trials <= 0:
        raise UserError(f"{src('trials')}: must be at least 1, got {quote(trials)}")
    if trials * len(methods) > MAX_TRIALS:
        raise UserError(f"{src('trials')}: {trials} seeds x {len(methods)} methods is more than "
                        f"{MAX_TRIALS:,} trials for one run; run it in parts (--seed S --trials N, one "
                        "--out each)")
    seed = pick("seed") or 0
    if seed < 0 or seed + trials > MAX_SEED:
        raise UserError(f"{src('seed')}: seeds must lie in 0 .. 2^63 - 1, got {quote(seed)} .. "
                        f"{quote(seed + trials - 1)}")
    check_options(args.backend, args.threads, args.address, args.retries)
    the_plan = plan(methods, range(seed, seed + trials), robot=pick("robot"), scenario=scenario_ref,
                    opponents=pick("opponents"), opponent_behavior=pick("opponent_behavior"),
                    opponent_motion=pick("opponent_motion"), left_wheel=pick("left_wheel"),
                    right_wheel=pick("right_wheel"), body=pick("body"), timestep=pick("timestep"),
                    perception=pick("perception"), names=src, team=pick("team"))
    given = getattr(args, "seed", None) is not None or "seed" in settings
    check_fixed_seed(the_plan, src("seed") if given else None, src("scenario"))
    return the_plan


# ---------------------------------------------------------------------------------------------------
# What a run prints


def print_run(results: Results, paths: dict, rows: list, the_plan: Plan, command: str) -> None:
    """Each method's success, notes on diverged and stalled trials (stderr), and the files written."""
    for row in rows:  # in the plan's order, then labels only the records know; none without records
        k, n = row["successes"], row["trials"]
        if row.get("repeats_of"):
            what = f"{n} identical repeats of" if n > 1 else "one trial of"
            print(f"{row['method']}: {k}/{n} succeeded ({100 * k / n:.0f} %; {what} the fixed scene "
                  f"{row['repeats_of']!r}, so no interval)")
            continue
        team = ""
        if "team_success_rate" in row:  # a team's run: robots above, trials here
            team = (f"; teams of {row['team']}: {row['team_successes']}/{row['team_trials']} trials with "
                    f"every robot arrived, collision_team {100 * row['collision_team_rate']:.0f} %")
        print(f"{row['method']}: {k}/{n} succeeded ({100 * k / n:.0f} %, "
              f"95 % interval {100 * row['success_ci_low']:.0f}-{100 * row['success_ci_high']:.0f} %){team}")
    diverged = [r for r in results.records if r["outcome"] == "diverged"]
    if diverged:
        # a robot the physics step is too coarse for: say what would cure it, not just the count
        finer = finer_step(the_plan.timestep)
        cure = f"a finer --timestep ({finer:g}, say) may cure it; " if finer is not None else ""
        print(f"ovruf {command}: note: {len(diverged)} trials diverged (MuJoCo: {diverged[0]['warning']}); "
              f"{cure}`ovruf check-robot ROBOT --timestep S` checks a robot at a step", file=sys.stderr)
    for line in stalled_warnings(results.records, the_plan.robot):
        print(f"ovruf {command}: warning: {line}", file=sys.stderr)
    print(results.out / "trials.jsonl")
    for key in ("csv", "md", "success", "trajectories", "html"):
        if key in paths and paths[key].exists():
            print(paths[key])


def gallery_clips(args) -> int:
    """--gallery N and --no-gallery as a number of clips (0: none); UserError on a negative N."""
    if args.no_gallery:
        return 0
    return GALLERY if args.gallery is None else check_gallery(args.gallery, "--gallery")


def print_sweep(result: SweepResults) -> None:
    """The best configuration, the held-out rows, whether a rerun of the committed study came back the
    same, and the files written."""
    rows, held = result.rows, result.held_out_summary
    if result.tuned is not None:
        _against_committed(result.tuned, result.tuned_path)
    if rows:
        best = rows[0]
        print(f"{len(result.records)} trials; best: {best['method']} "
              f"(success {100 * best['success_rate']:.1f} %, {best['trials']} trials)")
    if held is not None:
        for row in held["rows"]:
            print(f"held out: {row['method']}: {row['successes']}/{row['trials']} succeeded "
                  f"({100 * row['success_rate']:.1f} %)")
    for name in SWEEP_FILES:
        if (result.out / name).exists():
            print(result.out / name)
    if result.tuned_path is not None and result.tuned_path.exists():
        print(result.tuned_path)


def _against_committed(result: dict, path: Path) -> None:
    """If this was the committed study (ovruf.study.tuned), say whether its result came back byte for byte."""
    committed = tuned_study.committed_path()  # looked up when called: a test may stand in another
    try:
        theirs = committed.read_bytes()
        old = json.loads(theirs)
    except (OSError, ValueError):
        return
    if not isinstance(old, dict) or any(old.get(k) != result[k] for k in ("study", "robot")):
        return
    if path.read_bytes() == theirs:
        print(f"{path}: the committed study's result, byte for byte")
        return
    same = {k: v for k, v in old.items() if k != "provenance"} == {k: v for k, v in result.items()
                                                                   if k != "provenance"}
    print(f"{path}: the committed study, with " + (
        "the same results; only its provenance differs (" + ", ".join(
            f"{k} {old['provenance'].get(k)} there, {v} here" for k, v in result["provenance"].items()
            if old["provenance"].get(k) != v) + ")" if same else "other results than the committed ones"))


# A timeout whose path is under this share of the straight line to the goal barely moved: in its 20 s
# a robot that drives at the protocol's 0.7 m/s could cover that line three times over, while one whose
# casters drag covers a tenth of it (0.43 m of a 4 m line). Most of a method's trials, so that a trial
# pinned by an opponent now and then does not warn.
STALLED_SHARE = 0.25


def stalled_warnings(records, robot: dict | None) -> list[str]:
    """A line for each method most of whose trials timed out having barely moved (STALLED_SHARE)."""
    by_method: dict[str, list[dict]] = {}
    for r in records:
        by_method.setdefault(r["method"], []).append(r)
    robot = robot or {}
    names = [f"--{key.replace('_', '-')}={robot[key]}" for key in ("left_wheel", "right_wheel", "body")
             if key in robot]
    check = shlex.join(["ovruf", "check-robot", str(robot.get("robot", "default")), *names])
    lines = []
    for method, mine in by_method.items():
        stalled = [r for r in mine if r["outcome"] == "timeout" and r.get("path_ratio") is not None
                   and r["path_ratio"] < STALLED_SHARE]
        if 2 * len(stalled) > len(mine):
            longest = max(r["path_length"] for r in stalled)
            lines.append(f"{method}: {len(stalled)} of {len(mine)} trials timed out having barely moved "
                         f"(at most {longest:.2f} m of path): the robot may not drive; `{check}` drives it "
                         "and names the likely fault")
    return lines
