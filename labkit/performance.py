"""How well a controller does: per-state peak and settling of simulated runs, robustness to the load.

:func:`response_table` condenses runs (no control, trailer steering, torque vectoring) into the
largest excursion of every state and the time it takes to settle, so "which states does each
controller control best?" is answered with numbers.  :func:`effort_report` says of each
controlled run how hard its actuator worked, how long it sat at its limit, what is left of the
hitch angle later, and for a run that ended early when and why.  :func:`robustness_map` applies gains designed
for the nominal trailer to trailers with another mass and inertia or another centre of mass: the
smallest closed-loop damping over speed and the speed up to which each stays stable.
:func:`describe_swing` says what is left of a run's hitch-angle swing after a time, or why the run
ended first (notebook 03's slippery-road release, whose outcome depends on the parameters).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from . import _validate as V
from ._names import STATE_NAMES
from .linear_model import LinearModel, ModelError
from .lqr import LQRDesign, closed_loop_sweep
from .params import Params, ParamsError
from .simulation import INPUT_NAMES, SimulationResult
from .stability import MAX_MAP_POINTS, critical_speed, stability_sweep

__all__ = ["ResponseTable", "RobustnessMap", "EffortReport", "response_table", "robustness_map",
           "effort_report", "describe_swing", "MAX_CLOSED_LOOPS"]

#: most (controller, value) pairs of one :func:`robustness_map`: each is a critical-speed search
#: (about 5-7 ms here under load), so 1000 take some 5-10 s; its eigenvalue problems (pairs × speeds)
#: are bounded by :data:`labkit.stability.MAX_MAP_POINTS`, as a damping map's
MAX_CLOSED_LOOPS = 1000

# shown as: (heading, unit, factor from SI)
_UNITS = {"delta_f": "rad", "delta_t": "rad", "DeltaM": "N·m", "Fx": "N"}
_SHOWN = {"vyc": ("v_yc", "m/s", 1.0), "Ozc": ("Ω_zc", "deg/s", math.degrees(1.0)),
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
        head = ["run"] + [f"peak {_SHOWN[s][0]} [{_SHOWN[s][1]}]" for s in STATE_NAMES] + \
               [f"settling {_SHOWN[s][0]} [s]" for s in STATE_NAMES]
        rows = []
        for k, label in enumerate(self.labels):
            peaks = [f"{self.peak[k, i] * _SHOWN[s][2]:.3g}" for i, s in enumerate(STATE_NAMES)]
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
        does not match, a ``band`` outside (0, 1), a ``t_from`` that is not a number or lies
        outside a run's time span (before its start, or after the end of a run that ran to its
        end time: the settling clock would start where there is no run).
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
    _within_runs(t_from, "t_from", runs, labels)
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


#: the largest trailer_scale of robustness_map (a trailer 1000 times Table 1's is far beyond any
#: car's; past ~1e150 the characteristic polynomial overflows)
MAX_TRAILER_SCALE = 1000.0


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
        unknown ``name``, no ``values``, ``speeds`` empty or outside the road-speed range; and,
        before any work, a map costlier than :data:`MAX_CLOSED_LOOPS` controllers × values or
        :data:`labkit.stability.MAX_MAP_POINTS` controllers × values × speeds.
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
    loops = len(labels) * values.size
    advice = "use fewer values, speeds or controllers (20 values × 100 speeds draw a smooth map)"
    V.at_most(loops, MAX_CLOSED_LOOPS,
              f"robustness_map: {len(labels)} controller(s) × {values.size} values is {loops} "
              "closed loops, each a critical-speed search (about 5-10 ms)", advice,
              limit_name="labkit.performance.MAX_CLOSED_LOOPS")
    V.at_most(loops * speeds.size, MAX_MAP_POINTS,
              f"robustness_map: {len(labels)} controller(s) × {values.size} values × {speeds.size} "
              f"speeds is {loops * speeds.size} eigenvalue problems (about 5 µs each)", advice,
              limit_name="labkit.stability.MAX_MAP_POINTS")
    zeta = np.zeros((len(labels), values.size))
    v_ok = np.zeros_like(zeta)
    if name == "trailer_scale" and np.any((values <= 0) | (values > MAX_TRAILER_SCALE)):
        j = int(np.flatnonzero((values <= 0) | (values > MAX_TRAILER_SCALE))[0])
        raise ValueError(f"robustness_map: values[{j}] = {values[j]:g}: a trailer_scale must be "
                         f"positive and at most {MAX_TRAILER_SCALE:g} (it multiplies mt and It; 1 is "
                         "Table 1's trailer; labkit.performance.MAX_TRAILER_SCALE)")
    for j, value in enumerate(values):
        try:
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
        except (ParamsError, ModelError) as exc:
            raise ValueError(f"robustness_map: values[{j}] = {value:g} ({name}) gives a trailer "
                             f"that cannot be analysed: {exc}; use values nearer the nominal "
                             f"{1.0 if name == 'trailer_scale' else params.l2t:g}") from None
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


#: shown as: (what the actuator is, unit, factor from SI)
_EFFORT = {"delta_t": ("trailer steering", "°", math.degrees(1.0)),
           "DeltaM": ("yaw moment", " kN·m", 1e-3)}
_STOPPED = {"jackknife": "the hitch angle passed 90° (jackknife)",
            "low_speed": "the speed fell below 1 mm/s",
            "tire_range": "outside the tire model's range: an axle's slip angle passed 90°",
            "solver_failure": "the integrator gave up"}


@dataclasses.dataclass(frozen=True)
class EffortReport:
    """How hard each run's actuator worked, and what it achieved (see :func:`effort_report`).

    Attributes
    ----------
    labels : tuple of str
    actuators : tuple of str or None
        ``"delta_t"`` or ``"DeltaM"``: the input each run's feedback drove (None: no control).
    peak : ndarray, shape (n,)
        Largest ``|u|`` of that input [rad or N·m].
    at_limit : ndarray, shape (n,)
        Time the input spent at its limit [s] (NaN for a run without a limit).
    residual : ndarray, shape (n,)
        Largest ``|Γ|`` from ``t_after`` on [rad] (NaN when the run ended before).
    status, t_stop : tuple
        Why and when each run ended (as :class:`labkit.SimulationResult`).
    t_after : float
    """

    labels: tuple[str, ...]
    actuators: tuple[str | None, ...]
    peak: np.ndarray
    at_limit: np.ndarray
    residual: np.ndarray
    status: tuple[str, ...]
    t_stop: tuple[float, ...]
    t_after: float

    @property
    def stopped(self) -> tuple[str, ...]:
        """Labels of the runs that ended before their end time."""
        return tuple(lab for lab, st in zip(self.labels, self.status, strict=True) if st != "end_time")

    def lines(self) -> list[str]:
        """One sentence per run."""
        width = max(len(lab) for lab in self.labels)
        out = []
        for k, label in enumerate(self.labels):
            name = self.actuators[k]
            what, unit, factor = _EFFORT.get(name, ("", "", 1.0))
            effort = f"{_number(self.peak[k] * factor)}{unit} of {what}" if name else "no control"
            if self.status[k] != "end_time":
                verb = "the command needed" if np.isnan(self.at_limit[k]) else "the actuator gave"
                need = f": {verb} up to {effort}" if name else ""
                out.append(f"{label:<{width}}  stopped at {self.t_stop[k]:.2f} s "
                           f"({_STOPPED.get(self.status[k], self.status[k])}){need}")
                continue
            limit = "" if np.isnan(self.at_limit[k]) else f", at its limit for {self.at_limit[k]:.2f} s"
            left = ("" if np.isnan(self.residual[k]) else
                    f"; |Γ| after {self.t_after:g} s: up to {math.degrees(self.residual[k]):.2f}°")
            out.append(f"{label:<{width}}  up to {effort}{limit}{left}")
        return out

    def __repr__(self) -> str:
        return "\n".join(self.lines())


def effort_report(runs: Sequence[Any], labels: Sequence[str], limits: Sequence[Any] | None = None,
                  t_after: float = 4.0) -> EffortReport:
    """The actuator effort of controlled runs, whether the limit bit, and how they ended.

    Parameters
    ----------
    runs : sequence of SimulationResult
        Controlled runs (trailer steering or torque vectoring; a run without feedback is
        reported as "no control").
    labels : sequence of str
        One per run.
    limits : sequence of (dict or None), optional
        The ``limits`` each run was simulated with (None: unlimited), one per run: as
        :func:`labkit.simulate` takes them, input name -> a positive bound ``a`` (the range
        ``[-a, a]``) or a pair ``(low, high)`` with ``low < high``.
    t_after : float
        From when on the hitch angle left is measured [s]; within the time span of every run
        that ran to its end time.

    Returns
    -------
    EffortReport
        Its ``repr`` is one sentence per run, e.g. ``"δt unlimited  stopped at 0.18 s (the speed
        fell below 1 mm/s): the command needed up to 1485° of trailer steering"``.

    Raises
    ------
    TypeError, ValueError
        Naming the argument: a run that is not a SimulationResult, counts that do not match, a
        limit that is not None or a dict of input names to positive bounds (or ``(low,
        high)`` pairs), a ``t_after`` that is not a number or lies outside a run's time span.
    """
    if isinstance(runs, SimulationResult):
        runs = [runs]
    if isinstance(labels, str):
        labels = [labels]
    try:
        runs, labels = list(runs), tuple(str(s) for s in labels)
        limits = [None] * len(runs) if limits is None else list(limits)
    except TypeError:
        raise TypeError(f"runs, labels and limits must be lists (of SimulationResult, of str, of "
                        f"dict or None), got {type(runs).__name__}, {type(labels).__name__} and "
                        f"{type(limits).__name__}") from None
    if not runs:
        raise ValueError("runs must hold at least one SimulationResult (from labkit.simulate), got none")
    for k, run in enumerate(runs):
        V.instance(run, f"runs[{k}]", SimulationResult, "a SimulationResult (from labkit.simulate "
                   "or labkit.simulate_linear)")
    if not len(runs) == len(labels) == len(limits):
        raise ValueError(f"effort_report: {len(runs)} run(s), {len(labels)} label(s) and "
                         f"{len(limits)} limit(s): give one of each per run")
    bounds = [_bounds(lim, f"limits[{k}]") for k, lim in enumerate(limits)]
    t_after = V.real(t_after, "t_after", unit="s")
    _within_runs(t_after, "t_after", runs, labels)
    actuators, peak, at_limit, residual = [], [], [], []
    for run, lim in zip(runs, bounds, strict=True):
        name = next((n for n in ("delta_t", "DeltaM") if np.any(getattr(run, n) != 0)), None)
        signed = getattr(run, name) if name else np.zeros(1)
        u = np.abs(signed)
        actuators.append(name)
        peak.append(float(u.max()))
        bound = lim.get(name) if name else None
        if bound is None:
            at_limit.append(np.nan)
        else:
            # the applied input sits at a bound (to rounding) while the limit holds it
            low, high = bound
            tol = 1e-9 * max(abs(low), abs(high))
            held = (signed >= high - tol) | (signed <= low + tol)
            at_limit.append(float(np.sum(np.diff(run.t)[held[:-1]])))
        late = run.t >= t_after
        residual.append(float(np.abs(run.Gamma[late]).max()) if late.any() and run.status == "end_time"
                        else np.nan)
    return EffortReport(labels, tuple(actuators), np.array(peak), np.array(at_limit),
                        np.array(residual), tuple(r.status for r in runs),
                        tuple(r.t_stop for r in runs), float(t_after))


def _bounds(limits: Any, name: str) -> dict[str, tuple[float, float]]:
    """One run's ``limits`` (None or a dict as :func:`labkit.simulate` takes it) as
    ``{input: (low, high)}``; a ValueError or TypeError naming ``name`` and the entry otherwise."""
    if limits is None:
        return {}
    if not isinstance(limits, Mapping):
        raise TypeError(f"{name} must be None (no limit) or a dict of input names to bounds, as "
                        f"the run was simulated with, e.g. {{'delta_t': 0.087}}; got "
                        f"{type(limits).__name__} {V.describe(limits, 40)}")
    out = {}
    for key, value in limits.items():
        where = f"{name}[{key!r}]"
        if key not in INPUT_NAMES:
            raise ValueError(f"{name}: unknown input {V.describe(key, 40)}; the inputs are "
                             f"{', '.join(INPUT_NAMES)}{V.suggestion(key, INPUT_NAMES)}")
        if np.ndim(value) == 0 and not isinstance(value, (str, bytes)):
            bound = V.positive(value, where, unit=_UNITS[key])
            out[key] = (-bound, bound)
        else:
            pair = V.real_array(value, where, what="a positive bound or a pair (low, high)")
            if pair.shape != (2,):
                raise ValueError(f"{where} must be a positive bound a (the range [-a, a]) or a "
                                 f"pair (low, high), got shape {pair.shape}")
            out[key] = V.interval(pair.tolist(), where, unit=_UNITS[key])
    return out


def _within_runs(t: float, name: str, runs: Sequence[SimulationResult],
                 labels: Sequence[str]) -> None:
    """Refuse a time outside a run's span: before its start, or after the end of a run that ran
    to its end time (one that stopped early has no later part to measure, and says so)."""
    for k, (run, label) in enumerate(zip(runs, labels, strict=True)):
        start, end = float(run.t[0]), float(run.t[-1])
        if t < start or (run.status == "end_time" and t > end):
            raise ValueError(f"{name} = {t:g} s is outside runs[{k}] ({label!r}), which runs from "
                             f"{start:g} s to {end:g} s: give a time within the run (for example "
                             "the end of the steering input), or simulate for longer")


def _number(x: float) -> str:
    """Three significant digits, without an exponent up to 1e6."""
    return f"{x:.0f}" if 100 <= abs(x) < 1e6 else f"{x:.3g}"


def describe_swing(run: SimulationResult, t_after: float = 10.0) -> str:
    """What is left of a run's hitch-angle swing after ``t_after``, or why the run ended first.

    Notebook 03 releases the trailer from a large hitch angle on a slippery road; whether the
    swing persists, dies out or the car spins depends on the parameters, so the notebook prints
    this sentence instead of assuming one outcome.

    Parameters
    ----------
    run : SimulationResult
    t_after : float
        Time from which the swing is measured [s] (positive).

    Returns
    -------
    str
        ``"the hitch angle still swings by up to ±X° after T s (it started at Y°)"``, or, for a
        run that ended before ``t_after``, when and why: a car that stopped moving forward while
        still sliding (it spun), a jackknife, or the integrator's message.

    Raises
    ------
    TypeError, ValueError
        For ``run`` that is not a SimulationResult, or a ``t_after`` that is not a positive
        number, naming the argument.
    """
    if not isinstance(run, SimulationResult):
        raise TypeError(f"describe_swing: run must be a SimulationResult (from labkit.simulate), "
                        f"got {type(run).__name__}")
    t_after = V.positive(t_after, "t_after", unit="s")
    start = math.degrees(abs(float(run.Gamma[0])))
    late = run.t > t_after
    if run.t_stop > t_after and late.any():
        peak = math.degrees(float(np.abs(run.Gamma[late]).max()))
        return (f"the hitch angle still swings by up to ±{peak:.0f}° after {t_after:g} s "
                f"(it started at {start:.0f}°)")
    head = f"the run ended at {run.t_stop:.1f} s, before {t_after:g} s: "
    if run.status == "low_speed":
        speed = float(np.hypot(run.vx[-1], run.vyc[-1]))
        turn = math.degrees(float(run.psi_c[-1] - run.psi_c[0]))
        return head + (f"the car no longer moved forward although it still slid at {speed:.1f} m/s, "
                       f"turned by {turn:+.0f}° — the swing did not die out, the car–trailer spun")
    if run.status == "jackknife":
        return head + "the hitch angle passed 90° (the car–trailer jackknifed)"
    return head + run.message
