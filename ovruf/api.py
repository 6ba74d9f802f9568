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

from collections.abc import Sequence
from pathlib import Path

from ovruf.engine.plan import DEFAULT_OPPONENTS, as_methods, check_type, plan
from ovruf.engine.results import Results
from ovruf.engine.session import execute
from ovruf.errors import UserError, quote
from ovruf.opponents.behaviors import DEFAULT as DEFAULT_BEHAVIOR
from ovruf.report.summary import write_report
from ovruf.util.plugins import load_entry_points, load_plugin

__all__ = ["Results", "run"]


def _trials_report(records, out, order):
    return write_report(records, out, title="Trials (run)", order=order)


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

    _check_common(out, resume, logs, progress, backend, address, plugins)
    fixed = scenario is not None  # a fixed scene's own opponents and behaviour, unless others are asked
    the_plan = plan(as_methods(methods), seeds, robot=robot, scenario=scenario,
                    opponents=None if fixed and opponents == DEFAULT_OPPONENTS else opponents,
                    opponent_behavior=None if fixed and opponent_behavior == DEFAULT_BEHAVIOR
                    else opponent_behavior,
                    opponent_motion=opponent_motion, timestep=timestep, left_wheel=left_wheel,
                    right_wheel=right_wheel, body=body)
    results, _, _ = execute(the_plan, _trials_report, out=out, resume=resume, logs=logs, backend=backend,
                            address=address, threads=threads, retries=retries, progress=progress,
                            force_progress=progress, command="run", command_line="ovruf.run(...) from Python")
    return results

