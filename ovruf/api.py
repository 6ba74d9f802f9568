"""ovruf's Python API: `ovruf.run`, `ovruf.sweep` and `ovruf.reproduce`, the code paths of `ovruf
trials`, `ovruf sweep` and `ovruf reproduce` without the command line.

    import ovruf
    results = ovruf.run(["ruf", "ovruf:weights=0.5/0.5/1/1"], seeds=range(50))
    results.summary()        # the rows of summary.csv, one per method
    results.paired_tests()   # exact McNemar tests of success between every two methods

`ovruf trials` parses its flags and its --config file into the same `plan()` call and runs it through
the same `execute()` (ovruf.engine.session), so the command and the API cannot give different records;
`ovruf sweep` and `ovruf.sweep` share ovruf.study.sweep_run.run_sweep, `ovruf reproduce` and
`ovruf.reproduce` ovruf.paper.reproduce.reproduce. Files are written only when `out` is given (a
sweep and reproduce always write): then the records, run.json, the logs and the report, exactly as the
command writes them, and `resume=True` runs only what the directory lacks.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

from ovruf.engine.plan import DEFAULT_OPPONENTS, DEFAULT_TRIALS, as_methods, check_type, plan
from ovruf.engine.results import Results
from ovruf.engine.session import execute
from ovruf.errors import UserError, quote
from ovruf.opponents.behaviors import DEFAULT as DEFAULT_BEHAVIOR
from ovruf.paper.reproduce import PERCEPTION_SECTION, REACTIVE_TRIALS, ReproduceResults, reproduce_methods
from ovruf.paper.reproduce import reproduce as run_reproduce
from ovruf.report.html import GALLERY, check_gallery
from ovruf.report.plotseeds import check_plot_seeds
from ovruf.report.sweep import write_summary
from ovruf.study.sweep import load_sweep, parse_sweep
from ovruf.study.sweep_run import SweepResults, run_sweep, with_overrides
from ovruf.util.plugins import load_entry_points, load_plugin
from ovruf.video.gallery import trials_report

__all__ = ["Results", "ReproduceResults", "SweepResults", "reproduce", "run", "sweep"]


def _check_common(out, resume, logs, progress, backend, address, plugins, out_required=False) -> None:
    """The arguments every entry point takes, each checked by type, and the plugins loaded."""
    if out_required and out is None:
        raise UserError("out: required: a directory (str or Path) for the records and the summary")
    check_type(out, (str, Path), "out", "a directory (str or Path)" + ("" if out_required else " or None"))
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


def run(methods, seeds=range(100), robot=None, scenario=None, opponents=3, opponent_behavior="scripted", *,
        opponent_motion=None, perception=None, timestep=None, left_wheel=None, right_wheel=None, body=None,
        team=None, out=None, resume: bool = False, logs: bool = True, plot_seeds=None,
        backend: str = "local", address: str | None = None, threads: int | None = None,
        retries: int | None = None, progress: bool = False, plugins: Sequence[str] = (),
        gallery: int = GALLERY) -> Results:
    """Run trials of navigation methods, as `ovruf trials` does, and return their Results.

    Args:
        methods: a name ("ovruf"), a spec ("ovruf:weights=0.5/0.5/1/1", several comma-separated), a
            Method, a registered method (register_method's return), a list of these, or
            {label: any of these}.
        seeds: the protocol seeds (each gives one scene, the same for every method).
        robot: a bundled robot's name (`ovruf robots`) or an MJCF file; None: the default robot.
            left_wheel, right_wheel, body: its joints' and body's names, where they are not found alone.
        scenario: one fixed scene instead of the protocol: a name, a .json file or a Scenario; it
            brings its own opponents (an `opponents` other than 3 or its count is refused).
        opponents: opponents in each protocol scene. opponent_behavior: what they do (scripted,
            pursue, orca, or a registered behaviour). opponent_motion: "aimed" (default) or "random".
        perception: what the methods see: "none" (the exact state), "friendly", "realistic", a
            registered perception, "NAME:key=value,..." or a Perception; None (the default): a fixed
            scenario's own, else none.
        timestep: the physics step in seconds (default 0.002); it must divide the 10 ms control period.
        team: robots of ours per trial, 1 to 6 (docs/protocol.md, "Teams"): a record per robot; None
            (the default): a scenario's listed robots, else 1.
        out: a directory for trials.jsonl, run.json, logs (unless logs=False) and the report; None
            (the default) writes nothing. resume: keep out's records and run only the missing trials.
        plot_seeds: the seeds out/trajectories.png shows, each one of `seeds` ("0,5,17", "10-14",
            or integers; at most 10); None: the first three every method ran.
        backend: "local" (this process, `threads` threads) or "ray" (`address`: join a cluster; None:
            a private instance of `threads` CPUs; `retries`: reruns of a chunk whose worker died).
        progress: draw a progress bar on stderr. plugins: plugin files or modules to load first
            (as --plugin; under Ray their content travels to the workers).
        gallery: with `out`, at most this many clips in out/report.html (seeds where OV-RUF and
            another method ended differently, replayed from the logs); 0: none.

    Returns:
        Results: the records (with `out`, all of the directory's, a resumed run's earlier ones
        included), .summary() and .paired_tests().

    Raises:
        ovruf.UserError: bad input, in one line that names the argument (and the file).
    """

    _check_common(out, resume, logs, progress, backend, address, plugins)
    gallery = check_gallery(gallery)
    fixed = scenario is not None  # a fixed scene's own opponents and behaviour, unless others are asked
    the_plan = plan(as_methods(methods), seeds, robot=robot, scenario=scenario,
                    opponents=None if fixed and opponents == DEFAULT_OPPONENTS else opponents,
                    opponent_behavior=None if fixed and opponent_behavior == DEFAULT_BEHAVIOR
                    else opponent_behavior,
                    opponent_motion=opponent_motion, timestep=timestep, left_wheel=left_wheel,
                    right_wheel=right_wheel, body=body, perception=perception, team=team)
    if plot_seeds is not None and out is None:
        raise UserError("plot_seeds: only meaningful with out=DIR (the plots are written there)")
    shown = check_plot_seeds(plot_seeds, the_plan.seeds, "plot_seeds", logs=logs)
    results, _, _ = execute(the_plan, trials_report("Trials (run)", gallery, shown), out=out, resume=resume,
                            logs=logs, backend=backend,
                            address=address, threads=threads, retries=retries, progress=progress,
                            force_progress=progress, command="run", command_line="ovruf.run(...) from Python")
    return results


def sweep(study, out, *, robot=None, opponent_motion=None, opponent_behavior=None, perception=None,
          timestep=None, team=None, resume: bool = False, logs: bool = False, backend: str = "local",
          address: str | None = None, threads: int | None = None, retries: int | None = None,
          progress: bool = False, plugins: Sequence[str] = ()) -> SweepResults:
    """Run a parameter study, as `ovruf sweep` does, and return its results.

    Args:
        study: a sweep file (TOML, str or Path; ovruf.study.sweep describes it) or the same as a dict.
        out: the directory for sweep.jsonl, run.json, summary.md, summary.csv, heatmap.png and, with a
            [holdout] table, holdout.jsonl and tuned_METHOD.json (required: a sweep always writes).
        robot: a bundled robot's name or an MJCF file; None: the default robot.
        opponent_motion, opponent_behavior, perception, timestep: win over the study's keys, where given;
            team too (robots of ours per trial, 1 to 6; the study's `team`, else 1).
        resume: keep out's records and run only the missing trials. logs: keep each trial's log.
        backend, address, threads, retries, progress, plugins: as ovruf.run takes them.

    Returns:
        SweepResults: the search's records as Results (.summary(), .paired_tests()), with .rows (the
        configurations best first), .held_out (the held-out stage's Results, or None) and .tuned
        (the study's result, once its held-out stage is complete).

    Raises:
        ovruf.UserError: bad input or an unreadable study, in one line that names the argument, the
            file and the key.
    """
    _check_common(out, resume, logs, progress, backend, address, plugins, out_required=True)
    check_type(robot, (str, Path), "robot", "a bundled robot's name or an MJCF file")
    if isinstance(study, Mapping):
        the_sweep = parse_sweep(dict(study), "study")
        config = None
    else:
        check_type(study, (str, Path), "study", "a sweep file (str or Path) or a dict")
        if study is None:
            raise UserError("study: required: a sweep file (str or Path) or a dict")
        the_sweep, config = load_sweep(study), study
    the_sweep = with_overrides(the_sweep, opponent_motion, opponent_behavior, timestep, perception=perception,
                               team=team)
    return run_sweep(the_sweep, out, write_summary, config=config,
                     robot=None if robot is None else str(robot), resume=resume, logs=logs, backend=backend,
                     address=address, threads=threads, retries=retries, progress=progress,
                     force_progress=progress, command_line="ovruf.sweep(...) from Python")


def reproduce(out, *, trials: int = DEFAULT_TRIALS, seed: int = 0, robot=None, left_wheel=None,
              right_wheel=None, body=None, timestep=None, opponent_motion: str = "both",
              opponent_behavior: str = "all", perception=None, reactive_trials: int = REACTIVE_TRIALS,
              retune: bool = False, resume: bool = False, logs: bool = True, plot_seeds=None,
              backend: str = "local",
              address: str | None = None, threads: int | None = None, retries: int | None = None,
              progress: bool = False, plugins: Sequence[str] = (),
              perception_section=PERCEPTION_SECTION, gallery: int = GALLERY, team=None) -> ReproduceResults:
    """Run the paper's experiment, as `ovruf reproduce` does, and return its results.

    Args:
        out: the directory for the records, summary.md (our tables beside the paper's, and a verdict
            on each of its claims), summary.csv, logs and plots (required).
        trials, seed: each method runs on seeds seed .. seed + trials - 1.
        robot, left_wheel, right_wheel, body, timestep: as ovruf.run takes them.
        opponent_motion: "aimed", "random" or "both" (the default: aimed in out, random in
            out/random).
        opponent_behavior: "all" (the default: scripted for the tables and claims, and a table of
            every method under pursue and orca on the first `reactive_trials` seeds, in out/pursue and
            out/orca) or one behaviour for everything.
        perception: what the methods of the experiment's runs see, as ovruf.run takes it (None: none).
        retune: run the committed study again (about 10,000 trials) into out/retune and use its
            weights.
        perception_section: what every method sees when it runs again on the same seeds for the
            summary's perception section (a perception's name or "name:key=value,..." spec, written
            into out/NAME; the default "realistic" in out/realistic); "none" or None leaves it out.
        plot_seeds: the seeds of the trajectories plots (DIR and DIR/random), as ovruf.run takes them.
        resume, logs, backend, address, threads, retries, progress, plugins: as ovruf.run takes them;
            team too (every run of the experiment with teams of that size; no perception section then).
        gallery: at most this many clips in out/report.html, as ovruf.run takes it.

    Returns:
        ReproduceResults: the main run's records as Results (.summary(), .paired_tests()), with .runs
        (the other directories' Results by name: "random", "pursue", "orca"), .perception (the
        perception section's Results, or None) and .tuned (the study whose weights ran).

    Raises:
        ovruf.UserError: bad input, in one line that names the argument.
    """
    _check_common(out, resume, logs, progress, backend, address, plugins, out_required=True)
    for key, value in (("trials", trials), ("seed", seed), ("reactive_trials", reactive_trials)):
        check_type(value, (int,), key, "an integer")
    check_type(retune, (bool,), "retune", "True or False")
    if trials < 1:
        raise UserError(f"trials: must be at least 1, got {quote(trials)}")
    if seed < 0:
        raise UserError(f"seed: must be >= 0, got {quote(seed)}")
    base = plan(reproduce_methods(), range(seed, seed + trials), robot=robot, left_wheel=left_wheel,
                right_wheel=right_wheel, body=body, timestep=timestep, perception=perception, team=team)
    return run_reproduce(base, out, opponent_motion=opponent_motion, opponent_behavior=opponent_behavior,
                         reactive_trials=reactive_trials, retune=retune,
                         perception_section=perception_section, gallery=gallery, plot_seeds=plot_seeds,
                         resume=resume,
                         logs=logs,
                         backend=backend, address=address, threads=threads, retries=retries,
                         progress=progress, force_progress=progress,
                         command_line="ovruf.reproduce(...) from Python")
