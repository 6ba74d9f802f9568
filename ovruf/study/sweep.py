"""Parameter studies: a TOML file of method parameters, crossed with seeds, summarised best first.

A sweep file (see `runners/sweep_*.toml`):

    method = "ovruf"                 # a name from the registry
    seeds = {start = 0, count = 50}  # the seeds of every configuration: paired trials
    opponents = 3                    # protocol scenes with this many opponents (default 3), or
    # scenario = "crossing"          # one fixed scene (a name or a .json file) for every seed
    [params]                         # optional: fixed for every configuration
    r = 0.25
    [grid]                           # every combination of these values ...
    R = [0.6, 0.8, 1.0]
    weights.1 = [1.0, 3.0]           # ... a component of a vector parameter: the weight of case 1
    # or
    [random]                         # ... or n_samples draws from its own Generator(PCG64(seed))
    n_samples = 16
    seed = 1
    R = {low = 0.5, high = 1.2}
    interference_min_speed = {low = 0.01, high = 0.3, log = true}
    [holdout]                        # optional: the best `top` configurations again, on other seeds,
    seeds = {start = 0, count = 300} # beside these methods (ovruf.study.holdout)
    compare = ["ruf", "fruf"]
    top = 1

`opponent_motion = "random"` (default "aimed") draws the protocol opponents' headings at random
(docs/protocol.md). `opponent_behavior = "pursue"` (default "scripted", or a fixed scenario's own)
says what the opponents do (ovruf.opponents.behaviors), and `perception = "realistic"` (default
"none", or a fixed scenario's own; "NAME:key=value,..." as --perception takes it) what the methods see
(ovruf.perception).

Each configuration becomes one `Method` whose label lists the swept parameters in full, for example
`ovruf:weights=1/2/3/1`, which `ovruf trials --methods` accepts as it is. Every configuration runs on
the same seeds, so the configurations can be compared trial by trial (exact McNemar test).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ovruf.engine.batch import TrialSpec
from ovruf.engine.limits import MAX_SEED, MAX_TRIALS
from ovruf.errors import UserError, clip, quote
from ovruf.navigation import METHODS, Method, parse_method
from ovruf.opponents.behaviors import DEFAULT as DEFAULT_BEHAVIOR
from ovruf.opponents.behaviors import check_behavior
from ovruf.perception.registry import NONE, check_perception
from ovruf.protocol import DEFAULT_TIMESTEP, check_team, check_timestep
from ovruf.scenes.draw import MOTIONS, check_opponents, protocol_scenario
from ovruf.scenes.files import load_scenario
from ovruf.scenes.named import NAMED_SCENARIOS
from ovruf.util.files import read_toml
from ovruf.util.jsonutil import jsonable

# Configurations are built and checked, and run.json lists them, before the first trial starts: 10,000
# take about 4 s here (2 cores), 100,000 took 40 s and 1,000,000 minutes of silence. Split a larger
# study into sweeps.
MAX_CONFIGURATIONS = 10_000

TOP_KEYS = ("method", "seeds", "opponents", "opponent_motion", "opponent_behavior", "perception", "timestep",
            "scenario", "params", "grid", "random", "holdout", "team")
HOLDOUT_KEYS = ("seeds", "compare", "top")
RANDOM_KEYS = ("n_samples", "seed")
DISTRIBUTION_KEYS = ("low", "high", "log")
SIGNIFICANT = 4  # random draws are rounded so that a label gives the parameters exactly

@dataclass(frozen=True)
class Configuration:
    """One point of the sweep: its Method, and the swept keys' values as the file gave them."""

    method: object  # ovruf.navigation.Method
    values: dict  # swept key -> value (a component key like "weights.1" keeps its own value)

    @property
    def label(self) -> str:
        return self.method.label


@dataclass(frozen=True)
class Holdout:
    """The [holdout] table: seeds the search never saw, and the methods to set the best beside."""

    seed_start: int
    seed_count: int
    compare: tuple = ()  # ovruf.navigation.Method, labels unique
    top: int = 1

    @property
    def seeds(self) -> range:
        return range(self.seed_start, self.seed_start + self.seed_count)


