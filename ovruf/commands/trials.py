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
    # left_wheel = "..."   right_wheel = "..."   body = "..."
    [methods]
    baseline = "ruf"                           # label = a method spec, as --methods takes it
    "OV-RUF light" = { method = "ovruf", params = { weights = [1, 1, 1, 0.5] } }

Flags given on the command line win over the file.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from ..assets import is_robot_name
from ..backends import add_retries_flag
from ..behaviors import DEFAULT as DEFAULT_BEHAVIOR
from ..behaviors import check_behavior
from ..errors import UserError
from ..files import read_toml
from ..provenance import provenance
from ..runfiles import (
    MAX_SEED,
    MAX_TRIALS,
    check_manifest,
    check_record_value,
    experiment_identity,
    owned_out,
    read_records,
    run_missing,
)
from ..terminal import add_progress_flag

CONFIG_KEYS = ("trials", "seed", "opponents", "opponent_motion", "opponent_behavior", "scenario", "robot",
               "left_wheel", "right_wheel", "body", "methods")
METHOD_KEYS = ("method", "params")
DEFAULT_TRIALS = 100
DEFAULT_OPPONENTS = 3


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
    add_run_arguments(p)
    p.add_argument("--opponents", type=int, default=None, metavar="K",
                   help=f"opponents in each protocol scene (default {DEFAULT_OPPONENTS})")
    p.add_argument("--scenario", default=None, metavar="NAME|FILE.json",
                   help="run one fixed scene instead of the seeded protocol: crossing, head_on, "
                   "overtake, static, crowd, or a scenario JSON file")
    p.add_argument("--opponent-motion", default=None, choices=("aimed", "random"),
                   help="how protocol opponents pick each segment's heading: aimed at the start-target "
                   "line (default) or at random (docs/protocol.md); a seed keeps its start, target and "
                   "opponent starts")
    add_behavior_flag(p)
    p.set_defaults(func=run)


def add_behavior_flag(p, default=None, extra: str = "") -> None:
    """--opponent-behavior: what the opponents do (ovruf.behaviors), a different axis from
    --opponent-motion, which says how scripted paths are drawn."""
    p.add_argument("--opponent-behavior", default=default, metavar="NAME",
                   help="what the opponents do: scripted (follow the scene's paths; default), pursue (head "
                   "for the robot), orca (walk to goals of their own, avoiding each other and the robot), "
                   f"or a plugin's (ovruf.register_opponents); see docs/protocol.md{extra}")


def add_run_arguments(p, default_out: str = "results/trials") -> None:
    """The flags `trials` and `reproduce` share; `default_out` is where --out defaults to."""
    # --trials defaults to None, not DEFAULT_TRIALS, so that a --config file's `trials` can apply
    p.add_argument("--trials", type=int, default=None, metavar="N",
                   help=f"trials per method: seeds SEED .. SEED+N-1 (default {DEFAULT_TRIALS}; 1 with a "
                   "fixed --scenario, whose trials would only repeat each other)")
    p.add_argument("--seed", type=int, default=None, metavar="S", help="first seed (default 0)")
    p.add_argument("--robot", default=None, metavar="NAME|FILE",
                   help="the robot: a bundled name (see `ovruf robots`) or an MJCF file (default: default)")
    p.add_argument("--left-wheel", default=None, metavar="NAME", help="the robot's left wheel joint")
    p.add_argument("--right-wheel", default=None, metavar="NAME", help="the robot's right wheel joint")
    p.add_argument("--body", default=None, metavar="NAME", help="the robot's body (default: the first "
                   "free-jointed body)")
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
# The plan of a run


@dataclass
class Plan:
    methods: list  # ovruf.navigation.Method, labels unique
    seeds: range
    opponents: int
    scenario: object  # Scenario | None: None = the seeded protocol
    robot: dict | None  # build_world's keywords, or None for the bundled robot
    opponent_motion: str | None = "aimed"  # protocol scenes' (scenarios.MOTIONS); None: a fixed scene
    opponent_behavior: str = "scripted"  # what the opponents do (ovruf.behaviors)

    def manifest(self, command: str) -> dict:
        """What fixes the records' meaning; a resumed run must agree with it."""
        return {
            "command": command,
            "methods": {m.label: {"name": m.name, "params": m.params_dict()} for m in self.methods},
            "opponents": None if self.scenario is not None else self.opponents,
            "opponent_motion": self.opponent_motion,
            "opponent_behavior": self.opponent_behavior,
            "scenario": None if self.scenario is None else self.scenario.to_json(),
            "robot": self.robot,
        }


