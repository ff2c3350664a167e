"""Live panels for the notebooks: sliders over the numeric core, a figure updated in place.

A panel is a thin adapter (see ``STYLE.md``: widgets are adapters).  It owns ipywidgets sliders,
one :class:`matplotlib.figure.Figure` built once (not through pyplot, so the panel draws the same
whatever ``MPLBACKEND`` or ``%matplotlib`` mode is active), and a few HTML boxes.  When a slider
moves, the panel asks the core for new numbers, moves its artists (``set_data``, ``set_offsets``,
text) and renders the figure with Agg into an :class:`ipywidgets.Image` as a PNG.

:class:`Panel` is the reusable part:

* **Coalescing.**  A slider observer only records which slider changed.  Inside a running
  event loop (a Jupyter kernel) it schedules one update ``delay`` seconds later unless one is
  already pending; the update reads the sliders' current values, so while a slider is dragged
  stale values are skipped, the last value always wins and is always drawn.  Without a running
  loop (plain Python, pytest) the update runs at once, so a test can set ``.value`` and look.
  Reading :attr:`Panel.readout` (or any state a subclass exposes through :meth:`Panel.settle`)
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

A new panel, in outline (see :class:`TrailerExplorer` for a full one)::

    class MyPanel(Panel):
        def __init__(self, model, params):
            self.model, self.base = model, params
            sliders = {"q": FloatLogSlider(value=1.0, base=10, min=-2, max=2, step=0.1,
                                           description="Q ×")}
            figure = Figure(figsize=(8, 3.5), layout="constrained")
            ax = figure.subplots()
            (self._line,) = ax.plot([], [])
            ...                                  # static parts: labels, limits
            figure.draw_without_rendering()      # lay out once,
            figure.set_layout_engine("none")     # then freeze the layout
            super().__init__(sliders, figure, css_class="labkit-my-panel",
                             dynamic=[[self._line]], readout_label="result:")

        def _update(self, changed):              # a frozenset of slider keys
            result = some_core_function(self.model, self.base, self.sliders["q"].value)
            self._line.set_data(result.x, result.y)   # move artists, no physics here
            self._touch(0)                       # the layer that changed
            self._set_readout(str(result))

CSS classes (stable locators for browser tests): the root widget has ``labkit-panel`` and the
panel's own class (and ``labkit-updating`` while an update is pending); each slider
``labkit-slider-<key>``; the readout ``labkit-readout``; the figure ``labkit-figure``; the error
box ``labkit-error``; the notice box ``labkit-notice``; the status box ``labkit-status``.

:class:`TrailerExplorer` (notebook 04) moves the trailer's centre of mass and scales its mass.
"""

from __future__ import annotations

import asyncio
import base64
import dataclasses
import html
import io
import itertools
import math
from collections.abc import Mapping
from typing import Any

import ipywidgets as widgets
import numpy as np
import PIL.Image
import traitlets
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from . import _validate as V
from .linear_model import LinearModel
from .params import Params
from .plots.cached_text import CachedText
from .plots.legend import legend_covers, place_legend
from .plots.stability import MODE_COLORS, coinciding_modes, plot_damping, plot_locus
from .stability import CriticalSpeed, StabilitySweep, critical_speed, damping_ratio, stability_sweep

