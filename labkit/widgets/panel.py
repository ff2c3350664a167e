"""The panel engine: :class:`Panel` and the two sliders every panel uses.

:class:`Panel` is the reusable part of a labkit panel:

* **Coalescing.**  A slider observer only records which slider changed.  Inside a running
  event loop (a Jupyter kernel) it schedules one update ``delay`` seconds later unless one is
  already pending; the update reads the sliders' current values, so while a slider is dragged
  stale values are skipped, the last value always wins and is always drawn.  Without a running
  loop (plain Python, pytest) the update runs at once, so a test can set ``.value`` and look.
  Reading :attr:`Panel.readout` (or any state a subclass exposes through :func:`settled`)
  first runs a pending update, so code never sees a stale panel.
* **Errors do not vanish.**  Jupyter hides exceptions raised in widget callbacks in the widget's
  output state.  Here an exception inside an update is caught, written in plain words into the
  panel's ``labkit-error`` box and appended to :attr:`Panel.errors` (tests assert it is empty).
* **Values set from code.**  The sliders accept only finite numbers: a value outside the range is
  clamped to it with a note, text, booleans, None or NaN are refused (the slider keeps its value)
  with a note; notes show in the ``labkit-notice`` box and collect in :attr:`Panel.notices`.
  Nothing raises.
* **A static picture.**  Displaying a panel gives the widget view and, beside it, a PNG of the
  current figure, so an executed notebook reads well where widgets do not run.
* **Crisp.**  The figure is rendered at :data:`DPI` (a figure inch is a CSS inch) and shown at
  exactly that size, never stretched to the output's width; ``pixel_ratio=2`` renders twice as
  many pixels for a high-resolution screen and shows them at the same size.
* **Never stuck without a sign.**  From the slider change until its update is drawn, the panel
  carries the CSS class ``labkit-updating``, its status box says "updating…" and the figure is
  dimmed (a kernel busy with a timer-scheduled update looks idle in JupyterLab).
* **Fast redraws.**  The static part of the figure (axes, ticks, labels) is drawn once and
  cached; the artists an update moves are drawn over it in layers (blitting), and an update
  redraws only the layers it touched.  Keep texts out of fast layers (glyphs are costly) and no
  mathtext in texts that change (each new string is parsed anew).

A new panel, in outline (see :class:`labkit.widgets.TrailerExplorer` for a full one)::

    class MyPanel(Panel):
        result = settled("_result", "What the core said for the current sliders.")

        def __init__(self, model, params):
            self.model, self.base = model, params
            sliders = {"q": FloatLogSlider(value=1.0, base=10, min=-2, max=2, step=0.1,
                                           description="Q ×")}
            figure = Figure(figsize=(8, 3.5), layout="constrained")
            ax = figure.subplots()
            (self._line,) = ax.plot([], [])
            ...                                  # static parts: labels, limits
            freeze_layout(figure)                # lay out once, then keep that layout
            super().__init__(sliders, figure, css_class="labkit-my-panel",
                             dynamic=[[self._line]], readout_label="result:")

        def _update(self, changed):              # a frozenset of slider keys
            self._result = some_core_function(self.model, self.base, self.sliders["q"].value)
            self._line.set_data(self._result.x, self._result.y)   # move artists, no physics here
            self._touch(0)                       # the layer that changed
            self._set_readout(str(self._result))

CSS classes (stable locators for browser tests): the root widget has ``labkit-panel`` and the
panel's own class (and ``labkit-updating`` while an update is pending); each slider
``labkit-slider-<key>``; the readout ``labkit-readout``; the figure ``labkit-figure``; the error
box ``labkit-error``; the notice box ``labkit-notice``; the status box ``labkit-status``.
"""

from __future__ import annotations

import asyncio
import base64
import contextlib
import html
import math
import struct
import zlib
from collections.abc import Mapping
from typing import Any

import ipywidgets as widgets
import numpy as np
import traitlets
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .. import _validate as V
from ..plots.legend import covers_points, data_points, place_legend

__all__ = ["Panel", "FloatSlider", "FloatLogSlider", "DPI", "settled", "freeze_layout",
           "DPI_RANGE", "PIXEL_RATIO_RANGE", "DELAY_RANGE", "MAX_RENDER_DPI", "MAX_PANEL_SPEEDS",
           "check_display", "panel_speeds"]


