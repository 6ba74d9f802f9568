"""The registry of navigation methods, and Method: a method with its parameters under a label.

    parse_method("ovruf")                          -> OV-RUF with the spec's defaults, label "ovruf"
    parse_method("ovruf:weights=1/1/1/0.5,R=1.0")  -> label "ovruf:weights=1/1/1/0.5,R=1.0"
    Method.from_mapping("ovruf", {"weights": [1, 1, 1, 0.5]}, label="ovruf-light")   # TOML configs

Values are numbers ("0.5", "1e-3", "inf"), "pi" multiples ("pi/4", "3*pi/8") for scalar fields, and
"/"-separated numbers for tuple fields (weights). Errors are ValueError naming the key.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from ovruf.errors import UserError, quote
from ovruf.navigation.palette import default_case_colours, parse_colour
from ovruf.navigation.params import OVRUFParams, integer
from ovruf.util.registry import Registry, defined_in

MAX_CASE = 127  # case labels are int8 in the logs; 0 is "no case"


@dataclass(frozen=True)
class MethodInfo:
    """One registry entry (register_method builds it).

    factory(params, n) -> an object with step(obs) and optionally reset(ids), for n lock-stepped
    trials; function: the plain fn(obs, params) it was registered as, if it was (stateless).
    keys: the parameters a user may set (RUF and FRUF read only r and R from OVRUFParams).
    cases: ((number, name), ...) the method's own cases, in order; () for a method without cases.
    case_colours: ((number, (r, g, b)), ...) the colour of each case in videos and field plots.
    rings: plots and videos draw the rings r and R about the obstacle answered to.
    field(H, T, O, Vo, Vr, params) -> (F, case, obstacle) over (n, K, 2) obstacles: the built-in
    stateless methods as pure functions; None for the others.
    built_in: its outputs are trusted (the Navigator checks a user method's shapes every step).
    """

    name: str
    params_type: type
    keys: tuple[str, ...]
    summary: str
    factory: Callable
    cases: tuple[tuple[int, str], ...] = ()
    rings: bool = False
    field: Callable | None = None
    function: Callable | None = None
    built_in: bool = False
    source: str = ""
    case_colours: tuple[tuple[int, tuple[float, float, float]], ...] = ()

    @property
    def case_names(self) -> dict[int, str]:
        return dict(self.cases)

    @property
    def case_rgb(self) -> dict[int, tuple[float, float, float]]:
        """{number: (r, g, b)} of every case; {} without cases."""
        return dict(self.case_colours)

    @property
    def n_cases(self) -> int | None:
        """The highest case number (records list the shares of cases 1 to it); None without cases."""
        return max(c for c, _ in self.cases) if self.cases else None

    def units(self) -> dict[str, str]:
        """Each key's unit, from its dataclass field's metadata {"unit": ...} ("" where none)."""
        fields = {f.name: f for f in dataclasses.fields(self.params_type)}
        return {k: str(fields[k].metadata.get("unit", "")) for k in self.keys}

    def defaults(self) -> dict:
        d = self.params_type()
        return {k: getattr(d, k) for k in self.keys}


def _keys(cls) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls))


@dataclass(frozen=True)
class NoParams:
    """The parameters of a method registered without any."""


METHODS: Registry[MethodInfo] = Registry("method", "ovruf.methods")


KINDS = ("function", "factory")


def _is_function(name: str, fn, kind: str | None) -> bool:
    """Whether fn is a stateless fn(obs, params) (or fn(obs)) rather than a factory(params, n).

    Said by `kind`; without it, by what fn is, never by its parameters' names: a class is a factory
    (its instances step), any other callable a function."""
    if kind is None:
        return not isinstance(fn, type)
    if kind not in KINDS:
        raise ValueError(f"kind: {name}: expected 'function' (fn(obs, params)) or 'factory' "
                         f"(factory(params, n)), got {kind!r}")
    if kind == "function" and isinstance(fn, type):
        raise ValueError(f"kind: {name}: {fn.__name__} is a class, so a factory (its instances step); "
                         "kind='function' is for a plain fn(obs, params)")
    return kind == "function"


class _Function:
    """A stateless fn(obs, params) as a method object."""

    def __init__(self, name, fn, params, takes_params: bool):
        self.name, self.fn, self.params, self.takes_params = name, fn, params, takes_params

    def reset(self, ids) -> None:
        pass

    def step(self, obs):
        out = self.fn(obs, self.params) if self.takes_params else self.fn(obs)
        if callable(getattr(out, "step", None)):
            # a factory(params, n) registered without kind="factory": it was called as fn(obs, params)
            raise UserError(f"method {self.name}: {getattr(self.fn, '__name__', 'fn')}(obs, params) returned "
                            f"a {type(out).__name__}, an object with step(); a factory(params, n) is "
                            "registered with register_method(..., kind='factory')")
        return out


def _function_factory(name, fn):
    try:
        takes_params = len([p for p in inspect.signature(fn).parameters.values()
                            if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]) >= 2
    except (TypeError, ValueError):
        takes_params = True

    def factory(params, n):
        return _Function(name, fn, params, takes_params)

    return factory


def _check_cases(name: str, cases) -> tuple[tuple[tuple[int, str], ...], tuple]:
    """((number, name), ...) and ((number, rgb), ...) from {number: name or (name, colour)} or a list
    of them; a case without a colour takes the next of the user palette's (palette.py)."""
    if not cases:
        return (), ()
    if isinstance(cases, str):
        raise ValueError(f"cases: {name}'s cases are {{number: name}} or a list of names, got {cases!r}")
    items = cases.items() if isinstance(cases, Mapping) else enumerate(cases, start=1)
    names, colours = {}, {}
    for number, value in items:
        if isinstance(number, bool) or not isinstance(number, int) or not 1 <= number <= MAX_CASE:
            raise ValueError(f"cases: {name}'s case numbers are integers 1..{MAX_CASE}, got {quote(number)}")
        if number in names:
            raise ValueError(f"cases: {name}'s case {number} is given twice")
        label, colour = value, None
        if isinstance(value, tuple | list):
            if len(value) != 2:
                raise ValueError(f"cases: {name}'s case {number}: expected a name or (name, colour), "
                                 f"got {quote(value)}")
            label, colour = value
        label = str(label).strip()
        # summary.csv lists a method's cases as "1 stop; 2 free" in one cell
        if not label or ";" in label or not label.isprintable():
            raise ValueError(f"cases: {name}'s case {number}: a name is printable text without ';', "
                             f"got {quote(label)}")
        names[number] = label
        if colour is not None:
            try:
                colours[number] = parse_colour(colour)
            except ValueError as exc:
                raise ValueError(f"cases: {name}'s case {number} ({label}): colour {exc}") from None
    defaults = default_case_colours([c for c in names if c not in colours])
    return (tuple(sorted(names.items())),
            tuple(sorted((c, colours.get(c) or defaults[c]) for c in names)))


def register_method(name: str, factory: Callable, *, summary: str = "", replace: bool = False,
                    params: type | None = None, cases=None, keys: tuple[str, ...] | None = None,
                    rings: bool | None = None, field: Callable | None = None,
                    kind: str | None = None) -> MethodInfo:
    """Add a navigation method under `name`, as `ovruf.register_method`.

    A stateless method is a plain function of the observation; a stateful one is a factory of objects
    that each drive n lock-stepped trials. Either gives, per step, the heading F (m, 2), or a tuple
    (F, v_des) or (F, v_des, case): v_des (m,) in m/s or None for the speed law, case (m,) the case
    of each row (see `cases`).

    Args:
        name: Lower-case letters, digits, `_` and `-`, starting with a letter.
        factory: With kind="function", a stateless `fn(obs, params) -> F` (or `fn(obs)`, taking one
            argument). With kind="factory", `factory(params, n)` returning an object with `step(obs)`
            and optionally `reset(ids)`, for n lock-stepped trials.
        summary: One line for `ovruf methods`.
        replace: Take the place of a user's method of that name (a plugin loaded again); otherwise a
            name in use is a ValueError. A built-in method is never replaced.
        params: A frozen dataclass type whose fields, all with defaults, are the method's parameters
            (`name:key=value` on the command line, a table in TOML); None: no parameters. A field's
            metadata `{"unit": "m"}` is listed by `ovruf methods`.
        cases: The method's own cases, `{number: name}` (numbers 1..127) or a list of names (1, 2,
            ...); a name may come with its colour in videos and field plots, `{2: ("free",
            "#33a02c")}` (or 3 numbers in [0, 1]); the cases without one take the user palette's
            colours in their order. None: the method has no cases (records say none, not "case 5").
        keys: The fields a user may set (default: all).
        rings: Plots and videos draw the rings r and R of its parameters (default: when the
            parameters have an R).
        field: The method as a pure function `(H, T, O, Vo, Vr, params) -> (F, case, obstacle)` over
            any batch, which the built-ins give (Navigator calls theirs directly; field plots draw
            its rings).
        kind: "function", "factory", or None: a class is a factory, any other callable a function
            (parameter names are never read, so a factory function needs kind="factory").

    Returns:
        The registry entry (a `MethodInfo`), which `ovruf.run` also takes as a method.

    Raises:
        ValueError: A bad name, a name in use without `replace` (or a built-in's), a factory that is
            not callable, `params` that are not a frozen dataclass with defaults, unknown `keys`, or
            bad `cases`.
    """
    METHODS.check_entry(name, replace, factory, "factory(params, n) or fn(obs, params)")
    params = NoParams if params is None else params
    if not (isinstance(params, type) and dataclasses.is_dataclass(params)):
        raise ValueError(f"params: {name}: expected a frozen dataclass type, got {quote(params)}")
    if not params.__dataclass_params__.frozen:
        raise ValueError(f"params: {name}: {params.__name__} must be a frozen dataclass "
                         "(@dataclass(frozen=True))")
    try:
        params()
    except (TypeError, ValueError) as exc:
        raise ValueError(f"params: {name}: {params.__name__}() must give the defaults ({exc})") from None
    all_keys = _keys(params)
    keys = all_keys if keys is None else tuple(keys)
    unknown = [k for k in keys if k not in all_keys]
    if unknown:
        raise ValueError(f"keys: {name}: {unknown[0]!r} is not a field of {params.__name__}")
    function = None
    if _is_function(name, factory, kind):
        function, factory = factory, _function_factory(name, factory)
    if rings is None:
        rings = "R" in all_keys
    case_names, case_colours = _check_cases(name, cases)
    info = MethodInfo(name, params, keys, str(summary), factory, case_names, bool(rings),
                      field, function, False, defined_in(function or factory), case_colours)
    return METHODS.add(name, info, replace=replace)


def unregister_method(name: str) -> None:
    """Remove a user's method (tests; the built-in ones stay)."""
    METHODS.remove(name)


def method_info(name: str) -> MethodInfo:
    """The registry entry; an unknown name loads the installed plugins (the `ovruf.methods` entry
    points) once and looks again, so that an installed method is found on a Ray worker too."""
    return METHODS.lookup(name)


def _known() -> str:
    return ", ".join(METHODS)


_PI = re.compile(r"^(?:([0-9.eE+-]+)\s*\*?\s*)?pi$")


def _factor(key: str, text: str) -> float:
    t = text.strip().lower()
    m = _PI.match(t)
    try:
        x = (float(m.group(1)) if m.group(1) else 1.0) * math.pi if m else float(t)
    except ValueError:
        raise ValueError(f"{key}: expected a number, got {quote(text)}") from None
    if math.isnan(x):
        raise ValueError(f"{key}: must not be NaN")
    return x


def _scalar(key: str, text: str) -> float:
    num, slash, den = text.partition("/")
    if not slash:
        return _factor(key, num)
    d = _factor(key, den)
    if d == 0:
        raise ValueError(f"{key}: division by zero in {quote(text)}")
    return _factor(key, num) / d


def param_value(info: MethodInfo, key: str, value):
    """A user value (string from the CLI, or a TOML value) in the type of the field's default.

    The built-in parameter classes check their values themselves; a user's dataclass gets the
    values already in its defaults' types (numbers as floats, integers as ints, a vector of the
    default's length), so that its `name:key=value` fails with the built-ins' messages."""
    if key not in info.keys:
        raise ValueError(f"{key}: not a parameter of {info.name}; valid keys: {', '.join(info.keys)}")
    default = getattr(info.params_type(), key)
    if isinstance(default, tuple):
        if isinstance(value, str):
            vector = tuple(_factor(key, part) for part in value.split("/"))
        elif isinstance(value, list | tuple):
            vector = tuple(_factor(key, v) if isinstance(v, str) else v for v in value)
        else:
            raise ValueError(f"{key}: expected {len(default)} numbers, got {quote(value)}")
        if not info.built_in:
            if len(vector) != len(default):
                raise ValueError(f"{key}: expected {len(default)} numbers, got {quote(_format(value))}")
            vector = tuple(_real(key, v) for v in vector)
        return vector
    if isinstance(default, bool):
        return _boolean(key, value)
    if isinstance(default, int):
        return value if info.built_in else integer(key, value, minimum=-(2**63), maximum=2**63 - 1)
    if isinstance(default, float):
        if isinstance(value, str):
            return _scalar(key, value)
        return value if info.built_in else _real(key, value)
    return value  # strings and other types go to the dataclass as given


def _real(key: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{key}: expected a number, got {quote(value)}")
    try:
        x = float(value)
    except OverflowError:  # an int of 309 digits or more (TOML and Python take any)
        raise ValueError(f"{key}: too large for a number, got {quote(value)}") from None
    if math.isnan(x):
        raise ValueError(f"{key}: must not be NaN")
    return x


def _no_nan(params) -> None:
    for f in dataclasses.fields(params):
        value = getattr(params, f.name)
        for v in value if isinstance(value, tuple) else (value,):
            if isinstance(v, float) and math.isnan(v):
                raise ValueError(f"{f.name}: must not be NaN")


def _boolean(key: str, value) -> bool:
    if isinstance(value, bool):
        return value
    if isinstance(value, str) and value.strip().lower() in ("true", "false", "1", "0", "yes", "no"):
        return value.strip().lower() in ("true", "1", "yes")
    raise ValueError(f"{key}: expected true or false, got {quote(value)}")


def _format(value) -> str:
    if isinstance(value, list | tuple):
        return "/".join(_format(v) for v in value)
    return str(value)


@dataclass(frozen=True)
class Method:
    """A navigation method: its registry name, its parameters, and the label its results go under.

    params None gives the method's defaults; label None gives the name.
    """

    name: str
    params: object = None
    label: str | None = None

    def __post_init__(self):
        info = method_info(self.name)
        if self.params is None:
            object.__setattr__(self, "params", info.params_type())
        elif not isinstance(self.params, info.params_type):
            raise ValueError(f"params: {self.name} takes {info.params_type.__name__}, "
                             f"got {type(self.params).__name__}")
        elif not info.built_in:
            _no_nan(self.params)  # as name:key=nan is refused (the built-ins check their own)
        if self.label is None:
            object.__setattr__(self, "label", self.name)
        elif not isinstance(self.label, str) or not self.label.strip():
            raise ValueError(f"label: must be a non-empty string, got {quote(self.label)}")

    @property
    def info(self) -> MethodInfo:
        return method_info(self.name)

    @property
    def rings(self) -> tuple[float, float]:
        """(r, R): the method's own radii where its parameters have them, else OV-RUF's defaults
        (what logs, videos and field plots draw around the obstacle answered to)."""
        default = OVRUFParams()
        return (float(getattr(self.params, "r", default.r)), float(getattr(self.params, "R", default.R)))

    def params_dict(self) -> dict:
        """The parameters as plain JSON-ready values (tuples become lists)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self.params).items()}

    @classmethod
    def from_mapping(cls, name: str, mapping: Mapping | None = None, label: str | None = None) -> Method:
        """A method from a name and a mapping of parameters (a TOML table, say).

        label None gives "name:key=value,..." in the mapping's order (just "name" with no parameters).
        """
        info = method_info(name)
        mapping = dict(mapping or {})
        values = {str(k): param_value(info, str(k), v) for k, v in mapping.items()}
        params = info.params_type(**values)
        if label is None:
            pairs = ",".join(f"{k}={_format(v)}" for k, v in mapping.items())
            label = f"{name}:{pairs}" if mapping else name
        return cls(name, params, label)


def parse_method(text: str) -> Method:
    """'name' or 'name:key=value,key=value' -> Method, labelled with the text itself (stripped)."""
    if not isinstance(text, str) or not text.strip():
        raise ValueError(f"method: expected a method name such as 'ovruf'; known methods: {_known()}")
    label = text.strip()
    name, _, rest = label.partition(":")
    info = method_info(name.strip())
    name = info.name
    return Method(name, info.params_type(**parse_pairs(info, label, rest, "method")), label)


def parse_pairs(info, label: str, rest: str, what: str) -> dict:
    """The `key=value,...` after a name's colon, each value in its field's type (param_value): the
    parameters of a method's or a perception's string, with their one-line messages (`what` names
    the string where no key does)."""
    values: dict[str, object] = {}
    for item in rest.split(",") if rest.strip() else ():
        key, eq, value = item.partition("=")
        key = key.strip()
        if not eq or not key or not value.strip():
            raise ValueError(f"{key or item.strip() or what}: expected key=value in {quote(label)}; "
                             f"valid keys: {', '.join(info.keys) or 'none'}")
        if key in values:
            raise ValueError(f"{key}: given twice in {quote(label)}")
        values[key] = param_value(info, key, value.strip())
    return values
