"""The files of a run directory, shared by `trials`, `reproduce` and `sweep`: every problem is a
UserError that names the file.

A run directory holds a JSON-lines file of records, appended and flushed as each trial ends, and a
`run.json` manifest that says what the records mean, so that `--resume` can refuse to mix two
different experiments in one file. This module claims the directory, checks and writes the manifest,
and writes and reads back the records; ovruf.engine.session runs the trials a directory lacks.
"""

from __future__ import annotations

import dataclasses
import fcntl
import json
import math
import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from ovruf import __version__
from ovruf.errors import UserError
from ovruf.navigation.registry import method_info
from ovruf.opponents.behaviors import DEFAULT as DEFAULT_BEHAVIOR
from ovruf.protocol import DEFAULT_TIMESTEP
from ovruf.sim.control import ControllerParams
from ovruf.sim.robot import resolve_robot
from ovruf.sim.robot_files import robot_digest
from ovruf.trial.outcomes import OUTCOMES, known
from ovruf.util.atomic import write_text
from ovruf.util.files import read_json
from ovruf.util.jsonutil import jsonable

LOCK_NAME = ".ovruf.lock"
# The locks this process holds, by directory: an open file keeps its flock until the process ends,
# and the kernel drops it when the process dies, however it dies, so a killed run leaves no stale lock.
_LOCKS: dict[Path, object] = {}


def lock_out(out: Path) -> None:
    """Own the run directory for the rest of this process, or refuse: two processes appending to one
    trials.jsonl would lose and duplicate records. The lock file holds the owner's PID, for the message."""
    key = out.resolve()
    if key in _LOCKS:
        return
    try:
        fh = open(out / LOCK_NAME, "a+", encoding="utf-8")
    except OSError as exc:
        raise UserError(f"--out: cannot write in {out}: {exc.strerror or exc}") from None
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.seek(0)
        pid = fh.read().strip() or "unknown"
        fh.close()
        raise UserError(f"--out {out}: another ovruf run (PID {pid}) is writing there; wait for it to end, "
                        "or choose another --out") from None
    fh.seek(0)
    fh.truncate()
    fh.write(f"{os.getpid()}\n")
    fh.flush()
    _LOCKS[key] = fh


def unlock_out(out: Path) -> None:
    """Give up the directory before the process ends (the Python API runs several in one process)."""
    fh = _LOCKS.pop(Path(out).resolve(), None)
    if fh is not None:
        fh.close()


@contextmanager
def owned_out(out: str | Path, jsonl_name: str, resume: bool) -> Iterator[tuple[Path, Path]]:
    """prepare_out, and the directory given up again when the block ends."""
    out, jsonl = prepare_out(out, jsonl_name, resume)
    try:
        yield out, jsonl
    finally:
        unlock_out(out)


def prepare_out(out: str | Path, jsonl_name: str, resume: bool) -> tuple[Path, Path]:
    """Create the run directory and own it (lock_out); refuse to overwrite finished records unless
    resuming."""
    if not str(out).strip():  # Path("") is the working directory: never what was meant
        raise UserError("--out: an empty path; give a directory")
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--out: cannot create {out}: {exc.strerror or exc}") from None
    lock_out(out)
    jsonl = out / jsonl_name
    if not resume and jsonl.exists() and jsonl.stat().st_size > 0:
        raise UserError(f"--out: {jsonl} exists; pass --resume to complete it, or choose another --out")
    return out, jsonl