__all__ = ["Panel", "FloatSlider", "FloatLogSlider", "TrailerExplorer", "LQRTuner"]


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
#: the picture dims while an update is pending (one rule, kept in the status box)
_STYLE = ("<style>.labkit-panel.labkit-updating .labkit-figure {opacity: 0.55; "
          "transition: opacity 0.1s}</style>")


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
        inch, and the picture is shown at the size it is rendered at, never stretched).
    pixel_ratio : float
        The screen's device pixels per CSS pixel (``window.devicePixelRatio``; 2 on most
        high-resolution screens): the figure is rendered that much finer and shown at the
        same size, so it is as crisp there as at 1 on an ordinary screen.
    delay : float
        Coalescing delay inside a running event loop [s].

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
        if not (isinstance(pixel_ratio, (int, float)) and 0.5 <= pixel_ratio <= 4):
            raise ValueError(f"{type(self).__name__}: pixel_ratio must be a number from 0.5 to 4 "
                             f"(the screen's device pixels per CSS pixel), got {pixel_ratio!r}")
        self._dpi, self._delay = float(dpi) * float(pixel_ratio), float(delay)
        self._pixel_ratio = float(pixel_ratio)
        self._legend_axes = list(legends)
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
        width, height = canvas.get_width_height()
        picture = PIL.Image.frombuffer("RGBA", (width, height), canvas.buffer_rgba(), "raw",
                                       "RGBA", 0, 1).convert("RGB")
        buf = io.BytesIO()
        picture.save(buf, format="png", compress_level=1)  # fast; the PNG stays small
        self._image.value = buf.getvalue()
        self.renders += 1

    def _clear_legends(self) -> None:
        """Move a legend that would now hide data of its axes (see ``legends``)."""
        for ax in self._legend_axes:
            legend = ax.get_legend()
            if legend is None:
                continue
            box = legend.get_window_extent()
            if legend_covers(box, ax):
                kw = {"fontsize": legend.prop.get_size_in_points(), "ncol": legend._ncols}
                place_legend(ax, **kw)
                self._redraw_background()

    def _touch(self, layer: int) -> None:
        """For subclasses: the artists of ``layer`` (and so all above it) changed."""
        self._lowest = min(self._lowest, layer)

    def _redraw_background(self) -> None:
        """For subclasses: call when a static part changed (axis limits, labels)."""
        self._background = None

    def _note(self, text: str) -> None:
        self.notices.append(text)
        self._noted.append(text)  # shown with the update it belongs to, all of them
        self._notice_box.value = "<br>".join(html.escape(t) for t in self._noted)


# ---------------------------------------------------------------------------------------------
# notebook 04: the trailer's load


