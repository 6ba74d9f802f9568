"""The gallery of report.html: short clips of the seeds where OV-RUF and another method end differently,
replayed from the run's trial logs by ovruf.video.render (the same panels as `ovruf render`), and the
page written with them (ovruf.report.html).

A clip is two panels side by side, OV-RUF's trial and the other method's on the same seed, played
faster than real time so that it lasts a few seconds, then holding the outcomes. `ovruf trials`,
`ovruf reproduce` and their Python twins all come here, so their pages cannot differ.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco's first import fixes the GL backend

import dataclasses  # noqa: E402
import tempfile  # noqa: E402
from collections.abc import Sequence  # noqa: E402
from pathlib import Path  # noqa: E402

from ovruf.errors import UserError  # noqa: E402
from ovruf.report.html import GALLERY, Clip, write_page  # noqa: E402
from ovruf.report.summary import write_report  # noqa: E402
from ovruf.scenes.draw import scene_caption  # noqa: E402
from ovruf.study.teams import by_trial  # noqa: E402
from ovruf.trial.logfiles import log_file  # noqa: E402
from ovruf.video.render import ComparisonRenderer, open_writer, world_for_logs  # noqa: E402
from ovruf.video.triallog import TrialLog  # noqa: E402

REFERENCE = "ovruf"  # the method every clip compares with, by label (else the first of its name)
PANEL = (320, 256)  # px per trial: multiples of 16 (H.264 macroblocks), two side by side
PLAY_FPS = 15.0
CLIP_SECONDS = 4.0  # a trial, however long, plays in about this long...
HOLD = 0.6  # ...then its last frame (the outcomes) holds this long, in trial time


def reference_label(records: Sequence[dict], order: Sequence[str] = ()) -> str | None:
    """The label every clip compares with: "ovruf" where it ran, else the first label of the
    method ovruf (a labelled or tuned OV-RUF), else None (no OV-RUF: no gallery)."""
    labels = list(dict.fromkeys([*order, *(r["method"] for r in records)]))
    present = {r["method"] for r in records}
    if REFERENCE in present:
        return REFERENCE
    named = {r["method"] for r in records if r.get("name") == REFERENCE}
    return next((label for label in labels if label in named), None)


def telling_pairs(records: Sequence[dict], limit: int, order: Sequence[str] = ()) -> list[tuple[dict, dict]]:
    """Up to `limit` (reference record, other record) pairs on one seed that ended differently.

    Picked greedily for variety: a seed or a method shown less often so far first, then a pair where
    exactly one of the two reached the target (success against failure tells more than collision
    against timeout), then the methods in the run's order and the seeds in order. So 4 clips of a
    2-seed run show both seeds, each against two methods."""
    ref = reference_label(records, order)
    if ref is None or limit <= 0:
        return []
    rank = {label: i for i, label in enumerate(dict.fromkeys([*order, *(r["method"] for r in records)]))}
    by_seed: dict[int, dict[str, dict]] = {}
    for r in by_trial(records):  # a team's trial by its team's outcome, its clip robot 0's log
        by_seed.setdefault(int(r["seed"]), {}).setdefault(r["method"], r)
    candidates = []
    for seed, trials in by_seed.items():
        mine = trials.get(ref)
        if mine is None:
            continue
        for label, other in trials.items():
            if label != ref and other["outcome"] != mine["outcome"]:
                candidates.append((seed, label, mine, other))
    chosen: list[tuple[dict, dict]] = []
    seeds: dict[int, int] = {}
    methods: dict[str, int] = {}
    while candidates and len(chosen) < limit:
        best = min(candidates, key=lambda c: (
            seeds.get(c[0], 0), methods.get(c[1], 0),
            (c[2]["outcome"] == "success") == (c[3]["outcome"] == "success"), rank[c[1]], c[0]))
        candidates.remove(best)
        seeds[best[0]] = seeds.get(best[0], 0) + 1
        methods[best[1]] = methods.get(best[1], 0) + 1
        chosen.append((best[2], best[3]))
    return chosen


def _seen_by(log: TrialLog, record: dict) -> TrialLog:
    """The log, its meta naming the record's perception where it does not (the panel then says what
    the method saw, as `ovruf render --results` does)."""
    seen = record.get("perception")
    if not seen or "perception" in log.meta:
        return log
    return dataclasses.replace(log, meta={**log.meta, "perception": seen})


def _ending(record: dict) -> str:
    outcome = record["outcome"]
    if outcome == "success" and record.get("time_to_goal") is not None:
        return f"success in {record['time_to_goal']:.2f} s"
    return f"{outcome} at {record.get('sim_time', 0.0):.2f} s" if record.get("sim_time") else outcome


def _encode_png(frame) -> bytes:
    import imageio.v3 as iio

    return iio.imwrite("<bytes>", frame, extension=".png")


def render_clip(logs: Sequence[TrialLog], world, panel=PANEL) -> tuple[bytes, bytes]:
    """(MP4, PNG poster) of the logs side by side: the trials played in about CLIP_SECONDS (never
    slower than real time) at PLAY_FPS, then HOLD s of trial time on their outcomes; the poster is
    the last frame."""
    t_end = max(lg.t_end for lg in logs)
    speed = max(1.0, (t_end + HOLD) / CLIP_SECONDS)
    with ComparisonRenderer(world, logs, panel=panel, fps=PLAY_FPS / speed) as cr, \
            tempfile.TemporaryDirectory(prefix="ovruf-gallery-") as tmp:
        n = cr.n_frames(hold=HOLD)
        path = Path(tmp) / "clip.mp4"
        writer = open_writer(path, PLAY_FPS)
        try:
            for k in range(n):
                frame = cr.render_frame(k)
                writer.append_data(frame)
        finally:
            writer.close()
        return path.read_bytes(), _encode_png(frame)


def gallery(records: Sequence[dict], out_dir: str | Path, limit: int = GALLERY,
            order: Sequence[str] = (), others: Sequence[tuple[str, Sequence[dict], Path]] = ()
            ) -> tuple[list[Clip], str | None]:
    """The clips of a run directory's telling seeds, and a note for the page where there are fewer
    than asked for (no logs kept, no OV-RUF, no seed that ended differently, a log missing, or no
    offscreen OpenGL on this machine).

    others: (words, records, directory) of related runs (reproduce's random motion, reactive
    opponents, perception), whose telling seeds fill the gallery after this run's, each clip named
    with its run's words."""
    if limit <= 0:
        return [], None
    if records and not any(r.get("log") for r in records):
        return [], "No trial logs were kept (--no-logs), so there are no clips to replay."
    ref = reference_label(records, order)
    if ref is None:
        return [], "OV-RUF did not run here: the gallery compares it with the other methods."
    pairs = [("", Path(out_dir), *pair) for pair in telling_pairs(records, limit, order)]
    for words, recs, where in others:
        if len(pairs) >= limit:
            break
        pairs += [(words, Path(where), *pair) for pair in telling_pairs(recs, limit - len(pairs), order)]
    if not pairs:
        return [], f"{ref} ended every seed as every other method did: no seed tells them apart."
    clips: list[Clip] = []
    skipped = []
    worlds: dict = {}
    for words, where, mine, other in pairs:
        which = f"seed {mine['seed']}{f', {words}' if words else ''}"
        paths = [log_file(r, where) for r in (mine, other)]
        if any(p is None or not p.is_file() for p in paths):
            skipped.append(f"{which} ({other['method']}: a log is missing)")
            continue
        try:
            logs = [_seen_by(TrialLog.load(str(p)), r) for p, r in zip(paths, (mine, other), strict=True)]
            key = (logs[0].meta.get("robot"), logs[0].opp_pos.shape[1])
            if key not in worlds:
                worlds[key] = world_for_logs(logs)
                # no multisampling: on a software GL (llvmpipe) its resolve doubles each frame's cost,
                # and at a clip's size the edges it smooths are a pixel or two
                worlds[key].model.vis.quality.offsamples = 0
            mp4, poster = render_clip(logs, worlds[key])
        except UserError as exc:
            skipped.append(f"{which} ({other['method']}: {exc})")
            continue
        except RuntimeError as exc:  # no offscreen OpenGL context: every clip would fail alike
            return clips, f"The clips could not be rendered on this machine: {exc}"
        scene = logs[0].scene or scene_caption(mine.get("scenario"), int(mine["seed"]))
        if "seed" not in scene:  # a fixed scene's name: the seed said as well
            scene += f", seed {mine['seed']}"
        if words and words.split()[0] not in scene:  # "random motion" says "random opponents"
            scene += f", {words}"
        title = f"{scene}: {mine['method']} vs {other['method']}"
        caption = f"{mine['method']}: {_ending(mine)}; {other['method']}: {_ending(other)}"
        alt = (f"Replay of {scene}: {mine['method']} on the left "
               f"({mine['outcome']}), {other['method']} on the right ({other['outcome']})")
        clips.append(Clip(title, caption, alt, mp4, poster))
    note = None
    if skipped:
        note = "Left out: " + "; ".join(skipped) + "."
    return clips, note