def json_safe(x):
    """x with NaN and infinities, which JSON cannot hold, as None (null); dicts and lists recursively.

    For trial records (trials.jsonl, sweep.jsonl): a metric that is undefined reads back as None, as
    aggregates.aggregate expects. Parameter values are not this: the engine writes an infinite parameter
    as the string "inf" already (jsonable below does the same for parameters elsewhere), so it
    stays readable as the parameter it was.
    """
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {str(k): json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [json_safe(v) for v in x]
    return x


def record_line(record: dict) -> str:
    """One JSON line of a record file, newline included; strict JSON (no NaN or Infinity)."""
    return json.dumps(json_safe(record), allow_nan=False) + "\n"


# The measured fields of a record and what each may hold; None (JSON null) is an undefined value.
_NONNEGATIVE = ("time_to_goal", "path_length", "path_ratio", "energy", "turning_effort", "sim_time")
_SHARES = ("danger_share",)
_ANY_NUMBER = ("min_clearance",)
# Only what keys and counts a record is required; a measured field a tool did not write reads as null.
_REQUIRED = ("method", "seed", "outcome")


def _number_problem(key: str, value, low: float | None = None, high: float | None = None) -> str | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        return f"{key}: expected a number or null, got {json.dumps(value)}"
    if low is not None and value < low:
        return f"{key}: must be >= {low:g}, got {json.dumps(value)}"
    if high is not None and value > high:
        return f"{key}: must be <= {high:g}, got {json.dumps(value)}"
    return None


def _record_problem(rec) -> str | None:
    """What keeps a parsed line from being a trial record, as '<field>: <why>', or None.

    --resume keys on (method, seed) and the reports count outcomes and average the metrics: a
    hand-edited line must stop here with its line number, not as a TypeError deep in the summary or
    as a mean skewed by a negative time.
    """
    if not isinstance(rec, dict):
        return "not a JSON object"
    for key in _REQUIRED:
        if key not in rec:
            return f"{key}: missing"
    if not isinstance(rec["method"], str) or not rec["method"]:
        return f"method: expected a non-empty string, got {json.dumps(rec['method'])}"
    seed = rec["seed"]
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        return f"seed: expected an integer >= 0, got {json.dumps(seed)}"
    if not isinstance(rec["outcome"], str) or not known(rec["outcome"]):
        return f"outcome: expected one of {', '.join(OUTCOMES)}, got {json.dumps(rec['outcome'])}"
    problems = ([_number_problem(k, rec.get(k), low=0.0) for k in _NONNEGATIVE]
                + [_number_problem(k, rec.get(k), 0.0, 1.0) for k in _SHARES]
                + [_number_problem(k, rec.get(k)) for k in _ANY_NUMBER])
    if rec["outcome"] == "success" and "time_to_goal" in rec and rec["time_to_goal"] is None:
        problems.append("time_to_goal: a successful trial needs its time, got null")
    steps = rec.get("steps")
    if steps is not None and (isinstance(steps, bool) or not isinstance(steps, int) or steps < 0):
        problems.append(f"steps: expected an integer >= 0, got {json.dumps(steps)}")
    shares = rec.get("case_shares")
    if shares is not None:
        if not isinstance(shares, list) or not shares:
            problems.append(f"case_shares: expected a list of shares or null, got {json.dumps(shares)}")
        else:
            problems += [_number_problem(f"case_shares[{i}]", x, 0.0, 1.0) for i, x in enumerate(shares)]
            if any(x is None for x in shares):
                problems.append("case_shares: a share is null")
            elif not problems[-1:] or problems[-1] is None:
                if abs(sum(shares) - 1.0) > 1e-6:
                    problems.append(f"case_shares: must add up to 1, got {sum(shares):.6g}")
    return next((p for p in problems if p), None)


def read_records(path: str | Path, repair: bool = True) -> list[dict]:
    """The complete records of a JSON-lines file.

    A last line cut short by a crash (no newline: a record is written with its newline, at once) is
    dropped and, with repair (for a run that will append to the file), cut from the file, so that
    appended records start on a line of their own; repair=False only reads (a replay, or a run that
    may still be writing). Any complete line that is not JSON, the last one too, and any line that is
    JSON but not a trial record (a hand edit, not a crash), is a UserError naming the line and the
    field.
    """
    path = Path(path)
    if not path.exists():
        return []
    with open(path, "rb") as fh:
        lines = fh.readlines()
    records, ends, good_end = [], [], 0
    seen: dict[tuple, int] = {}  # (method, seed, robot index or None) -> its line
    for number, line in enumerate(lines, 1):
        if not line.endswith(b"\n"):  # only the last line can lack one
            break  # the write was cut, even if what got out happens to parse: run that trial again
        try:
            rec = json.loads(line)
        except (ValueError, RecursionError):
            raise UserError(f"{path}: line {number} is not a trial record; fix or remove it") from None
        problem = _record_problem(rec)
        if problem:
            raise UserError(f"{path}: line {number}: {problem}; fix or remove the line")
        key = (rec["method"], rec["seed"], rec.get("robot_index"))  # a team's trial: a record per robot
        if key in seen:
            raise UserError(f"{path}: line {number}: method {rec['method']!r}, seed {rec['seed']} again "
                            f"(first on line {seen[key]}); remove one of the two lines")
        seen[key] = number
        records.append(rec)
        good_end += len(line)
        ends.append((number, good_end))
    # a team's trial is written a record per robot, one after the other: a crash between two leaves
    # the trial's first robots at the end of the file, which go as a cut line goes (the trial runs
    # again); anywhere else a team short of robots is a hand edit
    short = _short_teams(records)
    if short and short[-1][1] == len(records):
        first, _ = short.pop()
        good_end = ends[first - 1][1] if first else 0
        del records[first:]
    if short:
        first, last = short[0]
        rec = records[first]
        raise UserError(f"{path}: line {ends[first][0]}: method {rec['method']!r}, seed {rec['seed']}: "
                        f"{last - first} of its team's {rec['team']} records; restore the others or remove "
                        "these lines")
    if repair and good_end != path.stat().st_size:
        with open(path, "r+b") as fh:
            fh.truncate(good_end)
    return records


def _short_teams(records: list[dict]) -> list[tuple[int, int]]:
    """The runs [first, last) of consecutive records of one team trial (one method and seed) that hold
    fewer records than its team's robots."""
    out, i = [], 0
    while i < len(records):
        rec = records[i]
        team = rec.get("team", 1)
        j, trial = i + 1, (rec["method"], rec["seed"])
        if isinstance(team, int) and team > 1:
            while j < len(records) and (records[j]["method"], records[j]["seed"]) == trial:
                j += 1
            if j - i < team:
                out.append((i, j))
        i = j
    return out


# What, besides the methods and the scenes, fixes what records mean: run.json holds all of it, and
# every record the part a reader needs to tell records of two experiments apart.
IDENTITY = {"n_opponents": "opponent count", "robot_sha256": "robot file's content",
            "controller": "controller parameters", "ovruf_version": "ovruf version"}
RECORD_IDENTITY = ("n_opponents", "robot_sha256", "ovruf_version")


def experiment_identity(robot: dict | None, n_opponents: int, controller=None) -> dict:
    """The identity of an experiment on `robot` (build_world's keywords, None for the default robot)
    with `n_opponents`: the SHA-256 of the robot's files (ovruf.sim.robot_files: a file edited between a
    run and its --resume, or one it includes or loads, is another robot, whatever its path), the
    controller's parameters and the ovruf version."""
    path, _ = resolve_robot(None if robot is None else robot.get("robot"))
    return {"n_opponents": int(n_opponents), "robot_sha256": robot_digest(path),
            "controller": jsonable(dataclasses.asdict(controller or ControllerParams())),
            "ovruf_version": __version__}


def check_record_identity(jsonl: Path, identity: dict, resume: bool) -> None:
    """On --resume, refuse records whose identity differs from the new run's. Checked before run.json
    is written, and whether or not it exists: a deleted run.json must not let two robots' or two
    opponent counts' records mix."""
    if not resume:
        return
    for number, rec in enumerate(read_records(jsonl), 1):
        for key in RECORD_IDENTITY:
            if key in rec and rec[key] != identity[key]:
                there, now = (str(v)[:16] for v in (rec[key], identity[key]))  # a digest's start will do
                raise UserError(f"--resume: {jsonl}: line {number} is a record of another experiment "
                                f"({IDENTITY[key]}: {there} there, {now} now); use another --out")


def check_record_value(jsonl: Path, key: str, value, what: str, resume: bool) -> None:
    """On --resume, refuse records whose `key` differs from this run's `value`: with run.json or
    without it, the records tell."""
    if not resume:
        return
    for number, rec in enumerate(read_records(jsonl, repair=False), 1):
        if key in rec and rec[key] != value:
            raise UserError(f"--resume: {jsonl}: line {number} is a record of another experiment "
                            f"({what}: {rec[key]} there, {value} now); use another --out")


def check_perception(out: Path, files, perception, resume: bool) -> None:
    """On --resume, refuse a run directory seen through another perception: another perception is
    another experiment, as another behaviour is. run.json names it only when it is not none (a run
    of before perception existed resumes as none), and so does each record; the parameters decide,
    not the words a perception was given in ("realistic" is "realistic:delay=0.045")."""
    if not resume:
        return
    want = (perception.name, jsonable(perception.params_dict()))
    path = out / "run.json"
    if path.exists():
        try:
            old = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError, RecursionError):
            old = None  # check_manifest names the problem
        there = old.get("perception") if isinstance(old, dict) else None
        if isinstance(old, dict) and _perception_of(there) != want:
            label = there.get("label") if isinstance(there, dict) else there
            raise UserError(f"--resume: the run in {out} saw through the perception "
                            f"{json.dumps(label or 'none')}, this one {json.dumps(str(perception.label))}: "
                            "another perception is another experiment; use another --out")
    for jsonl in files:
        for number, rec in enumerate(read_records(jsonl, repair=False), 1):
            label = str(rec.get("perception", "none"))
            name = perception.name if label == perception.label else label.partition(":")[0].strip()
            if (name, rec.get("perception_params", {})) != want:
                raise UserError(f"--resume: {jsonl}: line {number} is a record of another experiment "
                                f"(perception: {label} there, {perception.label} now); use another --out")