@dataclass(frozen=True)
class Sweep:
    path: str
    method: str
    seed_start: int
    seed_count: int
    opponents: int
    scenario: object  # ovruf.scenes.model.Scenario | None
    mode: str  # "grid" or "random"
    keys: tuple[str, ...]  # the swept keys, in file order
    grid: dict = field(default_factory=dict)  # grid mode: key -> list of values, in file order
    configurations: tuple[Configuration, ...] = ()
    opponent_motion: str = "aimed"  # protocol scenes only (None with a fixed scenario)
    holdout: Holdout | None = None
    document: dict = field(default_factory=dict)  # the file as parsed: the study, to run again
    opponent_behavior: str = DEFAULT_BEHAVIOR  # what the opponents do (ovruf.opponents.behaviors)
    timestep: float = DEFAULT_TIMESTEP  # s, the physics step (control stays at 100 Hz)
    perception: object = NONE  # what the methods see (ovruf.perception.registry.Perception)
    team: int = 1  # robots of ours per trial (docs/protocol.md, "Teams")

    @property
    def seeds(self) -> range:
        return range(self.seed_start, self.seed_start + self.seed_count)

    def manifest(self, robot=None) -> dict:
        """What fixes the records' meaning; a resumed sweep must agree with it where both have it."""
        manifest = {
            "method": self.method,
            "opponents": None if self.scenario is not None else self.opponents,
            "opponent_motion": self.opponent_motion,
            "opponent_behavior": self.opponent_behavior,
            "scenario": None if self.scenario is None else self.scenario.to_json(),
            "robot": robot,
            "timestep": self.timestep,
            "configurations": {c.label: c.method.params_dict() for c in self.configurations},
        }
        if not self.perception.exact:  # a sweep without perception keeps the manifest it always had
            manifest["perception"] = self.perception.manifest()
        if self.team > 1:  # likewise a one-robot sweep
            manifest["team"] = self.team
        if self.holdout is not None:
            h = self.holdout
            manifest["holdout"] = {"seeds": {"start": h.seed_start, "count": h.seed_count}, "top": h.top,
                                   "compare": {m.label: m.params_dict() for m in h.compare}}
        return jsonable(manifest)

    def specs(self):
        """Every (configuration, seed) trial, configuration-major."""
        # every seed's scene drawn here, as `ovruf trials` does: one that cannot be drawn fails before
        # anything runs, and the configurations on a seed share its Scenario object
        return self.specs_for([c.method for c in self.configurations], self.seeds)

    def specs_for(self, methods, seeds) -> list:
        """Every (method, seed) trial of these methods on these seeds' scenes, method-major."""
        scenes = {seed: self.scenario if self.scenario is not None
                  else protocol_scenario(seed, n_opponents=self.opponents, motion=self.opponent_motion)
                  for seed in seeds}
        return [TrialSpec(m, seed, scenes[seed], self.opponent_behavior, self.perception, self.team)
                for m in methods for seed in seeds]


# ------------------------------------------------------------------------------------------ parsing


def load_sweep(path: str | Path) -> Sweep:
    """Read and check a sweep file; every problem is a UserError naming the file and the key."""
    path = Path(path)
    return parse_sweep(read_toml(path, "sweep"), str(path), base_dir=path.parent)


