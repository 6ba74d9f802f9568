"""What an env sees under a perception (ovruf.perception): its stage, asked once per state of a slot,
and the state the observation and the info are built from.

The engine asks a stage about each running trial once per control step. The env reads every slot at
every observation, those that did not step too: an ended episode standing still (autoreset
disabled), the others of a masked reset. A stage that saw such a state again would take its frames
and update its filters twice, so `OncePerState` asks it only about the slots whose state is new and
holds what the others saw. It asks whether a command is lost once per state as well, and the env
asks it about the state an episode ends on, whose command the engine gives (never applied) and
whose loss the record counts: the stage meets the calls of `ovruf trials`, row for row.

A team env's stage (ovruf.trial.team) meets a SceneState per slot, only the active slots' rows and
the obstacles' headings (O_theta) with them: OncePerState cuts such a state by its rows' positions
and holds the headings a stage shows, so that a slot seen again gets them back too.
"""

from __future__ import annotations

import numpy as np

from ovruf.navigation.obs import State
from ovruf.perception.stage import SceneState
from ovruf.sim.world import forward_speed

_FIELDS = ("H", "theta", "omega", "Vr", "T", "O", "Vo")
HEADINGS = "O_theta"  # a SceneState's obstacles' headings, held where a stage shows them


def state_rows(state, rows: np.ndarray):
    """The state of some of its rows (positions), as the stage meets them. A single env's TrialState
    holds every slot, its positions its ids (TrialState.take); a team's SceneState only the active
    slots', cut here by position, its headings with them."""
    if hasattr(state, "take"):
        return state.take(state.ids[rows])
    heads = getattr(state, HEADINGS, None)
    mates = state.teammate
    return SceneState(*(getattr(state, name)[rows] for name in _FIELDS), state.ids[rows], state.dt,
                      np.asarray(state.k)[rows], O_theta=None if heads is None else heads[rows],
                      teammate=None if mates is None else mates[rows])


class OncePerState:
    """A perception stage over nsim slots, asked about each slot's state once (see, command_lost)."""

    def __init__(self, stage, nsim: int):
        self.stage = stage
        self.name = getattr(stage, "name", "perception")
        self.seen_at = np.full(nsim, -1, dtype=np.int64)  # each slot's step the stage has seen
        self.commanded_at = np.full(nsim, -1, dtype=np.int64)  # and has drawn a command's loss for
        self.held: dict[str, np.ndarray] = {}  # what each slot saw last, by State field

    def initialize_episode(self, slots, start, seeds) -> None:
        self.stage.initialize_episode(slots, start, seeds)
        self.seen_at[slots] = -1
        self.commanded_at[slots] = -1

    def see(self, state) -> State:
        ids, k = state.ids, state.k
        new = k != self.seen_at[ids]
        if new.all():
            seen = self.stage.see(state)
            self._hold(ids, seen)
        else:
            rows = np.flatnonzero(new)
            if len(rows):
                self._hold(ids[rows], self.stage.see(state_rows(state, rows)))
            held = self.held
            seen = State(*(held[name][ids].copy() for name in _FIELDS), ids, state.dt, state.k)
            if HEADINGS in held and getattr(state, HEADINGS, None) is not None:
                seen = SceneState(seen.H, seen.theta, seen.omega, seen.Vr, seen.T, seen.O, seen.Vo, ids,
                                  state.dt, state.k, O_theta=held[HEADINGS][ids].copy())
        self.seen_at[ids] = k
        return seen

    def _hold(self, ids, seen) -> None:
        names = _FIELDS if getattr(seen, HEADINGS, None) is None else (*_FIELDS, HEADINGS)
        for name in names:
            value = getattr(seen, name)
            if name not in self.held:
                n = len(self.seen_at)
                self.held[name] = np.zeros((n, *np.shape(value)[1:]), dtype=np.float64)
            self.held[name][ids] = value

    def command_lost(self, state):
        lost_of = getattr(self.stage, "command_lost", None)
        if lost_of is None:
            return None
        ids, k = state.ids, state.k
        new = k != self.commanded_at[ids]
        if new.all():
            lost = lost_of(state)
        else:
            lost = np.zeros(len(ids), dtype=bool)
            rows = np.flatnonzero(new)
            if len(rows):
                got = lost_of(state_rows(state, rows))
                if got is not None:
                    lost[rows] = got
        self.commanded_at[ids[new]] = k[new]
        return lost

    def end_episode(self, slot: int) -> None:
        end = getattr(self.stage, "end_episode", None)
        if end is not None:
            end(slot)

    def record_fields(self, slot: int) -> dict:
        fields = getattr(self.stage, "record_fields", None)
        return fields(slot) if fields is not None else {}


class Seen:
    """m rows as their methods see them (a TrialState's `seen`, a team's robots' rows of the camera's
    frame): the observation's source, with the forward speed as they see it, the estimator's velocity
    along the camera's heading."""

    __slots__ = ("H", "theta", "omega", "v", "Vr", "T", "O", "Vo", "m")

    def __init__(self, seen, m: int):
        self.H, self.theta, self.omega, self.Vr = seen.H, seen.theta, seen.omega, seen.Vr
        self.T, self.O, self.Vo, self.m = seen.T, seen.O, seen.Vo, m
        self.v = forward_speed(seen.Vr, seen.theta)


def observed(state):
    """What an observation is built from: the state itself, or what its methods see of it."""
    return state if state.seen is None else Seen(state.seen, state.m)


def pose_info(state, rows) -> dict:
    """An info's "seen" or "truth" entry: these rows (an int, or an index array) of a State, the
    robot's pose [x, y, heading] and velocity and the opponents' positions and velocities, in the
    world frame (robot_pose, opp_pos and opp_vel named as the log's channels)."""
    pose = np.concatenate([state.H[rows], np.asarray(state.theta[rows])[..., None]], axis=-1)
    return {"robot_pose": pose, "robot_vel": state.Vr[rows].copy(), "opp_pos": state.O[rows].copy(),
            "opp_vel": state.Vo[rows].copy()}