# ---------------------------------------------------------------------------------------------
# sliders that refuse what is not a number instead of raising


def _screen(slider: Any, proposal: Mapping[str, Any], low: float, high: float) -> float:
    """Validate a proposed slider value: clamp numbers, refuse the rest; report either."""
    value = proposal["value"]
    name = slider.labkit_key or slider.description or "slider"
    if isinstance(value, (bool, str, bytes)) or value is None:
        slider.labkit_note(f"{name}: {value!r} is not a number; the slider stays at {slider.value:g}")
        return slider.value
    try:
        number = float(value)
    except (TypeError, ValueError, OverflowError):
        slider.labkit_note(f"{name}: {value!r} is not a number; the slider stays at {slider.value:g}")
        return slider.value
    if not math.isfinite(number):
        slider.labkit_note(f"{name}: {number} is not a finite number; the slider stays at "
                           f"{slider.value:g}")
        return slider.value
    if number < low or number > high:
        clamped = min(max(number, low), high)
        slider.labkit_note(f"{name}: {number:g} is outside the slider's range {low:g} … {high:g}; "
                           f"set to {clamped:g}")
        return clamped
    return number


class _AnyValue(traitlets.Any):
    """Any value, None included, goes to the validator (which refuses what is not a number)."""

    allow_none = False


class _Screened:
    """Mixin for the two slider classes: who to tell about a refused or clamped value."""

    labkit_key: str = ""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        # ipywidgets sets the value before the range and then clamps it silently when min or
        # max arrive: say so when the value asked for is not the value the slider took
        if "value" in kwargs and not self.__dict__.get("labkit_early_notes"):
            try:
                wanted = float(kwargs["value"])
            except (TypeError, ValueError, OverflowError):
                return
            low, high = self.labkit_range()
            if math.isfinite(wanted) and wanted != self.value:
                self.labkit_note(f"{self.labkit_key or self.description}: {wanted:g} is outside the "
                                 f"slider's range {low:g} … {high:g}; set to {self.value:g}")

    def labkit_range(self) -> tuple[float, float]:
        """The lowest and highest value the slider takes."""
        raise NotImplementedError

    def labkit_note(self, text: str) -> None:
        """Until a panel takes the slider over (and replaces this), keep the note: a value given
        to the constructor that had to be clamped is reported when the panel is built."""
        self.__dict__.setdefault("labkit_early_notes", []).append(text)


class FloatSlider(_Screened, widgets.FloatSlider):
    """:class:`ipywidgets.FloatSlider` that clamps or refuses values set from code with a note."""

    value = _AnyValue(0.0, help="Float value").tag(sync=True)

    def labkit_range(self) -> tuple[float, float]:
        return float(self.min), float(self.max)

    @traitlets.validate("value")
    def _validate_value(self, proposal):
        return _screen(self, proposal, *self.labkit_range())


class FloatLogSlider(_Screened, widgets.FloatLogSlider):
    """:class:`ipywidgets.FloatLogSlider` that clamps or refuses values set from code with a note."""

    value = _AnyValue(1.0, help="Float value").tag(sync=True)

    def labkit_range(self) -> tuple[float, float]:
        return float(self.base**self.min), float(self.base**self.max)

    @traitlets.validate("value")
    def _validate_value(self, proposal):
        return _screen(self, proposal, *self.labkit_range())


# ---------------------------------------------------------------------------------------------
# the reusable panel

#: figure resolution of a panel [dots per inch]: one figure inch is one CSS inch (96 CSS px),
#: so a 9 pt label is as large as the notebook's own text and the PNG is shown 1 : 1
DPI = 96.0
#: accepted ``dpi`` of a panel: below 20 its 9 pt labels are a few pixels high, above 400 a
#: 10-inch figure is 4000 pixels wide
DPI_RANGE = (20.0, 400.0)
#: accepted ``pixel_ratio`` (the screen's device pixels per CSS pixel)
PIXEL_RATIO_RANGE = (0.5, 4.0)
#: accepted coalescing ``delay`` [s]: 0 updates at once, beyond 5 s a slider seems dead
DELAY_RANGE = (0.0, 5.0)
#: most dots per inch rendered (dpi × pixel_ratio): every slider move renders the figure, and
#: 800 dpi are some 8000 × 2900 pixels (90 MB) for a 10 × 3.6 inch panel
MAX_RENDER_DPI = 800.0
#: most speeds of a panel's sweeps: a panel redoes its sweeps on every slider move (about 10 µs
#: per speed and sweep, and the explorer makes ten sweeps when it is built), so 5000 speeds
#: keep an update within a fraction of a second
MAX_PANEL_SPEEDS = 5000


