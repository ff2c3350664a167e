"""Pictures of simulated runs: the course's eight time panels, linear vs nonlinear, top views.

Each function draws :class:`labkit.SimulationResult` objects (from :func:`labkit.simulate` or
:func:`labkit.simulation.simulate_linear`) and returns a dict of the artists it made; none calls
``plt.show()``.  Angles are shown in degrees, everything else in SI units.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.layout_engine import ConstrainedLayoutEngine
from matplotlib.patches import Polygon

from .._names import STATE_NAMES
from .._validate import describe, positive
from ..simulation import SimulationResult
from ._arguments import AXES, AXES_OR_GRID, checked, each, kind  # noqa: F401
from ._figure import subplots
from .legend import place_legend

__all__ = ["plot_time_series", "plot_linear_vs_nonlinear", "plot_top_view"]

# (attribute, label, unit, factor to the unit): the eight panels of the course's simulation.m
PANELS = (
    ("delta_f", r"front steering $\delta_f$", "deg", np.degrees),
    ("delta_t", r"trailer steering $\delta_t$", "deg", np.degrees),
    ("DeltaM", r"yaw moment $\Delta M$", "N m", None),
    ("vx", r"speed $v_x$", "m/s", None),
    ("vyc", r"lateral velocity $v_{y,c}$", "m/s", None),
    ("Ozc", r"yaw rate $\Omega_{z,c}$", "deg/s", np.degrees),
    ("dGamma", r"hitch-angle rate $\dot\Gamma$", "deg/s", np.degrees),
    ("Gamma", r"hitch angle $\Gamma$", "deg", np.degrees),
)
CAR_COLOR, TRAILER_COLOR = "tab:blue", "tab:orange"


@checked(axes=AXES_OR_GRID)
def plot_time_series(
    results: SimulationResult | Sequence[SimulationResult],
    labels: Sequence[str] | None = None,
    axes: Any = None,
    **line_kw: Any,
) -> dict[str, Any]:
    r"""The course's eight panels: δf, δt, ΔM, vx, v_yc, Ω_zc, Γ̇, Γ against time, runs overlaid.

    Parameters
    ----------
    results : SimulationResult or sequence of them
        One or several runs (e.g. no control, trailer steering, torque vectoring).
    labels : sequence of str, optional
        Legend entries, one per run (default "run 1", "run 2", ...).  A run that stopped early
        gets its status added, e.g. "(jackknife at 2.96 s)".
    axes : array of 8 Axes, optional
        Where to draw (any shape with 8 axes, in the panel order above); a new 4 × 2 figure
        with a shared time axis when ``None``.
    **line_kw
        Passed to every ``Axes.plot`` call (e.g. ``lw=1``).  With several runs each carries
        its own marker every tenth of its length, staggered, so that runs whose curves
        coincide (the same input, a limit never reached) can all still be seen.

    Returns
    -------
    dict
        ``"axes"``: the 8 Axes (flat array), ``"lines"``: per run a list of its 8 Line2D,
        ``"legend"``: the Legend: above the panels in a new figure (runs often share a panel's
        curve, the δf input for one, so a panel's legend could name a colour hidden there);
        with ``axes`` given, in the panel where the runs differ most, where it hides no data.
    """
    runs = _as_list(results)
    labels = _labels(runs, labels)
    axes = _axes(axes, 8, (4, 2), (10, 9))
    lines = []
    for k, (run, label) in enumerate(zip(runs, labels, strict=True)):
        kw = {"color": f"C{k % 10}", **_run_marks(k, len(runs)), **line_kw}
        row = []
        for ax, (name, _, _, conv) in zip(axes, PANELS, strict=True):
            values = getattr(run, name)
            values = conv(values) if conv else values
            row.append(ax.plot(run.t, values, label=label, **kw)[0])
            if run.status != "end_time":     # mark where an early stop happened
                ax.plot(run.t[-1], values[-1], "x", color=kw["color"], ms=7)
        lines.append(row)
    for ax, (_, text, unit, _) in zip(axes, PANELS, strict=True):
        ax.set_ylabel(f"{text} [{unit}]", fontsize=9)
        ax.grid(True, alpha=0.3)
    for ax in axes[-2:]:
        ax.set_xlabel("time $t$ [s]")
    return {"axes": axes, "lines": lines, "legend": _legend_for_runs(axes, lines)}


@checked(axes=AXES_OR_GRID)
def plot_linear_vs_nonlinear(
    nonlinear: SimulationResult | Sequence[SimulationResult],
    linear: SimulationResult | Sequence[SimulationResult],
    labels: Sequence[str] | None = None,
    axes: Any = None,
) -> dict[str, Any]:
    r"""Overlay nonlinear (solid) and linear (dashed) runs of the same manoeuvre.

    Six panels: δf, vx and the four lateral states v_yc, Ω_zc, Γ̇, Γ.  With one pair of runs each
    lateral panel's title gives the difference measure used by the tests: the largest
    |nonlinear − linear| as a percentage of the linear run's peak.

    Parameters
    ----------
    nonlinear, linear : SimulationResult or sequences of equal length
        Pairs of runs with the same inputs and output times (e.g. several steering amplitudes).
    labels : sequence of str, optional
        One per pair (default "run 1", ...).
    axes : array of 6 Axes, optional
        A new 3 × 2 figure when ``None``.

    Returns
    -------
    dict
        ``"axes"``, ``"nonlinear"`` and ``"linear"``: per pair a list of 6 Line2D, ``"legend"``.
    """
    nl, lin = _as_list(nonlinear, "nonlinear"), _as_list(linear, "linear")
    if len(nl) != len(lin):
        raise ValueError(f"give as many linear as nonlinear runs (got {len(lin)} and {len(nl)})")
    single = labels is None and len(nl) == 1  # one pair: the legend names the models only
    labels = _labels(nl, labels)
    panels = [PANELS[0], PANELS[3], *PANELS[4:]]
    axes = _axes(axes, 6, (3, 2), (10, 7.5))
    nl_lines, lin_lines = [], []
    for k, (a, b, label) in enumerate(zip(nl, lin, labels, strict=True)):
        rows = ([], [])
        for ax, (name, _, _, conv) in zip(axes, panels, strict=True):
            f = conv or (lambda v: v)
            (l1,) = ax.plot(a.t, f(getattr(a, name)), "-", color=f"C{k % 10}",
                            label="nonlinear model" if single else f"{label}, nonlinear")
            (l2,) = ax.plot(b.t, f(getattr(b, name)), "--", color=f"C{k % 10}", lw=1.8,
                            label="linear model" if single else f"{label}, linear")
            rows[0].append(l1)
            rows[1].append(l2)
        nl_lines.append(rows[0])
        lin_lines.append(rows[1])
    for ax, (name, text, unit, _) in zip(axes, panels, strict=True):
        ax.set_ylabel(f"{text} [{unit}]", fontsize=9)
        ax.grid(True, alpha=0.3)
        if len(nl) == 1 and name in STATE_NAMES:
            ax.set_title(f"max difference {_difference(nl[0], lin[0], name):.2g} % of peak",
                         fontsize=8)
    for ax in axes[-2:]:
        ax.set_xlabel("time $t$ [s]")
    legend = place_legend(axes[0], fontsize=8)
    return {"axes": axes, "nonlinear": nl_lines, "linear": lin_lines, "legend": legend}


@checked(result=kind(SimulationResult, "a SimulationResult (from labkit.simulate)"), ax=AXES)
def plot_top_view(
    result: SimulationResult,
    ax: Axes | None = None,
    every: float = 1.0,
    aspect: str = "equal",
    frame: str = "ground",
) -> dict[str, Any]:
    """Car and trailer seen from above, at true scale, with their outlines every ``every`` seconds.

    Parameters
    ----------
    result : SimulationResult
    ax : Axes, optional
        A new figure when ``None``.
    every : float
        Time between drawn outlines [s]; the last point of the run is always drawn.
    aspect : {"equal", "auto"}
        ``"equal"`` (true scale) unless you want the outlines distorted.
    frame : {"ground", "car"}
        ``"ground"``: the whole road, ``X`` along it.  ``"car"``: a frame that moves with the
        car's CoM (translating, not turning), so every outline is drawn over the car's current
        position; the trailer outlines then fan out by exactly its swing relative to the car,
        at true scale, however long the run (later outlines darker).

    Returns
    -------
    dict
        ``"ax"``, ``"car_path"``, ``"trailer_path"`` (Line2D), ``"outlines"``: per drawn time a
        tuple (car Polygon, trailer Polygon, drawbar Line2D).
    """
    every = positive(every, "plot_top_view: every", unit="s")
    if frame not in ("ground", "car"):
        raise ValueError(f"frame must be 'ground' or 'car', got {frame!r}")
    if ax is None:
        _, ax = subplots(figsize=(10, 4) if frame == "ground" else (10, 3.6))
    co_moving = frame == "car"
    sx = result.X if co_moving else np.zeros_like(result.X)
    sy = result.Y if co_moving else np.zeros_like(result.Y)
    (car_path,) = ax.plot(result.X - sx, result.Y - sy, color=CAR_COLOR, lw=1.2,
                          label="car CoM path")
    (trailer_path,) = ax.plot(result.X_t - sx, result.Y_t - sy, color=TRAILER_COLOR, lw=1.2,
                              label="trailer CoM path")
    times = np.arange(0.0, result.t_stop, every)
    idx = sorted({*np.searchsorted(result.t, times).tolist(), len(result.t) - 1})
    outlines = []
    for n, k in enumerate(idx):
        shapes = outline_points(result, k)
        dx = np.array([sx[k], sy[k]])
        # in the co-moving frame later outlines are drawn darker, so the fan reads in time
        alpha = 0.25 + 0.75 * n / max(len(idx) - 1, 1) if co_moving else 1.0
        car = Polygon(shapes["car"] - dx, closed=True, fill=False, ec=CAR_COLOR, lw=0.9, alpha=alpha)
        trailer = Polygon(shapes["trailer"] - dx, closed=True, fill=False, ec=TRAILER_COLOR, lw=0.9,
                          alpha=alpha)
        ax.add_patch(car)
        ax.add_patch(trailer)
        (bar,) = ax.plot(*(shapes["drawbar"] - dx).T, color="0.3", lw=0.9, alpha=alpha,
                         label="_drawbar")
        outlines.append((car, trailer, bar))
    # the legend names what fills the picture, the outlines, first (the darkest, the last one,
    # stands for them all), then the thin paths and the drawbar
    last_car, last_trailer, last_bar = outlines[-1]
    last_car.set_label(f"car, every {every:g} s")
    last_trailer.set_label(f"trailer, every {every:g} s")
    last_bar.set_label("drawbar")
    ax.set_aspect(aspect, adjustable="datalim")
    ax.set_xlabel("$X - X_c(t)$ [m] (a frame moving with the car's CoM)" if co_moving else "$X$ [m]")
    ax.set_ylabel("$Y - Y_c(t)$ [m] (left)" if co_moving else "$Y$ [m] (left)")
    ax.grid(True, alpha=0.3)
    ax.apply_aspect()  # the limits true scale gives, so the legend is placed where they put the data
    # three columns: a wide, low box fits above or below the bodies
    place_legend(ax, fontsize=8, ncol=3,
                 handles=[last_car, last_trailer, last_bar, car_path, trailer_path])
    return {"ax": ax, "car_path": car_path, "trailer_path": trailer_path, "outlines": outlines}


# ---------------------------------------------------------------------------------------------


def outline_points(result: SimulationResult, k: Any) -> dict[str, np.ndarray]:
    """Car and trailer rectangles and the drawbar in ground coordinates at output index ``k``.

    ``k`` is one index (corners of shape (4, 2), drawbar ends (2, 2)) or an array of n indices
    (shapes (n, 4, 2) and (n, 2, 2)) [m].
    """
    p = result.params
    X, Y, psi, Gam = result.X[k], result.Y[k], result.psi_c[k], result.Gamma[k]
    car = _box(X, Y, psi, p.l1c + 0.9, -(p.l2c + 0.9), 0.9)
    hx, hy = X - p.l3c * np.cos(psi), Y - p.l3c * np.sin(psi)
    psi_t = psi + Gam
    # trailer box: from 1.2 m behind the hitch back to 1 m behind the axle
    front, rear = p.l1t - 1.2, -(p.l2t + 1.0)
    xt, yt = hx - p.l1t * np.cos(psi_t), hy - p.l1t * np.sin(psi_t)
    trailer = _box(xt, yt, psi_t, front, rear, 1.0)
    bar_end = np.stack([xt + front * np.cos(psi_t), yt + front * np.sin(psi_t)], axis=-1)
    return {"car": car, "trailer": trailer,
            "drawbar": np.stack([np.stack([hx, hy], axis=-1), bar_end], axis=-2)}


def _box(x, y, psi, front, rear, half):
    """Corners of a rectangle (front, rear along the heading ``psi``, half-width ``half``)."""
    c, s = np.cos(psi)[..., None], np.sin(psi)[..., None]
    along, across = np.array([front, front, rear, rear]), np.array([half, -half, -half, half])
    return np.stack([np.asarray(x)[..., None] + c * along - s * across,
                     np.asarray(y)[..., None] + s * along + c * across], axis=-1)


_RUN_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*", "<", ">")


def _run_marks(k: int, n: int) -> dict[str, Any]:
    """Line style of run ``k`` of ``n``: plain for one run, else a marker of its own every tenth
    of the line's length, staggered so that the markers of coinciding runs do not overlap."""
    if n < 2:
        return {}
    return {"marker": _RUN_MARKERS[k % len(_RUN_MARKERS)], "ms": 4.0,
            "markevery": (0.1 * (k + 0.5) / n, 0.1)}


def _legend_for_runs(axes: np.ndarray, lines: list[list[Any]]) -> Any:
    """One legend entry per run: above the figure's panels, or in the panel where they differ."""
    fig = axes[0].figure
    handles = [row[0] for row in lines]
    if isinstance(fig.get_layout_engine(), ConstrainedLayoutEngine):
        return fig.legend(handles=handles, loc="outside upper center", ncol=min(len(handles), 4),
                          fontsize=8)

    def spread(k: int) -> float:  # the smallest difference between two runs in panel k
        ys = [np.asarray(row[k].get_ydata(), float) for row in lines]
        n = min(len(y) for y in ys)
        scale = max(np.ptp(np.concatenate([y[:n] for y in ys])), 1e-300)
        return min((np.abs(a[:n] - b[:n]).max() / scale for i, a in enumerate(ys) for b in ys[i + 1:]),
                   default=1.0)

    best = max(range(len(axes)), key=spread) if len(lines) > 1 else 0
    return place_legend(axes[best], handles=handles, fontsize=8)


def _as_list(results: Any, name: str = "results") -> list[SimulationResult]:
    if isinstance(results, SimulationResult):
        return [results]
    if isinstance(results, (str, bytes, dict)) or not hasattr(results, "__iter__"):
        raise TypeError(f"{name} must be a SimulationResult (from labkit.simulate) or a list of "
                        f"them, got {type(results).__name__} {describe(results, 40)}")
    runs = list(results)
    if not runs:
        raise ValueError(f"{name}: no runs to plot (an empty list)")
    for k, r in enumerate(runs):
        if not isinstance(r, SimulationResult):
            raise TypeError(f"{name}[{k}] must be a SimulationResult (from labkit.simulate), got "
                            f"{type(r).__name__} {describe(r, 40)}")
    return runs


def _labels(runs: list[SimulationResult], labels: Any) -> list[str]:
    if labels is None:
        labels = [f"run {k + 1}" for k in range(len(runs))]
    labels = [labels] if isinstance(labels, str) else list(labels)
    if len(labels) != len(runs):
        raise ValueError(f"got {len(labels)} labels for {len(runs)} runs")
    return [lab if r.status == "end_time"
            else f"{lab} ({_STOP_WORDS.get(r.status, r.status)} at {r.t_stop:.2f} s)"
            for lab, r in zip(labels, runs, strict=True)]


# a run's status as its legend says it (a status code is not a sentence; the others by their
# name, e.g. "jackknife")
_STOP_WORDS = {"low_speed": "no forward speed left", "solver_failure": "integrator gave up",
               "tire_range": "outside the tire model's range"}


def _axes(axes: Any, n: int, grid: tuple[int, int], size: tuple[float, float]) -> np.ndarray:
    if axes is None:
        _, axes = subplots(*grid, figsize=size, sharex=True, layout="constrained")
    axes = np.asarray(axes, dtype=object).ravel()
    if axes.size != n:
        raise ValueError(f"axes must hold {n} Axes, got {axes.size}")
    return axes


def _difference(a: SimulationResult, b: SimulationResult, name: str) -> float:
    x, y = getattr(a, name), getattr(b, name)
    n = min(len(x), len(y))
    peak = np.abs(y[:n]).max()
    return float(100 * np.abs(x[:n] - y[:n]).max() / peak) if peak > 0 else 0.0
