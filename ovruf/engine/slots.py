"""The slot ring: N simulations of one `mujoco.batch.Batch`, each running one trial at a time.

Both the engine (ovruf.engine.batch, trials refilled as they end) and the Gymnasium envs
(ovruf.envs, one episode per sub-env) step a Task through the same per-slot machinery, written here
once:

- the Batch, its view, and the task made on that view;
- the log buffers, a ring over loop iterations at the control rate: iteration g writes row
  g % rows of every slot at once (plain row copies, no scatter), and a trial that started at
  iteration g0 reads its rows g0 .. g0 + n - 1 (n <= rows) when it ends;
- the SlotContext the task's hooks read (ovruf.trial.task);
- the physics step of the batch, watching the contact sensors at every substep;
- the contacts of a slot's start state, and the names of MuJoCo's warnings a slot raised.

What a loop does with these (which slots run, when a trial starts or ends) is its caller's.
"""

from __future__ import annotations

import mujoco
import mujoco.batch
import numpy as np

from ovruf.trial.task import SlotContext


class SlotRing:
    """One Batch of nsim slots, its task and its log ring.

    make_task(view) -> the Task the slots run (its log_channels and max_steps size the ring).
    threads: the Batch's (None: one per CPU). Attributes: batch, view, task, nsim; rows, the ring's
    length (max_steps + 1); log, name -> (rows, nsim, ...) buffer; ctx, the task's SlotContext
    (ctx.step, (nsim,) control steps of each slot's trial, is `step`); g, loop iterations so far;
    slot_g0 (nsim,), the iteration at which each slot's trial started.
    """

    def __init__(self, world, nsim: int, threads, make_task):
        self.world = world
        self.nsim = nsim
        self.batch, self.warning_number = self._simulations(world.model, nsim, threads)
        self.view = world.view(self.batch)
        self.task = task = make_task(self.view)
        self.rows = rows = int(task.max_steps) + 1
        self.log = {name: np.zeros((rows, nsim, *shape), dtype=dtype)
                    for name, (shape, dtype) in task.log_channels.items()}
        self.ctx = SlotContext(nsim, self.log, self.warning_number, team=world.team)
        self.team = world.team
        self.step = self.ctx.step
        self.g = 0
        self.slot_g0 = np.zeros(nsim, dtype=np.int64)

    @staticmethod
    def _simulations(model, nsim: int, threads):
        """The slots' simulations (what the view wraps) and their live (nsim, mjNWARNING) warning
        counters."""
        batch = mujoco.batch.Batch(model, nsim, nthread=0 if threads is None else int(threads))
        return batch, batch.warning[..., 1]

    def begin_iteration(self) -> None:
        """Point the context at this iteration's row of the ring (and the last one's)."""
        self.ctx.row = self.g % self.rows
        self.ctx.prev_row = (self.g - 1) % self.rows

    def physics(self, ids) -> dict[int, str]:
        """The physics steps of a control step for ids (sorted; None: every slot), watching for
        touches at every substep; the simulations that raised, with their messages (they kept their
        state; the others stepped)."""
        rows = slice(None) if ids is None else ids
        if self.team > 1:  # (m, N) per robot, and the teammates' contacts
            opponent, wall, team, failed = self.view.step_watching_team_contacts(self.task.substeps, ids)
            self.ctx.touched_team[rows] = team
        else:
            opponent, wall, failed = self.view.step_watching_contacts(self.task.substeps, ids)
        self.ctx.touched_opponent[rows] = opponent
        self.ctx.touched_wall[rows] = wall
        return failed

    def started(self, slots: np.ndarray) -> None:
        """Slots whose trials the task has just set up: their step count, their first ring row, and
        the contacts of their start state (a scene never starts touching, but a custom robot might)."""
        self.step[slots] = 0
        self.slot_g0[slots] = self.g
        if self.team > 1:
            opponent, wall, team = self.view.team_contacts()
            self.ctx.touched_opponent[slots], self.ctx.touched_wall[slots] = opponent[slots], wall[slots]
            self.ctx.touched_team[slots] = team[slots]
            return
        self.ctx.touched_opponent[slots] = self.view.robot_opponent_contact()[slots]
        self.ctx.touched_wall[slots] = self.view.robot_wall_contact()[slots]

    def warning_text(self, s: int) -> str | None:
        """The names of the MuJoCo warnings slot s raised in its trial, or None."""
        names = [mujoco.mjtWarning(i).name for i in np.flatnonzero(self.warning_number[s])]
        return ", ".join(names) if names else None

    def trial_rows(self, s: int) -> dict[str, np.ndarray]:
        """Copies of slot s's log rows, 0 .. step (the last is the state read last): the ring reuses
        them."""
        n = int(self.step[s]) + 1
        g0 = int(self.slot_g0[s]) % self.rows
        wrap = g0 + n - self.rows  # rows past the ring's end continue at its start

        def rows(a: np.ndarray) -> np.ndarray:
            # one or two strided slices, copied (the same values as a fancy index over the ring)
            if wrap <= 0:
                return a[g0:g0 + n, s].copy()
            return np.concatenate((a[g0:, s], a[:wrap, s]))

        return {name: rows(a) for name, a in self.log.items()}