def parse_sweep(doc: dict, where: str = "<sweep>", base_dir: Path | None = None) -> Sweep:
    def fail(key, why):
        raise UserError(f"{where}: {key}: {why}")

    unknown = [k for k in doc if k not in TOP_KEYS]
    if unknown:
        fail(unknown[0], f"unknown key; expected some of {', '.join(TOP_KEYS)}")

    name = doc.get("method")
    if not isinstance(name, str) or not name:
        fail("method", "required: the name of a method, e.g. method = \"ovruf\"")
    methods = _registry()
    if name not in methods:
        fail("method", f"unknown method {quote(name)}; known: {', '.join(methods)}")

    start, count = _seed_table(doc.get("seeds"), "seeds", 50, fail)

    opponents = doc.get("opponents", 3)
    if not _is_int(opponents) or opponents < 0:
        fail("opponents", f"expected an integer >= 0, got {quote(opponents)}")
    scenario = None
    if "scenario" in doc:
        scenario = _scenario(doc["scenario"], base_dir, fail)
        # the scene's own count may be given too, as `ovruf trials` and ovruf.run take it
        if "opponents" in doc and opponents != scenario.n_opponents:
            fail("opponents", f"a fixed scenario sets its own opponents ({scenario.n_opponents}); give "
                 "one or the other")
    # here, so that a sweep that cannot run fails before run.json and sweep.jsonl exist
    if scenario is None:
        check_opponents(opponents, f"{where}: opponents")
    else:
        check_opponents(scenario.n_opponents, f"{where}: scenario")

    motion = doc.get("opponent_motion", "aimed")
    if motion not in MOTIONS:
        fail("opponent_motion", f"expected {' or '.join(repr(m) for m in MOTIONS)}, got {quote(motion)}")
    if scenario is not None:
        if "opponent_motion" in doc:
            fail("opponent_motion", "a fixed scenario's opponents follow its own paths; give one or "
                 "the other")
        motion = None
    behavior = _file_or_scene(doc, scenario, "opponent_behavior", check_behavior, DEFAULT_BEHAVIOR, where)
    timestep = check_timestep(doc.get("timestep", DEFAULT_TIMESTEP), f"{where}: timestep")
    perception = _file_or_scene(doc, scenario, "perception", check_perception, NONE, where)
    team = check_team(doc.get("team", 1), f"{where}: team")

    fixed = doc.get("params", {})
    if not isinstance(fixed, dict):
        fail("params", "expected a table of parameter = value")
    base = _method(name, fixed, None, lambda why: fail("params", why))

    has_grid, has_random = "grid" in doc, "random" in doc
    if has_grid == has_random:
        fail("grid", "give exactly one of [grid] and [random]")
    if has_grid:
        grid = doc["grid"]
        if not isinstance(grid, dict):
            fail("grid", "expected a table of parameter = [values...]")
        grid = _flatten(grid)
        if not grid:
            fail("grid", "empty: give at least one parameter = [values...]")
        for key, values in grid.items():
            if not isinstance(values, list):
                fail(f"grid.{key}", f"expected a list of values, got {quote(values)}")
            if not values:
                fail(f"grid.{key}", "empty list of values")
            if len({label_value(v) for v in values}) != len(values):
                fail(f"grid.{key}", "repeated value")
        keys = tuple(grid)
        size = math.prod(len(v) for v in grid.values())
        if size > MAX_CONFIGURATIONS:
            fail("grid", f"{size:,} configurations, more than {MAX_CONFIGURATIONS:,} in one sweep; split "
                 "the grid into several sweeps")
        points = [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*grid.values())]
        section, mode = "grid", "grid"
    else:
        rnd = doc["random"]
        if not isinstance(rnd, dict):
            fail("random", "expected a table")
        n_samples, sample_seed = rnd.get("n_samples"), rnd.get("seed", 0)
        if not _is_int(n_samples) or n_samples < 1:
            fail("random.n_samples", f"required: an integer >= 1, got {quote(n_samples)}")
        if n_samples > MAX_CONFIGURATIONS:
            fail("random.n_samples", f"at most {MAX_CONFIGURATIONS:,} configurations in one sweep, got "
                 f"{quote(n_samples)}")
        if not _is_int(sample_seed) or sample_seed < 0:
            fail("random.seed", f"expected an integer >= 0, got {quote(sample_seed)}")
        dists = _flatten({k: v for k, v in rnd.items() if k not in RANDOM_KEYS}, leaf=_is_distribution)
        if not dists:
            fail("random", "empty: give at least one parameter = {low = ..., high = ...}")
        for key, dist in dists.items():
            _check_distribution(dist, lambda why, key=key: fail(f"random.{key}", why))
        keys = tuple(dists)
        points = _sample(dists, n_samples, sample_seed)
        grid, section, mode = {}, "random", "random"

    configurations, labels = [], set()
    for point in points:
        params = dict(fixed)
        for key, value in point.items():
            _apply(params, key, value, base, lambda why, key=key: fail(f"{section}.{key}", why))
        label = f"{name}:" + ",".join(f"{k}={label_value(params[k])}" for k in _swept_fields(keys))
        method = _method(name, params, label, lambda why, label=label: fail(section, f"{clip(label)}: {why}"))
        if label in labels:
            continue  # random draws that round to the same point run once
        labels.add(label)
        configurations.append(Configuration(method, point))
    if count * len(configurations) > MAX_TRIALS or start + count > MAX_SEED:
        fail("seeds", f"{len(configurations)} configurations x {count} seeds from {start}: more than "
             f"{MAX_TRIALS:,} trials, or seeds past 2^63 - 1; split the study into several sweeps")
    holdout = None
    if "holdout" in doc:
        if scenario is not None:
            fail("holdout", "a fixed scenario is the same for every seed: there are no other seeds to "
                 "hold out")
        holdout = _holdout(doc["holdout"], range(start, start + count), configurations, fail)
    return Sweep(where, name, int(start), int(count), int(opponents), scenario, mode, keys, grid,
                 tuple(configurations), motion, holdout, jsonable(doc), behavior, timestep, perception, team)


