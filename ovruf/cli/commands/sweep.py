"""`ovruf sweep`: a grid or random study of a method's parameters, crossed with seeds."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from ovruf.cli.commands.trials import add_timestep_flag
from ovruf.engine.backends import add_retries_flag
from ovruf.engine.provenance import provenance
from ovruf.errors import UserError
from ovruf.util.terminal import add_progress_flag


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep",
        help="grid or random search over a method's parameters, crossed with seeds",
        description="Run every configuration of a sweep file on the same seeds. Writes DIR/sweep.jsonl "
        "(one record per trial, with its parameters), DIR/summary.md and DIR/summary.csv (every "
        "configuration with its success rate, Wilson interval and mean time, best first) and, for a "
        "2-parameter grid, DIR/heatmap.png. With a [holdout] table the best configurations then run "
        "again on the held-out seeds beside the compared methods (DIR/holdout.jsonl, a held-out section "
        "in summary.md, DIR/tuned_METHOD.json). See runners/*.toml for examples.",
    )
    p.add_argument("--config", required=True, metavar="SWEEP.toml", help="the sweep file (TOML)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument("--backend", default="local", choices=("local", "ray"),
                   help="where the trials run: this process (default) or Ray tasks")
    p.add_argument("--address", default=None, metavar="ADDR",
                   help="with --backend ray: join the Ray cluster at ADDR (auto, or HOST:PORT); "
                   "without it a private Ray instance is started and stopped")
    add_retries_flag(p)
    p.add_argument("--threads", type=int, default=None, metavar="N",
                   help="CPUs to use: the batch's threads (local) or the private Ray instance's CPUs "
                   "(default: all)")
    p.add_argument("--resume", action="store_true",
                   help="keep DIR/sweep.jsonl and run only the trials it lacks")
    p.add_argument("--robot", default=None, metavar="NAME|FILE",
                   help="the robot: a bundled name (see `ovruf robots`) or an MJCF file (default: default); "
                   "on a cluster a file must exist on every node, a name resolves on each")
    p.add_argument("--opponent-motion", default=None, choices=("aimed", "random"),
                   help="how protocol opponents pick their headings: aimed at the start-target line "
                   "(default) or random (see docs/protocol.md); wins over the file's opponent_motion")
    p.add_argument("--opponent-behavior", default=None, metavar="NAME",
                   help="what the opponents do: scripted (their paths; default), pursue, orca, or a plugin's "
                   "(see docs/protocol.md); wins over the file's opponent_behavior")
    add_timestep_flag(p, " (wins over the file's timestep)")
    p.add_argument("--logs", action="store_true",
                   help="also keep each trial's log under DIR/logs/ (large for big sweeps)")
    add_progress_flag(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from ovruf.engine.backends import check_options
    from ovruf.study.sweep import load_sweep

    check_options(args.backend, args.threads, args.address, args.retries)
    sweep = with_motion(load_sweep(args.config), args.opponent_motion, args.config)
    sweep = with_behavior(sweep, getattr(args, "opponent_behavior", None))
    sweep = with_timestep(sweep, getattr(args, "timestep", None))
    run_sweep(sweep, args, args.config)
    return 0


def with_motion(sweep, motion, where):
    """The sweep with --opponent-motion's motion, if given."""
    import dataclasses

    if motion is None:
        return sweep
    if sweep.scenario is not None:
        raise UserError(f"--opponent-motion: {where} runs the fixed scenario {sweep.scenario.name!r}, whose "
                        "opponents follow its own paths")
    return dataclasses.replace(sweep, opponent_motion=motion)


def with_behavior(sweep, behavior):
    """The sweep with --opponent-behavior's behaviour, if given."""
    import dataclasses

    from ovruf.opponents.behaviors import check_behavior

    if behavior is None:
        return sweep
    return dataclasses.replace(sweep, opponent_behavior=check_behavior(behavior, "--opponent-behavior"))


def with_timestep(sweep, timestep):
    """The sweep with --timestep's physics step, if given."""
    import dataclasses

    from ovruf.protocol import check_timestep

    if timestep is None:
        return sweep
    return dataclasses.replace(sweep, timestep=check_timestep(timestep, "--timestep"))