def check_display(owner: str, dpi: Any, pixel_ratio: Any, delay: Any) -> tuple[float, float, float]:
    """``dpi``, ``pixel_ratio`` and ``delay`` of a panel as floats, checked before any work;
    a ValueError naming the argument (and ``owner``, the panel's class) otherwise."""
    dpi = V.in_range(dpi, f"{owner}: dpi", *DPI_RANGE, unit="dots per inch")
    pixel_ratio = V.in_range(pixel_ratio, f"{owner}: pixel_ratio", *PIXEL_RATIO_RANGE,
                             unit="device pixels per CSS pixel")
    delay = V.in_range(delay, f"{owner}: delay", *DELAY_RANGE, unit="s")
    V.at_most(dpi * pixel_ratio, MAX_RENDER_DPI,
              f"{owner}: dpi = {dpi:g} × pixel_ratio = {pixel_ratio:g} renders {dpi * pixel_ratio:g} "
              "dots per inch on every slider move", "lower dpi or pixel_ratio (the default dpi "
              f"{DPI:g} with pixel_ratio 2 is crisp on a high-resolution screen)",
              limit_name="labkit.widgets.panel.MAX_RENDER_DPI")
    return dpi, pixel_ratio, delay


def panel_speeds(value: Any, name: str) -> Any:
    """The speeds of a panel's sweep: sorted, repeats dropped, at least two, at most
    :data:`MAX_PANEL_SPEEDS` (every slider move redoes the sweep)."""
    return V.speeds(value, name, order="sort", unique=True, min_size=2, max_size=MAX_PANEL_SPEEDS,
                    limit_name="labkit.widgets.panel.MAX_PANEL_SPEEDS",
                    advice=f"use fewer {name} (the default's 50 to 160 draw a smooth curve; the "
                    "panel redoes this sweep on every slider move)")


#: the picture dims while an update is pending (one rule, kept in the status box)
_STYLE = ("<style>.labkit-panel.labkit-updating .labkit-figure {opacity: 0.55; "
          "transition: opacity 0.1s}</style>")


_BLAS: list = []   # [threadpoolctl controller, or None without threadpoolctl], made once


def _one_blas_thread() -> Any:
    """A context in which BLAS and LAPACK run on one thread (a no-op without threadpoolctl).

    A panel's matrices are 4 × 4 to 9 × 9: a second BLAS thread only costs there, and on a busy
    machine a lot (a Riccati solve took 40 ms instead of 4 ms at a load of 8 on 2 cores, the
    kernel waiting for OpenBLAS's worker threads).  The libraries' own setting is restored after.
    """
    if not _BLAS:
        try:
            from threadpoolctl import ThreadpoolController
            _BLAS.append(ThreadpoolController())
        except Exception:   # not installed, or it cannot read the libraries: leave BLAS as it is
            _BLAS.append(None)
    if _BLAS[0] is None:
        return contextlib.nullcontext()
    return _BLAS[0].limit(limits=1, user_api="blas")


