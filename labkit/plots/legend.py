"""A legend placed where it hides no data: the first free corner or side, else outside the axes.

matplotlib's ``loc="best"`` only minimises the overlap with the data; :func:`place_legend` tries
the usual positions in order and keeps the first whose box covers no data point, no stretch of a
data line and no annotation of the axes, and puts the legend beside the axes when none is free.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.collections import PathCollection
from matplotlib.layout_engine import ConstrainedLayoutEngine
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon, Rectangle
from matplotlib.transforms import Bbox

__all__ = ["place_legend", "legend_covers", "data_points", "covers_points"]

#: tried in this order: corners first (they hide least), then the sides
LOCATIONS = ("lower left", "lower right", "upper right", "upper left", "center left", "center right",
             "lower center", "upper center")
_SAMPLE_PX = 2.0  # lines are sampled every 2 pixels: no stretch of a line can pass unseen
_PAD_PX = 3.0  # a marker (3 pt across) whose centre is this close to the box would touch it


def place_legend(ax: Any, *, locations: tuple[str, ...] = LOCATIONS, outside: str = "right",
                 **kw: Any) -> Any:
    """Add a legend to ``ax`` where it covers none of the axes' data; return the Legend.

    Parameters
    ----------
    ax : Axes
        Its lines (with data coordinates), collections and texts are what must stay visible;
        lines spanning the axes (``axhline``/``axvline``) are references, not data.
    locations : tuple of str
        Positions inside the axes, tried in order.
    outside : {"right", "below"}
        Where the legend goes when no position inside is free: beside the axes on the right, or
        below them, centred.
    **kw
        Passed to :meth:`Axes.legend` (``fontsize``, ``ncol``, ...).
    """
    figure = ax.figure
    if isinstance(figure.get_layout_engine(), ConstrainedLayoutEngine):
        figure.draw_without_rendering()  # constrained layout: the axes' final place first
    obstacles = None
    for loc in locations:
        legend = ax.legend(loc=loc, **kw)
        if obstacles is None:
            obstacles = data_points(ax)
        if not _covers(legend.get_window_extent().padded(_PAD_PX), obstacles):
            return legend
    if outside == "below":
        return ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), **kw)
    return ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, **kw)


def legend_covers(box: Bbox, ax: Any) -> bool:
    """Does the box (display coordinates [px]) cover any of the axes' data (see :func:`data_points`)?"""
    return _covers(box.padded(_PAD_PX), data_points(ax))


def covers_points(box: Bbox, points: np.ndarray) -> bool:
    """Does the box (display coordinates [px]) cover any of ``points`` (from :func:`data_points`)?"""
    return _covers(box.padded(_PAD_PX), points)


def data_points(ax: Any, keep: Any = None) -> np.ndarray:
    """Display coordinates [px] of everything a legend must not cover, shape (n, 2).

    Markers of every line, points every 2 px along every drawn line segment, the offsets of
    scatter plots, the outline of every bar and of every polygon (the top view's bodies), and
    the corners and centre of each text inside the axes.  ``keep``, a function of an artist,
    limits them to the artists it is true for (a panel keeps the points of its static artists
    and recomputes only those of the moving ones).
    """
    points = []
    if keep is None:
        def keep(artist: Any) -> bool:
            return True
    trans_data = ax.transData
    for line in ax.get_lines():
        if not keep(line):
            continue
        if not line.get_visible() or line.get_transform() != trans_data:
            continue  # axhline/axvline are drawn in blended coordinates: references, not data
        xy = np.column_stack([np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)])
        if xy.size == 0:
            continue
        px = trans_data.transform(xy)
        if _has_marker(line):
            points.append(px[np.all(np.isfinite(px), axis=1)])
        if line.get_linestyle() not in ("None", "none", "", " "):
            points.append(_along(px))
    for coll in ax.collections:  # scatter plots (a shaded region is no data point)
        if not keep(coll):
            continue
        if isinstance(coll, PathCollection) and coll.get_visible() and len(coll.get_offsets()):
            px = coll.get_offset_transform().transform(coll.get_offsets())
            points.append(px[np.all(np.isfinite(px), axis=1)])
    patches = [patch for patch in ax.patches if keep(patch)]
    for patch in patches:  # bars: their outline, every 2 px, and their centre
        if isinstance(patch, Rectangle) and patch.get_visible() and patch.get_transform() == trans_data:
            b = patch.get_window_extent()
            if b.width > 0 and b.height > 0:
                corners = np.array([[b.x0, b.y0], [b.x1, b.y0], [b.x1, b.y1], [b.x0, b.y1], [b.x0, b.y0]])
                points += [_along(corners), np.array([[0.5 * (b.x0 + b.x1), 0.5 * (b.y0 + b.y1)]])]
    for patch in patches:  # outlines (the top view's car and trailer): every 2 px along them
        if isinstance(patch, Polygon) and patch.get_visible() and patch.get_transform() == trans_data:
            xy = np.asarray(patch.get_xy(), float)
            if len(xy):
                points.append(_along(trans_data.transform(np.vstack([xy, xy[:1]]))))
    texts = [text for text in ax.texts if keep(text) and text.get_visible() and text.get_text()]
    axes_box = ax.get_window_extent() if texts else None
    for text in texts:
        b = text.get_window_extent()
        if b.overlaps(axes_box):
            points.append(np.array([[b.x0, b.y0], [b.x1, b.y0], [b.x0, b.y1], [b.x1, b.y1],
                                    [0.5 * (b.x0 + b.x1), 0.5 * (b.y0 + b.y1)]]))
    return np.vstack(points) if points else np.zeros((0, 2))


def _has_marker(line: Line2D) -> bool:
    return line.get_marker() not in (None, "None", "none", "", " ")


def _along(px: np.ndarray) -> np.ndarray:
    """Points every ``_SAMPLE_PX`` pixels along a polyline (NaNs break it)."""
    a, b = px[:-1], px[1:]
    ok = np.all(np.isfinite(a), axis=1) & np.all(np.isfinite(b), axis=1)
    a, b = a[ok], b[ok]
    if not len(a):
        return np.zeros((0, 2))
    n = np.maximum(1, np.ceil(np.hypot(*(b - a).T) / _SAMPLE_PX)).astype(int)
    # j / k for j = 0 … k - 1 of each segment (k = n[i]), without a Python loop over segments
    k = np.repeat(n, n)
    steps = (np.arange(k.size) - np.repeat(np.cumsum(n) - n, n)) / k
    start = np.repeat(a, n, axis=0)
    return np.vstack([start + steps[:, None] * (np.repeat(b, n, axis=0) - start), b[-1:]])


def _covers(box: Bbox, points: np.ndarray) -> bool:
    if not len(points):
        return False
    inside = ((points[:, 0] >= box.x0) & (points[:, 0] <= box.x1) &
              (points[:, 1] >= box.y0) & (points[:, 1] <= box.y1))
    return bool(inside.any())
