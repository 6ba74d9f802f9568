"""The paper's experiment: our Table 1 and Table 2 beside the paper's, and its claims.

Runs the trial protocol (three opponents, seeded, paired) for the paper's three methods, ruf, fruf and
ovruf, with apf, uvf and orca as further rows; OV-RUF also runs blind to interference (the velocity
ablation), and with the tuned weights of the committed study (ovruf.study.tuned), blind and not. Then it
writes DIR/summary.md with the comparison, the paper's claims with a verdict each and an honest note
on where and why the numbers differ, plus everything `ovruf trials` writes. By default all of it runs
twice, with the opponents aimed at the robot's line (DIR) and moving at random (DIR/random), and the
six methods run again on the first seeds with opponents that react (DIR/pursue, DIR/orca), for a table
of every method under each opponent behaviour, and every method runs again on the same seeds seeing the
world through a camera (`realistic` perception, DIR/realistic), for Table 1 and the claims under it
(ovruf.paper.perception).

`ovruf reproduce` and `ovruf.reproduce` both run `reproduce` here.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ovruf.engine.limits import MAX_TRIALS
from ovruf.engine.plan import Plan
from ovruf.engine.results import Results
from ovruf.engine.rundir import read_records
from ovruf.engine.session import execute
from ovruf.errors import UserError
from ovruf.navigation import Method, parse_method
from ovruf.opponents.behaviors import DEFAULT as DEFAULT_BEHAVIOR
from ovruf.opponents.behaviors import check_behavior
from ovruf.paper.claims import Labels, claims_markdown
from ovruf.paper.perception import perception_markdown
from ovruf.paper.tables import REPRODUCE_METHODS, reproduce_report
from ovruf.perception.registry import Perception, check_perception
from ovruf.report.behaviors import behaviors_markdown
from ovruf.report.html import GALLERY, check_gallery
from ovruf.report.plotseeds import check_plot_seeds
from ovruf.report.summary import write_report
from ovruf.report.sweep import write_summary
from ovruf.study.sweep import parse_sweep
from ovruf.study.sweep_run import SweepResults, run_sweep, with_overrides
from ovruf.study.tuned import NAME, Tuned, load_tuned
from ovruf.video.gallery import write_run_page

BLIND = "interference_min_speed=inf"  # OV-RUF never sees interference: cases 2 and 4 never fire
REACTIVE = ("pursue", "orca")  # the behaviours of the reactive table, beside scripted
MOTIONS = ("aimed", "random")  # "both" runs these, the first in DIR
REACTIVE_TRIALS = 20  # seeds per method of the reactive table (docs/performance.md: its cost)
PERCEPTION_SECTION = "realistic"  # what the methods see in the perception section; "none" leaves it out


@dataclass
class ReproduceResults(Results):
    """The main run's records (DIR/trials.jsonl: every method, the first motion, the paper's
    behaviour) as Results, and the others'.

    runs: the other directories' Results by name: the other motion ("random") and each reactive
    behaviour ("pursue", "orca"). perception: the perception section's run (DIR/realistic), or None
    where it was left out. tuned: the study whose weights ran (ovruf.study.tuned.Tuned). retune: the
    study run again (SweepResults), when asked for.
    """

    runs: dict = dataclasses.field(default_factory=dict)
    perception: Results | None = None
    tuned: Tuned | None = None
    retune: SweepResults | None = None


def reproduce_methods() -> list:
    """The paper's rows and the further ones (REPRODUCE_METHODS), then OV-RUF blind to interference."""
    return [Method(name) for name in REPRODUCE_METHODS] + [parse_method(f"ovruf:{BLIND}")]


def tuned_methods(tuned: Tuned) -> tuple:
    """OV-RUF with the tuned weights, and the same blind to interference."""
    label = tuned.label
    blind = label + ("," if ":" in label else ":") + BLIND
    return tuned.as_method(label), tuned.as_method(blind, interference_min_speed=float("inf"))


def behaviors(behavior: str, reactive_trials, flag: str = "") -> tuple[str, tuple[str, ...]]:
    """The behaviour of the paper's runs and those of the reactive table: "all" is scripted and
    REACTIVE; a name is that behaviour alone."""
    if reactive_trials < 0:
        raise UserError(f"{flag}{'reactive-trials' if flag else 'reactive_trials'}: must be >= 0, "
                        f"got {reactive_trials}")
    if behavior == "all":
        return DEFAULT_BEHAVIOR, REACTIVE
    where = f"{flag}opponent-behavior" if flag else "opponent_behavior"
    return check_behavior(behavior, where), ()