class TrailerExplorer(Panel):
    """Move the trailer's centre of mass and scale its mass: critical speed and eigenvalues live.

    Three sliders: ``l2t`` (trailer CoM to axle [m], L_t kept, as
    :meth:`labkit.Params.with_trailer_com`), ``trailer_scale`` (mt and It multiplied by one factor,
    logarithmic, as :meth:`labkit.Params.scale_trailer`) and ``vx`` (the speed at which the
    eigenvalues are marked [m/s]).  The figure shows the damping ratios over speed with the
    critical speed and the ``vx`` slider marked, and the eigenvalue locus with the eigenvalues at
    ``vx`` highlighted.  Display the object in a notebook to get the panel.

    Parameters
    ----------
    model : LinearModel
        The (student's) linear model.
    params : Params
        The base parameters; the sliders start at their ``l2t``, at factor 1 and at ``vx``.
    vx : float
        Initial speed of the ``vx`` slider [m/s].
    l2t_range : (float, float)
        Range of the ``l2t`` slider [m] (its upper end is kept below L_t).
    speeds : array_like, optional
        Speeds of the damping sweep [m/s], at least two (taken sorted, repeats dropped); the
        ``vx`` slider spans the same range.  Default: 1 … 80 m/s every 0.5 m/s.
    v_max : float
        Highest speed searched for the critical speed [m/s].
    dpi, pixel_ratio, delay
        As for :class:`Panel`.

    The four damping curves keep their colours as the sliders move: each update puts every
    curve on the line whose curve it continues, and modes with the same ζ at every speed (a
    complex pair) are drawn as one curve.

    Attributes
    ----------
    sliders : dict
        ``"l2t"``, ``"trailer_scale"``, ``"vx"``.
    params : Params
        The parameters the sliders describe now.
    critical : CriticalSpeed or None
        Their critical speed (None: stable up to ``v_max``).
    sweep : StabilitySweep
        The damping sweep drawn.
    marked : ndarray, shape (4,)
        The eigenvalues at the ``vx`` slider [1/s], sorted (as ``numpy.sort_complex``).
    readout : str
        The critical-speed text shown, e.g. ``"31.89 m/s (114.8 km/h), oscillatory at 0.40 Hz"``.
    figure : matplotlib.figure.Figure
    """

    #: the locus is zoomed on the slow modes, as in notebook 03 [1/s]
    LOCUS_XLIM = (-10.0, 2.0)

    def __init__(self, model: LinearModel, params: Params, *, vx: float = 25.0,
                 l2t_range: tuple[float, float] = (-1.0, 2.0), speeds: Any = None,
                 v_max: float = 100.0, dpi: float = DPI, pixel_ratio: float = 1.0,
                 delay: float = 0.03) -> None:
        if not isinstance(model, LinearModel):
            raise TypeError(f"TrailerExplorer: model must be a labkit.LinearModel, got "
                            f"{type(model).__name__}")
        if not isinstance(params, Params):
            raise TypeError(f"TrailerExplorer: params must be labkit.Params, got "
                            f"{type(params).__name__}")
        self.model, self.base_params, self.v_max = model, params, V.road_speed(v_max, "v_max")
        self._speeds = np.arange(1.0, 80.25, 0.5) if speeds is None else \
            V.speeds(speeds, "speeds", order="sort", unique=True, min_size=2)
        vx = V.real(vx, "vx", unit="m/s", what="a speed")   # then kept within the speeds
        lo, hi = V.interval(l2t_range, "l2t_range", unit="m")
        hi = min(hi, 0.9 * params.Lt)   # the CoM stays behind the hitch: l1t = L_t - l2t > 0
        if not lo < hi:
            raise ValueError(f"l2t_range must start below 0.9 L_t = {hi:g} m (l2t = L_t puts the "
                             f"CoM on the hitch), got {tuple(l2t_range)}")
        # values outside a slider's range are clamped by the slider, with a note in the panel
        sliders = {
            "l2t": FloatSlider(value=params.l2t, min=lo, max=hi, step=0.05,
                               description="l2t [m]", readout_format=".2f"),
            "trailer_scale": FloatLogSlider(value=1.0, base=2.0, min=-2.0, max=2.0, step=0.125,
                                            description="mt, It ×", readout_format=".2f"),
            "vx": FloatSlider(value=vx, min=float(self._speeds[0]), max=float(self._speeds[-1]),
                              step=0.5, description="vx [m/s]", readout_format=".1f"),
        }
        for s in sliders.values():
            s.style.description_width = "5em"
            s.layout.width = "28em"
        self._params: Params = params
        self._critical: CriticalSpeed | None = None
        self._sweep = stability_sweep(model, params, self._speeds)
        self._marked = np.zeros(4, complex)
        # one fixed height of the zoomed locus for every slider position (fixed axes: an update
        # only redraws the data), from the corners of the slider ranges
        corners = [params.with_trailer_com(l2t).scale_trailer(k)
                   for l2t in (lo, params.l2t, hi) for k in (0.25, 1.0, 4.0)]
        self._locus_height = _locus_height(
            [stability_sweep(model, c, self._speeds).eigenvalues for c in corners], self.LOCUS_XLIM)
        figure = Figure(figsize=(10.0, 3.6), layout="constrained")
        self._build(figure)
        super().__init__(sliders, figure, css_class="labkit-trailer-explorer",
                         dynamic=[[*self._modes, self._crit_line, self._crit_text, self._locus],
                                  [self._vx_line, self._vx_dots, self._marks]],
                         readout_label="critical speed:", dpi=dpi, pixel_ratio=pixel_ratio,
                         delay=delay)

    def _build(self, figure: Figure) -> None:
        ax_d, ax_l = figure.subplots(1, 2, width_ratios=(1.25, 1.0))
        # four lines of four colours, the curves drawn as the static plot draws them; from then
        # on an update puts each curve on the line whose curve it continues (see _draw_sweep)
        d = plot_damping(self._sweep, None, ax=ax_d, style="-", legend=False)
        self._modes = d["modes"]
        used = {line.get_color() for line in self._modes if len(line.get_xdata())}
        spare = iter(c for c in MODE_COLORS if c not in used)  # a hidden pair member's own colour
        for line in self._modes:
            if not len(line.get_xdata()):
                line.set_color(next(spare))
        ax_d.set_xlim(self._speeds[0], self._speeds[-1])
        self._crit_line = ax_d.axvline(np.nan, color="crimson", ls="--", lw=1.2)
        self._crit_text = ax_d.set_title("", color="crimson", fontsize=9)
        self._vx_line = ax_d.axvline(np.nan, color="0.3", lw=0.8, ls=":")
        self._vx_dots = ax_d.scatter(np.full(4, np.nan), np.full(4, np.nan), s=30,
                                     facecolors="none", edgecolors="k", zorder=3)
        loc = plot_locus(self._sweep, ax=ax_l, colorbar=True, xlim=self.LOCUS_XLIM)
        self._locus = loc["points"]
        self._locus.set_sizes([5])
        ax_l.set_ylim(-self._locus_height, self._locus_height)
        self._marks = ax_l.scatter(np.full(4, np.nan), np.full(4, np.nan), s=60, marker="o",
                                   facecolors="none", edgecolors="crimson", linewidths=1.8,
                                   zorder=3, label="at $v_x$ slider")
        # static title: text is costly to render, and the vx slider shows its value
        ax_l.set_title("eigenvalues over speed (circled: at the vx slider)", fontsize=9)
        self._ax_locus = ax_l
        # lay the figure out once for the longest texts, then freeze it: constrained layout on
        # every draw would cost as much as the drawing itself
        self._crit_text.set_text("critical speed: 00.00 m/s (000.0 km/h), oscillatory at 0.00 Hz")
        figure.draw_without_rendering()
        figure.set_layout_engine("none")

    # state, always after any pending update
    @property
    def params(self) -> Params:
        self.settle()
        return self._params

    @property
    def critical(self) -> CriticalSpeed | None:
        self.settle()
        return self._critical

    @property
    def sweep(self) -> StabilitySweep:
        self.settle()
        return self._sweep

    @property
    def marked(self) -> np.ndarray:
        self.settle()
        return self._marked

    def _update(self, changed: frozenset[str]) -> None:
        values = {key: float(s.value) for key, s in self.sliders.items()}
        if changed & {"l2t", "trailer_scale"}:
            params = self.base_params.with_trailer_com(values["l2t"]) \
                .scale_trailer(values["trailer_scale"])
            sweep = stability_sweep(self.model, params, self._speeds)
            crit = critical_speed(self.model, params, v_max=self.v_max)
            self._params, self._sweep, self._critical = params, sweep, crit
            self._draw_sweep()
            self._touch(0)  # the sweep's layer; a vx move alone redraws only the marks above it
        self._marked = np.sort_complex(
            stability_sweep(self.model, self._params, [values["vx"]]).eigenvalues[0])
        self._draw_marks(values["vx"])

    def _draw_sweep(self) -> None:
        sweep, crit = self._sweep, self._critical
        # one line per visible curve (modes with the same ζ at every speed are one curve), each
        # on the line (and so in the colour) whose curve it continues
        curves = [sweep.damping[:, group[0]] for group in coinciding_modes(sweep.damping)]
        drawn = [np.asarray(line.get_ydata(), float) for line in self._modes]
        nan = np.full(len(sweep.speeds), np.nan)
        for line, curve in zip(self._modes, _continue_curves(drawn, curves), strict=True):
            line.set_data(sweep.speeds, nan if curve is None else curve)
        if crit is None:
            text = f"stable up to {self.v_max:g} m/s"
            self._crit_line.set_xdata([np.nan, np.nan])
        elif crit.vx == 0.0:
            text = "unstable at every speed"
            self._crit_line.set_xdata([np.nan, np.nan])
        else:
            text = str(crit)
            self._crit_line.set_xdata([crit.vx, crit.vx])
        self._crit_text.set_text(f"critical speed: {text}")  # plain text: mathtext is slow
        self._set_readout(text)
        eig = sweep.eigenvalues
        self._locus.set_offsets(np.column_stack([eig.real.ravel(), eig.imag.ravel()]))

    def _draw_marks(self, vx: float) -> None:
        eig = self._marked
        self._vx_line.set_xdata([vx, vx])
        self._vx_dots.set_offsets(np.column_stack([np.full(4, vx), damping_ratio(eig)]))
        self._marks.set_offsets(np.column_stack([eig.real, eig.imag]))


