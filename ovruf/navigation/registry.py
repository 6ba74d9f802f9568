"""The registry of navigation methods, and Method: a method with its parameters under a label.

    parse_method("ovruf")                          -> OV-RUF with the spec's defaults, label "ovruf"
    parse_method("ovruf:weights=1/1/1/0.5,R=1.0")  -> label "ovruf:weights=1/1/1/0.5,R=1.0"
    Method.from_mapping("ovruf", {"weights": [1, 1, 1, 0.5]}, label="ovruf-light")   # TOML configs

Values are numbers ("0.5", "1e-3", "inf"), "pi" multiples ("pi/4", "3*pi/8") for scalar fields, and
"/"-separated numbers for tuple fields (weights). Errors are ValueError naming the key.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from .apf import APFParams, apf_with_nearest
from .fruf import fruf
from .nearest import answer_nearest
from .orca import OrcaParams
from .ovruf import ov_ruf
from .params import OVRUFParams
from .ruf import ruf
from .uvf import UVFParams, uvf


def _ovruf(H, T, O, Vo, Vr, params):
    return answer_nearest(ov_ruf, H, T, O, Vo, params)


def _ruf(H, T, O, Vo, Vr, params):
    return answer_nearest(ruf, H, T, O, Vo, params)


def _fruf(H, T, O, Vo, Vr, params):
    return answer_nearest(fruf, H, T, O, Vo, params)


def _uvf(H, T, O, Vo, Vr, params):
    return answer_nearest(uvf, H, T, O, Vo, params, Vr=Vr)


def _apf(H, T, O, Vo, Vr, params):
    F, case, index = apf_with_nearest(H, T, O, Vo, params)
    return F, case, np.where(case == 5, -1, index)


@dataclass(frozen=True)
class MethodInfo:
    """One registry entry.

    field(H, T, O, Vo, Vr, params) -> (F, case, obstacle) over (n, K, 2) obstacles, for the stateless
    methods; None for ORCA, which Navigator drives through one OrcaAgent per trial.
    keys: the parameters a user may set (RUF and FRUF read only r and R from OVRUFParams).
    """

    name: str
    params_type: type
    keys: tuple[str, ...]
    summary: str
    field: Callable | None


def _keys(cls) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls))


METHODS: dict[str, MethodInfo] = {
    info.name: info
    for info in (
        MethodInfo("ovruf", OVRUFParams, _keys(OVRUFParams),
                   "OV-RUF: ring field informed by the obstacle's velocity (the paper's method)", _ovruf),
        MethodInfo("ruf", OVRUFParams, ("r", "R"), "conventional ring univector field (baseline)", _ruf),
        MethodInfo("fruf", OVRUFParams, ("r", "R"), "ring field with a fuzzy gain (baseline)", _fruf),
        MethodInfo("apf", APFParams, _keys(APFParams), "artificial potential field (Khatib)", _apf),
        MethodInfo("uvf", UVFParams, _keys(UVFParams),
                   "univector field with a moving virtual obstacle", _uvf),
        MethodInfo("orca", OrcaParams, _keys(OrcaParams),
                   "ORCA through pyrvo (assumes reciprocal avoidance)", None),
    )
}


def _known() -> str:
    return ", ".join(METHODS)


_PI = re.compile(r"^(?:([0-9.eE+-]+)\s*\*?\s*)?pi$")


def _factor(key: str, text: str) -> float:
    t = text.strip().lower()
    m = _PI.match(t)
    try:
        if m:
            return (float(m.group(1)) if m.group(1) else 1.0) * math.pi
        return float(t)
    except ValueError:
        raise ValueError(f"{key}: expected a number, got {text!r}") from None


def _scalar(key: str, text: str) -> float:
    num, slash, den = text.partition("/")
    if not slash:
        return _factor(key, num)
    d = _factor(key, den)
    if d == 0:
        raise ValueError(f"{key}: division by zero in {text!r}")
    return _factor(key, num) / d


def _convert(info: MethodInfo, key: str, value):
    """A user value (string from the CLI, or a TOML value) in the type of the field's default."""
    if key not in info.keys:
        raise ValueError(f"{key}: not a parameter of {info.name}; valid keys: {', '.join(info.keys)}")
    default = getattr(info.params_type(), key)
    if isinstance(default, tuple):
        if isinstance(value, str):
            return tuple(_factor(key, part) for part in value.split("/"))
        if isinstance(value, list | tuple):
            return tuple(_factor(key, v) if isinstance(v, str) else v for v in value)
        raise ValueError(f"{key}: expected {len(default)} numbers, got {value!r}")
    if isinstance(value, str) and not isinstance(default, int):
        return _scalar(key, value)
    return value  # numbers, and integer fields, go to the dataclass, which checks them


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
        if self.name not in METHODS:
            raise ValueError(f"method: unknown method {self.name!r}; known methods: {_known()}")
        info = METHODS[self.name]
        if self.params is None:
            object.__setattr__(self, "params", info.params_type())
        elif not isinstance(self.params, info.params_type):
            raise ValueError(f"params: {self.name} takes {info.params_type.__name__}, "
                             f"got {type(self.params).__name__}")
        if self.label is None:
            object.__setattr__(self, "label", self.name)
        elif not isinstance(self.label, str) or not self.label.strip():
            raise ValueError(f"label: must be a non-empty string, got {self.label!r}")

    @property
    def info(self) -> MethodInfo:
        return METHODS[self.name]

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
        if name not in METHODS:
            raise ValueError(f"method: unknown method {name!r}; known methods: {_known()}")
        info = METHODS[name]
        mapping = dict(mapping or {})
        values = {str(k): _convert(info, str(k), v) for k, v in mapping.items()}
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
    name = name.strip()
    if name not in METHODS:
        raise ValueError(f"method: unknown method {name!r}; known methods: {_known()}")
    info = METHODS[name]
    values: dict[str, object] = {}
    for item in rest.split(",") if rest.strip() else ():
        key, eq, value = item.partition("=")
        key = key.strip()
        if not eq or not key or not value.strip():
            raise ValueError(f"{key or item.strip() or 'method'}: expected key=value in {label!r}; "
                             f"valid keys: {', '.join(info.keys)}")
        if key in values:
            raise ValueError(f"{key}: given twice in {label!r}")
        values[key] = _convert(info, key, value.strip())
    return Method(name, info.params_type(**values), label)
