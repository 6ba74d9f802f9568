"""`ovruf trials`: headless trials of navigation methods on seeded protocol scenes (or one fixed scene).

Every (method label, seed) pair is one trial. Records are appended to DIR/trials.jsonl and flushed as
each trial ends, so Ctrl-C or a crash keeps every finished trial and `--resume` runs only the missing
pairs. At the end DIR/summary.csv, DIR/summary.md and the plots are written from all of the records.

An experiment file (`--config FILE.toml`) holds what the flags hold, with a label per method:

    trials = 100            # seeds seed .. seed + trials - 1
    seed = 0
    opponents = 3           # protocol scenes with this many opponents; or
    # opponent_motion = "random"   # their headings at random, not aimed at the start-target line
    # opponent_behavior = "pursue" # what the opponents do: scripted (their paths), pursue, orca
    # scenario = "crossing" # one fixed scene: a name or a .json file (relative to this file)
    # robot = "vss"         # a bundled name (ovruf robots), or a file: "my_robot.xml" (relative to this file)
    # timestep = 0.002      # the physics step (s); it must divide the 10 ms control period
    # left_wheel = "..."   right_wheel = "..."   body = "..."
    # plugins = ["my_method.py"]  # files (relative to this file) or modules, loaded as --plugin
    [methods]
    baseline = "ruf"                           # label = a method spec, as --methods takes it
    "OV-RUF light" = { method = "ovruf", params = { weights = [1, 1, 1, 0.5] } }

Flags given on the command line win over the file.
"""

from __future__ import annotations

import shlex
import sys
from pathlib import Path

from ovruf.api import Plan, check_labels, parse_methods, plan, split_methods
from ovruf.api import execute as execute_plan
from ovruf.cli.commands.scene_flags import add_scene_flags, check_fixed_seed, check_scene_flags
from ovruf.engine.backends import add_retries_flag
from ovruf.engine.rundir import MAX_SEED, MAX_TRIALS
from ovruf.errors import UserError, quote
from ovruf.opponents.behaviors import check_behavior
from ovruf.sim.assets import is_robot_name
from ovruf.study.stepcheck import finer_step
from ovruf.util.files import read_toml
from ovruf.util.terminal import add_progress_flag

CONFIG_KEYS = ("trials", "seed", "opponents", "opponent_motion", "opponent_behavior", "scenario", "robot",
               "left_wheel", "right_wheel", "body", "timestep", "plugins", "methods")
METHOD_KEYS = ("method", "params")
DEFAULT_TRIALS = 100


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "trials",
        help="run seeded trials of navigation methods; write trials.jsonl, summary.csv/md and plots",
        description="Run every method on seeds SEED .. SEED+N-1 of the trial protocol (the same "
        "opponents on the same paths for every method), or on one fixed --scenario. Writes "
        "DIR/trials.jsonl (one record per trial, flushed as each ends), DIR/logs/*.npz, "
        "DIR/summary.csv, DIR/summary.md (with exact McNemar tests between methods) and PNG plots.",
    )
    p.add_argument("--methods", nargs="+", default=None, metavar="METHOD",
                   help="methods from the registry, comma- or space-separated; NAME:key=value,... sets "
                   "parameters, e.g. ruf,fruf,ovruf:weights=1/1/1/0.5")
    p.add_argument("--config", default=None, metavar="FILE.toml",
                   help="an experiment file: settings and a label per method (flags win over it)")
    add_run_arguments(p, scene_flags=True)
    add_scene_flags(p, "trials")
    add_behavior_flag(p)
    p.set_defaults(func=run)


def add_behavior_flag(p, default=None, extra: str = "") -> None:
    """--opponent-behavior: what the opponents do (ovruf.opponents.behaviors), a different axis from
    --opponent-motion, which says how scripted paths are drawn."""
    p.add_argument("--opponent-behavior", default=default, metavar="NAME",
                   help="what the opponents do: scripted (follow the scene's paths; default), pursue (head "
                   "for the robot), orca (walk to goals of their own, avoiding each other and the robot), "
                   f"or a plugin's (ovruf.register_behavior); see docs/protocol.md{extra}")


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
    add_progress_flag(p)
    p.set_defaults(default_out=default_out)


# ---------------------------------------------------------------------------------------------------
# The plan of a run: ovruf.api's, from the flags and the file


def read_config(path: str) -> tuple[dict, list | None]:
    """The experiment file's settings (paths made relative to it) and its methods, or UserError."""
    from ovruf.navigation import Method, parse_method

    p = Path(path)
    data = read_toml(p, "config")
    for key in data:
        if key not in CONFIG_KEYS:
            raise UserError(f"{path}: {key}: unknown key (known: {', '.join(CONFIG_KEYS)})")
    settings = {}
    if "timestep" in data:
        settings["timestep"] = data["timestep"]  # api.plan checks it, naming this file's key
    for key in ("trials", "seed", "opponents"):
        if key in data:
            v = data[key]
            if isinstance(v, bool) or not isinstance(v, int):
                raise UserError(f"{path}: {key}: expected an integer, got {quote(v)}")
            settings[key] = v
    for key in ("opponent_motion", "opponent_behavior", "scenario", "robot", "left_wheel", "right_wheel",
                "body"):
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
        from ovruf.scenes.draw import check_motion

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
    from ovruf.util.plugins import is_file_ref, load_plugin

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
    from ovruf.engine.backends import check_options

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
            from ovruf.navigation import METHODS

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
                    right_wheel=pick("right_wheel"), body=pick("body"), timestep=pick("timestep"), names=src)
    given = getattr(args, "seed", None) is not None or "seed" in settings
    check_fixed_seed(the_plan, src("seed") if given else None, src("scenario"))
    return the_plan


def execute(the_plan: Plan, args, command: str, reproduce: bool = False, out: str | Path | None = None,
            report=None) -> int:
    """Run the plan's missing trials into DIR (`out`, else --out, else the command's default) through
    ovruf.api.execute, then print each method's success and the files written. report(records, out,
    order) -> (paths, rows), by default report.write_report's."""
    from ovruf.report.summary import write_report

    out_arg = out if out is not None else args.default_out if args.out is None else args.out
    if report is None:
        def report(records, o, order):
            return write_report(records, o, reproduce=reproduce, title=f"Trials ({command})", order=order)
    results, paths, rows = execute_plan(
        the_plan, out=out_arg, resume=args.resume, logs=not args.no_logs, backend=args.backend,
        address=args.address, threads=args.threads, retries=args.retries, progress=not args.no_progress,
        command=command, command_line=getattr(args, "argv", None), report=report, flag="--")
    for row in rows:  # in the plan's order, then labels only the records know; none without records
        k, n = row["successes"], row["trials"]
        if row.get("repeats_of"):
            what = f"{n} identical repeats of" if n > 1 else "one trial of"
            print(f"{row['method']}: {k}/{n} succeeded ({100 * k / n:.0f} %; {what} the fixed scene "
                  f"{row['repeats_of']!r}, so no interval)")
            continue
        print(f"{row['method']}: {k}/{n} succeeded ({100 * k / n:.0f} %, "
              f"95 % interval {100 * row['success_ci_low']:.0f}-{100 * row['success_ci_high']:.0f} %)")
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
    for key in ("csv", "md", "success", "trajectories"):
        if paths[key].exists():
            print(paths[key])
    return 0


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


def run(args) -> int:
    return execute(make_plan(args), args, "trials")