def split_methods(items: list[str]) -> list[str]:
    """Method specs from the flag's words. A comma separates methods, except before a `key=value`
    with no `name:` of its own, which continues the previous method's parameters."""
    out: list[str] = []
    for item in items:
        for token in item.split(","):
            token = token.strip()
            if not token:
                continue
            if out and "=" in token and ":" not in token:
                out[-1] += "," + token
            else:
                out.append(token)
    return out


def parse_methods(specs: list[str], where: str = "--methods") -> list:
    from ..navigation import parse_method

    methods = []
    for text in specs:
        try:
            methods.append(parse_method(text))
        except (ValueError, TypeError) as exc:
            raise UserError(f"{where}: {text}: {exc}") from None
    return methods


def _check_unique(methods: list, where: str) -> None:
    """Labels name records, logs and table rows: unique, and free of characters that would break a
    line of trials.jsonl's readers or of summary.md (a newline, a tab, any control character)."""
    seen = set()
    for m in methods:
        if any(ord(ch) < 32 or ord(ch) == 127 for ch in m.label):
            raise UserError(f"{where}: the label {m.label!r} holds a control character (a newline, a tab); "
                            "labels are one line of printable text")
        if m.label in seen:
            raise UserError(f"{where}: the label {m.label!r} is given twice")
        seen.add(m.label)


def read_config(path: str) -> tuple[dict, list | None]:
    """The experiment file's settings (paths made relative to it) and its methods, or UserError."""
    from ..navigation import Method, parse_method

    p = Path(path)
    data = read_toml(p, "config")
    for key in data:
        if key not in CONFIG_KEYS:
            raise UserError(f"{path}: {key}: unknown key (known: {', '.join(CONFIG_KEYS)})")
    settings = {}
    for key in ("trials", "seed", "opponents"):
        if key in data:
            v = data[key]
            if isinstance(v, bool) or not isinstance(v, int):
                raise UserError(f"{path}: {key}: expected an integer, got {v!r}")
            settings[key] = v
    for key in ("opponent_motion", "opponent_behavior", "scenario", "robot", "left_wheel", "right_wheel",
                "body"):
        if key in data:
            v = data[key]
            if not isinstance(v, str) or not v:
                raise UserError(f"{path}: {key}: expected a string, got {v!r}")
            # a file is relative to this file; a bundled robot's or a scene's name is not a file
            if key == "robot":
                file = not is_robot_name(v)
            else:
                file = key == "scenario" and v.lower().endswith(".json")
            if file:
                v = str((p.parent / v).resolve()) if not Path(v).is_absolute() else v
            settings[key] = v
    if "opponent_motion" in settings:
        from ..scenarios import check_motion

        check_motion(settings["opponent_motion"], f"{path}: opponent_motion")
    if "opponent_behavior" in settings:
        check_behavior(settings["opponent_behavior"], f"{path}: opponent_behavior")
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
                        raise UserError(f"{where}.method: expected a method name, got {name!r}")
                    if not isinstance(params, dict):
                        raise UserError(f"{where}.params: expected a table, got {params!r}")
                    methods.append(Method.from_mapping(name, params, label=label))
                else:
                    raise UserError(f"{where}: expected a method spec string or a table, got {entry!r}")
            except (ValueError, TypeError) as exc:
                raise UserError(f"{where}: {exc}") from None
    return settings, methods


