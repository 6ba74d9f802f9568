"""A tiny bitmap font for video overlays: glyphs drawn once by matplotlib, then composed with numpy.

Per-frame text (the clock, the case) is built from cached glyph cells of a monospace font, so a frame
costs a few array slices and one alpha blend; matplotlib runs only when the atlas is built.
"""

from __future__ import annotations

import numpy as np

CHARSET = "".join(chr(c) for c in range(32, 127))


class GlyphAtlas:
    """Alpha masks (float32 in [0, 1]) of every printable ASCII character, one fixed cell each."""

    def __init__(self, px: int, bold: bool = False):
        import matplotlib

        matplotlib.use("Agg", force=False)
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.font_manager import FontProperties

        self.px = int(px)
        prop = FontProperties(family="DejaVu Sans Mono", weight="bold" if bold else "normal", size=self.px)
        # Cell geometry from the font itself: at 72 dpi one point is one pixel.
        self.cell_h = int(np.ceil(self.px * 1.25)) + 2
        self.cell_w = int(np.ceil(self.px * 0.62)) + 1
        n = len(CHARSET)
        fig = Figure(figsize=(self.cell_w * n / 72.0, self.cell_h / 72.0), dpi=72)
        canvas = FigureCanvasAgg(fig)
        baseline = int(round(self.cell_h * 0.26))
        for i, ch in enumerate(CHARSET):
            fig.text(i * self.cell_w / (self.cell_w * n), baseline / self.cell_h, ch, fontproperties=prop,
                     color="black", ha="left", va="baseline")
        fig.patch.set_alpha(0.0)
        canvas.draw()
        rgba = np.asarray(canvas.buffer_rgba())
        alpha = rgba[: self.cell_h, : self.cell_w * n, 3].astype(np.float32) / 255.0
        self._cells = {ch: np.ascontiguousarray(alpha[:, i * self.cell_w:(i + 1) * self.cell_w])
                       for i, ch in enumerate(CHARSET)}
        self._blank = np.zeros((self.cell_h, self.cell_w), np.float32)
        self._cache: dict[str, np.ndarray] = {}

    def mask(self, text: str, cache: bool = False) -> np.ndarray:
        """The (cell_h, cell_w * len(text)) alpha mask of `text`; `cache` keeps it (for fixed labels)."""
        m = self._cache.get(text)
        if m is None:
            m = np.hstack([self._cells.get(ch, self._blank) for ch in text]) if text else self._blank[:, :0]
            if cache:
                self._cache[text] = m
        return m


def blit(frame: np.ndarray, mask: np.ndarray, x: int, y: int, rgb, backdrop: float = 0.6,
         backdrop_rgb=(0.0, 0.0, 0.0)) -> tuple[int, int]:
    """Alpha-blend `mask` in colour `rgb` (0-1) onto `frame` (uint8, H x W x 3) at (x, y), top-left.

    A box under the text (colour `backdrop_rgb`, opacity `backdrop`) keeps it legible over the bright
    field. Clips at the frame's edges. Returns the (width, height) drawn.
    """
    H, W = frame.shape[:2]
    h, w = mask.shape
    x0, y0 = max(x, 0), max(y, 0)
    x1, y1 = min(x + w, W), min(y + h, H)
    if x1 <= x0 or y1 <= y0:
        return 0, 0
    a = mask[y0 - y:y1 - y, x0 - x:x1 - x, None]
    region = frame[y0:y1, x0:x1]
    base = region.astype(np.float32)
    if backdrop > 0:
        base += backdrop * (np.asarray(backdrop_rgb, np.float32) * 255.0 - base)
    color = np.asarray(rgb, np.float32) * 255.0
    region[...] = (base + a * (color - base)).astype(np.uint8)
    return x1 - x0, y1 - y0