def _file_or_scene(doc: dict, scenario, key: str, check, default, where: str):
    """The file's `key`, else its fixed scenario's own, else `default`; check(value, words) names
    where a bad value came from."""
    if key in doc:
        return check(doc[key], f"{where}: {key}")
    own = None if scenario is None else getattr(scenario, key)
    return default if own is None else check(own, f"{where}: scenario: {key}")


def _holdout(table, training: range, configurations, fail) -> Holdout:
    if not isinstance(table, dict):
        fail("holdout", "expected a table, e.g. [holdout] seeds = {start = 0, count = 300}")
    unknown = [k for k in table if k not in HOLDOUT_KEYS]
    if unknown:
        fail(f"holdout.{unknown[0]}", f"unknown key; expected some of {', '.join(HOLDOUT_KEYS)}")
    start, count = _seed_table(table.get("seeds"), "holdout.seeds", 300, fail)
    if start < training.stop and training.start < start + count:
        fail("holdout.seeds", f"seeds {start}..{start + count - 1} overlap the training seeds "
             f"{training.start}..{training.stop - 1}; held-out seeds must be ones the search never ran")
    compare = table.get("compare", [])
    if not isinstance(compare, list) or not all(isinstance(c, str) for c in compare):
        fail("holdout.compare", f"expected a list of method specs, e.g. [\"ruf\", \"fruf\"], got "
                                f"{quote(compare)}")
    methods, labels = [], {c.label for c in configurations}
    for i, text in enumerate(compare):
        try:
            method = parse_method(text)  # the registry's own parser: a plugin's method works too
        except (ValueError, TypeError) as exc:
            fail(f"holdout.compare[{i}]", str(exc))
        if method.label in labels:
            fail(f"holdout.compare[{i}]", f"{quote(method.label)} is already a configuration or given twice")
        labels.add(method.label)
        methods.append(method)
    top = table.get("top", 1)
    if not _is_int(top) or not 1 <= top <= len(configurations):
        fail("holdout.top", f"expected an integer from 1 to the {len(configurations)} configurations, "
             f"got {quote(top)}")
    # the chosen, the ablation and the compared methods, each on every held-out seed
    if count * (top + 1 + len(methods)) > MAX_TRIALS or start + count > MAX_SEED:
        fail("holdout.seeds", f"{count} held-out seeds from {start}: more than {MAX_TRIALS:,} trials, or "
             "seeds past 2^63 - 1")
    return Holdout(int(start), int(count), tuple(methods), int(top))


def _seed_table(seeds, key: str, example: int, fail) -> tuple[int, int]:
    """A `{start = S, count = N}` table (key: where it is in the file, for messages) as (S, N)."""
    if not isinstance(seeds, dict):
        fail(key, f"required: a table, e.g. {key.rpartition('.')[2]} = {{start = 0, count = {example}}}")
    extra = [k for k in seeds if k not in ("start", "count")]
    if extra:
        fail(f"{key}.{extra[0]}", "unknown key; expected start and count")
    start, count = seeds.get("start", 0), seeds.get("count")
    if not _is_int(start) or start < 0:
        fail(f"{key}.start", f"expected an integer >= 0, got {quote(start)}")
    if not _is_int(count) or count < 1:
        fail(f"{key}.count", f"expected an integer >= 1, got {quote(count)}")
    return start, count


def ablation(sweep: Sweep, config: Configuration) -> Method | None:
    """OV-RUF's velocity ablation of a configuration: the same with interference_min_speed = inf, under
    which no obstacle ever interferes (cases 2 and 4 never fire); None for another method, or for a
    configuration that is blind already."""
    if sweep.method != "ovruf" or math.isinf(config.method.params.interference_min_speed):
        return None
    params = {**config.method.params_dict(), "interference_min_speed": math.inf}
    shown = [*_swept_fields(sweep.keys), "interference_min_speed"]
    label = f"{sweep.method}:" + ",".join(f"{k}={label_value(params[k])}" for k in dict.fromkeys(shown))
    return Method.from_mapping(sweep.method, params, label=label)


