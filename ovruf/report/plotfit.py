"""Figures that keep their titles and legends inside, however few panels they have.

matplotlib's layout engines move the axes to make room for titles and legends but never make the
figure wider, so a suptitle or a figure legend wider than a one-panel figure was cut at the PNG's
edges. fit() measures them with the figure's own renderer and, in this order (least change to the
picture first), wraps titles at spaces and at the separators of a method's label, gives legends fewer
columns, and widens the figure. An axes title that has no break point narrow enough is broken inside
a word: cut at its panel's edge, as a long label was, it would say less.
"""

from __future__ import annotations

from ovruf.report.labels import TIERS, wrap_label

MARGIN = 6  # px kept clear between a title or legend and the figure's edge


def _width(artist, renderer) -> float:
    return artist.get_window_extent(renderer).width


def _wrap(text, avail: float, renderer, break_words: bool = False) -> None:
    """Rewrap `text` (a matplotlib Text) at its break points (spaces, and the separators of a method's
    label, then underscores: labels.wrap_label) into as few lines as keep it at most `avail` px
    wide, those lines as even as they stay so few. break_words: if no such wrapping fits, break
    inside words too; else the narrowest is kept."""
    words = " ".join(text.get_text().split())
    if not words:
        return
    tried: dict[str, float] = {}

    def width(candidate: str) -> float:
        if candidate not in tried:
            text.set_text(candidate)
            tried[candidate] = _width(text, renderer)
        return tried[candidate]

    # least change first: spaces and the coarsest of a label's separators (labels.TIERS), then finer
    # ones, then anywhere
    passes = [(False, at) for at in TIERS] + ([(True, TIERS[-1])] if break_words else [])
    for split, at in passes:
        # the widest line (in characters) that fits gives the fewest lines; then narrower ones as
        # long as they take no more lines, so that the last line is not a lone word
        best, lines = None, None
        for w in range(len(words), 0, -1):
            candidate = wrap_label(words, w, split, at)
            if best is None:
                if width(candidate) <= avail:
                    best, lines = candidate, candidate.count("\n")
            elif candidate.count("\n") != lines:
                break
            elif width(candidate) <= avail:
                best = candidate
        if best is not None:
            text.set_text(best)
            return
    text.set_text(min(tried, key=tried.get))


def wrap_ticks(ax, avail: float, renderer) -> None:
    """Wrap the x tick labels of `ax` to `avail` px each (breaking inside words where nothing else
    fits), and set them so, since an axis makes its tick labels anew from its formatter."""
    labels = ax.get_xticklabels()
    for label in labels:
        _wrap(label, avail, renderer, break_words=True)
    ax.set_xticks(ax.get_xticks(), [label.get_text() for label in labels])


def _fit_legend(make, avail: float, renderer):
    """The legend make(ncols) with the most columns that fit `avail` px, on as few rows as that
    allows with its entries spread evenly over them; make(1) if even that is too wide."""
    legend = make(1)
    n = max(len(legend.legend_handles), 1)
    ncols = n
    while True:
        legend.remove()
        legend = make(ncols)
        if ncols == 1 or _width(legend, renderer) <= avail:
            break
        ncols -= 1
    even = -(-n // -(-n // ncols))  # the same number of rows, with as few columns as that needs
    if even != ncols:
        legend.remove()
        legend = make(even)
    return legend


def fit(fig, titles=(), legends=()) -> list:
    """Make `titles` (Text artists: a suptitle, axes titles) and figure legends fit `fig`.

    An axes title must fit its axes' width, anything else the figure's. Each of `legends` is a
    function ncols -> Legend that adds the legend to the figure: matplotlib lays out a legend's
    columns once, when it is made, so fewer columns means a new legend. Returns the legends made.
    The figure must use a layout engine (constrained), so that a redraw makes room for the changes.
    """
    # Layout without rasterising: the measurements need the layout's positions and the renderer's
    # text extents, not pixels; savefig draws the pixels once (the PNG is the same to the byte)
    fig.draw_without_rendering()
    renderer = fig.canvas.get_renderer()
    for text in titles:
        ax = getattr(text, "axes", None)
        avail = ax.get_position().width * fig.bbox.width if ax is not None else fig.bbox.width
        _wrap(text, avail - 2 * MARGIN, renderer, break_words=ax is not None)
    made = [_fit_legend(make, fig.bbox.width - 2 * MARGIN, renderer) for make in legends]
    # What still does not fit (one long word, a legend of one wide column) gets a wider figure.
    wide = [t for t in titles if getattr(t, "axes", None) is None] + made
    need = max([_width(a, renderer) + 2 * MARGIN for a in wide], default=0.0)
    if need > fig.bbox.width:
        fig.set_figwidth(need / fig.dpi)
    fig.draw_without_rendering()
    return made
