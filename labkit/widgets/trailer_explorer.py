"""Notebook 04's panel: move the trailer's centre of mass and scale its mass, watch stability."""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from .. import _validate as V
from ..linear_model import LinearModel
from ..params import Params
from ..plots.legend import LOCATIONS, legend_covers
from ..plots.stability import MODE_COLORS, coinciding_modes, mode_name, plot_damping, plot_locus
from ..stability import CriticalSpeed, critical_speed, damping_ratio, stability_sweep
from .panel import (
    DPI,
    FloatLogSlider,
    FloatSlider,
    Panel,
    check_display,
    freeze_layout,
    panel_speeds,
    settled,
)

__all__ = ["TrailerExplorer"]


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
        Speeds of the damping sweep [m/s], at least two and at most
        :data:`~labkit.widgets.panel.MAX_PANEL_SPEEDS` (taken sorted, repeats dropped); the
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
        The current parameters: ``base_params`` with the CoM moved and the mass scaled as the
        ``l2t`` and ``trailer_scale`` sliders say now (what the figure shows).  Unlike
        :attr:`LQRTuner.params <labkit.widgets.LQRTuner.params>`, it changes with the sliders.
    base_params : Params
        The ``params`` given, unchanged: what the sliders modify.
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

    # state, read after any pending update (see the Attributes above)
    params = settled("_params", "The current parameters, as the sliders modify ``base_params``.")
    critical = settled("_critical", "Their critical speed (None: stable up to ``v_max``).")
    sweep = settled("_sweep", "The damping sweep drawn.")
    marked = settled("_marked", "The eigenvalues at the ``vx`` slider [1/s], sorted.")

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
        check_display("TrailerExplorer", dpi, pixel_ratio, delay)   # before any work
        self.model, self.base_params, self.v_max = model, params, V.road_speed(v_max, "v_max")
        self._speeds = np.arange(1.0, 80.25, 0.5) if speeds is None else panel_speeds(speeds, "speeds")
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
        self._legend = None  # made by each sweep update (its entries follow the curves)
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
        # the layout, made once, is made for the longest texts
        self._crit_text.set_text("critical speed: 00.00 m/s (000.0 km/h), oscillatory at 0.00 Hz")
        freeze_layout(figure)

    def _update(self, changed: frozenset[str]) -> None:
        values = self.values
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
        # the legend goes where it hides no curve and no mark: placed anew with a new sweep, and
        # moved when a vx move brings the marks under it
        if changed & {"l2t", "trailer_scale"} or legend_covers(self._legend.get_window_extent(),
                                                                self._legend.axes):
            self._draw_legend(self._shown)
            self._touch(0)

    def _draw_sweep(self) -> None:
        sweep, crit = self._sweep, self._critical
        # one line per visible curve (modes with the same ζ at every speed are one curve), each
        # on the line (and so in the colour) whose curve it continues
        groups = coinciding_modes(sweep.damping)
        curves = [sweep.damping[:, group[0]] for group in groups]
        drawn = [np.asarray(line.get_ydata(), float) for line in self._modes]
        nan = np.full(len(sweep.speeds), np.nan)
        names = {id(curve): mode_name(group) for curve, group in zip(curves, groups, strict=True)}
        shown = []
        for line, curve in zip(self._modes, _continue_curves(drawn, curves), strict=True):
            line.set_data(sweep.speeds, nan if curve is None else curve)
            if curve is not None:
                shown.append((line, names[id(curve)]))
        self._shown = shown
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

    def _draw_legend(self, shown: list) -> None:
        """The damping curves' legend, made anew for the curves now shown (their number and
        names change with the sliders), in the first place where it hides none of them."""
        ax = self._modes[0].axes
        # in the order the static plot of notebook 04 lists them: by mode number
        shown = sorted(shown, key=lambda item: int(item[1].split()[1].rstrip(",")))
        handles, labels = [line for line, _ in shown], [name for _, name in shown]
        legend = None
        for loc in (*LOCATIONS, "best"):
            legend = ax.legend(handles, labels, loc=loc, fontsize=8, framealpha=0.9)
            if loc == "best" or not legend_covers(legend.get_window_extent(), ax):
                break
        legend.set_animated(True)  # drawn with the curves, over the cached static picture
        layer = self._layers[0] if hasattr(self, "_layers") else None
        if layer is not None:
            if self._legend in layer:
                layer.remove(self._legend)
            layer.append(legend)
        self._legend = legend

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
