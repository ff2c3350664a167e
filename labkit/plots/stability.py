"""Pictures of the stability analysis: damping ratio over speed, eigenvalue locus, parameter maps.

Every function draws a result object of :mod:`labkit.stability` on ``ax`` (a new figure when
``ax`` is None) and returns the artists it made, so a widget can update them in place.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.axes import Axes

from ..stability import CriticalSpeed, DampingMap, StabilitySweep
from ._arguments import AXES, AXES_OR_GRID, checked, each, kind  # noqa: F401
from ._figure import subplots
from .legend import place_legend

__all__ = ["plot_damping", "plot_locus", "plot_damping_map", "coinciding_modes", "mode_colors"]

MODE_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red")


@checked(
    sweep=kind(StabilitySweep, "a StabilitySweep (from labkit.stability_sweep)"),
    critical=kind(CriticalSpeed, "a CriticalSpeed (from labkit.critical_speed) or None", optional=True),
    ax=AXES,
)
def plot_damping(
    sweep: StabilitySweep,
    critical: CriticalSpeed | None = None,
    ax: Axes | None = None,
    label: str | None = None,
    style: str = "o",
    legend: bool = True,
) -> dict[str, Any]:
    """Damping ratio of every eigenvalue against speed (m/s, with a km/h axis on top).

    Modes whose damping ratios agree at every speed (the two eigenvalues of a complex pair, or
    two real ones that both have ζ = 1) would be drawn on top of each other, so only the
    colour drawn last would show: they are drawn as one curve, in one colour, with one legend
    entry naming all of them ("modes 2, 3 (same ζ, one curve)").  The curves are coloured in
    the modes' order at the lowest speed (see :func:`mode_colors`), blue first, so the colours
    do not depend on the order in which the eigenvalue solver returns the eigenvalues.  The
    legend sits where it hides no data point (:func:`labkit.plots.legend.place_legend`),
    outside the axes if need be.

    Parameters
    ----------
    sweep : StabilitySweep
        From :func:`labkit.stability_sweep`.
    critical : CriticalSpeed, optional
        Marked with a vertical line and its value.
    ax : matplotlib Axes, optional
    label : str, optional
        Legend label prefix (useful when several sweeps share an axes).
    style : str
        Marker/line style for the modes; the course plots points (``"o"``).
    legend : bool
        Draw the legend (False when the caller draws one for several plots).

    Returns
    -------
    dict
        ``"modes"``: list of four Line2D (one per tracked mode; a mode drawn by another of its
        group has no data), ``"groups"``: the coinciding modes (:func:`coinciding_modes`),
        ``"zero"``: the ζ = 0 line, ``"critical"``: (Line2D, Text) or None, ``"kmh_axis"``:
        the secondary axis, ``"legend"``: the Legend or None.
    """
    if ax is None:
        _, ax = subplots(figsize=(8, 4.5))
    groups = coinciding_modes(sweep.damping)
    rank = [MODE_COLORS.index(c) for c in mode_colors(sweep)]  # each column's place in line
    by_rank = sorted(groups, key=lambda g: min(rank[k] for k in g))
    colors = {g[0]: MODE_COLORS[i % len(MODE_COLORS)] for i, g in enumerate(by_rank)}
    modes = [None] * sweep.damping.shape[1]
    for group in groups:
        first = group[0]
        name = mode_name(group)
        if label:
            name = f"{label}: {name}"
        for k in group:
            shown = k == first
            (line,) = ax.plot(sweep.speeds if shown else [], sweep.damping[:, k] if shown else [],
                              style, ms=3, color=colors[first] if label is None else None,
                              label=name if shown else f"_mode {k + 1}")
            modes[k] = line
    zero = ax.axhline(0.0, color="k", lw=0.8)
    marks = None
    if critical is not None:
        vline = ax.axvline(critical.vx, color="crimson", ls="--", lw=1.2)
        text = ax.annotate(
            f"$v_{{crit}}$ = {critical.vx:.1f} m/s\n({critical.kmh:.0f} km/h, {critical.kind})",
            xy=(critical.vx, 0.0), xytext=(6, 12), textcoords="offset points", color="crimson",
            fontsize=9,
        )
        marks = (vline, text)
    kmh = damping_over_speed_axes(ax, r"damping ratio $\zeta$ [-]", (-1.05, 1.05))
    drawn = place_legend(ax, fontsize=8) if legend else None
    return {"modes": modes, "groups": groups, "zero": zero, "critical": marks, "kmh_axis": kmh,
            "legend": drawn}


def damping_over_speed_axes(ax: Axes, ylabel: str, ylim: tuple[float, float]) -> Any:
    """Label ``ax`` for a damping ratio over speed (m/s), grid it and add the km/h axis on top,
    which is returned (as :func:`plot_damping` and ``plots.plot_min_damping`` draw).

    The km/h axis has no label line of its own above its numbers: its unit, "km/h", stands at
    the right end of the row of numbers (the returned axis's ``labkit_unit``, a Text).  A title
    set on ``ax`` (a panel's name) then sits right above the numbers, where matplotlib puts a
    title, instead of being stacked over an axis label it would read as one block with.
    """
    ax.set_xlabel("speed $v_x$ [m/s]")
    ax.set_ylabel(ylabel)
    ax.set_ylim(*ylim)
    ax.grid(True, alpha=0.3)
    kmh = ax.secondary_xaxis("top", functions=(lambda v: v * 3.6, lambda k: k / 3.6))

    def number_row(renderer):  # the box of the km/h numbers, found when the figure is drawn
        box = kmh.xaxis.get_tightbbox(renderer)
        return box if box is not None and np.isfinite(box.bounds).all() else ax.bbox

    size = kmh.xaxis.get_ticklabels()[0].get_fontsize() if kmh.xaxis.get_ticklabels() else None
    kmh.labkit_unit = ax.annotate("km/h", xy=(1.0, 0.0), xycoords=number_row, xytext=(4, 0),
                                  textcoords="offset points", ha="left", va="bottom",
                                  fontsize=size, annotation_clip=False)
    return kmh


def mode_name(group: list[int]) -> str:
    """The legend entry of a curve drawn for the modes ``group`` (column indices, from 0):
    "mode 2", or "modes 2, 3 (same ζ, one curve)" for modes whose curves coincide."""
    if len(group) == 1:
        return f"mode {group[0] + 1}"
    return f"modes {', '.join(str(j + 1) for j in group)} (same ζ, one curve)"


def mode_colors(sweep: StabilitySweep) -> list[str]:
    """A colour per tracked mode (column of ``sweep``), by the modes' order at the lowest speed.

    The columns come in the order the eigenvalue solver happens to return them at the first
    speed; ranking the modes by their eigenvalue there (real part, then imaginary part) gives
    every mode the same colour whatever that order was.
    """
    first = sweep.eigenvalues[0]
    rank = np.lexsort((first.imag, first.real))  # rank[i]: column of the i-th mode
    colors = [""] * len(first)
    for i, k in enumerate(rank):
        colors[k] = MODE_COLORS[i % len(MODE_COLORS)]
    return colors


def coinciding_modes(damping: np.ndarray) -> list[list[int]]:
    """Groups of mode indices whose damping ratios agree at every speed (their dots coincide).

    The two eigenvalues of a complex pair have one damping ratio, and two real ones both have
    ζ = 1, so their curves lie exactly on top of each other; 1e-9 is far above the rounding of
    ζ computed from the two conjugate eigenvalues (~1e-15) and far below any visible distance.
    """
    groups: list[list[int]] = []
    for k in range(damping.shape[1]):
        for g in groups:
            if np.allclose(damping[:, g[0]], damping[:, k], rtol=0, atol=1e-9):
                g.append(k)
                break
        else:
            groups.append([k])
    return groups


@checked(sweep=kind(StabilitySweep, "a StabilitySweep (from labkit.stability_sweep)"), ax=AXES)
def plot_locus(sweep: StabilitySweep, ax: Axes | None = None, colorbar: bool = True,
               xlim: tuple[float, float] | None = None) -> dict[str, Any]:
    """Eigenvalues in the complex plane, coloured by speed.

    ``xlim`` (in 1/s) zooms in on the slow modes: the fast real eigenvalues at low speed lie far
    to the left and would otherwise squeeze the interesting part into a few pixels.

    Returns
    -------
    dict
        ``"points"``: the PathCollection, ``"axis"``: the imaginary-axis line, ``"colorbar"``.
    """
    if ax is None:
        _, ax = subplots(figsize=(6.5, 5))
    eig = sweep.eigenvalues
    speeds = np.repeat(sweep.speeds[:, None], eig.shape[1], axis=1)
    points = ax.scatter(eig.real.ravel(), eig.imag.ravel(), c=speeds.ravel(), s=8, cmap="viridis")
    axis = ax.axvline(0.0, color="k", lw=0.8)
    bar = ax.figure.colorbar(points, ax=ax, label="speed $v_x$ [m/s]") if colorbar else None
    ax.set_xlabel(r"Re $\lambda$ [1/s]")
    ax.set_ylabel(r"Im $\lambda$ [rad/s]")
    ax.grid(True, alpha=0.3)
    if xlim is not None:
        ax.set_xlim(*xlim)
        inside = (eig.real >= xlim[0]) & (eig.real <= xlim[1])
        if inside.any():
            top = 1.1 * np.abs(eig.imag[inside]).max()
            ax.set_ylim(-top, top)
    return {"points": points, "axis": axis, "colorbar": bar}


_AXIS_LABELS = {
    "l2t": "trailer CoM to axle $l_{2,t}$ [m]",
    "trailer_scale": "trailer mass and inertia factor [-]",
}


@checked(dmap=kind(DampingMap, "a DampingMap (from labkit.damping_map)"), ax=AXES)
def plot_damping_map(dmap: DampingMap, ax: Axes | None = None, colorbar: bool = True) -> dict[str, Any]:
    """Minimum damping ratio over (parameter, speed), with the stability boundary ζ = 0.

    Returns
    -------
    dict
        ``"mesh"``: the QuadMesh, ``"boundary"``: the ζ = 0 contour set (or None if the map
        never crosses zero), ``"colorbar"``.
    """
    if ax is None:
        _, ax = subplots(figsize=(7, 5))
    mesh = ax.pcolormesh(dmap.speeds, dmap.values, dmap.min_damping, cmap="RdYlGn",
                         vmin=-0.5, vmax=0.5, shading="auto")
    boundary = None
    z = dmap.min_damping
    if z.min() < 0 < z.max():
        boundary = ax.contour(dmap.speeds, dmap.values, z, levels=[0.0], colors="k", linewidths=1.5)
    bar = ax.figure.colorbar(mesh, ax=ax, label=r"min damping ratio $\zeta_{min}$ [-]") if colorbar else None
    ax.set_xlabel("speed $v_x$ [m/s]")
    ax.set_ylabel(_AXIS_LABELS.get(dmap.name, dmap.name))
    return {"mesh": mesh, "boundary": boundary, "colorbar": bar}