def make_plan(args, methods: list | None = None) -> Plan:
    """Flags over the config file over the defaults; every bad value is a UserError naming its flag."""
    from ..backends import check_options
    from ..scenarios import check_opponents, load_scenario

    settings, config_methods = ({}, None)
    if getattr(args, "config", None):
        settings, config_methods = read_config(args.config)

    def pick(name):
        value = getattr(args, name, None)
        return settings.get(name) if value is None else value

    def src(name):
        """Where a setting came from, for messages: its flag, or the config file's key."""
        if getattr(args, name, None) is None and name in settings:
            return f"{args.config}: {name}"
        return "--" + name.replace("_", "-")

    if methods is None:
        if args.methods is not None:
            methods = parse_methods(split_methods(args.methods))
            where = "--methods"
            if not methods:
                raise UserError(f"--methods: no method in {' '.join(args.methods)!r}; give at least one, "
                                "e.g. --methods ruf,ovruf")
        elif config_methods:
            methods = config_methods
            where = f"{args.config}: methods"
        else:
            from ..navigation import METHODS

            raise UserError(f"--methods: give at least one method (known: {', '.join(METHODS)}), "
                            "or a --config file with a [methods] table")
        _check_unique(methods, where)
    scenario_ref = pick("scenario")
    trials = pick("trials")
    if trials is None:
        # a fixed scene is deterministic: more trials of it would only repeat the first
        trials = 1 if scenario_ref is not None else DEFAULT_TRIALS
    if trials <= 0:
        raise UserError(f"{src('trials')}: must be at least 1, got {trials}")
    if trials * len(methods) > MAX_TRIALS:
        raise UserError(f"{src('trials')}: {trials} seeds x {len(methods)} methods is more than "
                        f"{MAX_TRIALS:,} trials for one run; run it in parts (--seed S --trials N, one "
                        "--out each)")
    seed = pick("seed") or 0
    if seed < 0 or seed + trials > MAX_SEED:
        raise UserError(f"{src('seed')}: seeds must lie in 0 .. 2^63 - 1, got {seed} .. {seed + trials - 1}")
    check_options(args.backend, args.threads, args.address, args.retries)

    opponents = pick("opponents")
    scenario = None
    if scenario_ref is not None:
        if opponents is not None:
            raise UserError(f"{src('opponents')}: a fixed scenario ({src('scenario')}) sets its own "
                            "opponents; give one or the other")
        scenario = load_scenario(scenario_ref)
        opponents = scenario.n_opponents
    else:
        opponents = DEFAULT_OPPONENTS if opponents is None else opponents
        if opponents < 0:
            raise UserError(f"{src('opponents')}: must be >= 0, got {opponents}")

    check_opponents(opponents, f"{scenario_ref}: opponents" if scenario is not None else src("opponents"))
    motion = pick("opponent_motion")
    if scenario is not None:
        if motion is not None:
            raise UserError(f"{src('opponent_motion')}: a fixed scenario ({src('scenario')}) moves its "
                            "opponents along its own paths; give one or the other")
    elif motion is None:
        motion = "aimed"
    behavior = pick("opponent_behavior")
    if behavior is not None:
        behavior = check_behavior(behavior, src("opponent_behavior"))
    elif scenario is not None and scenario.opponent_behavior is not None:
        behavior = check_behavior(scenario.opponent_behavior, f"{scenario_ref}: opponent_behavior")
    else:
        behavior = DEFAULT_BEHAVIOR

    robot = None
    robot_kw = {k: pick(k) for k in ("robot", "left_wheel", "right_wheel", "body")}
    if any(v is not None for v in robot_kw.values()):
        from ..robot import load_robot, robot_ref

        if robot_kw["robot"] is not None:  # a bundled name stays a name: a Ray worker resolves it too
            robot_kw["robot"] = robot_ref(robot_kw["robot"], src("robot"))
        # Check the robot now, before any output is written; the engine builds it again per world.
        load_robot(robot_kw["robot"], left_wheel=robot_kw["left_wheel"],
                   right_wheel=robot_kw["right_wheel"], body=robot_kw["body"])
        robot = {k: v for k, v in robot_kw.items() if v is not None}
    return Plan(methods, range(seed, seed + trials), int(opponents), scenario, robot, motion, behavior)


# ---------------------------------------------------------------------------------------------------
# Records on disk


# Manifest keys added after runs were written without them: (key, its words in a message, the value
# every run of before had).
_LATER_KEYS = (("opponent_motion", "opponent motion", "aimed"),
               ("opponent_behavior", "opponent behaviour", DEFAULT_BEHAVIOR))


