"""The protocol's constants, each defined once (docs/protocol.md): the field, the bodies, the clock,
the top speed and the opponents' home grid. The outcomes of a trial are ovruf.trial.outcomes' registry.

A leaf: it imports only ovruf.errors (a leaf too), so that every module (navigation, scenarios,
metrics, the engine, the run files) can read these without importing the others.
"""

import numbers

from ovruf.errors import UserError, quote

# The field, centred on the origin (m).
FIELD = ((-2.5, 2.5), (-2.0, 2.0))
ROBOT_RADIUS = 0.1  # m, for collisions and clearances in the metrics
OPPONENT_RADIUS = 0.1  # m
TIME_LIMIT = 20.0  # s of simulated time per trial
GOAL_TOLERANCE = 0.1  # m, |H - T| at which a trial succeeds
DANGER_RADIUS = 0.25  # m between centres: the danger zone of the time-in-danger metric
V_MAX = 0.7  # m/s, the paper's robot top speed
CONTROL_PERIOD = 0.01  # s: navigation and control run at 100 Hz whatever the physics timestep
DEFAULT_TIMESTEP = 0.002  # s, the physics timestep of models/field.xml (--timestep changes it)
# s. At 0.1 ms a 20 s trial is already 200,000 physics steps (20x the default's) and its log buffer
# 100 steps per control step; the step check's reference is 1 ms (stepcheck.REFERENCE). Below, a
# trial would take hours, or (1e-300) ask for more memory than exists.
MIN_TIMESTEP = 1e-4
CONTROL_SUBSTEPS = 5  # physics steps per control step at the default timestep
PROTOCOL_OPPONENTS = 3  # opponents of a protocol scene

# Opponent home positions (m): a grid on the field away from the centre, where the opponents sit in
# a freshly reset world; its size caps the number of opponents a world can hold.
_HOME_X = (-1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5)
_HOME_Y = (1.5, -1.5, 0.9, -0.9)
HOMES = tuple((x, y) for y in _HOME_Y for x in _HOME_X)

# Teams (docs/protocol.md, "Teams"): robot 0 and up to five teammates. A teammate's home, where it
# sits in a freshly reset world, is on the centre line, clear of robot 0 (at the origin) and of the
# opponents' grid; a trial places every robot at its start.
MAX_TEAM = 6
TEAM_HOMES = ((-0.5, 0.0), (0.5, 0.0), (-1.0, 0.0), (1.0, 0.0), (-1.5, 0.0))
TEAM_SEPARATION = 0.5  # m: a teammate's start or target is redrawn until this far from those before it


def control_substeps(timestep: float, where: str | None = None) -> int:
    """Physics steps per control step on `timestep` seconds; ValueError unless it divides the
    control period (10 ms) into a whole number of steps, its message led by `where` (the name of
    the value) when given."""
    lead = "" if where is None else f"{where}: "
    try:
        step = float(timestep)
    except (TypeError, ValueError):
        raise ValueError(f"{lead}expected a number of seconds, got {quote(timestep)}") from None
    if not 0 < step <= CONTROL_PERIOD:  # NaN fails here too
        raise ValueError(f"{lead}must be in (0, {CONTROL_PERIOD}] s, got {quote(timestep)}")
    if step < MIN_TIMESTEP:
        raise ValueError(f"{lead}must be at least {MIN_TIMESTEP:g} s, got {quote(timestep)}: at "
                         f"{MIN_TIMESTEP:g} s a 20 s trial is already {round(TIME_LIMIT / MIN_TIMESTEP):,} "
                         f"physics steps, {round(DEFAULT_TIMESTEP / MIN_TIMESTEP)}x the default step's")
    n = round(CONTROL_PERIOD / step)
    if abs(n * step - CONTROL_PERIOD) > 1e-12:
        raise ValueError(f"{lead}must divide the 10 ms control period into whole steps (0.001, 0.002, "
                         f"0.0025, 0.005, 0.01, ...), got {quote(timestep)}")
    return n


def check_team(team, where: str) -> int:
    """A team size, 1 to MAX_TEAM, or a UserError naming `where` (a flag, a file's key)."""
    if isinstance(team, bool) or not isinstance(team, numbers.Integral):
        raise UserError(f"{where}: expected a whole number of robots, 1 to {MAX_TEAM}, got {quote(team)}")
    if not 1 <= team <= MAX_TEAM:
        raise UserError(f"{where}: must be 1 to {MAX_TEAM} robots, got {team}")
    return int(team)


def check_timestep(timestep, where: str) -> float:
    """A physics timestep in seconds that divides the 10 ms control period, or a UserError."""
    if isinstance(timestep, bool) or not isinstance(timestep, int | float):
        raise UserError(f"{where}: expected a number of seconds, got {quote(timestep)}")
    try:
        control_substeps(timestep, where)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    return float(timestep)