def _perception_of(entry) -> tuple:
    """A run.json `perception` entry as (name, parameters); absent: none's."""
    if entry is None:
        return ("none", {})
    return (entry.get("name"), entry.get("params")) if isinstance(entry, dict) else (entry, None)


def _n_cases(name) -> int | None | bool:
    """The registered method's number of cases (MethodInfo.n_cases), False for a method this process
    does not know (a plugin's, not loaded for this run): its records' shares cannot be checked."""

    try:
        return method_info(name).n_cases
    except (ValueError, TypeError):
        return False


def _params_difference(there, want, where: str) -> str:
    """The parameters that differ, as 'key: value there, value in run.json' (at most three)."""
    if not (isinstance(there, dict) and isinstance(want, dict)):
        return f"{json.dumps(there)} there, {json.dumps(want)} in {where}"
    missing = object()
    keys = [k for k in dict.fromkeys([*want, *there]) if there.get(k, missing) != want.get(k, missing)]
    return "; ".join(f"{k}: {json.dumps(there.get(k))} there, {json.dumps(want.get(k))} in {where}"
                     for k in keys[:3])


def check_record_methods(jsonl: Path, table: dict, method_of: Callable[[object], tuple],
                         where: str) -> None:
    """Every record's label must be one of `table`'s ({label: entry}, what `where` names in messages:
    "run.json"), with the method and parameters the table gives it (method_of(entry) -> (name,
    params)), and its case_shares as many as that method has cases: a record of another
    configuration, or a hand edit, would be pooled into the label's summary, and --resume would take
    its seed as done."""
    cases: dict[object, int | None | bool] = {}
    for number, rec in enumerate(read_records(jsonl, repair=False), 1):
        at = f"--resume: {jsonl}: line {number}:"
        label = rec["method"]
        if label not in table:
            raise UserError(f"{at} label {label!r} is not in {where}; remove the line or use another --out")
        name, params = method_of(table[label])
        if name is not None and rec.get("name", name) != name:
            raise UserError(f"{at} label {label!r} ran {rec['name']!r} there, {name!r} in {where}; remove "
                            "the line or use another --out")
        if params is not None and "params" in rec and rec["params"] != params:
            raise UserError(f"{at} label {label!r} has other parameters than in {where} ("
                            f"{_params_difference(rec['params'], params, where)}); remove the line or "
                            "use another --out")
        shares = rec.get("case_shares")
        if shares is None:
            continue  # a tool that writes no cases: nothing is pooled
        if name not in cases:
            cases[name] = _n_cases(name)
        n = cases[name]
        if n is not False and len(shares) != (n or 0):
            want = f"{n} cases" if n else "no cases (case_shares null)"
            count = f"{len(shares)} share" + "s" * (len(shares) != 1)
            raise UserError(f"{at} case_shares: {count}, but method {name!r} has {want}; remove the line "
                            "or use another --out")