def write_run_page(records: Sequence[dict], out_dir: str | Path, gallery_clips: int | None = GALLERY,
                   order: Sequence[str] = (), links: Sequence[tuple[str, str]] = (),
                   others: Sequence[tuple[str, Sequence[dict], Path]] = ()) -> Path:
    """DIR/report.html, with a gallery of up to `gallery_clips` clips (0: a page that says the gallery
    was turned off; None: no gallery section, as for a sub-run whose clips are on its parent's page).
    links: the related runs' pages; others: their records, for the gallery (`gallery`'s)."""
    if gallery_clips is None:
        return write_page(out_dir, links=links)
    if gallery_clips == 0:
        return write_page(out_dir, [], "The gallery was turned off (--no-gallery).", links=links)
    clips, note = gallery(records, out_dir, gallery_clips, order, others)
    intro = (f"Seeds on which {reference_label(records, order)} and another method ended differently, "
             "replayed from the trial logs: OV-RUF on the left, the other method on the right; the trail "
             "is coloured by the method's case, the rings are R and r around the obstacle it answers to, "
             "the white arrow its heading.") if clips else ""
    return write_page(out_dir, clips, note, links=links, gallery_intro=intro)


def trials_report(title: str, gallery_clips: int = GALLERY, plot_seeds=None):
    """The report of `ovruf trials` and ovruf.run: report(records, out, order) -> (paths, rows) for
    engine.session.execute, summary.md and the plots (report.summary.write_report; plot_seeds: the
    seeds trajectories.png draws, checked, or None), then report.html with its gallery (paths["html"])."""

    def report(records, out, order):
        paths, rows = write_report(records, out, title=title, order=order, plot_seeds=plot_seeds)
        paths["html"] = write_run_page(records, out, gallery_clips, order)
        return paths, rows

    return report
