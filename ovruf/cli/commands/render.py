"""`ovruf render`: side-by-side comparison videos (the paper's Fig. 7), replayed from trial logs.

Either runs the trials first (headless, through the engine, logs in a temporary directory) or, with
`--results DIR`, replays the logs that `ovruf trials` stored, without simulating anything. Trials run
under a perception (`--perception`, or stored ones) are drawn with the ghosts of what their methods
saw beside the truth (ovruf.video.ghosts), unless `--no-ghosts`.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before anything imports mujoco

import math  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

from ovruf.cli.commands.scene_flags import add_scene_flags, scene_plan  # noqa: E402
from ovruf.cli.common import add_perception_flag, add_team_flag, add_timestep_flag  # noqa: E402
from ovruf.errors import UserError, quote  # noqa: E402
from ovruf.util.terminal import add_progress_flag  # noqa: E402

DEFAULT_METHODS = "ruf,fruf,ovruf"


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "render",
        help="render trials side by side as an MP4 (one panel per method, top camera)",
        description="Run the methods' trials on one scene (or take them from --results DIR) and replay "
        "their logs offscreen with mujoco.Renderer: one panel per method, side by side, with the trail, "
        "the target, the R and r rings of the obstacle answered to, the time, the case and the outcome. "
        "Trials under a perception also show what their methods saw: each seen opponent as a "
        "translucent magenta disc with its seen velocity, the seen robot as a fainter one.",
    )
    add_scene_flags(p, "render")
    p.add_argument("--methods", nargs="+", default=None, metavar="METHOD",
                   help=f"methods, comma- or space-separated, one panel each (default {DEFAULT_METHODS}); "
                   "NAME:key=value,... sets parameters")
    p.add_argument("--results", default=None, metavar="DIR",
                   help="replay the stored trials of DIR/trials.jsonl for --seed instead of simulating")
    p.add_argument("--out", default="comparison.mp4", help="output MP4 (default comparison.mp4)")
    p.add_argument("--poster", default=None, metavar="PNG",
                   help="also write, as a PNG, the frame where the last trial has ended")
    p.add_argument("--duration", type=float, default=None,
                   help="video length in seconds (default: until the last trial ends, plus 1 s)")
    p.add_argument("--fps", type=float, default=30.0, help="frames per second (default 30)")
    p.add_argument("--panel", default="480x384",
                   help="panel size WIDTHxHEIGHT in pixels, multiples of 16 (default 480x384)")
    p.add_argument("--crf", type=int, default=23, help="H.264 quality, 0-51, lower is better (default 23)")
    p.add_argument("--robot", default=None, metavar="NAME|FILE",
                   help="the robot: a bundled name (see `ovruf robots`) or an MJCF file (default: the "
                   "robot the logs name, or default)")
    p.add_argument("--opponent-behavior", default=None, metavar="NAME",
                   help="what the opponents do in the trials run here: scripted (their paths; default, or "
                   "the scene file's), pursue, orca, or a plugin's (docs/protocol.md); with --results, the "
                   "stored trials' own")
    add_perception_flag(p, "; the video draws what they saw as ghosts. With --results, the stored "
                        "trials' own")
    add_team_flag(p, ". The video draws every robot with its trail; each panel follows the robot that "
                  "ran longest. With --results, the stored trials' own")
    p.add_argument("--no-ghosts", action="store_true",
                   help="draw the truth alone, without the ghosts of what the methods saw under a perception")
    p.add_argument("--left-wheel", default=None, help="the robot's left wheel joint name")
    p.add_argument("--right-wheel", default=None, help="the robot's right wheel joint name")
    add_timestep_flag(p, "; with --results, the stored trials' own")
    add_progress_flag(p)
    p.set_defaults(func=run)


def _perception(args):
    """The --perception given, checked before any trial runs (None: the plan's default)."""
    if args.perception is None:
        return None
    from ovruf.perception.registry import check_perception

    return check_perception(args.perception, "--perception")


def _check_numbers(args) -> tuple[int, int]:
    from ovruf.video.render import parse_panel

    panel = parse_panel(args.panel)
    if not (math.isfinite(args.fps) and 1 <= args.fps <= 240):
        raise UserError(f"--fps: must be within 1..240, got {args.fps}")
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise UserError(f"--duration: must be a positive number of seconds, got {args.duration}")
    if not 0 <= args.crf <= 51:
        raise UserError(f"--crf: must be within 0..51, got {args.crf}")
    from ovruf.engine.limits import MAX_SEED

    # as ovruf trials: records and logs keep a seed as an int64
    if args.seed is not None and not 0 <= args.seed < MAX_SEED:
        raise UserError(f"--seed: must be within 0 .. 2^63 - 1, got {quote(args.seed)}")
    return panel


def _methods(args):
    from ovruf.engine.plan import parse_methods, split_methods

    words = args.methods if args.methods else [DEFAULT_METHODS]
    methods = parse_methods(split_methods(words))
    labels = [m.label for m in methods]
    if len(set(labels)) != len(labels):
        raise UserError(f"--methods: a method is given twice in {', '.join(labels)}")
    if not methods:
        raise UserError("--methods: give at least one method")
    return methods


def _robot_kw(args):
    if args.robot is None and args.left_wheel is None and args.right_wheel is None:
        return None
    if args.robot is not None:
        from ovruf.sim.robot import resolve_robot

        resolve_robot(args.robot, "--robot")  # an unknown name fails before any trial runs
    return {"robot": args.robot, "left_wheel": args.left_wheel, "right_wheel": args.right_wheel}


def stored_logs(results: str | Path, seed: int, labels: list[str] | None) -> list[str]:
    """Log paths of DIR/trials.jsonl's records for `seed`, in the order of `labels` (default: file order).

    Read-only: a record cut short at the end of the file is skipped, never repaired here.
    """
    return [log for log, _ in _stored(results, seed, labels)]


def _stored(results: str | Path, seed: int, labels: list[str] | None) -> list[tuple[str, dict]]:
    """stored_logs' paths, each with its record."""
    from ovruf.engine.rundir import read_records
    from ovruf.trial.logfiles import log_file

    results = Path(results)
    jsonl = results / "trials.jsonl"
    if not jsonl.is_file():
        raise UserError(f"--results {results}: no trials.jsonl there")
    found: dict[str, tuple[str, dict]] = {}
    for rec in read_records(jsonl, repair=False):
        if rec["seed"] != seed:
            continue
        log = rec.get("log")
        if not log:
            raise UserError(f"{jsonl}: the record of {rec['method']} for seed {seed} has no log "
                            "(run `ovruf trials` with logs kept)")
        # a team's trial: the robot that ran longest, whose log holds every robot to the trial's end
        old = found.get(rec["method"])
        if old is None or rec.get("steps", 0) > old[1].get("steps", 0):
            found[rec["method"]] = (str(log_file(rec, results)), rec)
    if not found:
        raise UserError(f"{jsonl}: no trials with seed {seed}")
    if labels is None:
        return list(found.values())
    missing = [lb for lb in labels if lb not in found]
    if missing:
        raise UserError(f"{jsonl}: seed {seed} has no trial of {', '.join(missing)}; "
                        f"it has {', '.join(found)}")
    return [found[lb] for lb in labels]


def run(args) -> int:
    panel = _check_numbers(args)
    from ovruf.video import render

    progress = not args.no_progress
    out = Path(args.out)
    if out.suffix.lower() != ".mp4":
        raise UserError(f"--out {out}: the video is an MP4; give a name ending in .mp4")
    robot = _robot_kw(args)
    with tempfile.TemporaryDirectory(prefix="ovruf-render-") as tmp:
        if args.results is not None:
            given = [flag for flag, value in (
                ("--protocol", args.protocol), ("--scenario", args.scenario), ("--opponents", args.opponents),
                ("--opponent-motion", args.opponent_motion), ("--opponent-behavior", args.opponent_behavior),
                ("--timestep", args.timestep), ("--perception", args.perception), ("--team", args.team))
                if value not in (None, False)]
            if given:
                raise UserError(f"--results replays stored trials: {', '.join(given)} "
                                f"{'does' if len(given) == 1 else 'do'} not apply (--seed picks the trials)")
            labels = [m.label for m in _methods(args)] if args.methods else None
            stored = _stored(args.results, args.seed or 0, labels)
        else:
            stored = _simulate(args, robot, tmp, progress)
        logs = [_seen_by(render.TrialLog.load(log), record) for log, record in stored]
        world = render.world_for_logs(logs, **(robot or {}))
        info = render.render_comparison(logs, out, fps=args.fps, panel=panel, duration=args.duration,
                                        crf=args.crf, progress=progress, world=world, poster=args.poster,
                                        ghosts=not args.no_ghosts)
    w, h = info["size"]
    print(f"{out}: {info['frames']} frames, {w}x{h}, {args.fps:g} fps", file=sys.stderr)
    print(out)
    return 0


def _seen_by(log, record: dict):
    """The log, its meta naming the record's perception where the meta does not (the panel says it)."""
    seen = record.get("perception")
    if not seen or "perception" in log.meta:
        return log
    import dataclasses

    return dataclasses.replace(log, meta={**log.meta, "perception": seen})


def _simulate(args, robot, tmp: str, progress: bool) -> list[tuple[str, dict]]:
    from ovruf.engine.batch import run_trials
    from ovruf.util.terminal import progress_bar

    # the trials' plan as `ovruf trials` would make it for this one seed: the same scene, behaviour
    # and timestep checks and messages
    the_plan, _ = scene_plan(args, _methods(args), opponent_behavior=args.opponent_behavior,
                             timestep=args.timestep, perception=_perception(args), team=args.team,
                             **(robot or {}))
    specs = the_plan.specs("--opponents")
    with progress_bar(progress, total=len(specs), desc="trials", unit="trial", leave=False) as bar:
        try:
            records = run_trials(specs, robot=the_plan.world(), log_dir=Path(tmp) / "logs",
                                 progress=bar.update)
        except ValueError as exc:
            raise UserError(f"render: {exc}") from None
    return _longest(records)


def _longest(records) -> list[tuple[str, dict]]:
    """(log, record) per method in order: a team's trial by the robot that ran longest (its log's
    team_pose holds every robot to the trial's end); a one-robot trial's own."""
    best: dict = {}
    for r in records:
        if r["method"] not in best or r["steps"] > best[r["method"]]["steps"]:
            best[r["method"]] = r
    return [(r["log"], r) for r in best.values()]
