"""`ovruf methods`: every navigation method ovruf knows, with its summary, parameters and cases.

The built-in six, those of installed plugins (the `ovruf.methods` entry points) and those of
`--plugin FILE.py|MODULE`, then the opponent behaviours and the perceptions, which are not methods.
`--json` prints the methods alone as one JSON object, for scripts.
"""

from __future__ import annotations

import dataclasses
import json
import math


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "methods",
        help="list the navigation methods: summary, parameters with defaults and units, cases",
        description="List every navigation method: the built-in ones, those of installed plugins and "
        "those of --plugin files. A parameter is set as NAME:key=value on the command line, or in a "
        "[methods] table of an experiment file; see docs/methods.md for the built-in methods' math.",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.set_defaults(func=run)


def _value(x):
    """A default as JSON (inf as "inf", tuples as lists)."""
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    if isinstance(x, list | tuple):
        return [_value(v) for v in x]
    return x


def describe() -> dict:
    """{name: {summary, parameters: [{key, default, unit}], cases: {number: name}, case_colours:
    {number: "#rrggbb"}, built_in, source}}."""
    from ovruf.navigation import METHODS
    from ovruf.navigation.palette import hex_colour

    out = {}
    for name, info in METHODS.items():
        units, defaults = info.units(), info.defaults()
        out[name] = {
            "summary": info.summary,
            "parameters": [{"key": k, "default": _value(defaults[k]), "unit": units[k]} for k in info.keys],
            "cases": {str(c): label for c, label in info.cases},
            "case_colours": {str(c): hex_colour(rgb) for c, rgb in info.case_colours},
            "built_in": info.built_in,
            "source": "" if info.built_in else info.source,
        }
    return out


def _text(methods: dict) -> str:
    lines = []
    for name, m in methods.items():
        where = "" if m["built_in"] else f"  [{m['source']}]"
        lines.append(f"{name}: {m['summary'] or '(no summary)'}{where}")
        for p in m["parameters"]:
            default = p["default"]
            shown = "/".join(map(str, default)) if isinstance(default, list) else str(default)
            lines.append(f"    {p['key']} = {shown}" + (f" {p['unit']}" if p["unit"] else ""))
        if not m["parameters"]:
            lines.append("    (no parameters)")
        cases = "; ".join(f"{c} {label}" for c, label in m["cases"].items())
        lines.append(f"    cases: {cases or 'none'}")
    return "\n".join(lines)


def _behaviors_text() -> str:
    """The opponent behaviours, which --opponent-behavior takes (their own registry, not methods)."""
    from ovruf.opponents.behaviors import BEHAVIORS

    lines = ["", "opponent behaviours (--opponent-behavior NAME; not navigation methods):"]
    for name, info in BEHAVIORS.items():
        where = "" if info.built_in else f"  [{info.source}]"
        lines.append(f"  {name}: {info.summary or '(no summary)'}{where}")
    return "\n".join(lines)


def _perceptions_text() -> str:
    """The perceptions, which --perception takes, each with its keys and their defaults."""
    from ovruf.perception.registry import PERCEPTIONS

    lines = ["", "", "perceptions (--perception NAME[:key=value,...]; what the methods see):"]
    for name, info in PERCEPTIONS.items():
        where = "" if info.built_in else f"  [{info.source}]"
        lines.append(f"  {name}: {info.summary or '(no summary)'}{where}")
        keys = []
        for f in dataclasses.fields(info.params_type):
            unit = f.metadata.get("unit", "") if f.metadata else ""
            keys.append(f"{f.name} = {_value(getattr(info.defaults, f.name))}" + (f" {unit}" if unit else ""))
        row = ""
        for key in keys:  # wrapped between keys, never inside one
            if row and len(row) + len(key) > 92:
                lines.append(f"      {row},")
                row = ""
            row = f"{row}, {key}" if row else key
        if row:
            lines.append(f"      {row}")
    return "\n".join(lines)


def run(args) -> int:
    methods = describe()
    # --json stays the methods alone: its keys are method names, which scripts iterate
    print(json.dumps(methods, indent=1) if args.json else _text(methods) + _behaviors_text()
          + _perceptions_text())
    return 0
