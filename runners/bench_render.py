"""How fast `ovruf render` makes composite frames, against the bare mujoco.Renderer.

    python runners/bench_render.py [--panel 480x384] [--methods ruf,fruf,ovruf] [--frames 90] [--repeats 3]

Prints, as JSON:
- bare_panel_fps: frames per second of a bare `mujoco.Renderer` at one panel's size on the same
  model and camera (`update_scene` + `render` into a reused buffer, state fixed);
- bare_composite_fps: that rate divided by the number of panels (the best any composite could do);
- composite_fps: composite frames per second of the render path, everything included (per panel:
  pose from the log, mj_forward, update_scene, overlay geoms, render, text; then the H.264 writer),
  over frames where every trial is still running, so that no panel is skipped as held;
- composite_fps_no_encode: the same without the writer;
- ratio (composite_fps / bare_composite_fps) and ratio_no_encode (the targets: docs/performance.md).

Bare and composite runs alternate, `--repeats` times each, and the best of each is kept: the machine
is shared, so the best run is the one least disturbed. It is a runner, never a test.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import argparse  # noqa: E402
import json  # noqa: E402
import resource  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from ovruf.engine.batch import TrialSpec, run_trials  # noqa: E402
from ovruf.navigation import parse_method  # noqa: E402
from ovruf.scenes.files import load_scenario  # noqa: E402
from ovruf.video.render import ComparisonRenderer, TrialLog, open_writer, parse_panel, world_for_logs  # noqa: E402


def _cpu() -> float:
    """CPU seconds of this process (every thread: llvmpipe renders on several) and its waited children
    (ffmpeg, once the writer is closed)."""
    me = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def bare_fps(world, panel: tuple[int, int], frames: int) -> tuple[float, float]:
    """One panel's rate of a bare Renderer, update_scene + render and nothing else: (wall, CPU) fps."""
    from ovruf.video.overlay import top_camera

    model = world.model
    w, h = panel
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), w)
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), h)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    camera = top_camera(model)
    buf = np.empty((h, w, 3), np.uint8)
    with mujoco.Renderer(model, height=h, width=w) as r:
        r.update_scene(data, camera=camera)
        r.render(out=buf)  # warm-up: first frame builds GL state
        t0, c0 = time.perf_counter(), _cpu()
        for _ in range(frames):
            r.update_scene(data, camera=camera)
            r.render(out=buf)
        return frames / (time.perf_counter() - t0), frames / (_cpu() - c0)


def composite_fps(world, logs, panel, frames: int, fps: float = 30.0,
                  encode: bool = True) -> tuple[float, float]:
    """Composite frames per second of the render path over frames 1..`frames`: (wall, CPU).

    With `encode`, the clock runs until the writer is closed, so ffmpeg's encoding is all counted.
    """
    with ComparisonRenderer(world, logs, panel=panel, fps=fps) as cr, tempfile.TemporaryDirectory() as tmp:
        writer = open_writer(Path(tmp) / "bench.mp4", fps) if encode else None
        cr.render_frame(0)  # warm-up, as for the bare rate
        t0, c0 = time.perf_counter(), _cpu()
        try:
            for k in range(1, frames + 1):
                frame = cr.render_frame(k)
                if writer is not None:
                    writer.append_data(frame)
        finally:
            if writer is not None:
                writer.close()
        return frames / (time.perf_counter() - t0), frames / (_cpu() - c0)


def measure(panel=(480, 384), methods=("ruf", "fruf", "ovruf"), scenario="crossing", frames: int = 90,
            repeats: int = 3, fps: float = 30.0) -> dict:
    """Both rates, the best of `repeats` alternating runs each, and their ratios."""
    with tempfile.TemporaryDirectory() as tmp:
        sc = load_scenario(scenario)
        records = run_trials([TrialSpec(parse_method(m), 0, sc) for m in methods], log_dir=tmp)
        logs = [TrialLog.load(r["log"]) for r in records]
    world = world_for_logs(logs)
    # Only frames where every trial still runs: a held panel costs nothing and would flatter us.
    frames = int(min(frames, np.floor(min(lg.t_end for lg in logs) * fps) - 1))
    if frames < 10:
        raise SystemExit("bench_render: the trials end too soon for a measurement")
    n = len(logs)
    runs = {"bare": [], "composite": [], "no_encode": []}
    for _ in range(repeats):
        runs["bare"].append(bare_fps(world, panel, frames * n))
        runs["composite"].append(composite_fps(world, logs, panel, frames, fps, encode=True))
        runs["no_encode"].append(composite_fps(world, logs, panel, frames, fps, encode=False))
    best = {k: (max(w for w, _ in v), max(c for _, c in v)) for k, v in runs.items()}
    bare_wall, bare_cpu = best["bare"]
    out = {
        "panel": f"{panel[0]}x{panel[1]}",
        "panels": n,
        "frames": frames,
        "bare_panel_fps": round(bare_wall, 2),
        "bare_composite_fps": round(bare_wall / n, 2),
        "composite_fps": round(best["composite"][0], 2),
        "composite_fps_no_encode": round(best["no_encode"][0], 2),
        "ratio": round(best["composite"][0] / (bare_wall / n), 3),
        "ratio_no_encode": round(best["no_encode"][0] / (bare_wall / n), 3),
        # Per CPU second instead of per wall second: steadier when other jobs share the cores.
        "ratio_cpu": round(best["composite"][1] / (bare_cpu / n), 3),
        "ratio_cpu_no_encode": round(best["no_encode"][1] / (bare_cpu / n), 3),
        "runs_wall_fps": {k: [round(w, 2) for w, _ in v] for k, v in runs.items()},
        "MUJOCO_GL": os.environ.get("MUJOCO_GL"),
        "cpus": os.cpu_count(),
        "load_average": [round(x, 2) for x in os.getloadavg()],
    }
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--panel", default="480x384", help="panel size WIDTHxHEIGHT (default 480x384)")
    p.add_argument("--methods", default="ruf,fruf,ovruf", help="one panel per method (default: the three)")
    p.add_argument("--scenario", default="crossing", help="scene of the trials (default crossing)")
    p.add_argument("--frames", type=int, default=90, help="composite frames per run (default 90)")
    p.add_argument("--repeats", type=int, default=3, help="alternating runs of each kind (default 3)")
    a = p.parse_args(argv)
    result = measure(parse_panel(a.panel), [m for m in a.methods.split(",") if m], a.scenario, a.frames,
                     a.repeats)
    json.dump(result, sys.stdout, indent=2)
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