def _continue_curves(drawn: list[np.ndarray], curves: list[np.ndarray]) -> list[np.ndarray | None]:
    """Put each new curve on the line whose drawn curve it continues (None: a line left empty).

    Of all ways to give the new curves distinct lines, the one with the smallest sum of mean
    distances to what those lines showed; a line that showed nothing costs 2, the largest
    possible mean distance of two damping ratios, so it is taken only for a curve that is new.
    """
    n = len(drawn)
    cost = np.full((len(curves), n), 2.0)
    for j, old in enumerate(drawn):
        if old.shape == curves[0].shape and np.isfinite(old).all():
            for i, new in enumerate(curves):
                cost[i, j] = np.abs(new - old).mean()
    best = min(itertools.permutations(range(n), len(curves)),
               key=lambda lines: sum(cost[i, j] for i, j in enumerate(lines)))
    out: list[np.ndarray | None] = [None] * n
    for i, j in enumerate(best):
        out[j] = curves[i]
    return out


def _locus_height(eigenvalues: list[np.ndarray], xlim: tuple[float, float]) -> float:
    """Half-height [rad/s] that shows every eigenvalue with Re λ in ``xlim``, in whole 2 rad/s."""
    tops = [np.abs(e.imag[(e.real >= xlim[0]) & (e.real <= xlim[1])]).max(initial=0.0)
            for e in eigenvalues]
    return 2.0 * math.ceil(max(1.1 * max(tops), 1.0) / 2.0)