def section_perception(value, base: Plan, flag: str = "") -> Perception | None:
    """The perception section's perception from a flag or an argument: None where it is left out
    (`none`, or the main run's own perception: nothing to compare)."""
    where = f"{flag}perception-section" if flag else "perception_section"
    if value is None:
        return None
    perception = check_perception(value, where)
    if perception.exact or (perception.name, perception.params) == (base.perception.name,
                                                                     base.perception.params):
        return None
    if perception.name in {*MOTIONS, *REACTIVE, "retune", "logs"}:
        raise UserError(f"{where}: a perception named {perception.name!r} would write into "
                        f"DIR/{perception.name}, which reproduce uses for another run; register it under "
                        "another name")
    return perception


def reproduce(base: Plan, out, *, opponent_motion: str = "both", opponent_behavior: str = "all",
              reactive_trials: int = REACTIVE_TRIALS, retune: bool = False,
              perception_section=PERCEPTION_SECTION, plot_seeds=None, on_run: Callable | None = None,
              on_sweep: Callable | None = None, flag: str = "", gallery: int = GALLERY,
              **options) -> ReproduceResults:
    """Run the paper's experiment into `out` on `base`'s seeds, robot and timestep (its methods,
    motion and behaviour are set here).

    opponent_motion: "aimed", "random" or "both" (aimed in DIR, random in DIR/random).
    opponent_behavior: "all" (scripted for the tables and claims, and the reactive table of REACTIVE
    on the first `reactive_trials` seeds) or one behaviour for everything. perception_section: what
    every method sees when it runs again on the same seeds for the perception section, into DIR/NAME
    (a perception's name or spec, or a Perception; "none" or None leaves the section out). retune: run
    the committed study again into DIR/retune and use its weights. gallery: clips in DIR/report.html
    (the seeds where OV-RUF and another method ended differently; 0: none; each other directory's
    report.html has none). plot_seeds: the seeds of the trajectories plots (report.plotseeds:
    "0,5,17", "10-14" or integers, each one of base's; None: the first three). on_run(heading, plan, results,
    paths, rows) after each directory's run (heading: a line that names it, or None for the only
    one); on_sweep(heading, results) after the retune. options: engine.session.execute's (resume,
    logs, backend, address, threads, retries, progress, force_progress, command_line). `flag`
    prefixes option names in messages ("--": a command's).
    """
    gallery = check_gallery(gallery, f"{flag}gallery")
    if opponent_motion not in (*MOTIONS, "both"):
        raise UserError(f"{flag}opponent{'-' if flag else '_'}motion: expected aimed, random or both, "
                        f"got {opponent_motion!r}")
    behavior, reactive = behaviors(opponent_behavior, reactive_trials, flag)
    seen = section_perception(perception_section, base, flag)
    plot_seeds = check_plot_seeds(plot_seeds, base.seeds, f"{flag}plot-seeds" if flag else "plot_seeds",
                                  logs=options.get("logs", True))
    out = Path(out)
    retuned_study = None
    if retune:
        retuned_study = _retune(base, out, on_sweep, flag, options)
        tuned, source = load_tuned(retuned_study.tuned_path), "the study derived again in DIR/retune"
    else:
        tuned, source = load_tuned(), f"`{NAME}`, the committed study shipped with ovruf"
    tuned_ov, tuned_blind = tuned_methods(tuned)
    methods = [*reproduce_methods(), tuned_ov, tuned_blind]
    if len(base.seeds) * len(methods) > MAX_TRIALS:
        raise UserError(f"{flag}trials: {len(base.seeds)} seeds x {len(methods)} methods is more than "
                        f"{MAX_TRIALS:,} trials for one run; run it in parts")
    blind = methods[len(REPRODUCE_METHODS)]
    printed = Labels("ovruf", blind.label)
    retuned = Labels(tuned_ov.label, tuned_blind.label)
    base = dataclasses.replace(base, methods=tuple(methods), opponent_behavior=behavior)
    robot = (base.robot or {}).get("robot", "default")
    motions = MOTIONS if opponent_motion == "both" else (opponent_motion,)
    order = [m.label for m in methods]
    results = ReproduceResults([], order, out, tuned=tuned, retune=retuned_study)

    # the other directories: their report.html, linked from DIR's, and their records, whose telling
    # seeds fill DIR's gallery after its own
    pages, others = [], []

    def run(heading, the_plan, where, report, clips=None):
        def with_page(records, o, order_):
            paths, rows = report(records, o, order_)
            if clips is None:
                paths["html"] = write_run_page(records, o, None)
            else:
                paths["html"] = write_run_page(records, o, clips, order_, links=pages, others=others)
            return paths, rows

        done, paths, rows = execute(the_plan, with_page, out=where, command="reproduce", flag=flag,
                                    **options)
        if clips is None:  # a directory of its own inside DIR: linked by its name there
            words = heading.rsplit(", in ", 1)[0]
            pages.append((words, f"{Path(where).name}/report.html"))
            others.append((words.split(", ")[0], done.records, done.out))  # "pursue opponents"
        if on_run is not None:
            on_run(heading, the_plan, done, paths, rows)
        return done

    def plain(records, o, order_):
        return reproduce_report(records, o, order=order_, tuned=tuned_ov.label, plot_seeds=plot_seeds)

    # The other motions first: the main summary's claims read their records. They run only the
    # methods the claims compare (docs/performance.md). Each directory is its own engine run, as
    # `ovruf trials` would run it: the order its records end in (its batch's) is then trials' too,
    # and summary.csv's means, which depend on that order in their last digits, are trials' to the
    # byte (tests/test_claims.py).
    claimed = tuple(m for m in methods if m.label in {*vars(printed).values(), *vars(retuned).values()})
    runs = {}
    for motion in motions[1:]:
        where = out / motion
        run(f"{motion} opponents, in {where}:",
            dataclasses.replace(base, opponent_motion=motion, methods=claimed), where, plain)
        runs[motion] = read_records(where / "trials.jsonl", repair=False)
        results.runs[motion] = Results(runs[motion], [m.label for m in claimed], where)

    # The reactive behaviours' table: the six methods again on the first seeds, each behaviour in a
    # directory of its own (its records and summary), the main motion's scenes, without plots
    # (docs/performance.md).
    reacted = {}
    n_reactive = min(len(base.seeds), reactive_trials)
    six = tuple(m for m in methods if m.name in REPRODUCE_METHODS and m.label == m.name)
    for name in reactive if n_reactive else ():
        where = out / name
        seeds = range(base.seeds.start, base.seeds.start + n_reactive)
        run(f"{name} opponents, {n_reactive} seeds, in {where}:",
            dataclasses.replace(base, opponent_motion=motions[0], opponent_behavior=name, methods=six,
                                seeds=seeds), where,
            lambda records, o, order_, name=name: write_report(
                records, o, title=f"Trials (reproduce, {name} opponents)", order=order_, plots=False))
        reacted[name] = read_records(where / "trials.jsonl", repair=False)
        results.runs[name] = Results(reacted[name], [m.label for m in six], where)

    # The perception section: every method again on the same seeds and scenes, each seeing through
    # the camera; its own engine run and directory, without plots, as the reactive ones.
    seen_records = None
    if seen is not None:
        where = out / seen.name
        run(f"{seen.label} perception, in {where}:",
            dataclasses.replace(base, opponent_motion=motions[0], perception=seen), where,
            lambda records, o, order_: write_report(
                records, o, title=f"Trials (reproduce, {seen.label} perception)", order=order_, plots=False))
        seen_records = read_records(where / "trials.jsonl", repair=False)
        results.perception = Results(seen_records, order, where)

    def report(records, o, order_):
        both = {motions[0]: records, **runs}
        claims = claims_markdown(both, printed, retuned, tuned, base.seeds, robot, order, source)
        if reacted:
            claims += behaviors_markdown({behavior: records, **reacted}, [m.label for m in six], motions[0])
        if seen_records is not None:
            claims += perception_markdown(records, seen_records, order, printed, retuned, seen,
                                          str(base.perception.label), f"{seen.name}/")
        return reproduce_report(records, o, order=order_, appendix=claims, tuned=tuned_ov.label,
                                plot_seeds=plot_seeds)

    heading = f"{motions[0]} opponents, in {out}:" if len(motions) > 1 else None
    if retuned_study is not None:
        pages.insert(0, ("the study derived again, in retune", "retune/report.html"))
    main = run(heading, dataclasses.replace(base, opponent_motion=motions[0]), out, report, gallery)
    results.records, results.out = main.records, main.out
    return results


