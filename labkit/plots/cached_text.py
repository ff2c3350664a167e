"""A text artist whose Agg rendering is kept per string, for panels that redraw it often.

Matplotlib rasterises every glyph of a text anew on each draw (about 0.1 ms a glyph here), so
a 50-character title costs some 5 ms per frame, more than the lines of a whole panel.  A
:class:`CachedText` draws a string once into a transparent scratch buffer, keeps the pixels
and pastes them on later draws of the same string at the same place; a panel whose titles
switch between a few strings then pays for the glyphs once.  Other renderers (PDF, SVG, ...)
draw it as ordinary text.
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import RendererAgg
from matplotlib.colors import to_rgba
from matplotlib.text import Text

__all__ = ["CachedText"]


class CachedText(Text):
    """:class:`matplotlib.text.Text` that pastes a kept bitmap when it draws a string again.

    Parameters
    ----------
    *args, **kwargs
        As for :class:`~matplotlib.text.Text`.
    cache_size : int
        How many strings (with their place and style) to keep, the least recently drawn
        dropped first.

    Notes
    -----
    The picture is that of :meth:`Text.draw` on a transparent buffer, alpha-composited where
    the text goes: Agg blends it as it blends the glyphs (to one level of rounding).  A text
    with a box (``bbox=``), path effects or a clip box draws normally.
    """

    def __init__(self, *args: Any, cache_size: int = 32, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._bitmaps: OrderedDict = OrderedDict()
        self._cache_size = int(cache_size)
        self.rasterised = 0   # strings drawn from glyphs (for tests: a kept string is not)

    @classmethod
    def replacing(cls, text: Text, **kwargs: Any) -> CachedText:
        """A CachedText in place of ``text`` (same position, transform and style), which is hidden.

        Call it once the figure's layout is final (a title's place is set when it is laid out).
        """
        x, y = text.get_position()
        new = cls(x, y, text.get_text(), **kwargs)
        new.update_from(text)
        new.set_transform(text.get_transform())
        new.set_clip_on(False)
        new.set_in_layout(False)
        figure = text.get_figure(root=False)
        figure.add_artist(new, clip=False)
        text.set_visible(False)
        return new

    def draw(self, renderer: Any) -> None:
        if (not isinstance(renderer, RendererAgg) or not self.get_visible() or self.get_text() == ""
                or self.get_bbox_patch() is not None or self.get_path_effects()
                or (self.get_clip_on() and (self.get_clip_box() is not None
                                            or self.get_clip_path() is not None))):
            super().draw(renderer)
            return
        key = self._key(renderer)
        kept = self._bitmaps.get(key)
        if kept is None:
            kept = self._rasterise(renderer)
            self._bitmaps[key] = kept
            if len(self._bitmaps) > self._cache_size:
                self._bitmaps.popitem(last=False)
        else:
            self._bitmaps.move_to_end(key)
        pixels, x0, y0 = kept
        if pixels is not None:
            gc = renderer.new_gc()
            renderer.draw_image(gc, x0, y0, pixels)
            gc.restore()
        self.stale = False

    # -- private ---------------------------------------------------------------------------------
    def _key(self, renderer: RendererAgg) -> tuple:
        x, y = self.get_transform().transform(self.get_unitless_position())
        return (self.get_text(), renderer.dpi, int(renderer.width), int(renderer.height),
                round(float(x), 3), round(float(y), 3), to_rgba(self.get_color(), self.get_alpha()),
                hash(self.get_fontproperties()), self.get_horizontalalignment(),
                self.get_verticalalignment(), self._multialignment, self.get_rotation(),
                self.get_rotation_mode(), self.get_linespacing(), self.get_antialiased(),
                self.get_usetex())

    def _rasterise(self, renderer: RendererAgg) -> tuple:
        """The text drawn alone on a transparent buffer of the canvas's size, cropped to its ink."""
        scratch = RendererAgg(int(renderer.width), int(renderer.height), renderer.dpi)
        super().draw(scratch)
        self._renderer = renderer
        self.rasterised += 1
        rgba = np.asarray(scratch.buffer_rgba())
        ink = rgba[..., 3]
        rows, cols = np.flatnonzero(ink.any(axis=1)), np.flatnonzero(ink.any(axis=0))
        if rows.size == 0:
            return None, 0, 0
        # Agg's draw_image takes rows bottom to top and the lower-left corner, y counted from
        # the bottom of the canvas
        pixels = rgba[rows[-1]:rows[0] - 1 if rows[0] else None:-1, cols[0]:cols[-1] + 1].copy()
        return pixels, int(cols[0]), int(renderer.height) - int(rows[-1]) - 1
