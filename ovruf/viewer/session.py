"""The viewer's loop: one trial in the window at a time, its methods and seeds a key away.

`watch(trials, ...)` runs the window over a set of trials: `LiveTrials` (ovruf.viewer.live, a plan's
methods stepped live) or `ReplayTrials` (a run directory's stored logs). Each refresh it takes the
keys pressed, brings the trial to the simulated time the wall clock says (Pacer: --speed simulated
seconds per second, held while paused), draws its log's row and syncs the window. `view` is the
Python API of `ovruf view`; the command builds its plan from its flags and calls `watch_plan`, as
`view` does from its arguments.
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path

from ovruf.engine.plan import Plan, as_methods, check_labels, plan
from ovruf.engine.rundir import read_records
from ovruf.errors import UserError
from ovruf.protocol import CONTROL_PERIOD
from ovruf.trial.logfiles import log_file
from ovruf.video.render import world_for_logs
from ovruf.video.triallog import TrialLog
from ovruf.viewer.live import LiveTrials
from ovruf.viewer.window import FPS, Pacer, ReplayTrial, TrialWindow, check_display, wait_frame

LAG = 0.1  # s of simulated time a live trial may fall behind the clock before the clock waits for it


class ReplayTrials:
    """The stored trials of a run directory (DIR/trials.jsonl and the logs its records name).

    `labels`: the methods to show, in order (None: every method of the file, in its order). The
    seeds are those every one of them has, in increasing order.
    """

    def __init__(self, results: str | Path, labels: list[str] | None = None, robot=None):
        results = Path(results)
        jsonl = results / "trials.jsonl"
        if not jsonl.is_file():
            raise UserError(f"--results {results}: no trials.jsonl there")
        found: dict[str, dict[int, tuple[Path, dict]]] = {}
        no_log = None
        for rec in read_records(jsonl, repair=False):
            if not rec.get("log"):
                no_log = rec
                continue
            # a team's trial: the robot that ran longest, whose log holds every robot's pose to the end
            # (as `ovruf render` picks it)
            trials = found.setdefault(rec["method"], {})
            kept = trials.get(int(rec["seed"]))
            if kept is None or int(rec.get("steps") or 0) > int(kept[1].get("steps") or 0):
                trials[int(rec["seed"])] = (log_file(rec, results), rec)
        if not found:
            cure = " (run `ovruf trials` with logs kept)" if no_log is not None else ""
            raise UserError(f"{jsonl}: no trial with a log{cure}")
        if labels is None:
            labels = list(found)
        missing = [lb for lb in labels if lb not in found]
        if missing:
            raise UserError(f"{jsonl}: no trials of {', '.join(missing)}; it has {', '.join(found)}")
        seeds = set.intersection(*(set(found[lb]) for lb in labels))
        if not seeds:
            raise UserError(f"{jsonl}: no seed that {', '.join(labels)} all ran")
        self.labels, self.found, self.robot = list(labels), found, robot
        self.all_seeds = sorted(seeds)
        self._worlds: dict = {}

    def first_seed(self, seed: int | None) -> int:
        if seed is None:
            return self.all_seeds[0]
        if seed not in self.all_seeds:
            near = ", ".join(map(str, self.all_seeds[:8])) + (" ..." if len(self.all_seeds) > 8 else "")
            raise UserError(f"--seed {seed}: the stored trials of {', '.join(self.labels)} have no such seed "
                            f"(they have {near})")
        return seed

    def seeds(self, seed: int, step: int) -> int:
        """The stored seed `step` places from `seed`, round the list."""
        i = self.all_seeds.index(seed) if seed in self.all_seeds else 0
        return self.all_seeds[(i + step) % len(self.all_seeds)]

    def open(self, index: int, seed: int) -> ReplayTrial:
        path, rec = self.found[self.labels[index]][seed]
        log = TrialLog.load(str(path))
        seen = rec.get("perception")
        if seen and "perception" not in log.meta:  # as `ovruf render`: the record names it
            log = dataclasses.replace(log, meta={**log.meta, "perception": seen})
        key = (self.robot or log.meta.get("robot"), log.opp_pos.shape[1])
        if key not in self._worlds:  # one world per robot and opponent count: the window keeps it
            self._worlds[key] = world_for_logs([log], robot=self.robot)
        return ReplayTrial(self._worlds[key], log)

    def close(self) -> None:
        pass


def watch(trials, method: int = 0, seed: int = 0, *, speed: float = 1.0, frames: int | None = None,
          on_frame=None, all_rings: bool = False) -> dict:
    """Show `trials` (LiveTrials or ReplayTrials) in a viewer window until it is closed, or for
    `frames` refreshes. Starts on method index `method` and `seed`; the keys (ovruf.viewer.window.KEYS)
    pause, step, restart and move between seeds and methods.

    `on_frame(window, trial, n)`, if given, is called after the n-th refresh has been handed to
    the window (a script's screenshots, or a test's). `all_rings`: also draw the R and r rings, in
    grey, round every opponent the method is not answering to. Returns what was shown last: {"frames",
    "method", "seed", "t", "outcome"} (outcome None while the trial runs).
    """
    check_display()  # before a trial is made
    pacer = Pacer(speed)
    if frames is not None and frames < 1:
        raise ValueError(f"frames: must be at least 1, got {frames}")
    # a refresh brings a live trial at most twice the steps due in it: a slow step drops behind,
    # and the window stays responsive
    most = max(2, math.ceil(2.0 * speed / (FPS * CONTROL_PERIOD)))
    n = len(trials.labels)
    trial = trials.open(method, seed)
    window = TrialWindow(trial.world, trial.data, all_rings)
    pacer.reset(trial.t)  # the clock starts with the window open
    last = time.monotonic()
    try:
        while window.is_running():
            for action in window.actions():
                if action == "pause":
                    pacer.pause(not pacer.paused)
                elif action == "step":
                    pacer.pause(True)
                    trial.step()
                    pacer.reset(trial.t)
                elif action == "restart":
                    trial.restart()
                    pacer.reset(trial.t)
                else:
                    if action in ("next_seed", "previous_seed"):
                        seed = trials.seeds(seed, 1 if action == "next_seed" else -1)
                    else:
                        method = (method + (1 if action == "next_method" else -1)) % n
                    trial = trials.open(method, seed)
                    pacer.reset(trial.t)
                    if trial.world is not window.world:  # another model: a window of its own
                        window.close()
                        window = TrialWindow(trial.world, trial.data, all_rings)
                        pacer.reset(trial.t)
            if not pacer.paused:
                due = pacer.due()
                trial.seek(due, most)
                if not trial.ended and due - trial.t > LAG:
                    pacer.reset(trial.t)
            lg, i = trial.frame()
            state = f"x{speed:g}" + (", paused" if pacer.paused else "")
            window.draw(lg, i, trial.ended, lines=(("speed", state),))
            window.sync()
            if on_frame is not None:
                on_frame(window, trial, window.frames)
            if frames is not None and window.frames >= frames:
                break
            last = wait_frame(last)
    finally:
        window.close()
        trials.close()
    lg, i = trial.frame()
    return {"frames": window.frames, "method": trials.labels[method], "seed": seed, "t": float(lg.t[i]),
            "outcome": lg.outcome if trial.ended else None}


def watch_plan(the_plan: Plan, seed: int, **kwargs) -> dict:
    """watch() of the plan's methods, live, from its first method on `seed`."""
    check_display()  # before the env is built
    return watch(LiveTrials(the_plan), 0, seed, **kwargs)


