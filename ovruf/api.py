"""ovruf's Python API: `ovruf.run`, the code path of `ovruf trials` without the command line.

    import ovruf
    results = ovruf.run(["ruf", "ovruf:weights=0.5/0.5/1/1"], seeds=range(50))
    results.summary()        # the rows of summary.csv, one per method
    results.paired_tests()   # exact McNemar tests of success between every two methods

`ovruf trials` parses its flags and its --config file into the same `plan()` call and runs it through
the same `execute()`, so the command and the API cannot give different records. Files are written
only when `out` is given: then trials.jsonl, run.json, the logs and the report, exactly as the command
writes them, and `resume=True` runs only what the directory lacks.
"""

from __future__ import annotations

import itertools
import sys
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from ovruf.engine.backends import check_options, run_specs
from ovruf.engine.batch import TrialSpec
from ovruf.engine.provenance import provenance
from ovruf.engine.rundir import (
    MAX_SEED,
    MAX_TRIALS,
    check_manifest,
    check_record_value,
    experiment_identity,
    owned_out,
    read_records,
    run_missing,
    stamp,
)
from ovruf.errors import UserError, clip, quote
from ovruf.navigation import Method, parse_method
from ovruf.navigation.registry import MethodInfo
from ovruf.opponents.behaviors import DEFAULT as DEFAULT_BEHAVIOR
from ovruf.opponents.behaviors import check_behavior
from ovruf.protocol import DEFAULT_TIMESTEP, check_timestep
from ovruf.report.summary import write_report
from ovruf.scenes.draw import check_motion, check_opponents, protocol_scenario
from ovruf.scenes.files import load_scenario
from ovruf.scenes.model import Scenario
from ovruf.sim.robot import load_robot, robot_ref
from ovruf.trial.metrics import aggregate, paired_tests
from ovruf.util.files import read_json
from ovruf.util.plugins import load_entry_points, load_plugin
from ovruf.util.terminal import progress_bar

DEFAULT_OPPONENTS = 3
DEFAULT_MOTION = "aimed"


@dataclass(frozen=True)
class Plan:
    """What a run is: its methods (ovruf.navigation.Method, labels unique), seeds and scenes."""

    methods: tuple  # of Method
    seeds: Sequence[int]  # a range, or distinct seeds in order
    opponents: int
    scenario: object = None  # Scenario | None: None = the seeded protocol
    robot: dict | None = None  # build_world's keywords, or None for the bundled default robot
    opponent_motion: str | None = DEFAULT_MOTION  # protocol scenes' (scenarios.MOTIONS); None: a fixed scene
    opponent_behavior: str = "scripted"  # what the opponents do (ovruf.opponents.behaviors)
    timestep: float = DEFAULT_TIMESTEP  # s, the physics step; control stays at 100 Hz

    def world(self) -> dict:
        """The engine's world keywords (build_world's): the robot's and the timestep."""
        return {**(self.robot or {}), "timestep": self.timestep}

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
            "timestep": self.timestep,
        }

    def specs(self, where: str = "opponents") -> list:
        """The trials, seed-major: an interrupted run still holds every method on its first seeds
        (paired). Every scene is drawn here, before anything is written."""

        specs = []
        for seed in self.seeds:
            scene = self.scenario
            if scene is None:
                try:
                    scene = protocol_scenario(seed, self.opponents, self.opponent_motion)
                except ValueError as exc:
                    raise UserError(f"{where}: {exc}") from None
            specs.extend(TrialSpec(m, seed, scene, self.opponent_behavior) for m in self.methods)
        return specs


# ---------------------------------------------------------------------------------------------------
# Methods from what a user writes


def split_methods(items: Iterable[str]) -> list[str]:
    """Method specs from words. A comma separates methods, except before a `key=value` with no
    `name:` of its own, which continues the previous method's parameters."""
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


def parse_methods(specs: Iterable[str], where: str = "--methods") -> list:

    methods = []
    for text in specs:
        try:
            methods.append(parse_method(text))
        except (ValueError, TypeError) as exc:
            raise UserError(f"{where}: {clip(text)}: {exc}") from None
    return methods