class Panel:
    """Base of the labkit panels: sliders → core → artists moved in place → PNG.

    A subclass builds its sliders and its :class:`~matplotlib.figure.Figure` (with
    ``Figure(...)``, never pyplot), calls ``super().__init__(sliders, figure, css_class=...)``
    and implements :meth:`_update`.  The constructor draws the initial state.

    Parameters
    ----------
    sliders : mapping of str to slider widget
        Keyed by the names the subclass's :meth:`_update` receives; each gets the CSS class
        ``labkit-slider-<key>``.  Use :class:`FloatSlider` / :class:`FloatLogSlider`.
    figure : matplotlib.figure.Figure
        Built once by the subclass; rendered with Agg.
    css_class : str
        The panel's own CSS class (besides ``labkit-panel``), e.g. ``"labkit-trailer-explorer"``.
    dynamic : sequence of artists, or sequence of sequences of artists (layers)
        The artists an update moves.  They are drawn over a cached picture of the rest of the
        figure (blitting), which is redrawn only after :meth:`_redraw_background`.  Given as
        layers (lowest first), an update redraws only the layers from the lowest one it touched
        (:meth:`_touch`) upwards, over a cached picture of those below; an update that touches
        none redraws the top layer.
    readout_label : str
        Bold label shown before the readout.
    extra : sequence of widgets
        More widgets for the control column, below the readout.
    legends : sequence of Axes
        Axes whose legend must never hide the moving data: after each update the legend is
        checked against the axes' data and, where it would cover some, moved to a free place
        (:func:`labkit.plots.legend.place_legend`; the static picture is then redrawn once).
    dpi : float
        Resolution of the PNG [dots per inch] (default :data:`DPI`: a figure inch is a CSS
        inch, and the picture is shown at the size it is rendered at, never stretched), in
        :data:`DPI_RANGE`.
    pixel_ratio : float
        The screen's device pixels per CSS pixel (``window.devicePixelRatio``; 2 on most
        high-resolution screens): the figure is rendered that much finer and shown at the
        same size, so it is as crisp there as at 1 on an ordinary screen.  In
        :data:`PIXEL_RATIO_RANGE`, and ``dpi × pixel_ratio`` at most :data:`MAX_RENDER_DPI`.
    delay : float
        Coalescing delay inside a running event loop [s], in :data:`DELAY_RANGE`.

    Attributes
    ----------
    sliders : dict
    figure : Figure
    errors : list of str
        Every error raised inside an update, in plain words (empty when all went well).
    notices : list of str
        Every value refused or clamped by a slider.
    widget : ipywidgets.VBox
        The root widget (what displaying the panel shows).
    renders : int
        How many times the figure has been rendered (for tests of the coalescing).
    """

    def __init__(self, sliders: Mapping[str, Any], figure: Figure, *, css_class: str,
                 dynamic: Any = (), readout_label: str = "", dpi: float = DPI,
                 pixel_ratio: float = 1.0, delay: float = 0.03, extra: Any = (),
                 legends: Any = ()) -> None:
        self.sliders = dict(sliders)
        self.figure = figure
        self.errors: list[str] = []
        self.notices: list[str] = []
        self.renders = 0
        dpi, pixel_ratio, delay = check_display(type(self).__name__, dpi, pixel_ratio, delay)
        self._dpi, self._delay = dpi * pixel_ratio, delay
        self._pixel_ratio = pixel_ratio
        self._legend_axes = list(legends)
        self._legend_static: dict = {}   # axes -> (key, legend box, points of its static artists)
        self._canvas = FigureCanvasAgg(figure)
        layers = list(dynamic)
        if layers and not isinstance(layers[0], (list, tuple)):
            layers = [layers]  # one flat list: a single layer
        self._layers = [list(layer) for layer in layers] or [[]]
        self._background = None
        self._cache: list = []
        self._lowest = 0
        figure.set_dpi(self._dpi)
        self._noted: list[str] = []
        self._pending: set[str] = set()
        self._handle: asyncio.TimerHandle | None = None
        self._readout = ""
        self._readout_box = widgets.HTML("").add_class("labkit-readout")
        self._error_box = widgets.HTML("").add_class("labkit-error")
        self._notice_box = widgets.HTML("").add_class("labkit-notice")
        # "updating…" while an update is scheduled or running (the kernel may look idle then)
        self._status = widgets.HTML(_STYLE).add_class("labkit-status")
        self._image = widgets.Image(format="png").add_class("labkit-figure")
        # shown at the size it is rendered at (in CSS pixels), not stretched to the output's
        # width: stretching a PNG is what blurs it; narrower outputs shrink it (max-width)
        width, height = (round(v / self._pixel_ratio) for v in self._canvas.get_width_height())
        self._image.layout = widgets.Layout(width=f"{width}px", max_width="100%", height="auto",
                                            align_self="flex-start")
        for key, slider in self.sliders.items():
            slider.add_class(f"labkit-slider-{key}")
            slider.labkit_key = key
            early = slider.__dict__.pop("labkit_early_notes", [])
            slider.labkit_note = self._note
            for text in early:  # clamped or refused before the panel took the slider over
                self._note(text)
            slider.observe(lambda change, key=key: self._changed(key), names="value")
        controls = widgets.VBox([*self.sliders.values(),
                                 widgets.HBox([widgets.HTML(f"<b>{html.escape(readout_label)}</b>"),
                                               self._readout_box]), *extra])
        self.widget = widgets.VBox([controls, self._error_box, self._notice_box, self._status,
                                    self._image])
        self.widget.add_class("labkit-panel")
        self.widget.add_class(css_class)
        self._pending = set(self.sliders)
        self.settle()

    # -- public ---------------------------------------------------------------------------------
    @property
    def readout(self) -> str:
        """The text shown in the readout box (after any pending update)."""
        self.settle()
        return self._readout

    @property
    def updating(self) -> bool:
        """True while an update is scheduled or running (the panel shows "updating…")."""
        return "labkit-updating" in self.widget._dom_classes

    @property
    def values(self) -> dict[str, float]:
        """Current slider values, by key."""
        return {key: float(s.value) for key, s in self.sliders.items()}

    def settle(self) -> None:
        """Run a pending update now (an update scheduled by a slider change is then dropped)."""
        if self._handle is not None:
            self._handle.cancel()
            self._handle = None
        if self._pending:
            self._flush()

    def png(self) -> bytes:
        """The figure as PNG bytes, as shown in the panel."""
        self.settle()
        return bytes(self._image.value)

    def _repr_mimebundle_(self, include=None, exclude=None) -> dict[str, Any]:
        self.settle()
        bundle = self.widget._repr_mimebundle_(include=include, exclude=exclude) or {}
        bundle = dict(bundle)
        bundle["image/png"] = base64.b64encode(bytes(self._image.value)).decode("ascii")
        bundle["text/plain"] = repr(self)
        return bundle

    def __repr__(self) -> str:
        values = ", ".join(f"{k}={v:g}" for k, v in self.values.items())
        return f"{type(self).__name__}({values}): {self._readout}"

    # -- for subclasses --------------------------------------------------------------------------
    def _update(self, changed: frozenset[str]) -> None:
        """Recompute what depends on the ``changed`` slider keys and move the artists."""
        raise NotImplementedError

    def _set_readout(self, text: str) -> None:
        self._readout = text
        self._readout_box.value = html.escape(text)

    # -- machinery -------------------------------------------------------------------------------
    def _changed(self, key: str) -> None:
        self._pending.add(key)
        try:
            loop = asyncio.get_running_loop()
        except RuntimeError:  # plain Python: update now
            self._flush()
            return
        if self._handle is None:
            self._show_updating(True)  # sent now, before the computation holds the kernel
            self._handle = loop.call_later(self._delay, self._on_timer)

    def _show_updating(self, on: bool) -> None:
        if on == self.updating:
            return
        if on:
            self.widget.add_class("labkit-updating")
            self._status.value = _STYLE + "<i>updating…</i>"
        else:
            self.widget.remove_class("labkit-updating")
            self._status.value = _STYLE

    def _on_timer(self) -> None:
        self._handle = None
        if self._pending:
            self._flush()

    def _flush(self) -> None:
        changed, self._pending = frozenset(self._pending), set()
        try:
            with _one_blas_thread():
                self._update(changed)
            self._clear_legends()
            self._render()
        except Exception as exc:  # shown in the panel and kept: never lost in widget state
            text = f"could not update the panel ({', '.join(sorted(changed))} changed): " \
                   f"{type(exc).__name__}: {exc}"
            self.errors.append(text)
            self._error_box.value = html.escape(text)
        else:
            self._error_box.value = ""
        self._notice_box.value = "<br>".join(html.escape(t) for t in self._noted)
        self._noted = []
        self._show_updating(False)

    def _render(self) -> None:
        """Blit in layers: the static part (axes, ticks, labels) is drawn once; each layer of
        ``self._layers`` is drawn over the cached picture of the layers below it, and the
        layers below the lowest one an update touched are not drawn again."""
        canvas = self._canvas
        if self._background is None:
            for layer in self._layers:
                for artist in layer:
                    artist.set_animated(True)  # left out of a full draw
            canvas.draw()
            self._background = canvas.copy_from_bbox(self.figure.bbox)
            self._cache = [None] * len(self._layers)
            self._lowest = 0
        start = min(self._lowest, len(self._layers) - 1)
        below = self._background if start == 0 else self._cache[start - 1]
        if below is None:  # a layer below was never drawn: start from the bottom
            start, below = 0, self._background
        canvas.restore_region(below)
        for k in range(start, len(self._layers)):
            for artist in self._layers[k]:
                self.figure.draw_artist(artist)
            if k < len(self._layers) - 1:
                self._cache[k] = canvas.copy_from_bbox(self.figure.bbox)
        self._lowest = len(self._layers)
        self._image.value = png_bytes(canvas.buffer_rgba())
        self.renders += 1

    def _clear_legends(self) -> None:
        """Move a legend that would now hide data of its axes (see ``legends``).

        Only the moving artists (those of ``dynamic``) are looked at anew on each update: the
        legend's box and the points of the static artists are kept while the legend, the axes'
        place and their limits stay the same, until :meth:`_redraw_background`.
        """
        moving = {id(artist) for layer in self._layers for artist in layer}
        for ax in self._legend_axes:
            legend = ax.get_legend()
            if legend is None:
                continue
            key = (legend, tuple(ax.viewLim.bounds), tuple(ax.bbox.bounds))
            kept = self._legend_static.get(ax)
            if kept is None or kept[0] != key:
                box = legend.get_window_extent()
                kept = (key, box, data_points(ax, keep=lambda a: id(a) not in moving))
                self._legend_static[ax] = kept
            _, box, static = kept
            if covers_points(box, static) or \
                    covers_points(box, data_points(ax, keep=lambda a: id(a) in moving)):
                kw = {"fontsize": legend.prop.get_size_in_points(), "ncol": legend._ncols}
                place_legend(ax, **kw)
                self._redraw_background()

    def _touch(self, layer: int) -> None:
        """For subclasses: the artists of ``layer`` (and so all above it) changed."""
        self._lowest = min(self._lowest, layer)

    def _redraw_background(self) -> None:
        """For subclasses: call when a static part changed (axis limits, labels)."""
        self._background = None
        self._legend_static.clear()   # the static artists' points kept for the legend check

    def _note(self, text: str) -> None:
        self.notices.append(text)
        self._noted.append(text)  # shown with the update it belongs to, all of them
        self._notice_box.value = "<br>".join(html.escape(t) for t in self._noted)