def check_manifest(path: str | Path, manifest: dict, resume: bool, fixed: dict[str, str],
                   table: str, provenance: dict | None = None, identity: dict | None = None,
                   records: Path | None = None,
                   method_of: Callable[[object], tuple] | None = None) -> None:
    """On --resume, the records in the directory must mean what the new run means; then save the union.

    fixed: manifest keys that must not change, each with the words that name it in the message.
    table: the manifest key of a {label: parameters} table; a label may be added, but one that ran
    before must keep its parameters. provenance (ovruf.engine.provenance) is appended to the manifest's
    `provenance` list, one entry per run that wrote into the directory, oldest first. identity
    (experiment_identity) joins the manifest, each of its keys fixed; on --resume the `records`
    file's records must carry it too (check_record_identity), and, with method_of (a table entry as
    (method name, parameters)), be of the table's labels with their parameters (check_record_methods,
    against run.json's table, or the new run's without one), checked before run.json is written.
    """
    path = Path(path)
    new = jsonable({**manifest, **(identity or {})})
    fixed = {**fixed, **{k: IDENTITY[k] for k in identity or {}}}
    labels, where = new[table], "this run's methods (there is no run.json)"  # the records' check
    if resume and path.exists():
        try:
            old = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError, RecursionError):
            raise UserError(f"{path}: unreadable; remove it to resume without the check") from None
        if not isinstance(old, dict):
            raise UserError(f"{path}: not a run manifest (expected a JSON object, got "
                            f"{type(old).__name__}); remove it to resume without the check")
        for key, what in fixed.items():
            if old.get(key) != new.get(key):
                raise UserError(f"--resume: the {what} differs from the run in {path.parent}; "
                                "use another --out")
        old_table = old.get(table, {})
        for label, params in new[table].items():
            if label in old_table and old_table[label] != params:
                raise UserError(f"--resume: {label!r} ran in {path.parent} with other parameters "
                                f"({old_table[label]}); use another label or --out")
        labels, where = old_table, path.name
        new[table] = {**old_table, **new[table]}
        if provenance is not None:
            history = old.get("provenance")
            new["provenance"] = (history if isinstance(history, list) else []) + [jsonable(provenance)]
    elif provenance is not None:
        new["provenance"] = [jsonable(provenance)]
    if identity is not None and records is not None:  # with run.json or without it: the records tell
        check_record_identity(records, identity, resume)
    if resume and method_of is not None and records is not None:
        check_record_methods(records, labels, method_of, where)
    write_text(path, json.dumps(new, indent=1, allow_nan=False) + "\n", "run manifest")


def stamp(identity: dict | None) -> dict:
    """The part of an experiment's identity every record carries (RECORD_IDENTITY)."""
    return {k: identity[k] for k in RECORD_IDENTITY} if identity else {}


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
