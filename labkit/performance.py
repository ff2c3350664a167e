"""How well a controller does: per-state peak and settling of simulated runs, robustness to the load.

:func:`response_table` condenses runs (no control, trailer steering, torque vectoring) into the
largest excursion of every state and the time it takes to settle, so "which states does each
controller control best?" is answered with numbers.  :func:`robustness_map` applies gains designed
for the nominal trailer to trailers with another mass and inertia or another centre of mass: the
smallest closed-loop damping over speed and the speed up to which each stays stable.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from . import _validate as V
from .linear_model import LinearModel
from .lqr import LQRDesign, closed_loop_sweep
from .params import Params
from .simulation import SimulationResult
from .stability import critical_speed, stability_sweep

__all__ = ["ResponseTable", "RobustnessMap", "response_table", "robustness_map"]

_STATES = ("vy", "Ozc", "dGamma", "Gamma")
# shown as: (heading, unit, factor from SI)
_SHOWN = {"vy": ("v_yc", "m/s", 1.0), "Ozc": ("Ω_zc", "deg/s", math.degrees(1.0)),
          "dGamma": ("Γ̇", "deg/s", math.degrees(1.0)), "Gamma": ("Γ", "deg", math.degrees(1.0))}


@dataclasses.dataclass(frozen=True)
class ResponseTable:
    """Peak and settling time of each state, one row per run.

    Attributes
    ----------
    labels : tuple of str
        One per run.
    peak : ndarray, shape (n_runs, 4)
        Largest ``|x_i|`` over the run, SI units (m/s, rad/s, rad/s, rad), for
        ``[vyc, Ozc, dGamma, Gamma]``.
    settling : ndarray, shape (n_runs, 4)
        Time [s] from ``t_from`` after which ``|x_i|`` stays within ``band`` of its peak;
        ``inf`` when it never does (the run grows, stops early, or is still outside at its end).
    t_from : float
        Start of the settling clock [s] (the end of the manoeuvre).
    band : float
        Settling band as a share of the peak [-].
    """

    labels: tuple[str, ...]
    peak: np.ndarray
    settling: np.ndarray
    t_from: float
    band: float

    def _cells(self) -> tuple[list[str], list[list[str]]]:
        head = ["run"] + [f"peak {_SHOWN[s][0]} [{_SHOWN[s][1]}]" for s in _STATES] + \
               [f"settling {_SHOWN[s][0]} [s]" for s in _STATES]
        rows = []
        for k, label in enumerate(self.labels):
            peaks = [f"{self.peak[k, i] * _SHOWN[s][2]:.3g}" for i, s in enumerate(_STATES)]
            settle = [f"{v:.1f}" if np.isfinite(v) else "never" for v in self.settling[k]]
            rows.append([label, *peaks, *settle])
        return head, rows

    def _repr_markdown_(self) -> str:
        head, rows = self._cells()
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        lines += ["| " + " | ".join(r) + " |" for r in rows]
        note = (f"\n\nSettling: time after t = {self.t_from:.2f} s until the state stays within "
                f"{100 * self.band:g} % of its peak.")
        return "\n".join(lines) + note

    def __repr__(self) -> str:
        head, rows = self._cells()
        widths = [max(len(r[c]) for r in [head, *rows]) for c in range(len(head))]
        return "\n".join("  ".join(cell.ljust(w) for cell, w in zip(r, widths, strict=True)).rstrip()
                         for r in [head, *rows])


@dataclasses.dataclass(frozen=True)
class RobustnessMap:
    """Fixed gains on trailers they were not designed for.

    Attributes
    ----------
    name : {"trailer_scale", "l2t"}
        What was varied: mt and It scaled by one factor, or the CoM moved (L_t kept).
    values : ndarray, shape (m,)
        The factors [-] or l2t values [m].
    labels : tuple of str
        The controllers (``"no control"`` for the open loop).
    speeds : ndarray, shape (n,)
        The speeds the damping is taken over [m/s].
    min_damping : ndarray, shape (k, m)
        Smallest damping ratio over all modes and speeds, per controller and value [-].
    v_stable : ndarray, shape (k, m)
        The speed up to which the closed loop stays stable [m/s] (its critical speed), ``inf``
        when stable up to the top of ``speeds``; 0 when unstable already at the lowest speeds.
    nominal : float
        The value of the nominal trailer (1 or the Table 1 l2t).
    """

    name: str
    values: np.ndarray
    labels: tuple[str, ...]
    speeds: np.ndarray
    min_damping: np.ndarray
    v_stable: np.ndarray
    nominal: float


def response_table(runs: Sequence[Any], labels: Sequence[str], t_from: float = 0.0,
                   band: float = 0.05) -> ResponseTable:
    """Per-state peak and settling time of simulated runs.

    Parameters
    ----------
    runs : sequence of SimulationResult
    labels : sequence of str
        One per run.
    t_from : float
        Start of the settling clock [s], for example the end of the steering input.
    band : float
        Settling band as a share of each state's peak [-], in (0, 1).

    Returns
    -------
    ResponseTable

    Raises
    ------
    TypeError, ValueError
        Naming the run or label that is not a SimulationResult or text, a count of labels that
        does not match, a ``band`` outside (0, 1) or a ``t_from`` that is not a number.
    """
    if isinstance(runs, SimulationResult):
        runs = [runs]
    if isinstance(labels, str):
        labels = [labels]
    try:
        runs, labels = list(runs), tuple(labels)
    except TypeError:
        raise TypeError(f"runs and labels must be lists (of SimulationResult, of str), got "
                        f"{type(runs).__name__} and {type(labels).__name__}") from None
    if not runs:
        raise ValueError("runs must hold at least one SimulationResult (from labkit.simulate), got none")
    for k, run in enumerate(runs):
        V.instance(run, f"runs[{k}]", SimulationResult, "a SimulationResult (from labkit.simulate "
                   "or labkit.simulate_linear)")
    for k, label in enumerate(labels):
        V.instance(label, f"labels[{k}]", str, "text (the name of the run)")
    if len(runs) != len(labels):
        raise ValueError(f"labels: {len(labels)} label(s) for {len(runs)} run(s)")
    t_from = V.real(t_from, "t_from", unit="s")
    band = V.in_range(band, "band", 0.0, 1.0, low_open=True, high_open=True)
    peak = np.zeros((len(runs), 4))
    settling = np.full((len(runs), 4), np.inf)
    for k, run in enumerate(runs):
        x = np.abs(run.x)
        peak[k] = x.max(axis=0)
        if run.status != "end_time":
            continue   # a run that stopped early (a jackknife) has not settled
        for i in range(4):
            outside = np.nonzero(x[:, i] > band * peak[k, i])[0]
            if peak[k, i] == 0:
                settling[k, i] = 0.0
            elif outside[-1] < len(run.t) - 1:
                settling[k, i] = max(0.0, float(run.t[outside[-1] + 1]) - t_from)
    return ResponseTable(labels, peak, settling, float(t_from), float(band))


def robustness_map(model: Any, params: Params, designs: Mapping[str, LQRDesign | None], name: str,
                   values: Any, speeds: Any) -> RobustnessMap:
    """Minimum damping over speed and stable speed range of fixed gains on changed trailers.

    Parameters
    ----------
    model : LinearModel
    params : Params
        The nominal parameters (the gains were designed for these).
    designs : mapping label -> LQRDesign or None
        The controllers; None is the uncontrolled car–trailer.
    name : {"trailer_scale", "l2t"}
        ``"trailer_scale"`` multiplies mt and It (:meth:`Params.scale_trailer`); ``"l2t"`` moves
        the trailer's CoM keeping L_t (:meth:`Params.with_trailer_com`).
    values : array_like, shape (m,)
    speeds : array_like, shape (n,)
        Speeds [m/s]; the top one is the highest speed checked for stability.

    Returns
    -------
    RobustnessMap

    Raises
    ------
    TypeError, ValueError
        Naming the argument: ``designs`` not a mapping of labels to LQRDesign or None, an
        unknown ``name``, no ``values``, ``speeds`` empty or outside the road-speed range.
    """
    V.instance(model, "model", LinearModel, "a labkit.LinearModel")
    V.instance(params, "params", Params, "a labkit.Params (from load_params)")
    vary = {"trailer_scale": params.scale_trailer, "l2t": params.with_trailer_com}
    name = V.choice(name, "name", vary)
    values = V.real_array(values, "values", ndim=1, min_size=1)
    speeds = V.speeds(speeds, "speeds", order="sort", unique=True)
    v_max = float(speeds.max())
    _check_designs(designs)
    labels = tuple(designs)
    zeta = np.zeros((len(labels), values.size))
    v_ok = np.zeros_like(zeta)
    for j, value in enumerate(values):
        p = vary[name](float(value))
        for k, label in enumerate(labels):
            d = designs[label]
            if d is None:
                sweep, crit = stability_sweep(model, p, speeds), critical_speed(model, p, v_max)
            else:
                sweep = closed_loop_sweep(model, p, speeds, d)
                crit = sweep.critical
            zeta[k, j] = sweep.min_damping.min()
            v_ok[k, j] = np.inf if crit is None else crit.vx
    nominal = 1.0 if name == "trailer_scale" else params.l2t
    return RobustnessMap(name, values, labels, speeds, zeta, v_ok, nominal)



def _check_designs(designs: Any) -> None:
    if not isinstance(designs, Mapping):
        raise TypeError(f"designs must be a mapping of labels to LQRDesign or None (None: no "
                        f"control), e.g. {{'no control': None, 'δt': ctrl_t}}, got "
                        f"{type(designs).__name__} {V.describe(designs, 40)}")
    if not designs:
        raise ValueError("designs must hold at least one controller (or None for no control), got none")
    for label, d in designs.items():
        if d is not None and not isinstance(d, LQRDesign):
            raise TypeError(f"designs[{label!r}] must be an LQRDesign (from labkit.lqr.design) or "
                            f"None (no control), got {type(d).__name__}")
