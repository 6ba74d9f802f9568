"""Is a robot safe at a physics timestep? The same protocol trials at that step and at 1 ms.

An open-loop drive is no test: full torque makes the wheels slip, and the path then depends on the
step at any step (the default robot's strays 13 cm between 2 ms and 1 ms in 2 s). What matters is
the closed loop of the protocol, so the check runs it: METHOD on the first SEEDS protocol seeds at
the step and at the 1 ms reference. The step is fine for the robot when no trial diverges (a MuJoCo
warning or a non-finite state) and the outcomes agree on all but at most MAX_DISAGREE seeds
(runners/timestep_study.py does the same on 300 seeds and every method). `ovruf check-robot` prints
the verdict.
"""

from __future__ import annotations

from dataclasses import dataclass

from ovruf.engine.plan import as_methods, plan
from ovruf.engine.session import execute
from ovruf.protocol import DEFAULT_TIMESTEP

REFERENCE = 0.001  # s
METHOD = "uvf"  # the built-in that reaches the target most often: the most trials run to their end
SEEDS = 20
MAX_DISAGREE = 1  # of SEEDS; on 300 seeds the default step agrees with 1 ms on 99.7 % of the trials
FINER = (0.005, 0.0025, 0.002, 0.001, 0.0005)  # the steps a message suggests, coarsest first


@dataclass(frozen=True)
class StepCheck:
    timestep: float
    reference: float
    seeds: int
    diverged: int  # trials at the step that diverged
    warning: str | None  # the first diverged trial's MuJoCo warning
    disagree: int  # seeds whose outcome differs from the reference's

    @property
    def ok(self) -> bool:
        return self.diverged == 0 and self.disagree <= MAX_DISAGREE

    @property
    def finer(self) -> float:
        """The next step to try: the coarsest usual one below this one."""
        return finer_step(self.timestep) or self.reference

    def line(self) -> str:
        ms = f"{self.timestep * 1000:g} ms"
        what = f"{self.seeds} protocol trials of {METHOD} at {ms} and at {self.reference * 1000:g} ms"
        if self.diverged:
            return (f"step check: {what}: {self.diverged} diverged at {ms} ({self.warning}); this robot "
                    f"needs a finer step: try --timestep {self.finer:g}")
        verdict = "fine" if self.ok else f"too coarse for this robot; try --timestep {self.finer:g}"
        return (f"step check: {what}: no divergence, {self.seeds - self.disagree}/{self.seeds} outcomes "
                f"the same: {verdict}")


def finer_step(timestep: float) -> float | None:
    """The step to suggest to a robot that `timestep` is too coarse for: the coarsest of FINER below
    it (None below them all)."""
    return next((t for t in FINER if t < timestep), None)


def step_check(robot=None, timestep: float = DEFAULT_TIMESTEP, reference: float = REFERENCE,
               seeds: int = SEEDS, threads: int | None = None, **robot_kw) -> StepCheck:
    """Run the check on `robot` (a bundled name, an MJCF file, or None for the default robot);
    robot_kw: left_wheel, right_wheel, body, as ovruf.run takes them."""
    at = {ts: {r["seed"]: r for r in _records(robot, ts, seeds, threads, robot_kw)}
          for ts in dict.fromkeys((reference, timestep))}
    mine, ref = at[timestep], at[reference]
    diverged = [r for r in mine.values() if r["outcome"] == "diverged"]
    disagree = sum(mine[s]["outcome"] != ref[s]["outcome"] for s in mine)
    return StepCheck(float(timestep), float(reference), seeds, len(diverged),
                     diverged[0]["warning"] if diverged else None, disagree)


def _records(robot, timestep: float, seeds: int, threads: int | None, robot_kw: dict) -> list[dict]:
    """The records of METHOD's protocol trials on the first `seeds` seeds at `timestep`, written nowhere."""
    the_plan = plan(as_methods([METHOD]), range(seeds), robot=robot, timestep=timestep, **robot_kw)
    results, _, _ = execute(the_plan, None, threads=threads)
    return results.records