def later_keys(out: Path, resume: bool, **values) -> dict:
    """The opponent motion and behaviour as manifest keys a resumed run must keep (values: this run's,
    by key), except a key that the run being resumed was written without (an older run.json) while
    this run asks for what that run had: aimed, scripted."""
    from ..files import read_json

    old = None
    if resume and (out / "run.json").exists():
        try:
            old = read_json(out / "run.json", "run manifest")
        except UserError:
            pass  # check_manifest names the problem
    return {key: words for key, words, before in _LATER_KEYS
            if not (isinstance(old, dict) and key not in old and values[key] == before)}


def execute(plan: Plan, args, command: str, reproduce: bool = False, out: str | Path | None = None,
            report=None) -> int:
    """Run the plan's missing trials into DIR (`out`, else --out, else the command's default), then
    write the report of all of DIR's records: report(records, out, order) -> (paths, rows), by default
    report.write_report's."""
    from ..engine import TrialSpec
    from ..report import write_report
    from ..scenarios import protocol_scenario

    # Seed-major order: an interrupted run still holds every method on its first seeds (paired).
    # The scenes are drawn before anything is written, so that one that cannot be drawn writes nothing.
    specs = []
    for seed in plan.seeds:
        scene = plan.scenario
        if scene is None:
            try:
                scene = protocol_scenario(seed, plan.opponents, plan.opponent_motion)
            except ValueError as exc:
                raise UserError(f"--opponents: {exc}") from None
        specs.extend(TrialSpec(m, seed, scene, plan.opponent_behavior) for m in plan.methods)

    out_arg = out if out is not None else args.default_out if args.out is None else args.out
    with owned_out(out_arg, "trials.jsonl", args.resume) as (out, jsonl):
        # The same methods under the same labels, the same scenes and robot.
        identity = experiment_identity(plan.robot, plan.opponents)
        # before run.json is written: records of other opponents must not get this run's manifest
        check_record_value(jsonl, "opponent_behavior", plan.opponent_behavior, DEFAULT_BEHAVIOR,
                           "opponent behaviour", args.resume)
        check_manifest(out / "run.json", plan.manifest(command), args.resume,
                       fixed={"opponents": "opponent count", "scenario": "scenario", "robot": "robot",
                              **later_keys(out, args.resume, opponent_motion=plan.opponent_motion,
                                           opponent_behavior=plan.opponent_behavior)},
                       table="methods",
                       provenance=provenance(getattr(args, "argv", None), plan.seeds, len(specs)),
                       identity=identity, records=jsonl)
        if plan.scenario is not None and len(plan.seeds) > 1:
            print(f"ovruf {command}: note: the fixed scene {plan.scenario.name!r} is the same for every "
                  "seed, and the physics is deterministic, so its trials repeat each other", file=sys.stderr)
        run_missing(jsonl, specs, args.resume, command, progress=not args.no_progress, identity=identity,
                    annotate=lambda record: {**record, "opponent_motion": plan.opponent_motion},
                    backend=args.backend, address=args.address,
                    threads=args.threads, robot=plan.robot, log_dir=None if args.no_logs else out / "logs",
                    retries=args.retries)
        records = read_records(jsonl)
        order = [m.label for m in plan.methods]
        if report is None:
            paths, rows = write_report(records, out, reproduce=reproduce, title=f"Trials ({command})",
                                       order=order)
        else:
            paths, rows = report(records, out, order)
        for row in rows:  # in `order`, then labels only the records know; none without records
            k, n = row["successes"], row["trials"]
            if row.get("repeats_of"):
                what = f"{n} identical repeats of" if n > 1 else "one trial of"
                print(f"{row['method']}: {k}/{n} succeeded ({100 * k / n:.0f} %; {what} the fixed scene "
                      f"{row['repeats_of']!r}, so no interval)")
                continue
            print(f"{row['method']}: {k}/{n} succeeded ({100 * k / n:.0f} %, "
                  f"95 % interval {100 * row['success_ci_low']:.0f}-{100 * row['success_ci_high']:.0f} %)")
        print(jsonl)
        for key in ("csv", "md", "success", "trajectories"):
            if paths[key].exists():
                print(paths[key])
    return 0


def run(args) -> int:
    return execute(make_plan(args), args, "trials")
