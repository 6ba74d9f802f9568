"""The built-in perception: an overhead camera's frames, late, noisy and incomplete (docs/protocol.md,
"Perception"), batched over a Batch's slots.

Frame f is taken at f / rate (the first at t = 0) and holds, for the robot and each opponent, the
true position plus N(0, position_noise^2) per coordinate, and the robot's true heading plus
N(0, heading_noise^2); each object is missing from it with probability `missing`. The true state of
a frame between two control steps is theirs interpolated linearly (the state is only read at the
control steps). A frame arrives `delay` after it was taken; at a control step the methods see the
latest frame that has arrived, an object missing from it where it was last seen (before any frame,
the start state at rest), and velocities from the estimator over the frames that have arrived. The
robot's yaw rate is the true one (the robot's gyro), as is the target.

Every draw comes from PCG64([seed, 2]), at the trial's start, in one fixed order: the normals of
every frame (frame by frame, object by object, x, y, heading), then the uniform numbers of the
misses (frame by frame, object by object), then those of the commands (control step by step). So a
seed's noise is the same for every method and every parameter value (a larger sigma scales the same
normals, a larger `missing` misses a superset).
"""

from __future__ import annotations

import numpy as np

from ovruf.navigation.obs import State
from ovruf.perception import kernels
from ovruf.perception.estimators import make_estimator
from ovruf.perception.stage import SceneState
from ovruf.util import jit
from ovruf.util.angles import wrap

_EPS = 1e-9  # frame and arrival times are compared with the control clock's rounded products


def frame_counts(t_grid: np.ndarray, rate: float, delay: float) -> tuple[np.ndarray, np.ndarray]:
    """(taken, arrived) (steps + 1,): the frames taken, and those arrived, by each control step."""
    taken = np.floor(t_grid * rate + _EPS).astype(np.int64) + 1
    arrived = np.maximum(np.floor((t_grid - delay) * rate + _EPS).astype(np.int64) + 1, 0)
    return taken, arrived


def _new_frames(counts: np.ndarray, slots: np.ndarray, k: np.ndarray):
    """The frames each slot's count (taken or arrived, by control step) gained at its step k, one at
    a time for all slots at once: (rows, their slots, their frame indices) per round."""
    first = np.where(k > 0, counts[np.maximum(k - 1, 0)], 0)
    last = counts[k]
    for j in range(int((last - first).max(initial=0))):
        f = first + j
        rows = np.flatnonzero(f < last)
        if not len(rows):
            break
        yield rows, slots[rows], f[rows]