def view(methods="ovruf", seed: int | None = None, *, results=None, robot=None, scenario=None,
         opponents=None, opponent_behavior=None, opponent_motion=None, timestep=None, perception=None,
         speed: float = 1.0, frames: int | None = None, on_frame=None, all_rings: bool = False) -> dict:
    """Watch trials in MuJoCo's viewer: `ovruf view`'s code path (docs/viewer.md).

    Live (results None): the methods' trials on `seed` (default 0), stepped as they run, on the
    protocol scene of the seed or a fixed `scenario`, with the keywords of `ovruf.run`. Replayed
    (`results` a run directory): its stored trials of the methods (None: all) from their logs,
    starting at `seed` (default: the first stored).

    Args:
        methods: A method, a spec ("ovruf:R=0.6"), or a list of them (the Down and Up keys cycle).
        speed: Simulated seconds per wall second.
        frames: Close the window after this many refreshes (None: when the user closes it).
        on_frame: on_frame(window, trial, n), called after each refresh.
        all_rings: Also draw the R and r rings, in grey, round every other opponent.

    Returns:
        What was shown last: {"frames", "method", "seed", "t", "outcome"}.

    Raises:
        UserError: A bad argument, or no display to open a window on.
    """
    if results is not None:
        given = [k for k, v in (("scenario", scenario), ("opponents", opponents),
                                ("opponent_behavior", opponent_behavior),
                                ("opponent_motion", opponent_motion), ("timestep", timestep),
                                ("perception", perception)) if v is not None]
        if given:
            raise UserError(f"results replays stored trials: {', '.join(given)} does not apply")
        labels = None if methods is None else [m.label for m in as_methods(methods)]
        trials = ReplayTrials(results, labels, robot=robot)
        return watch(trials, 0, trials.first_seed(seed), speed=speed, frames=frames, on_frame=on_frame,
                     all_rings=all_rings)
    chosen = as_methods(methods)
    check_labels(chosen, "methods")
    the_plan = plan(chosen, [0 if seed is None else seed],
                    robot=robot, scenario=scenario, opponents=opponents, opponent_behavior=opponent_behavior,
                    opponent_motion=opponent_motion, timestep=timestep, perception=perception)
    return watch_plan(the_plan, the_plan.seeds[0], speed=speed, frames=frames, on_frame=on_frame,
                      all_rings=all_rings)
