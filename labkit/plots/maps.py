"""Pictures of the parameter studies (:mod:`labkit.studies`): stability boundaries, sensitivities.

Each function draws a result object on ``ax`` (a new figure when ``ax`` is None) and returns the
artists it made.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.axes import Axes

from ..params import PARAMETER_INFO
from ..studies import Sensitivities, StabilityBoundaries
from ._arguments import AXES, AXES_OR_GRID, checked, each  # noqa: F401
from ._arguments import kind as one_of
from ._figure import subplots
from .legend import place_legend

__all__ = ["plot_stability_boundaries", "plot_sensitivities"]

BRANCH_COLORS = {"oscillatory": "tab:blue", "divergent": "tab:red"}
_AXIS_LABELS = {
    "l2t": "trailer CoM ahead of its axle $l_{2,t}$ [m] ($L_t$ kept)",
    "trailer_scale": "factor on trailer mass $m_t$ and inertia $I_t$ [-]",
}


@checked(
    bounds=one_of(StabilityBoundaries, "a StabilityBoundaries (from labkit.studies.stability_boundaries)"),
    ax=AXES,
)
def plot_stability_boundaries(
    bounds: StabilityBoundaries,
    ax: Axes | None = None,
    marks: Sequence[float] = (),
    v_top: float | None = None,
) -> dict[str, Any]:
    """Speed at which each kind of instability starts, against the varied parameter.

    Both branches are drawn (solid where that branch is the critical speed, dashed where the
    other comes first), the region above the critical speed is shaded, the hand-over points are
    marked, and vertical lines mark the values in ``marks`` (e.g. ``(0.0, 0.5)``).  A
    ``trailer_scale`` axis is logarithmic.  km/h on a second axis.

    Parameters
    ----------
    bounds : StabilityBoundaries
        From :func:`labkit.studies.stability_boundaries`.
    ax : Axes, optional
    marks : sequence of float or of (float, str)
        Parameter values to mark, each labelled with its critical speed; a (value, text) pair
        is labelled with the text only (a value whose speed the reader is to find).
    v_top : float, optional
        Upper speed limit of the plot [m/s] (default: ``bounds.v_max``).

    Returns
    -------
    dict
        ``"oscillatory"``, ``"divergent"``: (solid Line2D, dashed Line2D); ``"unstable"``: the
        shaded region; ``"handover"``: list of Line2D markers; ``"marks"``: list of
        (Line2D, Text); ``"kmh_axis"``.
    """
    if ax is None:
        _, ax = subplots(figsize=(8, 4.5))
    x, crit, kinds = bounds.values, bounds.critical, bounds.kind
    branches = {"oscillatory": bounds.oscillatory, "divergent": bounds.divergent}
    # the hand-over points join the two branches: insert them with both branches at that speed
    for value, speed in bounds.handover:
        k = int(np.searchsorted(x, value))
        x = np.insert(x, k, value)
        crit = np.insert(crit, k, speed)
        kinds = np.insert(kinds, k, "both")
        branches = {kind: np.insert(v, k, speed) for kind, v in branches.items()}
    top = bounds.v_max if v_top is None else float(v_top)
    out: dict[str, Any] = {}
    for kind, v in branches.items():
        first = (kinds == kind) | (kinds == "both")
        shown = np.where(first, v, np.nan)
        (solid,) = ax.plot(x, shown, color=BRANCH_COLORS[kind], lw=2.2,
                           label=_label(f"{kind} (the critical speed)", shown, top))
        other = ~first | (kinds == "both")
        shown = np.where(other, v, np.nan)
        (dashed,) = ax.plot(x, shown, color=BRANCH_COLORS[kind], lw=1.2, ls="--",
                            label=_label(f"{kind}, above the other", shown, top))
        out[kind] = (solid, dashed)
    out["unstable"] = ax.fill_between(x, np.where(np.isfinite(crit), crit, top), top,
                                      where=np.isfinite(crit), color="0.92", zorder=0,
                                      label="unstable")
    out["handover"] = []
    for n, (value, speed) in enumerate(bounds.handover):
        (dot,) = ax.plot([value], [speed], "kD", ms=7, zorder=4,
                         label="hand-over (the kind changes)" if n == 0 else "_hand-over")
        ax.annotate(f"hand-over\n{bounds.name} = {value:.3g}, {speed:.0f} m/s", (value, speed),
                    xytext=(10, -4), textcoords="offset points", fontsize=8, va="top")
        out["handover"].append(dot)
    out["marks"] = []
    for mark in marks:
        value, label = (mark, None) if np.isscalar(mark) else (float(mark[0]), str(mark[1]))
        k = int(np.argmin(np.abs(x - value)))
        line = ax.axvline(value, color="0.4", lw=0.9, ls=":")
        v = crit[k]
        if label is None:
            label = f"{bounds.name} = {value:g}\n" + (f"{v:.1f} m/s" if np.isfinite(v) else "stable")
            where = (value, min(v, top) if np.isfinite(v) else top)
        else:  # a name only, at the top: the speed there is for the reader to find
            where = (value, 0.93 * top)
        text = ax.annotate(label, where, xytext=(4, 6), textcoords="offset points", fontsize=8)
        out["marks"].append((line, text))
    if bounds.name == "trailer_scale":
        ax.set_xscale("log", base=2)
    ax.set_xlim(x[0], x[-1])
    ax.set_ylim(0, top)
    unit = PARAMETER_INFO[bounds.name][0] if bounds.name in PARAMETER_INFO else "-"
    ax.set_xlabel(_AXIS_LABELS.get(bounds.name, f"{bounds.name} [{unit}]"))
    ax.set_ylabel("speed where the instability starts [m/s]")
    ax.grid(True, alpha=0.3)
    kmh = ax.secondary_yaxis("right", functions=(lambda v: v * 3.6, lambda k: k / 3.6))
    kmh.set_ylabel("[km/h]")
    place_legend(ax, fontsize=8)
    out["kmh_axis"] = kmh
    return out


@checked(
    sensitivities=each(Sensitivities,
                       "a list of Sensitivities (from labkit.studies.critical_speed_sensitivities)"),
    labels=each(str, "a list of str"),
    ax=AXES,
)
def plot_sensitivities(
    sensitivities: Sequence[Sensitivities],
    labels: Sequence[str],
    ax: Axes | None = None,
) -> dict[str, Any]:
    """Bar chart: percent change of the critical speed per percent change of each parameter.

    Parameters
    ----------
    sensitivities : sequence of Sensitivities
        One or more, from :func:`labkit.studies.critical_speed_sensitivities`, with the same
        parameter names.
    labels : sequence of str
        Legend entry of each (e.g. ``"l2t = 0"``).

    Returns
    -------
    dict
        ``"bars"``: one BarContainer per entry, ``"zero"``: the zero line.
    """
    if len(sensitivities) != len(labels):
        raise ValueError(f"{len(sensitivities)} sensitivities but {len(labels)} labels")
    names = sensitivities[0].names
    if any(s.names != names for s in sensitivities):
        raise ValueError("all sensitivities must be over the same parameters")
    if ax is None:
        _, ax = subplots(figsize=(9, 4))
    n = len(sensitivities)
    width = 0.8 / n
    pos = np.arange(len(names))
    bars = []
    for k, (s, label) in enumerate(zip(sensitivities, labels, strict=True)):
        kind = s.critical.kind
        bars.append(ax.bar(pos + (k - (n - 1) / 2) * width, s.elasticity, width,
                           label=f"{label}: {s.critical.vx:.1f} m/s, {kind}"))
    zero = ax.axhline(0.0, color="k", lw=0.8)
    ticks = [f"${_TEX.get(nm, nm)}$" + ("\n(per % of $L_t$)" if nm == "l2t" else "") for nm in names]
    ax.set_xticks(pos, ticks)
    ax.set_ylabel("% change of $v_{crit}$ per % change [-]")
    ax.grid(True, axis="y", alpha=0.3)
    place_legend(ax, fontsize=8)
    return {"bars": bars, "zero": zero}


def _label(text: str, speeds: np.ndarray, top: float) -> str:
    """The legend label of a branch, or a hidden one when nothing of it is inside the plot."""
    return text if np.any(np.isfinite(speeds) & (speeds <= top)) else f"_{text}"


_TEX = {"mc": "m_c", "Ic": "I_c", "l1c": "l_{1,c}", "l2c": "l_{2,c}", "l3c": "l_{3,c}",
        "mt": "m_t", "It": "I_t", "l1t": "l_{1,t}", "l2t": "l_{2,t}", "kf": "k_f", "kr": "k_r",
        "kt": "k_t"}