def _chunk(tag: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data))


def png_bytes(rgba: Any) -> bytes:
    """An RGB PNG of an (height, width, 4) array of 8-bit RGBA pixels; the alpha is dropped.

    A panel's picture is opaque.  Written here rather than with PIL, whose encoder tries five row
    filters per row: rows without a filter, deflated at level 1, make a PNG of about the same
    size in half the time (~5 ms instead of ~8 ms for a 960 × 326 panel), on every slider move.
    """
    pixels = np.asarray(rgba)
    height, width = pixels.shape[:2]
    rows = np.zeros((height, 1 + 3 * width), np.uint8)   # each row: filter type 0, then RGB
    rows[:, 1:].reshape(height, width, 3)[...] = pixels[..., :3]
    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)   # 8 bits, RGB
    return (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", header)
            + _chunk(b"IDAT", zlib.compress(rows, 1)) + _chunk(b"IEND", b""))


def settled(name: str, doc: str) -> property:
    """A read-only panel attribute: the private ``name``, read after any pending update.

    For a panel's state (``params = settled("_params", "...")``), so code never sees values of
    an update still waiting for its timer.
    """
    def get(panel: Panel) -> Any:
        panel.settle()
        return getattr(panel, name)

    return property(get, doc=doc)


def freeze_layout(figure: Figure) -> None:
    """Lay ``figure`` out once (with its longest texts set), then keep that layout.

    Constrained layout on every draw would cost as much as the drawing itself, and a layout that
    moved with the texts would make the cached static picture of :class:`Panel` wrong.
    """
    figure.draw_without_rendering()
    figure.set_layout_engine("none")