def as_methods(methods, where: str = "methods") -> list:
    """Methods from the API's forms: a spec string ("ruf", "ovruf:R=1.2", or several comma-separated),
    a Method, a registered method (what register_method returned), a sequence of these, or a mapping
    {label: any of these} that names the results."""

    def one(item, label=None) -> list:
        if isinstance(item, str):
            found = parse_methods(split_methods([item]), where)
            if label is not None:
                if len(found) != 1:
                    raise UserError(f"{where}: {label}: one method per label, got {quote(item)}")
                found = [Method(found[0].name, found[0].params, label)]
            return found
        if isinstance(item, MethodInfo):
            return [Method(item.name, None, label)]
        if isinstance(item, Method):
            return [item if label is None else Method(item.name, item.params, label)]
        raise UserError(f"{where}: expected a method name, a 'name:key=value' string, a Method or a "
                        f"registered method, got {quote(item)}")

    try:
        if isinstance(methods, Mapping):
            found = [m for label, item in methods.items() for m in one(item, str(label))]
        elif isinstance(methods, str | Method | MethodInfo):
            found = one(methods)
        else:
            found = [m for item in methods for m in one(item)]
    except (ValueError, TypeError) as exc:
        raise UserError(f"{where}: {exc}") from None
    if not found:
        raise UserError(f"{where}: no method given; give at least one, e.g. ['ruf', 'ovruf']")
    check_labels(found, where)
    return found


def check_labels(methods: Sequence, where: str) -> None:
    """Labels name records, logs and table rows: unique, and free of characters that would break a
    line of trials.jsonl's readers or of summary.md (a newline, a tab, any control character)."""
    seen = set()
    for m in methods:
        if any(ord(ch) < 32 or ord(ch) == 127 for ch in m.label):
            raise UserError(f"{where}: the label {quote(m.label)} holds a control character (a newline, "
                            "a tab); labels are one line of printable text")
        if m.label in seen:
            raise UserError(f"{where}: the label {quote(m.label)} is given twice")
        seen.add(m.label)


# ---------------------------------------------------------------------------------------------------
# The plan


def _seeds(seeds, where: str) -> Sequence[int]:
    too_many = UserError(f"{where}: more than {MAX_TRIALS:,} seeds for one run; run it in parts")
    if isinstance(seeds, range):
        try:
            len(seeds)
        except OverflowError:  # range(10**30): longer than a C ssize_t
            raise too_many from None
        if len(seeds) > MAX_TRIALS:
            raise too_many
        if seeds.step != 1:
            seeds = tuple(seeds)
    else:
        try:
            # at most one past the cap: an endless iterator (itertools.count()) must not hang here
            seeds = tuple(itertools.islice(seeds, MAX_TRIALS + 1))
        except TypeError:
            raise UserError(f"{where}: expected seeds such as range(100) or [0, 5, 9], "
                            f"got {quote(seeds)}") from None
        for s in seeds:
            if isinstance(s, bool) or not hasattr(s, "__index__"):
                raise UserError(f"{where}: seeds are integers, got {quote(s)}")
        seeds = tuple(int(s) for s in seeds)
        if len(set(seeds)) != len(seeds):
            raise UserError(f"{where}: a seed is given twice")
        if seeds and seeds == tuple(range(seeds[0], seeds[0] + len(seeds))):
            seeds = range(seeds[0], seeds[0] + len(seeds))  # run.json then says start and count
    if len(seeds) == 0:
        raise UserError(f"{where}: no seed given; give at least one")
    if len(seeds) > MAX_TRIALS:
        raise too_many
    if min(seeds) < 0 or max(seeds) >= MAX_SEED:
        raise UserError(f"{where}: seeds must lie in 0 .. 2^63 - 1, got {quote(min(seeds))} .. "
                        f"{quote(max(seeds))}")
    return seeds


def check_type(value, types: tuple, where: str, what: str) -> None:
    """A UserError naming the argument `where` unless value is None or one of `types` (what: their
    words): a wrong type must not reach a file system call or C as a TypeError from deep inside."""
    if value is not None and (isinstance(value, bool) and bool not in types or not isinstance(value, types)):
        raise UserError(f"{where}: expected {what}, got {quote(value)}")


