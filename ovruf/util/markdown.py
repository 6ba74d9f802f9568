"""Markdown for the reports: what a table cell must escape, and how a number, a share and a p-value read."""

DASH = "–"  # a value that is not defined (a mean over no successes): the en dash of every report


def cell(text) -> str:
    """A label as a Markdown table cell: a "|" would end the cell (GitHub reads "\\|" inside code too)."""
    return str(text).replace("|", "\\|")


def number(x: float | None, digits: int = 2) -> str:
    """x with `digits` decimals; DASH for None."""
    return DASH if x is None else f"{x:.{digits}f}"


def percent(x: float | None, digits: int = 0) -> str:
    """A share as a percentage with `digits` decimals ("42 %"); DASH for None."""
    return DASH if x is None else f"{100 * x:.{digits}f} %"


def interval(low: float, high: float) -> str:
    """A Wilson interval of shares, in whole percent: "[12, 34]"."""
    return f"[{100 * low:.0f}, {100 * high:.0f}]"


def p_value(p: float) -> str:
    """Three significant digits, in scientific notation below 1e-4 (where "0.0001" would hide how small)."""
    return f"{p:.3g}" if p >= 1e-4 else f"{p:.1e}"
