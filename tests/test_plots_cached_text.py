"""Tests of labkit.plots.cached_text: a title drawn from kept pixels looks exactly like a Text."""

from __future__ import annotations

import io

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from labkit.plots.cached_text import CachedText

TEXT = "fixed gain unstable from 42.3 m/s (152 km/h), oscillatory"


def _panel(cached: bool, **kwargs):
    """A figure with an animated title over a cached background, as the panels blit it."""
    figure = Figure(figsize=(6, 2), dpi=72)
    canvas = FigureCanvasAgg(figure)
    ax = figure.subplots()
    ax.plot([0, 1], [0, 1])
    title = ax.set_title(TEXT, fontsize=9, color="crimson", **kwargs)
    figure.draw_without_rendering()
    if cached:
        title = CachedText.replacing(title)
    title.set_animated(True)
    canvas.draw()
    return figure, canvas, title, canvas.copy_from_bbox(figure.bbox)


def _frame(figure, canvas, title, background) -> np.ndarray:
    canvas.restore_region(background)
    figure.draw_artist(title)
    return np.asarray(canvas.buffer_rgba()).astype(int)


def test_kept_pixels_equal_a_plain_text_and_are_not_rasterised_again():
    plain = _frame(*_panel(False))
    figure, canvas, title, background = _panel(True)
    first = _frame(figure, canvas, title, background)
    assert title.rasterised == 1
    again = _frame(figure, canvas, title, background)
    assert title.rasterised == 1                     # pasted, not drawn from glyphs
    np.testing.assert_array_equal(again, first)
    # Agg blends the kept bitmap as it blends glyphs: at most one level of rounding
    assert np.abs(first - plain).max() <= 1
    ink = (plain[..., :3] < 250).any(axis=2).sum()
    assert ink > 500                                 # the title is really there


def test_a_new_string_is_drawn_once_and_the_cache_is_bounded():
    figure, canvas, title, background = _panel(True)
    title._cache_size = 3
    frames = {}
    for text in ("a 1", "a 2", "a 3", "a 1", "a 4", "a 2"):
        title.set_text(text)
        frames.setdefault(text, []).append(_frame(figure, canvas, title, background))
    # "a 1" was kept (drawn again while 3 strings fit); "a 2" had been dropped by then
    assert title.rasterised == 5
    np.testing.assert_array_equal(frames["a 1"][0], frames["a 1"][1])
    np.testing.assert_array_equal(frames["a 2"][0], frames["a 2"][1])
    assert not np.array_equal(frames["a 1"][0], frames["a 2"][0])
    assert len(title._bitmaps) == 3


def test_moving_or_restyling_the_text_draws_it_anew():
    figure, canvas, title, background = _panel(True)
    first = _frame(figure, canvas, title, background)
    title.set_color("k")
    dark = _frame(figure, canvas, title, background)
    title.set_x(0.3)
    moved = _frame(figure, canvas, title, background)
    assert title.rasterised == 3
    assert not np.array_equal(first, dark) and not np.array_equal(dark, moved)


def test_vector_output_and_boxed_text_draw_real_text():
    figure, canvas, title, background = _panel(True)
    title.set_animated(False)
    buffer = io.BytesIO()
    with matplotlib.rc_context({"svg.fonttype": "none"}):   # text as <text>, not outlines
        figure.savefig(buffer, format="svg")
    assert TEXT.split(" (")[0] in buffer.getvalue().decode()
    assert title.rasterised == 0
    boxed = CachedText(0.5, 0.5, TEXT, bbox={"facecolor": "w"}, transform=figure.transFigure)
    figure.add_artist(boxed)
    boxed.set_animated(True)
    _frame(figure, canvas, boxed, background)
    assert boxed.rasterised == 0