class Camera:
    """The camera of PerceptionParams over nsim slots."""

    name = "camera"

    def __init__(self, params, setup):
        self.params = p = params
        self.nsim, self.K, self.dt = setup.nsim, setup.k, setup.dt
        self.n_obj = n_obj = setup.k + 1  # the robot first, then the opponents
        self.max_steps = setup.max_steps
        self.taken, self.arrived = frame_counts(setup.t_grid, p.rate, p.delay)
        self.n_frames = int(self.taken[-1])
        # a ring of frames, long enough for every frame from the last one shown at the previous step
        # to the last one taken at this step (more than one frame a control step arrives above 100 Hz)
        since = np.concatenate(([0], self.arrived[:-1]))
        self.R = R = int(np.max(self.taken - since)) + 2
        nsim = self.nsim
        self.noise = np.zeros((nsim, self.n_frames, n_obj, 3))
        self.missed = np.zeros((nsim, self.n_frames, n_obj), dtype=bool)
        self.lost = np.zeros((nsim, self.max_steps + 1), dtype=bool)
        self.meas = np.zeros((nsim, R, n_obj, 3))  # what frame f measured, at f % R
        self.held = np.zeros((nsim, R, n_obj, 3))  # where frame f shows each object (the last seen)
        self.start_pose = np.zeros((nsim, n_obj, 3))
        self.prev_true = np.zeros((nsim, n_obj, 3))
        self.sigma = np.array([p.position_noise, p.position_noise, p.heading_noise])
        self.estimator = make_estimator(p, nsim, n_obj)
        self.n_arrived = np.zeros(nsim, dtype=np.int64)
        self.n_missed = np.zeros(nsim, dtype=np.int64)
        self.n_lost = np.zeros(nsim, dtype=np.int64)
        self.seen_at = np.full(nsim, -1, dtype=np.int64)  # the control step each slot was last seen at

    def initialize_episode(self, slots, start, seeds) -> None:
        p = self.params
        for slot, seed in zip(np.asarray(slots).tolist(), np.asarray(seeds).tolist(), strict=True):
            rng = np.random.Generator(np.random.PCG64([int(seed), 2]))
            z = rng.standard_normal((self.n_frames, self.n_obj, 3))
            u = rng.random((self.n_frames, self.n_obj))
            c = rng.random(self.max_steps + 1)
            self.noise[slot] = z * self.sigma
            self.missed[slot] = u < p.missing
            self.lost[slot] = c < p.command_loss
        self.start_pose[slots] = start
        self.prev_true[slots] = start
        self.estimator.start(slots, start[..., :2])
        self.n_arrived[slots] = 0
        self.n_missed[slots] = 0
        self.n_lost[slots] = 0
        self.seen_at[slots] = -1

    def see(self, s) -> State:
        slots, k = np.asarray(s.ids), np.minimum(np.asarray(s.k), self.max_steps)
        # a slot seen again at the step it was seen at (the Gymnasium env observes every slot when
        # some restart) takes and gives the estimator no frame twice
        fresh = self.seen_at[slots] != k
        if jit.ENABLED and kernels.serves(self, Camera):  # the same arrays and State, compiled
            if fresh.all():
                self.seen_at[slots] = k
                return kernels.camera_see(self, s)
            rows = np.flatnonzero(fresh)
            if len(rows):
                heads = getattr(s, "O_theta", None)
                part = SceneState(s.H[rows], s.theta[rows], s.omega[rows], s.Vr[rows], s.T[rows], s.O[rows],
                                  s.Vo[rows], slots[rows], s.dt, np.asarray(s.k)[rows],
                                  O_theta=None if heads is None else heads[rows])
                kernels.camera_see(self, part)
            self.seen_at[slots] = k
            return self._seen(s, slots, k)
        true = np.empty((len(slots), self.n_obj, 3))
        true[:, 0, :2] = s.H
        true[:, 0, 2] = s.theta
        true[:, 1:, :2] = s.O
        heads = getattr(s, "O_theta", None)
        true[:, 1:, 2] = 0.0 if heads is None else heads  # an opponent's is not given to the methods
        if not fresh.all():
            rows = np.flatnonzero(fresh)
            slots_new, k_new, true = slots[rows], k[rows], true[rows]
        else:
            slots_new, k_new = slots, k
        self._take(slots_new, k_new, true)
        self.prev_true[slots_new] = true
        self._arrive(slots_new, k_new)
        self.seen_at[slots] = k
        return self._seen(s, slots, k)

    def _take(self, slots, k, true) -> None:
        """The frames taken since the last control step: the truth interpolated, plus the noise."""
        for rows, sl, fr in _new_frames(self.taken, slots, k):
            # the frame's weight on this step's state (1 at a frame taken at this step's time)
            w = np.where(k[rows] > 0, (fr / self.params.rate - (k[rows] - 1) * self.dt) / self.dt, 1.0)
            w = np.clip(w, 0.0, 1.0)[:, None]
            cur, prev = true[rows], self.prev_true[sl]
            truth = (1.0 - w[..., None]) * prev + w[..., None] * cur
            truth[..., 2] = cur[..., 2] - (1.0 - w) * wrap(cur[..., 2] - prev[..., 2])
            meas = truth + self.noise[sl, fr]
            meas[..., 2] = wrap(meas[..., 2])
            before = np.where((fr > 0)[:, None, None], self.held[sl, (fr - 1) % self.R], self.start_pose[sl])
            missed = self.missed[sl, fr]
            self.meas[sl, fr % self.R] = meas
            self.held[sl, fr % self.R] = np.where(missed[..., None], before, meas)

    def _arrive(self, slots, k) -> None:
        """The frames arrived since the last control step, into the estimator."""
        for _, sl, fr in _new_frames(self.arrived, slots, k):
            seen = ~self.missed[sl, fr]
            self.estimator.frame(sl, fr, self.meas[sl, fr % self.R][..., :2], seen)
            self.n_arrived[sl] += 1
            self.n_missed[sl] += (~seen).sum(axis=1)

    def _seen(self, s, slots, k) -> State:
        last = self.arrived[k]
        shown = np.where((last > 0)[:, None, None], self.held[slots, (last - 1) % self.R],
                         self.start_pose[slots])
        V = self.estimator.velocity(slots)
        if getattr(s, "O_theta", None) is not None:
            return SceneState(shown[:, 0, :2], shown[:, 0, 2], s.omega, V[:, 0], s.T, shown[:, 1:, :2],
                              V[:, 1:], s.ids, s.dt, s.k, O_theta=shown[:, 1:, 2])
        return State(shown[:, 0, :2], shown[:, 0, 2], s.omega, V[:, 0], s.T, shown[:, 1:, :2], V[:, 1:],
                     s.ids, s.dt, s.k)

    def command_lost(self, s) -> np.ndarray:
        slots, k = np.asarray(s.ids), np.minimum(np.asarray(s.k), self.max_steps)
        lost = self.lost[slots, k]
        self.n_lost[slots] += lost
        return lost

    def end_episode(self, slot: int) -> None:
        pass

    def record_fields(self, slot: int) -> dict:
        """The frames that arrived in the trial, the detections they missed, the commands lost."""
        return {"frames": int(self.n_arrived[slot]), "missed_detections": int(self.n_missed[slot]),
                "lost_commands": int(self.n_lost[slot])}
