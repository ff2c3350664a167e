"""Pictures of the control task: closed-loop damping over speed, controlled runs, robustness.

Each function draws result objects of :mod:`labkit.lqr`, :mod:`labkit.performance` or
:mod:`labkit.simulation` on given axes (new ones when None) and returns the artists it made, so a
widget can update them in place.  Actuator effort is shown in readable units: δt in degrees, ΔM in
kN·m.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.axes import Axes

from ..performance import RobustnessMap
from ..stability import CriticalSpeed, StabilitySweep
from ._arguments import AXES, AXES_OR_GRID, checked, each, kind  # noqa: F401
from ._figure import subplots
from .legend import place_legend
from .simulation import plot_time_series
from .stability import damping_over_speed_axes

__all__ = ["plot_min_damping", "plot_control_runs", "plot_robustness", "KNM"]

KNM = 1e-3   # N·m -> kN·m


@checked(
    sweeps=each(StabilitySweep, "a list of StabilitySweep"),
    labels=each(str, "a list of str"),
    criticals=each((CriticalSpeed, type(None)), "a list of CriticalSpeed or None", optional=True),
    ax=AXES,
)
def plot_min_damping(
    sweeps: Sequence[StabilitySweep],
    labels: Sequence[str],
    criticals: Sequence[CriticalSpeed | None] | None = None,
    colors: Sequence[str] | None = None,
    ax: Axes | None = None,
    *,
    styles: Sequence[str] | None = None,
    widths: Sequence[float] | None = None,
) -> dict[str, Any]:
    """The smallest damping ratio at each speed, one line per sweep, critical speeds marked.

    Open loop and closed loops on one plot: a scheduled sweep (``sweep.scheduled``) is drawn
    dashed, a fixed-gain one solid.  A sweep's critical speed is ``criticals[k]`` or, without
    ``criticals``, the sweep's own ``critical`` (open loop: up to the top of the sweep; see
    :class:`labkit.StabilitySweep`); it is marked by a vertical line in the sweep's colour.

    Parameters
    ----------
    sweeps : sequence of StabilitySweep or ClosedLoopSweep
    labels : sequence of str
        One legend label per sweep.
    criticals : sequence of CriticalSpeed or None, optional
        One per sweep (None: not marked); default each sweep's own ``critical``.
    colors : sequence of str, optional
        One colour per sweep (default ``C0``, ``C1``, ...).
    ax : Axes, optional
    styles : sequence of str, optional
        One line style per sweep (default ``"--"`` for a scheduled sweep, ``"-"`` otherwise).
    widths : sequence of float, optional
        One line width per sweep [pt] (default 1.6 each), e.g. a thinner reference line.

    Returns
    -------
    dict
        ``"lines"``: one Line2D per sweep, ``"critical"``: per sweep a Line2D or None,
        ``"zero"``: the ζ = 0 line, ``"legend"``, ``"kmh_axis"``.
    """
    if ax is None:
        _, ax = subplots(figsize=(8, 4.5))
    for name, given in (("labels", labels), ("criticals", criticals), ("colors", colors),
                        ("styles", styles), ("widths", widths)):
        if given is not None and len(given) != len(sweeps):
            raise ValueError(f"{name}: {len(given)} value(s) for {len(sweeps)} sweep(s), one each")
    criticals = list(criticals) if criticals is not None else [s.critical for s in sweeps]
    colors = list(colors) if colors is not None else [f"C{k % 10}" for k in range(len(sweeps))]
    styles = list(styles) if styles is not None else \
        ["--" if getattr(s, "scheduled", False) else "-" for s in sweeps]
    widths = list(widths) if widths is not None else [1.6] * len(sweeps)
    lines, marks = [], []
    for sweep, label, crit, color, ls, lw in zip(sweeps, labels, criticals, colors, styles, widths,
                                                 strict=True):
        (line,) = ax.plot(sweep.speeds, sweep.min_damping, ls, color=color, lw=lw, label=label)
        lines.append(line)
        if crit is not None:
            marks.append(ax.axvline(crit.vx, color=color, ls=":", lw=1.4))
        else:
            marks.append(None)
    zero = ax.axhline(0.0, color="k", lw=0.8)
    kmh = damping_over_speed_axes(ax, r"smallest damping ratio $\zeta_{min}$ [-]", (-0.3, 1.05))
    legend = place_legend(ax, fontsize=8)
    return {"lines": lines, "critical": marks, "zero": zero, "legend": legend, "kmh_axis": kmh}


@checked(axes=AXES_OR_GRID)
def plot_control_runs(
    results: Sequence[Any],
    labels: Sequence[str] | None = None,
    limits: dict[str, float] | None = None,
    axes: Any = None,
    **line_kw: Any,
) -> dict[str, Any]:
    """The course's eight panels for controlled runs, ΔM in kN·m, actuator limits drawn.

    Parameters
    ----------
    results : sequence of SimulationResult
    labels : sequence of str, optional
    limits : dict, optional
        ``{"delta_t": rad, "DeltaM": N·m}``: symmetric limits, drawn as grey dashed lines.
    axes : array of 8 Axes, optional
    **line_kw
        Passed to every line (see :func:`labkit.plots.plot_time_series`).

    Returns
    -------
    dict
        As :func:`labkit.plots.plot_time_series`, plus ``"limits"``: the limit lines.
    """
    art = plot_time_series(results, labels=labels, axes=axes, **line_kw)
    ax_dm = art["axes"][2]
    for line in ax_dm.get_lines():                 # runs and early-stop markers alike
        line.set_ydata(np.asarray(line.get_ydata(), dtype=float) * KNM)
    ax_dm.set_ylabel(r"yaw moment $\Delta M$ [kN m]", fontsize=9)
    ax_dm.relim()
    ax_dm.autoscale_view()
    drawn = []
    for name, k, factor in (("delta_t", 1, np.degrees(1.0)), ("DeltaM", 2, KNM)):
        if limits and name in limits:
            a = float(limits[name]) * factor
            for sign in (1, -1):
                drawn.append(art["axes"][k].axhline(sign * a, color="0.5", ls="--", lw=0.9))
    art["limits"] = drawn
    return art


_XLABELS = {"trailer_scale": "trailer mass and yaw inertia, factor on $m_t$ and $I_t$ [-]",
            "l2t": "trailer CoM ahead of its axle $l_{2,t}$ [m]"}


@checked(
    rmap=kind(RobustnessMap, "a RobustnessMap (from labkit.performance.robustness_map)"),
    axes=AXES_OR_GRID,
)
def plot_robustness(rmap: RobustnessMap, axes: Any = None,
                    colors: Sequence[str] | None = None) -> dict[str, Any]:
    """Smallest damping over speed, and the speed each controller stays stable up to.

    Two panels against the varied quantity; the nominal trailer is marked.  A controller stable
    over the whole speed range is drawn at the top of the lower panel, with a triangle.

    Returns
    -------
    dict
        ``"axes"``, ``"damping"`` and ``"stable"``: one Line2D per controller each.
    """
    if axes is None:
        _, axes = subplots(2, 1, figsize=(7, 6), sharex=True)
    axes = np.asarray(axes).ravel()
    colors = list(colors) if colors is not None else [f"C{k % 10}" for k in range(len(rmap.labels))]
    v_top = float(rmap.speeds.max())
    damp, stable = [], []
    log = rmap.name == "trailer_scale"
    for k, (label, color) in enumerate(zip(rmap.labels, colors, strict=True)):
        damp.append(axes[0].plot(rmap.values, rmap.min_damping[k], "o-", ms=3, color=color,
                                 label=label)[0])
        v = np.where(np.isfinite(rmap.v_stable[k]), rmap.v_stable[k], v_top)
        stable.append(axes[1].plot(rmap.values, v, "o-", ms=3, color=color, label=label)[0])
        top = ~np.isfinite(rmap.v_stable[k])
        if top.any():
            axes[1].plot(rmap.values[top], np.full(top.sum(), v_top), "^", color=color, ms=6)
    for ax in axes[:2]:
        ax.axvline(rmap.nominal, color="0.4", lw=1, ls=":")
        ax.grid(True, alpha=0.3)
        if log:   # factors: equal ratios equally spaced, ticks as plain numbers
            ax.set_xscale("log")
            ticks = [v for v in (0.25, 0.5, 0.7, 1.0, 1.4, 2.0, 4.0)
                     if rmap.values.min() <= v <= rmap.values.max()]
            ax.set_xticks(ticks, [f"×{v:g}" for v in ticks])
            ax.minorticks_off()
    axes[0].axhline(0.0, color="k", lw=0.8)
    axes[0].set_ylabel(r"$\zeta_{min}$ over " + f"{rmap.speeds.min():g}–{v_top:g} m/s [-]")
    place_legend(axes[0], fontsize=8)
    axes[1].set_ylabel("stable up to [m/s]")
    axes[1].set_ylim(0, v_top * 1.08)
    axes[1].set_xlabel(_XLABELS.get(rmap.name, rmap.name))
    axes[1].annotate("nominal", xy=(rmap.nominal, 0.02), xycoords=("data", "axes fraction"),
                     fontsize=8, color="0.4", xytext=(3, 0), textcoords="offset points")
    return {"axes": axes, "damping": damp, "stable": stable}