def _registry():
    return METHODS


def _method(name, params, label, fail):
    """A Method from plain values; the parameters' own ValueError becomes the caller's UserError."""
    try:
        return Method.from_mapping(name, params, label=label)
    except (ValueError, TypeError) as exc:
        fail(str(exc))


def _is_int(x) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _is_distribution(x) -> bool:
    return isinstance(x, dict) and any(k in x for k in DISTRIBUTION_KEYS)


def _flatten(table: dict, leaf=lambda v: not isinstance(v, dict)) -> dict:
    """`weights.1 = ...` parses as {"weights": {"1": ...}}; give it back as {"weights.1": ...}."""
    out = {}
    for key, value in table.items():
        if leaf(value) or not isinstance(value, dict):
            out[key] = value
        else:
            for sub, v in _flatten(value, leaf).items():
                out[f"{key}.{sub}"] = v
    return out


def _check_distribution(dist, fail):
    if not isinstance(dist, dict):
        fail(f"expected {{low = ..., high = ...}}, got {quote(dist)}")
    extra = [k for k in dist if k not in DISTRIBUTION_KEYS]
    if extra:
        fail(f"unknown key {quote(extra[0])}; expected low, high and optionally log")
    low, high, log = dist.get("low"), dist.get("high"), dist.get("log", False)
    for what, x in (("low", low), ("high", high)):
        if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(_float(x)):
            fail(f"{what}: expected a finite number, got {quote(x)}")
    if not low < high:
        fail(f"low must be below high, got low = {low}, high = {high}")
    if not isinstance(log, bool):
        fail(f"log: expected true or false, got {quote(log)}")
    if log and not low > 0:
        fail(f"log = true needs low > 0, got {low}")


def _float(x: int | float) -> float:
    """x as a float, an int past float's range (309 digits or more) as inf, never an OverflowError."""
    try:
        return float(x)
    except OverflowError:
        return math.inf


def _sample(dists: dict, n: int, seed: int) -> list[dict]:
    """n points, drawn sample-major, keys in file order, from Generator(PCG64(seed))."""
    rng = np.random.Generator(np.random.PCG64(seed))
    points = []
    for _ in range(n):
        point = {}
        for key, d in dists.items():
            lo, hi = float(d["low"]), float(d["high"])
            if d.get("log", False):
                x = math.exp(rng.uniform(math.log(lo), math.log(hi)))
            else:
                x = rng.uniform(lo, hi)
            point[key] = float(f"{x:.{SIGNIFICANT}g}")
        points.append(point)
    return points


def _apply(params: dict, key: str, value, base, fail):
    """Set `key` (or one component, `weights.2`: 1-based, the case number) in params."""
    if "." not in key:
        params[key] = value
        return
    name, _, index = key.partition(".")
    current = params.get(name, getattr(base.params, name, None))
    if not isinstance(current, list | tuple) or not index.isdigit():
        fail(f"{name} has no components; set {name} itself")
    i = int(index)
    if not 1 <= i <= len(current):
        fail(f"component {i} out of range: {name} has components 1 to {len(current)}")
    vector = list(current)
    vector[i - 1] = value
    params[name] = vector


def _swept_fields(keys) -> list[str]:
    """The parameter names a label shows: a component key shows its whole vector."""
    out = []
    for key in keys:
        name = key.partition(".")[0]
        if name not in out:
            out.append(name)
    return out


def label_value(value) -> str:
    """A value as it appears in a label: the shortest exact float, vectors joined by '/'."""
    if isinstance(value, list | tuple):
        return "/".join(label_value(v) for v in value)
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        if value.is_integer():
            return str(int(value))
        return repr(value)
    return str(value)


def _scenario(value, base_dir, fail):
    if not isinstance(value, str) or not value:
        fail("scenario", f"expected a scenario name or a .json file, got {quote(value)}")
    if value not in NAMED_SCENARIOS and base_dir is not None and not Path(value).is_absolute():
        local = Path(base_dir) / value
        if local.exists():
            value = str(local)
    try:
        return load_scenario(value)
    except UserError as exc:
        fail("scenario", str(exc))
