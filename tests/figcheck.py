"""Test helper: what a saved figure cuts off at its edges.

`saved` (a fixture factory, see `catch_saves`) wraps Figure.savefig so that every figure a plot
function writes is laid out with its own renderer first and checked: every visible title, label,
tick label and legend must have its window extent inside the figure. Nothing is drawn differently;
the real savefig still writes the PNG afterwards.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

from matplotlib.figure import Figure  # noqa: E402
from matplotlib.legend import Legend  # noqa: E402
from matplotlib.text import Text  # noqa: E402

SLACK = 1.0  # px: extents are rounded to pixels by the renderer


def cut_off(fig: Figure) -> list[str]:
    """Every visible text and legend of `fig` whose window extent is not inside the figure, as
    'what: extent' strings (empty when nothing is cut)."""
    fig.canvas.draw()  # runs the layout engine, as savefig does
    renderer = fig.canvas.get_renderer()
    box = fig.bbox
    # Tick labels exist for ticks outside the view too, which are never drawn: the axes' own tight
    # boxes hold only the drawn ones (and the axis labels).
    axes = [(axis, f"{type(axis).__name__} of axes {i}") for i, ax in enumerate(fig.axes)
            for axis in (ax.xaxis, ax.yaxis)]
    ticks = {id(label) for axis, _ in axes for tick in axis.get_major_ticks() + axis.get_minor_ticks()
             for label in (tick.label1, tick.label2)}
    checked = [(t, repr(t.get_text())) for t in fig.findobj(Text)
               if t.get_visible() and t.get_text().strip() and id(t) not in ticks]
    checked += [(leg, "legend") for leg in fig.findobj(Legend) if leg.get_visible()]
    checked += axes
    bad = []
    for a, what in checked:
        e = a.get_tightbbox(renderer) if a in [x for x, _ in axes] else a.get_window_extent(renderer)
        if e is None:
            continue
        if (e.x0 < box.x0 - SLACK or e.y0 < box.y0 - SLACK or e.x1 > box.x1 + SLACK
                or e.y1 > box.y1 + SLACK):
            bad.append(f"{what}: x {e.x0:.0f}..{e.x1:.0f}, y {e.y0:.0f}..{e.y1:.0f} "
                       f"outside 0..{box.x1:.0f}, 0..{box.y1:.0f}")
    return bad


def titles_and_legends(fig: Figure) -> tuple[list[Text], list[Legend]]:
    """The figure's suptitle and axes titles (non-empty), and its legends: what the brief checks by
    name, so that a test can also say they exist."""
    titles = [t for t in fig.findobj(Text) if t.get_text().strip()
              and (t is getattr(fig, "_suptitle", None) or any(t is ax.title for ax in fig.axes))]
    return titles, [leg for leg in fig.findobj(Legend)]


def catch_saves(monkeypatch) -> list[dict]:
    """Patch Figure.savefig to record, for every figure saved, what it cuts off and its titles'
    texts and legends' texts. Returns the list the records go into."""
    seen: list[dict] = []
    real = Figure.savefig

    def savefig(self, *args, **kwargs):
        titles, legends = titles_and_legends(self)
        seen.append({
            "cut": cut_off(self),
            "titles": [t.get_text() for t in titles],
            "legends": [[t.get_text() for t in leg.get_texts()] for leg in legends],
            "path": str(args[0]) if args else str(kwargs.get("fname")),
            "figure": self,  # closing it in pyplot leaves its artists to inspect
        })
        return real(self, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", savefig)
    return seen
