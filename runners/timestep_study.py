"""How coarse a physics step can the protocol take? Outcomes at each timestep against a 1 ms reference.

    python runners/timestep_study.py [--seeds 300] [--timesteps 0.001,0.002,0.0025,0.005]
        [--robots default,vss,burger] [--robot-file FILE ...] [--methods ruf,fruf,ovruf,apf,uvf,orca]
        [--json FILE] [--threads N]

For every robot and timestep, every method runs on the same protocol seeds (ovruf.run, so the
records are those of `ovruf trials --timestep`). Against the finest timestep (the reference) it
reports, per robot and timestep:

- agreement: the share of (method, seed) trials whose outcome equals the reference's;
- each method's successes, and the exact McNemar test of success against the reference (paired on
  the seeds); the smallest p over the methods, and how many are below 0.05;
- diverged: trials MuJoCo's divergence check ended (a robot the step is too coarse for);
- cpu ms per trial: process CPU time (every thread of the batch) over the trials.

Then it names the coarsest timestep that diverges on no robot and agrees with the reference within
0.2 percentage points of what 2 ms does on every robot: the rule the default timestep follows.
--robot-file adds an MJCF robot (MuJoCo's own car, say); a runner, not a test: it takes about
20 CPU-minutes at 300 seeds on the three bundled robots.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

import ovruf  # noqa: E402
from ovruf.protocol import DEFAULT_TIMESTEP  # noqa: E402
from ovruf.study.stats import mcnemar_exact  # noqa: E402

METHODS = ("ruf", "fruf", "ovruf", "apf", "uvf", "orca")
TIMESTEPS = (0.001, 0.002, 0.0025, 0.005)
TOLERANCE = 0.002  # agreement may fall this much (0.2 points) below 2 ms's for a coarser default


def study(robots: dict, timesteps, methods, seeds, threads=None, progress=True) -> list[dict]:
    """One row per (robot, timestep), the reference's included."""
    rows = []
    reference = min(timesteps)
    for name, robot in robots.items():
        runs = {}
        for ts in sorted(timesteps):
            start = time.process_time()
            results = ovruf.run(list(methods), seeds=seeds, robot=robot, timestep=ts, threads=threads,
                                progress=progress)
            cpu = time.process_time() - start
            runs[ts] = ({(r["method"], r["seed"]): r for r in results.records}, cpu)
            if progress:
                print(f"{name} {ts * 1000:g} ms: {len(results.records)} trials, {cpu:.1f} s CPU",
                      file=sys.stderr)
        ref = runs[reference][0]
        for ts in sorted(timesteps):
            by, cpu = runs[ts]
            same = sum(by[k]["outcome"] == ref[k]["outcome"] for k in ref)
            tests = {}
            for m in methods:
                a = [ref[(m, s)]["outcome"] == "success" for s in seeds]
                b = [by[(m, s)]["outcome"] == "success" for s in seeds]
                tests[m] = {"successes": sum(b), "reference_successes": sum(a), "p": mcnemar_exact(a, b)}
            rows.append({
                "robot": name, "timestep": ts, "trials": len(by), "agreement": same / len(ref),
                "diverged": sum(r["outcome"] == "diverged" for r in by.values()),
                "cpu_ms_per_trial": 1000 * cpu / len(by), "methods": tests,
                "min_p": min(t["p"] for t in tests.values()),
                "below_005": sum(t["p"] < 0.05 for t in tests.values()),
            })
    return rows


def recommend(rows: list[dict], baseline: float = DEFAULT_TIMESTEP) -> float | None:
    """The coarsest timestep with no divergence on any robot whose agreement is within TOLERANCE of
    the baseline's on every robot (None if the baseline itself was not studied)."""
    robots = {r["robot"] for r in rows}
    at = {(r["robot"], r["timestep"]): r for r in rows}
    if not all((name, baseline) in at for name in robots):
        return None
    good = [ts for ts in sorted({r["timestep"] for r in rows})
            if all((name, ts) in at and at[(name, ts)]["diverged"] == 0
                   and at[(name, ts)]["agreement"] >= at[(name, baseline)]["agreement"] - TOLERANCE
                   for name in robots)]
    return max(good) if good else None


def markdown(rows: list[dict], methods, seeds) -> str:
    ref = min(r["timestep"] for r in rows)
    head = " | ".join(methods)
    lines = [f"Outcomes against {ref * 1000:g} ms, {len(seeds)} protocol seeds x {len(methods)} methods "
             "(successes per method; McNemar against the reference)", "",
             f"| robot | timestep | agreement | {head} | min McNemar p | diverged | CPU ms / trial |",
             "|---|---|---|" + "---|" * len(methods) + "---|---|---|"]
    for r in rows:
        cells = " | ".join(str(r["methods"][m]["successes"]) for m in methods)
        p = "–" if r["timestep"] == ref else f"{r['min_p']:.2g}"
        lines.append(f"| {r['robot']} | {r['timestep'] * 1000:g} ms | {100 * r['agreement']:.2f} % | {cells} "
                     f"| {p} | {r['diverged']} | {r['cpu_ms_per_trial']:.1f} |")
    best = recommend(rows)
    lines += ["", "coarsest timestep within the rule (no divergence; agreement within 0.2 points of 2 ms's "
              f"on every robot): {'none' if best is None else f'{best * 1000:g} ms'}"]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=300, help="protocol seeds 0 .. N-1 (default 300)")
    ap.add_argument("--timesteps", default=",".join(f"{t:g}" for t in TIMESTEPS),
                    help="comma-separated timesteps in seconds; the finest is the reference "
                    "(default 0.001,0.002,0.0025,0.005)")
    ap.add_argument("--robots", default="default,vss,burger", help="bundled robots (default all three)")
    ap.add_argument("--robot-file", action="append", default=[], metavar="FILE",
                    help="also an MJCF robot file (repeatable)")
    ap.add_argument("--methods", default=",".join(METHODS), help="built-in methods (default all six)")
    ap.add_argument("--threads", type=int, default=None, help="threads of the batch (default: all)")
    ap.add_argument("--json", default=None, metavar="FILE", help="also write the rows as JSON")
    ap.add_argument("--no-progress", action="store_true", help="no progress bars or per-run lines")
    args = ap.parse_args(argv)
    try:
        timesteps = [float(t) for t in args.timesteps.split(",") if t.strip()]
    except ValueError:
        ap.error(f"--timesteps: expected numbers of seconds, got {args.timesteps!r}")
    if DEFAULT_TIMESTEP not in timesteps:
        timesteps.append(DEFAULT_TIMESTEP)  # the rule compares with it
    robots = {name: (None if name == "default" else name) for name in args.robots.split(",") if name}
    for f in args.robot_file:
        robots[Path(f).stem] = str(Path(f).resolve())
    methods = [m for m in args.methods.split(",") if m]
    seeds = range(args.seeds)
    try:
        rows = study(robots, timesteps, methods, seeds, args.threads, progress=not args.no_progress)
    except ovruf.UserError as exc:
        print(f"timestep_study: error: {exc}", file=sys.stderr)
        return 2
    print(markdown(rows, methods, seeds), end="")
    if args.json:
        Path(args.json).write_text(json.dumps({"seeds": args.seeds, "methods": methods, "rows": rows,
                                               "recommended": recommend(rows)}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
