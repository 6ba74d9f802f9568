"""The shape of a perception stage, what its factory is told, and the check of a user's stage.

A stage serves one Batch of nsim slots, over the engine's rows (numpy over slots, no loop over trials):

    initialize_episode(slots, start, seeds)   # trials start: start (m, 1 + K, 3), the robot's and
                                              # the opponents' (x, y, heading) at rest; their seeds
    see(state) -> State                        # what the methods see of the true state's rows, once
                                              # per control step (state.k: each row's step)
    command_lost(state) -> (m,) bool | None    # the rows whose command does not reach the robot
    end_episode(slot)                          # the slot's trial ended
    record_fields(slot) -> dict                # the trial's own figures for its record (optional)

The seen State has the true state's shapes: H (m, 2), theta (m,), omega (m,), Vr (m, 2), T (m, 2),
O and Vo (m, K, 2), the same ids, dt and k.

A team's trial (ovruf.trial.team) hands its stage a SceneState per slot: the robot is robot 0 and
the K obstacles are the opponents, then robots 1 .. N-1, whose true headings it adds (O_theta). A
stage that measures them returns a SceneState too, with the headings it shows; one that returns a
plain State leaves the teammates' headings true.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ovruf.errors import UserError
from ovruf.navigation.obs import State
from ovruf.util.plugins import located


class SceneState(State):
    """A State with the obstacles' headings, O_theta (m, K) (rad): a team's trial gives the true ones
    of its robots (an opponent's is 0: not given to the methods), a stage the ones it shows."""

    __slots__ = ("O_theta",)

    def __init__(self, H, theta, omega, Vr, T, O, Vo, ids, dt, k=None, O_theta=None, teammate=None):
        State.__init__(self, H, theta, omega, Vr, T, O, Vo, ids, dt, k, teammate=teammate)
        self.O_theta = O_theta


@dataclass(frozen=True, eq=False)
class PerceptionSetup:
    """What a perception's factory is told about the Batch its stage serves.

    nsim: the Batch's slots; k: opponents per trial; dt: the control period (s); t_grid: the control
    times 0, dt, ..., the time limit (s).
    """

    nsim: int
    k: int
    dt: float
    t_grid: np.ndarray

    @property
    def max_steps(self) -> int:
        return len(self.t_grid) - 1


def checked_stage(perception, setup: PerceptionSetup):
    """A user's stage, whose mistakes are UserErrors naming the perception, its file and line."""
    info = perception.info
    try:
        stage = info.factory(perception.params, setup)
    except UserError:
        raise
    except Exception as exc:
        raise UserError(f"perception {perception.name}: {located(exc, info.source or None)}") from None
    if stage is None:
        return None
    return _Checked(stage, perception.name, info.source, setup.k)


class _Checked:
    def __init__(self, stage, name: str, source: str, k: int):
        self.stage, self.name, self.source, self.k = stage, name, source, k

    def _call(self, hook: str, *args, optional: bool = False):
        fn = getattr(self.stage, hook, None)
        if fn is None:
            if optional:
                return None
            raise UserError(f"perception {self.name}: its stage has no {hook}()")
        try:
            return fn(*args)
        except UserError:
            raise
        except Exception as exc:
            raise UserError(f"perception {self.name}: {hook}: {located(exc, self.source or None)}") from None

    def initialize_episode(self, slots, start, seeds) -> None:
        self._call("initialize_episode", slots, start, seeds)

    def see(self, state) -> State:
        seen = self._call("see", state)
        m = len(state.ids)
        shapes = {"H": (m, 2), "theta": (m,), "omega": (m,), "Vr": (m, 2), "T": (m, 2),
                  "O": (m, self.k, 2), "Vo": (m, self.k, 2)}
        if not isinstance(seen, State):
            raise UserError(f"perception {self.name}: see must return an ovruf State, "
                            f"got {type(seen).__name__}")
        arrays = {}
        for name, shape in shapes.items():
            try:
                a = np.asarray(getattr(seen, name), dtype=np.float64)
            except (TypeError, ValueError):
                a = None
            if a is None or a.shape != shape:
                raise UserError(f"perception {self.name}: see gave {name} of shape "
                                f"{None if a is None else a.shape}, expected {shape}")
            if not np.isfinite(a).all():
                raise UserError(f"perception {self.name}: see gave a non-finite {name}")
            arrays[name] = a
        a = arrays
        heads = getattr(seen, "O_theta", None)
        if heads is None or getattr(state, "O_theta", None) is None:
            return State(a["H"], a["theta"], a["omega"], a["Vr"], a["T"], a["O"], a["Vo"], state.ids,
                         state.dt, state.k)
        try:
            heads = np.asarray(heads, dtype=np.float64)
        except (TypeError, ValueError):
            heads = np.zeros(0)
        if heads.shape != (m, self.k) or not np.isfinite(heads).all():
            raise UserError(f"perception {self.name}: see gave O_theta of shape {heads.shape}, expected "
                            f"{(m, self.k)}, finite")
        return SceneState(a["H"], a["theta"], a["omega"], a["Vr"], a["T"], a["O"], a["Vo"], state.ids,
                          state.dt, state.k, O_theta=heads)

    def command_lost(self, state):
        lost = self._call("command_lost", state, optional=True)
        if lost is None:
            return None
        lost = np.asarray(lost)
        if lost.shape != (len(state.ids),) or lost.dtype != np.bool_:
            raise UserError(f"perception {self.name}: command_lost must give ({len(state.ids)},) bool, got "
                            f"{lost.dtype} of shape {lost.shape}")
        return lost

    def end_episode(self, slot: int) -> None:
        self._call("end_episode", slot, optional=True)

    def record_fields(self, slot: int) -> dict:
        fields = self._call("record_fields", slot, optional=True)
        return dict(fields or {})