def plan(methods, seeds=range(100), robot=None, scenario=None, opponents=None, opponent_behavior=None,
         opponent_motion=None, left_wheel=None, right_wheel=None, body=None, timestep=None,
         names: Callable[[str], str] | None = None) -> Plan:
    """A checked Plan; every bad value is a UserError naming it (`names(key)`: its flag or file key,
    by default the keyword itself).

    opponents None: 3 on protocol scenes, and a fixed scenario's own (another count is refused).
    opponent_motion None: "aimed" on protocol scenes. opponent_behavior None: the scenario's, if it
    names one, else "scripted". timestep None: 2 ms; it must divide the 10 ms control period.
    """

    name = names or (lambda key: key)
    methods = list(methods)
    seeds = _seeds(seeds, name("seeds"))
    if len(seeds) * len(methods) > MAX_TRIALS:
        raise UserError(f"{name('seeds')}: {len(seeds)} seeds x {len(methods)} methods is more than "
                        f"{MAX_TRIALS:,} trials for one run; run it in parts")

    if scenario is not None:
        ref = scenario
        scenario = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        if opponents is not None and opponents != scenario.n_opponents:
            raise UserError(f"{name('opponents')}: a fixed scenario ({name('scenario')}) sets its own "
                            f"opponents ({scenario.n_opponents}); give one or the other")
        opponents = scenario.n_opponents
        where = f"{ref if isinstance(ref, str | Path) else scenario.name}: opponents"
        if opponent_motion is not None:
            raise UserError(f"{name('opponent_motion')}: a fixed scenario ({name('scenario')}) moves its "
                            "opponents along its own paths; give one or the other")
    else:
        opponents = DEFAULT_OPPONENTS if opponents is None else opponents
        if isinstance(opponents, bool) or not isinstance(opponents, int):
            raise UserError(f"{name('opponents')}: expected an integer, got {quote(opponents)}")
        if opponents < 0:
            raise UserError(f"{name('opponents')}: must be >= 0, got {quote(opponents)}")
        where = name("opponents")
        opponent_motion = check_motion(DEFAULT_MOTION if opponent_motion is None else opponent_motion,
                                       name("opponent_motion"))
    check_opponents(opponents, where)

    if opponent_behavior is not None:
        behavior = check_behavior(opponent_behavior, name("opponent_behavior"))
    elif scenario is not None and scenario.opponent_behavior is not None:
        behavior = check_behavior(scenario.opponent_behavior, f"{scenario.name}: opponent_behavior")
    else:
        behavior = DEFAULT_BEHAVIOR

    timestep = DEFAULT_TIMESTEP if timestep is None else check_timestep(timestep, name("timestep"))

    robot_kw = {"robot": robot, "left_wheel": left_wheel, "right_wheel": right_wheel, "body": body}
    for key, what in (("robot", "a bundled robot's name or an MJCF file"),
                      ("left_wheel", "the left wheel joint's name"),
                      ("right_wheel", "the right wheel joint's name"),
                      ("body", "the robot body's name")):
        check_type(robot_kw[key], (str, Path) if key == "robot" else (str,), name(key), what)
    robot_kw = {k: (str(v) if isinstance(v, Path) else v) for k, v in robot_kw.items() if v is not None}
    if robot_kw:

        if "robot" in robot_kw:  # a bundled name stays a name: a Ray worker resolves it too
            robot_kw["robot"] = robot_ref(robot_kw["robot"], name("robot"))
        # Check the robot now, before any output is written; the engine builds it again per world.
        load_robot(robot_kw.get("robot"), left_wheel=robot_kw.get("left_wheel"),
                   right_wheel=robot_kw.get("right_wheel"), body=robot_kw.get("body"))
    return Plan(tuple(methods), seeds, int(opponents), scenario, robot_kw or None, opponent_motion, behavior,
                timestep)


# ---------------------------------------------------------------------------------------------------
# Results