def run_sweep(sweep, args, config=None):
    """Run a sweep into args.out (its search, then its held-out stage) and write its summaries; the
    held-out result (DIR/tuned_METHOD.json), or None. args: the sweep command's options; config: the
    sweep file, copied into DIR (None: a study given as a document, written there as sweep.json)."""
    from ovruf.engine.provenance import code_commit
    from ovruf.engine.rundir import (
        check_manifest,
        check_record_identity,
        check_record_methods,
        check_record_value,
        experiment_identity,
        owned_out,
        read_records,
        run_missing,
    )
    from ovruf.opponents.behaviors import DEFAULT as DEFAULT_BEHAVIOR
    from ovruf.protocol import DEFAULT_TIMESTEP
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
    from ovruf.study.sweep import paired_against_best, summarize, write_summary
    from ovruf.study.tuned import COMMITTED
    from ovruf.util.atomic import write_text
    from ovruf.util.jsonutil import jsonable

    try:
        specs = sweep.specs()  # the scenes too, before anything is written
    except ValueError as exc:  # protocol_scenario: opponents that cannot be placed
        raise UserError(f"{args.config}: opponents: {exc}") from None
    from ovruf.sim.robot import load_robot, robot_ref

    robot = None if args.robot is None else robot_ref(args.robot)
    if robot is not None:
        load_robot(robot)  # a bad robot fails now, before anything is written
    result = None
    with owned_out(args.out, "sweep.jsonl", args.resume) as (out, jsonl):
        held = out / "holdout.jsonl"
        if sweep.holdout is not None and not args.resume and held.exists() and held.stat().st_size > 0:
            raise UserError(f"--out: {held} exists; pass --resume to complete it, or choose another --out")
        # A changed sweep file must not mix its records with the old ones.
        n_opponents = sweep.scenario.n_opponents if sweep.scenario is not None else sweep.opponents
        identity = experiment_identity(None if robot is None else {"robot": robot}, n_opponents)
        check_record_identity(held, identity, args.resume)
        for records_file in (jsonl, held):
            check_record_value(records_file, "opponent_behavior", sweep.opponent_behavior, DEFAULT_BEHAVIOR,
                               "opponent behaviour", args.resume)
            check_record_value(records_file, "timestep", sweep.timestep, DEFAULT_TIMESTEP, "physics timestep",
                               args.resume)
        check_manifest(out / "run.json", sweep.manifest(robot), args.resume,
                       fixed={"method": "method", "opponents": "opponent count", "scenario": "scenario",
                              "robot": "robot", **_fixed(out, sweep, args.resume)},
                       table="configurations",
                       provenance=provenance(getattr(args, "argv", None), sweep.seeds, len(specs)),
                       identity=identity, records=jsonl, method_of=lambda params: (sweep.method, params))
        if config is None:
            write_text(out / "sweep.json", json.dumps(sweep.document, indent=1) + "\n", "sweep")
        elif Path(config).resolve() != (out / "sweep.toml").resolve():
            shutil.copyfile(config, out / "sweep.toml")  # the study travels with its results

        if args.resume and sweep.holdout is not None and held.exists():
            done = read_records(jsonl)
            if training_complete(sweep, done):
                # the search's records fix the held-out plan, and so what held-out records hold
                planned = plan_holdout(sweep, summarize(sweep, done)).methods
                check_record_methods(held, {m.label: (m.name, jsonable(m.params)) for m in planned},
                                     lambda entry: entry, "the held-out plan")
        values = {c.label: jsonable(c.values) for c in sweep.configurations}
        world = {**({} if robot is None else {"robot": robot}), "timestep": sweep.timestep}
        options = dict(progress=not args.no_progress, backend=args.backend, address=args.address,
                       threads=args.threads, robot=world, log_dir=out / "logs" if args.logs else None,
                       retries=args.retries, identity=identity)
        appendix, held_summary, plan = "", None, None
        try:
            run_missing(jsonl, specs, args.resume, "sweep",
                        annotate=lambda record: {**record, "sweep": values[record["method"]],
                                                 "opponent_motion": sweep.opponent_motion},
                        **options)
            records = read_records(jsonl)
            if sweep.holdout is not None and training_complete(sweep, records):
                plan = plan_holdout(sweep, summarize(sweep, records))
                held_specs = sweep.specs_for(plan.methods, sweep.holdout.seeds)
                run_missing(held, held_specs, args.resume, "holdout",
                            annotate=annotate(plan, sweep.opponent_motion), **options)
        finally:
            # after Ctrl-C too: the summary of the trials that finished
            records = read_records(jsonl)
            if plan is not None:
                held_summary = summarize_holdout(sweep, plan, read_records(held))
                appendix = holdout_markdown(sweep, plan, held_summary)
            rows = write_summary(sweep, records, out, appendix) if records else []
        if held_summary is not None and held_summary["complete"]:
            tests = paired_against_best(rows, records)
            result = tuned_result(sweep, rows, tests, plan, held_summary, robot, code_commit((COMMITTED,)))
            write_tuned(result, out / tuned_name(sweep))
            _against_committed(result, out / tuned_name(sweep))
        if rows:
            best = rows[0]
            print(f"{len(records)} trials; best: {best['method']} "
                  f"(success {100 * best['success_rate']:.1f} %, {best['trials']} trials)")
        if held_summary is not None:
            for row in held_summary["rows"]:
                print(f"held out: {row['method']}: {row['successes']}/{row['trials']} succeeded "
                      f"({100 * row['success_rate']:.1f} %)")
        names = ["sweep.jsonl", "holdout.jsonl", "summary.md", "summary.csv", "heatmap.png"]
        for name in names + ([tuned_name(sweep)] if result is not None else []):
            if (out / name).exists():
                print(out / name)
    return result


def _against_committed(result: dict, path: Path) -> None:
    """If this was the committed study (ovruf.study.tuned), say whether its result came back byte for byte."""
    from ovruf.study.tuned import committed_path

    committed = committed_path()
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


def _fixed(out: Path, sweep, resume: bool) -> dict:
    """The manifest keys a resumed sweep must keep beside the method's, scene's and robot's: the
    opponent motion and behaviour and the timestep (api.later_keys), and the [holdout] table once its records
    exist or a run.json names one (adding a [holdout] to a finished search is a way to run it)."""
    from ovruf.api import later_keys
    from ovruf.util.files import read_json

    fixed = later_keys(out, resume, opponent_motion=sweep.opponent_motion,
                       opponent_behavior=sweep.opponent_behavior, timestep=sweep.timestep)
    named = False
    if resume and (out / "run.json").exists():
        try:
            old = read_json(out / "run.json", "run manifest")
        except UserError:
            old = None  # check_manifest names the problem
        named = isinstance(old, dict) and "holdout" in old
    held = out / "holdout.jsonl"
    if named or (held.exists() and held.stat().st_size > 0):
        fixed["holdout"] = "[holdout] table"
    return fixed