# ---------------------------------------------------------------------------------------------
# notebook 05: the LQR weights


class LQRTuner(Panel):
    """Tune the LQR weights live: gains, closed-loop damping over speed, a nonlinear run.

    Sliders (all logarithmic except ``vx``): ``q1`` … ``q4`` the diagonal of Q (weights on
    ``vyc, Ozc, dGamma, Gamma``), ``R`` the input weight, ``vx`` the design speed [m/s].  For
    every change the panel designs the LQR (:func:`labkit.lqr.design`), shows its gains with
    units in the readout, and draws: the smallest closed-loop damping ratio over speed with the
    gain held fixed and scheduled, against the open loop, with the critical speeds; and a short
    nonlinear run (:func:`labkit.simulate`) of the course manoeuvre above the open-loop critical
    speed with the fixed gain, its hitch angle and the actuator effort (δt in degrees, ΔM in
    kN·m) within the actuator limits.

    Parameters
    ----------
    model : LinearModel
        The (student's) linear model the design uses.
    params : Params
        Parameters of the plant (design and simulation).
    actuator : {"delta_t", "DeltaM"}
    Q : sequence of 4 floats, optional
        Initial weights (default :attr:`DEFAULT_Q`: a starting point, not a tuned answer).
    R : float
        Initial input weight.
    vx : float
        Initial design speed [m/s].
    speeds : array_like, optional
        Speeds of the fixed-gain damping curve [m/s], at least two (taken sorted, repeats
        dropped; default 1 … 50 m/s, 50 points).
    scheduled_speeds : array_like, optional
        Speeds at which the scheduled gain is designed [m/s] (default every 2 m/s): one LQR
        per speed is the costliest part of an update.
    run_speed : float, optional
        Speed of the nonlinear run [m/s] (default 3 m/s above the open-loop critical speed).
    t_end : float
        Length of the run [s].
    dt, rtol : float
        Output interval [s] and relative tolerance of the run: 0.02 s draws an 8 s run with 400
        points, more than the panel has pixels across, and 1e-6 is a thousandth of a pixel (the
        notebooks' own runs use 0.01 s and 1e-8; finer costs time and shows nothing more).
    limits : dict, optional
        Actuator limits (default ±5° for δt, ±3 kN·m for ΔM, as notebook 05 argues).
    dpi, pixel_ratio, delay
        As for :class:`Panel`.

    Attributes
    ----------
    sliders : dict
        ``"q1"`` … ``"q4"``, ``"R"``, ``"vx"``.
    design : LQRDesign
        The current design.
    fixed, scheduled : ClosedLoopSweep
        The closed-loop sweeps drawn.
    run : SimulationResult
        The nonlinear run drawn.
    readout : str
        The gains with units and the fixed gain's verdict over the speed range.
    figure : matplotlib.figure.Figure
    """

    #: starting weights to tune from: Q = I for δt; for ΔM (in N·m) 1e6·I, which acts but, held
    #: fixed, gives up above about 42 m/s with Table 1 — something to improve
    DEFAULT_Q = {"delta_t": (1.0, 1.0, 1.0, 1.0), "DeltaM": (1e6, 1e6, 1e6, 1e6)}
    #: slider ranges of the weights, log10 (ΔM is in N·m: its useful weights are ~1e6 larger)
    Q_RANGE = {"delta_t": (-3.0, 5.0), "DeltaM": (2.0, 11.0)}
    DEFAULT_LIMITS = {"delta_t": math.radians(5.0), "DeltaM": 3000.0}

    def __init__(self, model: LinearModel, params: Params, actuator: str, *, Q: Any = None,
                 R: float = 1.0, vx: float = 30.0, speeds: Any = None, scheduled_speeds: Any = None,
                 run_speed: float | None = None, t_end: float = 8.0, dt: float = 0.02,
                 rtol: float = 1e-6, limits: Mapping[str, float] | None = None, dpi: float = DPI,
                 pixel_ratio: float = 1.0, delay: float = 0.03) -> None:
        from . import lqr
        from .simulation import course_sine_steer

        if not isinstance(model, LinearModel):
            raise TypeError(f"LQRTuner: model must be a labkit.LinearModel, got {type(model).__name__}")
        if not isinstance(params, Params):
            raise TypeError(f"LQRTuner: params must be labkit.Params, got {type(params).__name__}")
        if actuator not in self.DEFAULT_Q:
            raise ValueError(f"LQRTuner: actuator must be 'delta_t' or 'DeltaM', got {actuator!r}")
        self.model, self.params, self.actuator = model, params, actuator
        self._lqr, self._steer = lqr, course_sine_steer
        self._speeds = np.linspace(1.0, 50.0, 50) if speeds is None else \
            V.speeds(speeds, "speeds", order="sort", unique=True, min_size=2)
        self._sched_speeds = np.arange(2.0, self._speeds.max() + 1e-9, 2.0) if scheduled_speeds is None \
            else V.speeds(scheduled_speeds, "scheduled_speeds", order="sort", unique=True,
                          max_size=lqr.MAX_SCHEDULED_SPEEDS)
        if self._sched_speeds.size == 0:   # speeds that all lie below 2 m/s
            self._sched_speeds = self._speeds
        q0 = self.DEFAULT_Q[actuator] if Q is None else _weights(Q)
        R, vx = V.positive(R, "R"), V.road_speed(vx, "vx")
        run_speed = None if run_speed is None else V.road_speed(run_speed, "run_speed")
        self._limits = dict(self.DEFAULT_LIMITS if limits is None else limits)
        self._t_end = V.positive(t_end, "t_end", unit="s")
        self._dt, self._rtol = V.positive(dt, "dt", unit="s"), V.positive(rtol, "rtol")
        self._open = stability_sweep(model, params, self._speeds)
        self._open_crit = critical_speed(model, params, v_max=float(self._speeds.max()))
        base = self._open_crit.vx if self._open_crit is not None and self._open_crit.vx > 0 else 30.0
        self._run_speed = float(run_speed) if run_speed is not None else base + 3.0
        from .simulation import simulate

        self._simulate = simulate
        self._uncontrolled = simulate(params, self._run_speed, self._t_end, delta_f=course_sine_steer,
                                      dt=self._dt, rtol=self._rtol)
        lo, hi = self.Q_RANGE[actuator]
        sliders = {f"q{k + 1}": FloatLogSlider(value=q0[k], base=10.0, min=lo, max=hi, step=0.25,
                                               description=f"Q[{k}] {name}", readout_format=".3g")
                   for k, name in enumerate(("vyc", "Ozc", "dGamma", "Gamma"))}
        sliders["R"] = FloatLogSlider(value=float(R), base=10.0, min=-3.0, max=3.0, step=0.25,
                                      description="R", readout_format=".3g")
        top = float(self._speeds.max())
        sliders["vx"] = FloatSlider(value=float(vx), min=5.0 if top > 5.0 else float(self._speeds[0]),
                                    max=top, step=1.0,
                                    description="design vx [m/s]", readout_format=".0f")
        for s in sliders.values():
            s.style.description_width = "9em"
            s.layout.width = "30em"
        self._design = None
        self._fixed = self._sched_sweep = None
        self._run = None
        self._weights: tuple[float, ...] = ()
        figure = Figure(figsize=(10.0, 3.4), layout="constrained")
        self._build(figure)
        super().__init__(sliders, figure, css_class="labkit-lqr-tuner",
                         dynamic=[self._fixed_line, self._sched_line, self._crit_line,
                                  self._design_line, self._gamma_line, self._effort_line,
                                  *self._limit_lines, self._title_damping, self._title_run,
                                  self._title_effort],
                         readout_label="gain:", dpi=dpi, pixel_ratio=pixel_ratio, delay=delay,
                         legends=self._legend_axes_lqr)

    # -- figure --------------------------------------------------------------------------------
    def _build(self, figure: Figure) -> None:
        ax_d, ax_g, ax_u = figure.subplots(1, 3, width_ratios=(1.3, 1.0, 1.0))
        ax_d.plot(self._open.speeds, self._open.min_damping, color="k", lw=1.2, label="open loop")
        if self._open_crit is not None:
            ax_d.axvline(self._open_crit.vx, color="k", ls=":", lw=1.0)
        color = "C0" if self.actuator == "delta_t" else "C1"
        nan = np.full(2, np.nan)
        (self._fixed_line,) = ax_d.plot(nan, nan, "-", color=color, lw=1.6, label="fixed gain")
        (self._sched_line,) = ax_d.plot(nan, nan, "--", color=color, lw=1.4, label="scheduled")
        self._crit_line = ax_d.axvline(np.nan, color="crimson", ls="--", lw=1.2)
        self._design_line = ax_d.axvline(np.nan, color="0.5", lw=0.8)
        ax_d.axhline(0.0, color="k", lw=0.6)
        ax_d.set_xlim(0.0, float(self._speeds.max()))
        ax_d.set_ylim(-0.3, 1.05)
        ax_d.set_xlabel("speed $v_x$ [m/s]")
        ax_d.set_ylabel(r"smallest $\zeta$ [-]")
        ax_d.grid(True, alpha=0.3)
        ax_d.legend(loc="lower left", fontsize=8)  # moved by the panel should it hide data
        self._title_damping = ax_d.set_title("", fontsize=9)
        run = self._uncontrolled
        ax_g.plot(run.t, np.degrees(run.Gamma), color="0.6", lw=1.0, label="no control")
        (self._gamma_line,) = ax_g.plot(nan, nan, color=color, lw=1.4, label="with the fixed gain")
        top = 1.1 * float(np.degrees(np.abs(run.Gamma).max()))
        ax_g.set_ylim(-top, top)
        ax_g.set_xlim(0.0, self._t_end)
        ax_g.set_xlabel("time $t$ [s]")
        ax_g.set_ylabel(r"hitch angle $\Gamma$ [deg]")
        ax_g.grid(True, alpha=0.3)
        ax_g.legend(loc="lower left", fontsize=8)
        self._legend_axes_lqr = (ax_d, ax_g)
        self._title_run = ax_g.set_title("", fontsize=9)
        # the effort is drawn as a share of a "nice" full scale on fixed axes, so a change of
        # scale moves artists only (a new axis scale would mean redrawing the whole figure)
        if self.actuator == "delta_t":
            self._factor, self._unit, what = math.degrees(1.0), "°", r"trailer steering $\delta_t$"
        else:
            self._factor, self._unit, what = 1e-3, " kN·m", r"yaw moment $\Delta M$"
        (self._effort_line,) = ax_u.plot(nan, nan, color=color, lw=1.4)
        self._limit_lines = [ax_u.axhline(np.nan, color="0.5", ls="--", lw=0.9) for _ in (1, -1)]
        ax_u.axhline(0.0, color="k", lw=0.6)
        ax_u.set_xlim(0.0, self._t_end)
        ax_u.set_ylim(-1.05, 1.05)
        ax_u.set_yticks([-1.0, -0.5, 0.0, 0.5, 1.0], ["−1", "", "0", "", "1"])
        ax_u.set_xlabel("time $t$ [s]")
        ax_u.set_ylabel(what + " / full scale")
        ax_u.grid(True, alpha=0.3)
        self._title_effort = ax_u.set_title("", fontsize=9)
        self._title_effort.set_text("full scale ±0000 kN·m (limit ±0000 kN·m)")
        self._title_damping.set_text("fixed gain unstable at the lowest speeds")
        self._title_run.set_text("nonlinear run at 00.0 m/s, fixed gain (jackknife)")
        figure.draw_without_rendering()
        figure.set_layout_engine("none")
        # the titles change with the sliders but return to earlier strings often (the run's title
        # changes only with vx, the effort's with its 1-2-5 scale): drawn from kept bitmaps, a
        # title costs ~0.05 ms instead of ~5 ms of glyphs
        self._title_damping, self._title_run, self._title_effort = (
            CachedText.replacing(t) for t in (self._title_damping, self._title_run, self._title_effort))

    # -- state ---------------------------------------------------------------------------------
    @property
    def design(self):
        self.settle()
        return self._design

    @property
    def fixed(self):
        self.settle()
        return self._fixed

    @property
    def scheduled(self):
        self.settle()
        return self._sched_sweep

    @property
    def run(self):
        self.settle()
        return self._run

    # -- update --------------------------------------------------------------------------------
    def _update(self, changed: frozenset[str]) -> None:
        lqr = self._lqr
        v = {key: float(s.value) for key, s in self.sliders.items()}
        Q = [v["q1"], v["q2"], v["q3"], v["q4"]]
        d = lqr.design(self.model, self.params, v["vx"], self.actuator, Q, v["R"])
        weights = (*Q, v["R"])
        if self._sched_sweep is not None and weights == self._weights:
            # the scheduled gain depends on Q and R only, not on the design speed
            scheduled = dataclasses.replace(self._sched_sweep, design=d)
        else:
            scheduled = lqr.closed_loop_sweep(self.model, self.params, self._sched_speeds, d,
                                              scheduled=True)
        if self._design is not None and np.array_equal(d.L, self._design.L):
            # the same gain: the same fixed-gain curve and nonlinear run
            fixed, run = dataclasses.replace(self._fixed, design=d), self._run
        else:
            fixed = lqr.closed_loop_sweep(self.model, self.params, self._speeds, d)
            run = self._simulate(self.params, self._run_speed, self._t_end, delta_f=self._steer,
                                 feedback=d, limits=self._limits, dt=self._dt, rtol=self._rtol)
        self._design, self._fixed, self._sched_sweep, self._run = d, fixed, scheduled, run
        self._weights = weights
        self._draw(d, fixed, scheduled, run)

    def _draw(self, d, fixed, scheduled, run) -> None:
        self._fixed_line.set_data(fixed.speeds, fixed.min_damping)
        self._sched_line.set_data(scheduled.speeds, scheduled.min_damping)
        self._design_line.set_xdata([d.vx, d.vx])
        top = float(self._speeds.max())
        crit = fixed.critical
        # the titles say the verdict in short and round (a new string costs ~0.1 ms a glyph to
        # draw; a string drawn before is pasted); the readout says it in full
        if crit is None:
            verdict = f"fixed gain stable up to {top:g} m/s, smallest ζ {fixed.min_damping.min():.2f}"
            title = f"fixed gain stable up to {top:g} m/s"
            self._crit_line.set_xdata([np.nan, np.nan])
        elif crit.vx > 0:
            verdict = f"fixed gain unstable from {crit.vx:.1f} m/s ({crit.kmh:.0f} km/h), {crit.kind}"
            title = f"fixed gain unstable from {crit.vx:.0f} m/s"   # the line marks it exactly
            self._crit_line.set_xdata([crit.vx, crit.vx])
        else:
            verdict = title = "fixed gain unstable at the lowest speeds"
            self._crit_line.set_xdata([crit.vx, crit.vx])
        self._title_damping.set_text(title)
        self._gamma_line.set_data(run.t, np.degrees(run.Gamma))
        effort = getattr(run, self.actuator) * self._factor
        scale = _nice_ceiling(1.15 * float(np.abs(effort).max(initial=0.0)))
        self._effort_line.set_data(run.t, effort / scale)
        limit = self._limits.get(self.actuator)
        text = f"full scale ±{scale:.3g}{self._unit}"
        if limit is not None:
            level = limit * self._factor / scale
            for line, sign in zip(self._limit_lines, (1, -1), strict=True):
                line.set_ydata([sign * level] * 2)
            text += f" (limit ±{limit * self._factor:.3g}{self._unit})"
        self._title_effort.set_text(text)
        self._title_run.set_text(f"nonlinear run at {self._run_speed:.1f} m/s, fixed gain"
                                 + ("" if run.status == "end_time" else f" ({run.status})"))
        name = self.actuator
        gains = ", ".join(f"{g:.4g} {u}" for *_, g, u in d.gain_table())
        self._set_readout(f"{name} = -[{gains}] · [vyc, Ozc, dGamma, Gamma] (designed at {d.vx:g} m/s); "
                          f"{verdict}; "
                          f"scheduled: smallest ζ {scheduled.min_damping.min():.2f}")


def _weights(Q: Any) -> tuple[float, ...]:
    """The four diagonal weights of Q for the sliders: four finite numbers.

    A weight outside a slider's range (zero or negative included) is clamped by the slider with
    a note in the panel, like every other constructor value.
    """
    return tuple(V.real_array(Q, "Q", shape=(4,)).tolist())


def _nice_ceiling(x: float) -> float:
    """The smallest of 1, 2, 5 × 10^k at or above ``x`` (a stable axis scale)."""
    if not x > 0 or not math.isfinite(x):
        return 1.0
    k = math.floor(math.log10(x))
    for m in (1.0, 2.0, 5.0, 10.0):
        if m * 10**k >= x:
            return m * 10**k
    return 10.0 ** (k + 1)
