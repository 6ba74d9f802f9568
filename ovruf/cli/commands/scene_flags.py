"""The scene flags of `trials`, `render` and `field`, defined once so that the three cannot drift.

    --protocol             the seeded protocol scene of each seed (docs/protocol.md)
    --scenario NAME|FILE   one fixed scene instead: a named one or a scene file
    --seed S               the protocol scene's seed (trials: the first of its seeds)
    --opponents K          opponents in each protocol scene
    --opponent-motion M    how the protocol draws their paths: aimed or random

`trials` runs the protocol unless --scenario is given; `render` and `field` show the crossing scene
unless --protocol or --scenario is given. A flag that does not apply to the scene chosen is refused
with one line naming it, never ignored: a fixed scene has its own opponents and paths, and with
scripted opponents nothing in it depends on a seed.
"""

from __future__ import annotations

from ovruf.engine.plan import DEFAULT_MOTION, DEFAULT_OPPONENTS, Plan, plan
from ovruf.errors import UserError
from ovruf.scenes.draw import MOTIONS
from ovruf.scenes.named import NAMED_SCENARIOS

DEFAULT_SCENE = "crossing"  # render's and field's: the paper's Fig. 7
FLAGS = {"scenario": "--scenario", "opponents": "--opponents", "opponent_motion": "--opponent-motion",
         "opponent_behavior": "--opponent-behavior", "timestep": "--timestep", "seeds": "--seed",
         "robot": "--robot", "left_wheel": "--left-wheel", "right_wheel": "--right-wheel", "body": "--body",
         "perception": "--perception"}


def add_scene_flags(p, command: str) -> None:
    """Add the scene flags to `command`'s parser: "trials" (the protocol by default, --seed the first
    of many), "render" or "field" (the crossing scene by default, one seed)."""
    many = command == "trials"
    names = ", ".join(NAMED_SCENARIOS)
    if many:
        protocol = "the seeded protocol scenes, one per seed (docs/protocol.md); the default here"
        scenario = f"one fixed scene instead of the protocol: {names}, or a scene JSON file"
        seed = ("first seed (default 0): the trials run seeds S .. S+N-1. With --scenario only for "
                "opponents that react (--opponent-behavior), whose draws come from it")
    else:
        protocol = "show the protocol scene of --seed (docs/protocol.md) instead of the crossing scene"
        scenario = f"show this fixed scene: {names}, or a scene JSON file (default {DEFAULT_SCENE})"
        seed = "with --protocol: the protocol scene's seed (default 0)"
        if command == "render":
            seed += ("; with --scenario, only for opponents that react (--opponent-behavior), whose "
                     "draws come from it; with --results: the stored trials of this seed")
    p.add_argument("--protocol", action="store_true", help=protocol)
    p.add_argument("--scenario", default=None, metavar="NAME|FILE.json", help=scenario)
    p.add_argument("--seed", type=int, default=None, metavar="S", help=seed)
    p.add_argument("--opponents", type=int, default=None, metavar="K",
                   help=f"opponents in each protocol scene (default {DEFAULT_OPPONENTS}); a fixed scene "
                   "has its own, and only that count is taken with --scenario")
    p.add_argument("--opponent-motion", default=None, choices=MOTIONS,
                   help="how protocol opponents pick each segment's heading: aimed at the start-target "
                   "line (default) or at random (docs/protocol.md); a seed keeps its start, target and "
                   "opponent starts. Protocol scenes only")


def check_scene_flags(args, fixed_default: str | None) -> str | None:
    """The fixed scene the flags name (--scenario, else `fixed_default` unless --protocol), or None
    for the protocol; a UserError for a flag that cannot apply to it, before any scene is loaded."""
    protocol, scenario = getattr(args, "protocol", False), getattr(args, "scenario", None)
    if protocol and scenario is not None:
        raise UserError("--protocol and --scenario: give one of them")
    fixed = None if protocol else scenario if scenario is not None else fixed_default
    if fixed is not None and getattr(args, "opponent_motion", None) is not None:
        cure = "give one or the other" if scenario is not None else "add --protocol for protocol scenes"
        raise UserError(f"--opponent-motion: a fixed scenario ({fixed}) moves its opponents along its own "
                        f"paths; {cure}")
    return fixed


def check_fixed_seed(the_plan: Plan, seed_from: str | None, fixed_by: str) -> None:
    """A seed given (`seed_from`: its flag or file key, None if not given) for a fixed scene whose
    opponents are scripted and whose methods see the exact state: nothing of the trial depends on it,
    so it is refused, not ignored (a perception draws its noise from the seed)."""
    if seed_from is None or the_plan.scenario is None or the_plan.opponent_behavior != "scripted" \
            or not the_plan.perception.exact:
        return
    cure = "add --protocol for the protocol scene of a seed" if fixed_by == "the default" else "leave it out"
    raise UserError(f"{seed_from}: the fixed scenario {the_plan.scenario.name!r} ({fixed_by}) is the same "
                    f"for every seed, and its scripted opponents draw nothing from one; {cure}")


def scene_plan(args, methods=(), fixed_default: str = DEFAULT_SCENE, **world) -> tuple[Plan, int]:
    """`render`'s and `field`'s one scene: the checked ovruf.api Plan of `methods` on the seed the
    flags name (the plan's scenario is None for the protocol), and that seed. `world`: plan()'s
    other keywords (robot, opponent_behavior, timestep, ...), None where not given."""
    fixed = check_scene_flags(args, fixed_default)
    seed = getattr(args, "seed", None)
    if seed is not None and seed < 0:
        raise UserError(f"--seed: must be >= 0, got {seed}")
    opponents = getattr(args, "opponents", None)
    if fixed is not None and args.scenario is None and opponents is not None:
        from ovruf.scenes.files import load_scenario

        own = load_scenario(fixed).n_opponents
        raise UserError(f"--opponents: the default scene, {fixed}, has its own opponents ({own}); add "
                        f"--protocol for a protocol scene with {opponents}")
    the_plan = plan(list(methods), [0 if seed is None else seed], scenario=fixed, opponents=opponents,
                    opponent_motion=getattr(args, "opponent_motion", None),
                    names=lambda key: FLAGS.get(key, key), **world)
    check_fixed_seed(the_plan, None if seed is None else "--seed",
                     "--scenario" if args.scenario is not None else "the default")
    return the_plan, the_plan.seeds[0]


def plan_scene(the_plan: Plan, seed: int):
    """The Scenario of `seed` under the plan: its fixed scene, or the protocol's draw."""
    if the_plan.scenario is not None:
        return the_plan.scenario
    from ovruf.scenes.draw import protocol_scenario

    try:
        return protocol_scenario(seed, the_plan.opponents, the_plan.opponent_motion or DEFAULT_MOTION)
    except ValueError as exc:
        raise UserError(f"--opponents: {exc}") from None
