"""Running a sweep into its directory: the search, then its held-out stage, through one run session.

`ovruf sweep` and `ovruf.sweep` both run here; the caller hands in the report (ovruf.report.sweep's
write_summary), which is drawn from the records however the run ends, after Ctrl-C too.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ovruf.engine.backends import check_options
from ovruf.engine.provenance import code_commit, provenance
from ovruf.engine.results import Results
from ovruf.engine.rundir import check_record_methods, experiment_identity, later_keys
from ovruf.engine.session import RunSession
from ovruf.errors import UserError
from ovruf.opponents.behaviors import check_behavior
from ovruf.perception.registry import check_perception
from ovruf.protocol import check_team, check_timestep
from ovruf.scenes.draw import protocol_scenario
from ovruf.scenes.team import team_of
from ovruf.sim.robot import load_robot, robot_ref
from ovruf.study.holdout import (
    annotate,
    holdout_markdown,
    plan_holdout,
    summarize_holdout,
    training_complete,
    tuned_name,
    tuned_result,
    write_tuned,
)
from ovruf.study.sweep import Sweep
from ovruf.study.sweep_summary import paired_against_best, summarize
from ovruf.study.tuned import COMMITTED
from ovruf.util.atomic import write_text
from ovruf.util.files import read_json
from ovruf.util.jsonutil import jsonable

HELD_OUT = "holdout.jsonl"
# What a sweep directory may hold, in the order a command lists them.
FILES = ("sweep.jsonl", HELD_OUT, "summary.md", "summary.csv", "heatmap.png", "report.html")


@dataclass
class SweepResults(Results):
    """A sweep's records (those of sweep.jsonl, every configuration's) as Results, and what the study
    computed from them.

    rows: the summary, one row per configuration that ran, best first (summary.csv's). held_out: the
    held-out stage's Results (holdout.jsonl's records), None without a [holdout] table or before the
    search is complete; held_out_summary: their rows and tests (study.holdout.summarize_holdout).
    tuned: the study's result (DIR/tuned_METHOD.json's content), None until the held-out stage is
    complete. tuned_path: where it was written.
    """

    rows: list = dataclasses.field(default_factory=list)
    held_out: Results | None = None
    held_out_summary: dict | None = None
    tuned: dict | None = None
    tuned_path: Path | None = None


def with_overrides(sweep: Sweep, motion=None, behavior=None, timestep=None,
                   names: Callable[[str], str] = lambda key: key, perception=None, team=None) -> Sweep:
    """The sweep with another opponent motion, behaviour, timestep or perception, where given (not
    None): the command's flags and the API's keywords win over the file's keys. names(key): the flag
    or keyword, for messages."""
    if motion is not None:
        if sweep.scenario is not None:
            raise UserError(f"{names('opponent_motion')}: {sweep.path} runs the fixed scenario "
                            f"{sweep.scenario.name!r}, whose opponents follow its own paths")
        sweep = dataclasses.replace(sweep, opponent_motion=motion)
    if behavior is not None:
        behavior = check_behavior(behavior, names("opponent_behavior"))
        sweep = dataclasses.replace(sweep, opponent_behavior=behavior)
    if timestep is not None:
        sweep = dataclasses.replace(sweep, timestep=check_timestep(timestep, names("timestep")))
    if perception is not None:
        sweep = dataclasses.replace(sweep, perception=check_perception(perception, names("perception")))
    if team is not None:
        sweep = dataclasses.replace(sweep, team=check_team(team, names("team")))
    return sweep


def check_sweep_team(sweep: Sweep, where: str) -> None:
    """A team's sweep: a scene's listed robots, and every seed's teammates drawn (held-out seeds too)
    before anything is written; UserErrors naming `where` (its flag or key)."""
    if sweep.team == 1:
        return
    seeds = list(sweep.seeds) + (list(range(sweep.holdout.seed_start, sweep.holdout.seed_start
                                            + sweep.holdout.seed_count)) if sweep.holdout else [])
    for seed in seeds:
        scene = sweep.scenario or protocol_scenario(seed, n_opponents=sweep.opponents,
                                                     motion=sweep.opponent_motion)
        try:
            team_of(seed, sweep.team, scene)
        except ValueError as exc:
            raise UserError(f"{where}: {exc}") from None


def run_sweep(sweep: Sweep, out, report: Callable, *, config=None, robot=None, resume: bool = False,
              logs: bool = False, backend: str = "local", address: str | None = None,
              threads: int | None = None, retries: int | None = None, progress: bool = False,
              force_progress: bool = False, command_line=None, flag: str = "") -> SweepResults:
    """Run a sweep into `out` (its search, then its held-out stage) and write its summaries.

    report(sweep, records, out, appendix) -> rows: the summary files (ovruf.report.sweep.write_summary).
    config: the sweep file, copied into DIR (None: a study given as a document, written there as
    sweep.json). robot: a bundled name or an MJCF file (None: the default robot). logs: keep each
    trial's log. `flag` prefixes option names in messages ("--": a command's).
    """
    check_options(backend, threads, address, retries, flag)
    check_sweep_team(sweep, f"{flag}team" if flag else f"{sweep.path}: team")
    try:
        specs = sweep.specs()  # the scenes too, before anything is written
    except ValueError as exc:  # protocol_scenario: opponents that cannot be placed
        raise UserError(f"{sweep.path}: opponents: {exc}") from None
    robot = None if robot is None else robot_ref(robot)
    if robot is not None:
        load_robot(robot)  # a bad robot fails now, before anything is written
    n_opponents = sweep.scenario.n_opponents if sweep.scenario is not None else sweep.opponents
    identity = experiment_identity(None if robot is None else {"robot": robot}, n_opponents)
    world = {**({} if robot is None else {"robot": robot}), "timestep": sweep.timestep}
    values = {c.label: jsonable(c.values) for c in sweep.configurations}
    with RunSession(out, "sweep.jsonl", resume, identity, also=(HELD_OUT,), logs=logs, progress=progress,
                    force_progress=force_progress, backend=backend, address=address, threads=threads,
                    robot=world, retries=retries) as session:
        out = session.out
        # A changed sweep file must not mix its records with the old ones.
        session.check(sweep.manifest(robot),
                      fixed={"method": "method", "opponents": "opponent count", "scenario": "scenario",
                             "robot": "robot", "team": "team size", **_fixed(out, sweep, resume)},
                      table="configurations", provenance=provenance(command_line, sweep.seeds, len(specs)),
                      method_of=lambda params: (sweep.method, params), behavior=sweep.opponent_behavior,
                      timestep=sweep.timestep, perception=sweep.perception)
        if config is None:
            write_text(out / "sweep.json", json.dumps(sweep.document, indent=1) + "\n", "sweep")
        elif Path(config).resolve() != (out / "sweep.toml").resolve():
            shutil.copyfile(config, out / "sweep.toml")  # the study travels with its results
        held = out / HELD_OUT
        if resume and sweep.holdout is not None and held.exists():
            done = session.records()
            if training_complete(sweep, done):
                # the search's records fix the held-out plan, and so what held-out records hold
                planned = plan_holdout(sweep, summarize(sweep, done)).methods
                check_record_methods(held, {m.label: (m.name, jsonable(m.params)) for m in planned},
                                     lambda entry: entry, "the held-out plan")

        appendix, held_summary, plan, held_records = "", None, None, None
        try:
            records = session.run(specs, "sweep", lambda record: {
                **record, "sweep": values[record["method"]], "opponent_motion": sweep.opponent_motion})
            if sweep.holdout is not None and training_complete(sweep, records):
                plan = plan_holdout(sweep, summarize(sweep, records))
                session.run(sweep.specs_for(plan.methods, sweep.holdout.seeds), "holdout",
                            annotate(plan, sweep.opponent_motion), name=HELD_OUT)
        finally:
            # after Ctrl-C too: the summary of the trials that finished
            records = session.records()
            if plan is not None:
                held_records = session.records(HELD_OUT)
                held_summary = summarize_holdout(sweep, plan, held_records)
                appendix = holdout_markdown(sweep, plan, held_summary)
            rows = report(sweep, records, out, appendix) if records else []
        held_out = None if plan is None else Results(held_records, [m.label for m in plan.methods], out)
        result = SweepResults(records, [c.label for c in sweep.configurations], out, rows=rows,
                              held_out=held_out, held_out_summary=held_summary)
        if held_summary is not None and held_summary["complete"]:
            tests = paired_against_best(rows, records)
            commit = code_commit((COMMITTED,))
            result.tuned = tuned_result(sweep, rows, tests, plan, held_summary, robot, commit)
            result.tuned_path = out / tuned_name(sweep)
            write_tuned(result.tuned, result.tuned_path)
    return result


def _fixed(out: Path, sweep: Sweep, resume: bool) -> dict:
    """The manifest keys a resumed sweep must keep beside the method's, scene's and robot's: the
    opponent motion and behaviour and the timestep (rundir.later_keys), and the [holdout] table once
    its records exist or a run.json names one (adding a [holdout] to a finished search is a way to
    run it)."""
    fixed = later_keys(out, resume, opponent_motion=sweep.opponent_motion,
                       opponent_behavior=sweep.opponent_behavior, timestep=sweep.timestep)
    named = False
    if resume and (out / "run.json").exists():
        try:
            old = read_json(out / "run.json", "run manifest")
        except UserError:
            old = None  # check_manifest names the problem
        named = isinstance(old, dict) and "holdout" in old
    held = out / HELD_OUT
    if named or (held.exists() and held.stat().st_size > 0):
        fixed["holdout"] = "[holdout] table"
    return fixed