@dataclass
class Results:
    """The records of a run and what the reports compute from them. records: those of trials.jsonl
    (docs/files.md); with `out`, all of the directory's, a resumed run's earlier ones included."""

    records: list[dict]
    order: list[str] = field(default_factory=list)  # method labels, as the run gave them
    out: Path | None = None  # where the files are, when the run wrote any

    def _ordered(self) -> list[dict]:
        rank = {label: i for i, label in enumerate(self.order)}
        return sorted(self.records, key=lambda r: rank.get(r["method"], len(rank)))

    def summary(self) -> list[dict]:
        """One row per method, in the run's order: the columns of summary.csv (docs/files.md)."""

        return aggregate(self._ordered())

    def paired_tests(self) -> list[dict]:
        """For every two methods: the seeds both ran (pairs), those only a or only b succeeded on,
        and the exact McNemar p-value."""

        return paired_tests(self._ordered())  # the module's function, not this method

    def __repr__(self) -> str:
        rows = ", ".join(f"{r['method']} {r['successes']}/{r['trials']}" for r in self.summary())
        return f"Results({len(self.records)} trials: {rows or 'none'})"


# ---------------------------------------------------------------------------------------------------
# Running a plan


# Manifest keys added after runs were written without them: (key, its words in a message, the value
# every run of before had).
_LATER_KEYS = (("opponent_motion", "opponent motion", "aimed"),
               ("opponent_behavior", "opponent behaviour", DEFAULT_BEHAVIOR),
               ("timestep", "physics timestep", DEFAULT_TIMESTEP))


def later_keys(out: Path, resume: bool, **values) -> dict:
    """The opponent motion and behaviour and the timestep as manifest keys a resumed run must keep
    (values: this run's, by key), except a key that the run being resumed was written without (an
    older run.json) while this run asks for what that run had: aimed, scripted, 2 ms."""
    old = None
    if resume and (out / "run.json").exists():
        try:
            old = read_json(out / "run.json", "run manifest")
        except UserError:
            pass  # check_manifest names the problem
    return {key: words for key, words, before in _LATER_KEYS
            if not (isinstance(old, dict) and key not in old and values[key] == before)}


def _method_of(entry) -> tuple:
    """A run.json `methods` entry as (method name, parameters)."""
    return (entry.get("name"), entry.get("params")) if isinstance(entry, dict) else (None, None)


def execute(the_plan: Plan, out=None, resume: bool = False, logs: bool = True, backend: str = "local",
            address: str | None = None, threads: int | None = None, retries: int | None = None,
            progress: bool = False, command: str = "run", command_line=None, report=None,
            title: str | None = None, force_progress: bool = False, flag: str = ""):
    """Run the plan. With `out`: its missing trials into DIR (records appended as each trial ends),
    then the report of all of DIR's records, report(records, out, order) -> (paths, rows), by default
    report.write_report's; returns (Results, paths, rows). Without `out`: nothing is written, and
    (Results, None, None) comes back. `flag` prefixes option names in messages ("--": a command's)."""

    check_options(backend, threads, address, retries, flag)
    specs = the_plan.specs()
    order = [m.label for m in the_plan.methods]
    identity = experiment_identity(the_plan.robot, the_plan.opponents)
    motion = the_plan.opponent_motion

    def annotate(record: dict) -> dict:
        return {**record, "opponent_motion": motion}

    options = dict(backend=backend, address=address, threads=threads, robot=the_plan.world(), retries=retries)
    if out is None:
        if resume:
            raise UserError("resume: only meaningful with out=DIR")
        marks = stamp(identity)
        bar = progress_bar(progress, force=force_progress, total=len(specs), desc=command, unit="trial")
        try:
            records = run_specs(specs, progress=bar, log_dir=None, **options)
        finally:
            bar.close()
        return Results([annotate({**r, **marks}) for r in records], order), None, None


    with owned_out(out, "trials.jsonl", resume) as (out, jsonl):
        # before run.json is written: records of other opponents must not get this run's manifest
        check_record_value(jsonl, "opponent_behavior", the_plan.opponent_behavior, DEFAULT_BEHAVIOR,
                           "opponent behaviour", resume)
        check_record_value(jsonl, "timestep", the_plan.timestep, DEFAULT_TIMESTEP, "physics timestep", resume)
        check_manifest(out / "run.json", the_plan.manifest(command), resume,
                       fixed={"opponents": "opponent count", "scenario": "scenario", "robot": "robot",
                              **later_keys(out, resume, opponent_motion=motion,
                                           opponent_behavior=the_plan.opponent_behavior,
                                           timestep=the_plan.timestep)},
                       table="methods",
                       provenance=provenance(command_line, the_plan.seeds, len(specs)),
                       identity=identity, records=jsonl, method_of=_method_of)
        if the_plan.scenario is not None and len(the_plan.seeds) > 1:
            print(f"ovruf {command}: note: the fixed scene {the_plan.scenario.name!r} is the same for every "
                  "seed, and the physics is deterministic, so its trials repeat each other", file=sys.stderr)
        run_missing(jsonl, specs, resume, command, progress=progress, force_progress=force_progress,
                    identity=identity, annotate=annotate, log_dir=(out / "logs") if logs else None, **options)
        records = read_records(jsonl)
        if report is None:

            paths, rows = write_report(records, out, title=title or f"Trials ({command})", order=order)
        else:
            paths, rows = report(records, out, order)
    return Results(records, order, out), paths, rows