def _retune(base: Plan, out: Path, on_sweep, flag: str, options: dict) -> SweepResults:
    """Run the committed study again into DIR/retune (its search, then its held-out seeds), at the
    run's robot and physics step."""
    if set(base.robot or {}) - {"robot"}:
        wheels = ("--left-wheel, --right-wheel and --body" if flag else "left_wheel, right_wheel and body")
        raise UserError(f"{flag}retune: a sweep takes the robot by {flag}robot alone; leave out {wheels}, "
                        "or name the wheels in the robot's file")
    committed = load_tuned()
    sweep = parse_sweep(committed.document["study"], f"{committed.path}: study")
    # the study at the run's own step, and with its team: the weights tuned for the robots that run
    sweep = with_overrides(sweep, timestep=base.timestep, team=base.team if base.team > 1 else None)
    where = out / "retune"
    keep = ("resume", "backend", "address", "threads", "retries", "progress", "force_progress",
            "command_line")
    study = run_sweep(sweep, where, write_summary, robot=(base.robot or {}).get("robot"), logs=False,
                      flag=flag, **{k: v for k, v in options.items() if k in keep})
    if on_sweep is not None:
        on_sweep(f"{flag}retune: the study, in {where}:", study)
    if study.tuned is None:
        raise UserError(f"{flag}retune: the study in {where} did not finish; {flag}resume completes it")
    return study
