"""One run session: a run directory from its claim to its records read back, or, without a directory,
trials that write nothing.

Every command that runs trials (`trials`, `sweep`, `reproduce`) and the Python API go through the same
sequence, so that each refuses the same mixed directories and writes the same records:

    with RunSession(out, "trials.jsonl", resume, identity, **run_options) as session:
        session.check(manifest, ...)          # the records and run.json must mean what this run means
        records = session.run(specs, "trials")  # the missing trials, appended as each ends; all read back

A record gets the experiment's identity stamped in (rundir.RECORD_IDENTITY) and whatever `annotate`
adds, in the directory and in memory alike.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from ovruf.engine.backends import check_options, run_specs
from ovruf.engine.plan import Plan
from ovruf.engine.provenance import provenance
from ovruf.engine.results import Results
from ovruf.engine.rundir import (
    check_manifest,
    check_perception,
    check_record_identity,
    check_record_value,
    experiment_identity,
    later_keys,
    prepare_out,
    read_records,
    record_line,
    stamp,
    unlock_out,
)
from ovruf.errors import UserError
from ovruf.perception.registry import NONE
from ovruf.trial.logfiles import relative_log
from ovruf.util.terminal import progress_bar


class RunSession:
    """The trials of one run and where their records go.

    out: the run directory (None: nothing is written, and `run` returns the records in memory).
    records: the name of its main records file ("trials.jsonl", "sweep.jsonl"); `also`: other
    records files of the run ("holdout.jsonl"), which resume=False refuses to find holding records too.
    identity: rundir.experiment_identity's, stamped into every record and checked on resume.
    logs: keep each trial's log under DIR/logs. progress, force_progress: the progress bar on stderr
    (terminal_bar's). run_options: backends.run_specs's backend, address, threads, retries and robot
    (the engine's world keywords).
    """

    def __init__(self, out, records: str, resume: bool, identity: dict | None, *, also: Sequence[str] = (),
                 logs: bool = True, progress: bool = False, force_progress: bool = False, **run_options):
        if out is None and resume:
            raise UserError("resume: only meaningful with out=DIR")
        self.out = out  # as given until claimed: prepare_out refuses "", which Path would make "."
        self.jsonl: Path | None = None
        self._records, self._also, self.resume, self.identity = records, tuple(also), resume, identity
        self._logs, self._progress, self._force = logs, progress, force_progress
        self._options = run_options

    # --------------------------------------------------------------------------- the directory

    def __enter__(self) -> RunSession:
        if self.out is not None:
            self.out, self.jsonl = prepare_out(self.out, self._records, self.resume)
            for name in self._also:
                other = self.out / name
                if not self.resume and other.exists() and other.stat().st_size > 0:
                    unlock_out(self.out)
                    raise UserError(f"--out: {other} exists; pass --resume to complete it, or choose "
                                    "another --out")
        return self

    def __exit__(self, *exc) -> None:
        if self.out is not None:
            unlock_out(self.out)

    def path(self, name: str | None = None) -> Path:
        """A records file of the run: the main one, or another by name."""
        return self.jsonl if name is None else self.out / name

    def check(self, manifest: dict, fixed: dict[str, str], table: str, provenance: dict | None,
              method_of: Callable[[object], tuple], behavior: str, timestep: float,
              perception=NONE) -> None:
        """On resume, every records file must hold records of this experiment alone (its identity,
        opponent behaviour, physics step and perception), and run.json must agree with `manifest`
        (rundir.check_manifest: fixed, table, provenance, method_of); then run.json holds the union.
        Checked before run.json is written, so that records of another experiment never get this
        run's manifest. Nothing to check without a directory."""
        if self.out is None:
            return
        files = [self.jsonl, *(self.out / name for name in self._also)]
        for other in files[1:]:  # the main file's identity is check_manifest's
            check_record_identity(other, self.identity, self.resume)
        for jsonl in files:
            check_record_value(jsonl, "opponent_behavior", behavior, "opponent behaviour", self.resume)
            check_record_value(jsonl, "timestep", timestep, "physics timestep", self.resume)
        check_perception(self.out, files, perception, self.resume)
        check_manifest(self.out / "run.json", manifest, self.resume, fixed=fixed, table=table,
                       provenance=provenance, identity=self.identity, records=self.jsonl,
                       method_of=method_of)

    def records(self, name: str | None = None) -> list[dict]:
        """The complete records of a records file of the run, as they are now."""
        return read_records(self.path(name))

    # --------------------------------------------------------------------------- the trials

    def run(self, specs: Sequence, desc: str, annotate: Callable[[dict], dict] | None = None,
            name: str | None = None) -> list[dict]:
        """Run the specs and return the records. With a directory: only those whose (label, seed) the
        records file `name` (None: the main one) lacks (all of them unless resuming), each appended
        to it, flushed, as its trial ends, so that Ctrl-C or a crash keeps every finished trial; then
        all of the file's records. Without: every spec, its records in the order of `specs`.

        annotate(record) may add to a record before it is kept. The progress bar counts all of
        `specs`, the finished ones included.
        """
        marks = stamp(self.identity)

        def finish(record: dict) -> dict:
            record = {**record, **marks}
            return annotate(record) if annotate else record

        if self.out is None:
            with self._bar(len(specs), 0, desc) as bar:
                records = run_specs(specs, progress=bar, log_dir=None, **self._options)
            return [finish(r) for r in records]
        jsonl = self.path(name)
        done = {(r["method"], r["seed"]) for r in read_records(jsonl)} if self.resume else set()
        todo = [s for s in specs if (s.method.label, s.seed) not in done]
        try:
            with self._bar(len(specs), len(specs) - len(todo), desc) as bar, \
                    open(jsonl, "a", encoding="utf-8") as fh:

                def on_record(record: dict) -> None:
                    fh.write(record_line(finish(relative_log(record, jsonl.parent))))
                    fh.flush()  # a crash keeps every finished trial

                if todo:
                    run_specs(todo, on_record=on_record, progress=bar,
                              log_dir=self.out / "logs" if self._logs else None, **self._options)
        except OSError as exc:  # a full disk or a directory gone read-only, for a record or a log
            where = exc.filename or jsonl
            raise UserError(f"{where}: cannot write: {exc.strerror or exc}; the finished records are kept "
                            f"in {jsonl}, and --resume completes the run") from None
        return read_records(jsonl)

    def _bar(self, total: int, initial: int, desc: str):
        # a tqdm bar closes itself when its `with` block ends, however it ends
        return progress_bar(self._progress, force=self._force, total=total, initial=initial, desc=desc,
                            unit="trial")


# ---------------------------------------------------------------------------------------------------
# A plan's run: `ovruf trials`, `ovruf reproduce` and ovruf.run


def _method_of(entry) -> tuple:
    """A run.json `methods` entry as (method name, parameters)."""
    return (entry.get("name"), entry.get("params")) if isinstance(entry, dict) else (None, None)


def execute(the_plan: Plan, report: Callable | None, out=None, resume: bool = False, logs: bool = True,
            backend: str = "local", address: str | None = None, threads: int | None = None,
            retries: int | None = None, progress: bool = False, command: str = "run", command_line=None,
            force_progress: bool = False, flag: str = "") -> tuple[Results, dict | None, list | None]:
    """Run the plan. With `out`: its missing trials into DIR (records appended as each trial ends),
    then the report of all of DIR's records, report(records, out, order) -> (paths, rows); returns
    (Results, paths, rows). Without `out`: nothing is written, and (Results, None, None) comes back.
    `flag` prefixes option names in messages ("--": a command's)."""
    check_options(backend, threads, address, retries, flag)
    specs = the_plan.specs()
    order = [m.label for m in the_plan.methods]
    identity = experiment_identity(the_plan.robot, the_plan.opponents)
    motion = the_plan.opponent_motion

    def annotate(record: dict) -> dict:
        return {**record, "opponent_motion": motion}

    with RunSession(out, "trials.jsonl", resume, identity, logs=logs, progress=progress,
                    force_progress=force_progress, backend=backend, address=address, threads=threads,
                    robot=the_plan.world(), retries=retries) as session:
        if out is None:
            return Results(session.run(specs, command, annotate), order), None, None
        session.check(the_plan.manifest(command),
                      fixed={"opponents": "opponent count", "scenario": "scenario", "robot": "robot",
                             "team": "team size",
                             **later_keys(session.out, resume, opponent_motion=motion,
                                          opponent_behavior=the_plan.opponent_behavior,
                                          timestep=the_plan.timestep)},
                      table="methods", provenance=provenance(command_line, the_plan.seeds, len(specs)),
                      method_of=_method_of, behavior=the_plan.opponent_behavior, timestep=the_plan.timestep,
                      perception=the_plan.perception)
        # a perception draws its noise from the seed: then a fixed scene's trials differ
        if the_plan.scenario is not None and len(the_plan.seeds) > 1 and the_plan.perception.exact:
            print(f"ovruf {command}: note: the fixed scene {the_plan.scenario.name!r} is the same for every "
                  "seed, and the physics is deterministic, so its trials repeat each other", file=sys.stderr)
        records = session.run(specs, command, annotate)
        paths, rows = report(records, session.out, order)
    return Results(records, order, session.out), paths, rows