def run(methods, seeds=range(100), robot=None, scenario=None, opponents=3, opponent_behavior="scripted", *,
        opponent_motion=None, timestep=None, left_wheel=None, right_wheel=None, body=None, out=None,
        resume: bool = False, logs: bool = True,
        backend: str = "local", address: str | None = None, threads: int | None = None,
        retries: int | None = None, progress: bool = False, plugins: Sequence[str] = ()) -> Results:
    """Run trials of navigation methods, as `ovruf trials` does, and return their Results.

    methods: a name ("ovruf"), a spec ("ovruf:weights=0.5/0.5/1/1", several comma-separated), a Method,
        a registered method (register_method's return), a list of these, or {label: any of these}.
    seeds: the protocol seeds (each gives one scene, the same for every method).
    robot: a bundled robot's name (`ovruf robots`) or an MJCF file; None: the default robot.
        left_wheel, right_wheel, body: its joints' and body's names, where they are not found alone.
    scenario: one fixed scene instead of the protocol: a name, a .json file or a Scenario; it brings
        its own opponents (an `opponents` other than 3 or its count is refused).
    opponents: opponents in each protocol scene. opponent_behavior: what they do (scripted, pursue,
        orca, or a registered behaviour). opponent_motion: "aimed" (default) or "random".
    timestep: the physics step in seconds (default 0.002); it must divide the 10 ms control period.
    out: a directory for trials.jsonl, run.json, logs (unless logs=False) and the report; None (the
        default) writes nothing. resume: keep out's records and run only the missing trials.
    backend: "local" (this process, `threads` threads) or "ray" (`address`: join a cluster; None: a
        private instance of `threads` CPUs; `retries`: reruns of a chunk whose worker died).
    progress: draw a progress bar on stderr. plugins: plugin files or modules to load first
        (as --plugin; under Ray their content travels to the workers).

    Bad input raises ovruf.UserError, whose one-line message names the argument (and the file).
    """

    check_type(out, (str, Path), "out", "a directory (str or Path) or None")
    for key, value in (("resume", resume), ("logs", logs), ("progress", progress)):
        check_type(value, (bool,), key, "True or False")
    check_type(backend, (str,), "backend", "'local' or 'ray'")
    check_type(address, (str,), "address", "a Ray address such as 'auto' or 'HOST:PORT'")
    load_entry_points()
    refs = [plugins] if isinstance(plugins, str | Path) else plugins
    if not isinstance(refs, list | tuple):
        raise UserError(f"plugins: expected plugin files or modules (a str, a Path or a list of them), "
                        f"got {quote(plugins)}")
    for ref in refs:
        check_type(ref, (str, Path), "plugins", "a plugin file or module (a str or a Path)")
        load_plugin(str(ref), where="plugins")
    fixed = scenario is not None  # a fixed scene's own opponents and behaviour, unless others are asked
    the_plan = plan(as_methods(methods), seeds, robot=robot, scenario=scenario,
                    opponents=None if fixed and opponents == DEFAULT_OPPONENTS else opponents,
                    opponent_behavior=None if fixed and opponent_behavior == DEFAULT_BEHAVIOR
                    else opponent_behavior,
                    opponent_motion=opponent_motion, timestep=timestep, left_wheel=left_wheel,
                    right_wheel=right_wheel, body=body)
    results, _, _ = execute(the_plan, out=out, resume=resume, logs=logs, backend=backend, address=address,
                            threads=threads, retries=retries, progress=progress, force_progress=progress,
                            command="run", command_line="ovruf.run(...) from Python")
    return results
