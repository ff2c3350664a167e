"""Notebook 05's panel: tune the LQR weights, watch the gains, the damping and a nonlinear run."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from .. import _validate as V
from .. import lqr
from .._names import STATE_NAMES
from ..linear_model import LinearModel
from ..params import Params
from ..plots.cached_text import CachedText
from ..plots.control import plot_min_damping
from ..simulation import course_sine_steer, simulate
from ..stability import StabilitySweep, critical_speed, stability_sweep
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

__all__ = ["LQRTuner", "MAX_RUN_SECONDS", "MAX_RUN_POINTS", "RTOL_RANGE"]

#: longest nonlinear run of the tuner [s]: it is simulated again on every slider move (the 8 s
#: default takes about 0.1 s, 60 s about 1 s)
MAX_RUN_SECONDS = 60.0
#: most output points of that run (t_end / dt): more than the figure has pixels across is waste
MAX_RUN_POINTS = 20_000
#: accepted ``rtol`` of that run: tighter costs time on every slider move and shows nothing more
#: at a pixel's resolution; looser than 1e-2 draws a wrong run
RTOL_RANGE = (1e-10, 1e-2)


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
        Parameters of the plant (design and simulation), kept as :attr:`params`.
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
        The run is redone on every slider move: ``t_end`` at most :data:`MAX_RUN_SECONDS`,
        ``t_end / dt`` at most :data:`MAX_RUN_POINTS`, ``rtol`` in :data:`RTOL_RANGE`.
    limits : dict, optional
        Actuator limits, input name -> a positive bound ``a`` (the range ``[-a, a]``, drawn as
        two lines) (default ±5° for δt, ±3 kN·m for ΔM, as notebook 05 argues).
    dpi, pixel_ratio, delay
        As for :class:`Panel`.

    Attributes
    ----------
    sliders : dict
        ``"q1"`` … ``"q4"``, ``"R"``, ``"vx"``.
    params : Params
        The parameters it designs for and simulates: the ``params`` given, which no slider
        changes (unlike :attr:`TrailerExplorer.params <labkit.widgets.TrailerExplorer.params>`,
        the slider-modified ones).
    model : LinearModel
    actuator : str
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

    # state, read after any pending update (see the Attributes above)
    design = settled("_design", "The current design.")
    fixed = settled("_fixed", "The fixed-gain closed-loop sweep drawn.")
    scheduled = settled("_sched_sweep", "The scheduled closed-loop sweep drawn.")
    run = settled("_run", "The nonlinear run drawn.")

    def __init__(self, model: LinearModel, params: Params, actuator: str, *, Q: Any = None,
                 R: float = 1.0, vx: float = 30.0, speeds: Any = None, scheduled_speeds: Any = None,
                 run_speed: float | None = None, t_end: float = 8.0, dt: float = 0.02,
                 rtol: float = 1e-6, limits: Mapping[str, float] | None = None, dpi: float = DPI,
                 pixel_ratio: float = 1.0, delay: float = 0.03) -> None:
        if not isinstance(model, LinearModel):
            raise TypeError(f"LQRTuner: model must be a labkit.LinearModel, got {type(model).__name__}")
        if not isinstance(params, Params):
            raise TypeError(f"LQRTuner: params must be labkit.Params, got {type(params).__name__}")
        if actuator not in self.DEFAULT_Q:
            raise ValueError(f"LQRTuner: actuator must be 'delta_t' or 'DeltaM', got {actuator!r}")
        # every argument is checked before any work (the sweeps, the first run, the figure)
        check_display("LQRTuner", dpi, pixel_ratio, delay)
        self.model, self.params, self.actuator = model, params, actuator
        self._speeds = np.linspace(1.0, 50.0, 50) if speeds is None else panel_speeds(speeds, "speeds")
        self._sched_speeds = np.arange(2.0, self._speeds.max() + 1e-9, 2.0) if scheduled_speeds is None \
            else V.speeds(scheduled_speeds, "scheduled_speeds", order="sort", unique=True,
                          max_size=lqr.MAX_SCHEDULED_SPEEDS,
                          limit_name="labkit.lqr.MAX_SCHEDULED_SPEEDS",
                          advice="use fewer scheduled_speeds (the default, every 2 m/s, draws a "
                          "smooth curve; each is one Riccati equation on every slider move)")
        if self._sched_speeds.size == 0:   # speeds that all lie below 2 m/s
            self._sched_speeds = self._speeds
        q0 = self.DEFAULT_Q[actuator] if Q is None else _weights(Q)
        R, vx = V.positive(R, "R"), V.road_speed(vx, "vx")
        run_speed = None if run_speed is None else V.road_speed(run_speed, "run_speed")
        self._limits = _limits(self.DEFAULT_LIMITS if limits is None else limits)
        self._t_end = V.positive(t_end, "t_end", unit="s")
        self._dt = V.positive(dt, "dt", unit="s")
        self._rtol = V.in_range(rtol, "rtol", *RTOL_RANGE)
        V.at_most(self._t_end, MAX_RUN_SECONDS,
                  f"LQRTuner: t_end = {self._t_end:g} s is simulated again on every slider move",
                  "shorten t_end (the default 8 s shows the manoeuvre and its end)",
                  limit_name="labkit.widgets.lqr_tuner.MAX_RUN_SECONDS")
        V.at_most(self._t_end / self._dt, MAX_RUN_POINTS,
                  f"LQRTuner: t_end = {self._t_end:g} s with dt = {self._dt:g} s is "
                  f"{self._t_end / self._dt:.3g} output points of the run drawn on every slider move",
                  "raise dt (0.02 s draws an 8 s run with 400 points)",
                  limit_name="labkit.widgets.lqr_tuner.MAX_RUN_POINTS")
        self._open = stability_sweep(model, params, self._speeds)
        self._open_crit = critical_speed(model, params, v_max=float(self._speeds.max()))
        base = self._open_crit.vx if self._open_crit is not None and self._open_crit.vx > 0 else 30.0
        self._run_speed = float(run_speed) if run_speed is not None else base + 3.0
        self._uncontrolled = simulate(params, self._run_speed, self._t_end, delta_f=course_sine_steer,
                                      dt=self._dt, rtol=self._rtol)
        lo, hi = self.Q_RANGE[actuator]
        sliders = {f"q{k + 1}": FloatLogSlider(value=q0[k], base=10.0, min=lo, max=hi, step=0.25,
                                               description=f"Q[{k}] {name}", readout_format=".3g")
                   for k, name in enumerate(STATE_NAMES)}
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
        color = "C0" if self.actuator == "delta_t" else "C1"
        # the open loop (its critical speed marked) as the static reference, and the fixed and
        # scheduled gains as empty lines that each update fills; the fixed gain's critical speed
        # is the panel's own line (an error in the first design then shows in the panel)
        nan = np.full(2, np.nan)
        empty = StabilitySweep(nan, np.full((2, 4), np.nan, complex), np.full((2, 4), np.nan))
        self._damping = plot_min_damping(
            [self._open, empty, empty], ["open loop", "fixed gain", "scheduled"],
            criticals=[self._open_crit, None, None], colors=["k", color, color],
            styles=["-", "-", "--"], widths=[1.2, 1.6, 1.4], ax=ax_d)
        self._fixed_line, self._sched_line = self._damping["lines"][1:]
        self._crit_line = ax_d.axvline(np.nan, color="crimson", ls="--", lw=1.2)
        self._design_line = ax_d.axvline(np.nan, color="0.5", lw=0.8)
        ax_d.set_xlim(0.0, float(self._speeds.max()))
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
        self._title_run.set_text("nonlinear run at 00.0 m/s, fixed gain (outside the tire range)")
        freeze_layout(figure)
        # the titles change with the sliders but return to earlier strings often (the run's title
        # changes only with vx, the effort's with its 1-2-5 scale): drawn from kept bitmaps, a
        # title costs ~0.05 ms instead of ~5 ms of glyphs
        self._title_damping, self._title_run, self._title_effort = (
            CachedText.replacing(t) for t in (self._title_damping, self._title_run, self._title_effort))

    # -- update --------------------------------------------------------------------------------
    def _update(self, changed: frozenset[str]) -> None:
        v = self.values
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
            run = simulate(self.params, self._run_speed, self._t_end, delta_f=course_sine_steer,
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
                                 + ("" if run.status == "end_time" else
                                    " (outside the tire range)" if run.status == "tire_range"
                                    else f" ({run.status})"))
        name = self.actuator
        gains = ", ".join(f"{g:.4g} {u}" for *_, g, u in d.gain_table())
        self._set_readout(f"{name} = -[{gains}] · [{', '.join(STATE_NAMES)}] (designed at {d.vx:g} m/s); "
                          f"{verdict}; "
                          f"scheduled: smallest ζ {scheduled.min_damping.min():.2f}")


def _weights(Q: Any) -> tuple[float, ...]:
    """The four diagonal weights of Q for the sliders: four finite numbers.

    A weight outside a slider's range (zero or negative included) is clamped by the slider with
    a note in the panel, like every other constructor value.
    """
    return tuple(V.real_array(Q, "Q", shape=(4,)).tolist())


def _limits(limits: Any) -> dict[str, float]:
    """The tuner's actuator limits: a dict of input names to one positive bound each."""
    from ..simulation import INPUT_NAMES

    if not isinstance(limits, Mapping):
        raise TypeError(f"LQRTuner: limits must be a dict of input names to positive bounds, e.g. "
                        f"{{'delta_t': 0.087}}, or None for the defaults; got "
                        f"{type(limits).__name__} {V.describe(limits, 40)}")
    out = {}
    for key, value in limits.items():
        if key not in INPUT_NAMES:
            raise ValueError(f"LQRTuner: limits: unknown input {V.describe(key, 40)}; the inputs "
                             f"are {', '.join(INPUT_NAMES)}{V.suggestion(key, INPUT_NAMES)}")
        if np.ndim(value) != 0:
            raise ValueError(f"limits[{key!r}] must be one positive bound a (the panel draws the "
                             f"range [-a, a]), got {V.describe(value, 40)}")
        out[key] = V.positive(value, f"limits[{key!r}]", unit="N·m" if key == "DeltaM" else
                              "N" if key == "Fx" else "rad")
    return out


def _nice_ceiling(x: float) -> float:
    """The smallest of 1, 2, 5 × 10^k at or above ``x`` (a stable axis scale)."""
    if not x > 0 or not math.isfinite(x):
        return 1.0
    k = math.floor(math.log10(x))
    for m in (1.0, 2.0, 5.0, 10.0):
        if m * 10**k >= x:
            return m * 10**k
    return 10.0 ** (k + 1)
